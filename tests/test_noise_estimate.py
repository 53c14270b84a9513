"""hypermd.geometry.estimate_noise: the Gaussian noise level of a mesh from the mesh alone, and denoise's report of it."""

import numpy as np
import pytest
import trimesh

from conftest import random_rotation
from hypermd.denoise import main as denoise_main
from hypermd.denoise import trained_gaussian_range
from hypermd.export import save_model
from hypermd.geometry import MeshError, add_gaussian_noise, estimate_noise, noise_levels, save_mesh, vertex_normals
from hypermd.models import create_model


@pytest.fixture(scope="module")
def ball():
    """An icosphere of 20,480 faces: smooth, near-uniform, curved everywhere (bend about 2 degrees per ring)."""
    m = trimesh.creation.icosphere(subdivisions=5)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def loop_estimate(v, f, smooth=2, spread="robust"):
    """The same estimate, vertex by vertex with Python sets and loops (the slow reference)."""
    neighbours = [set() for _ in range(len(v))]
    for a, b, c in f:
        for x, y in ((a, b), (b, c), (c, a)):
            neighbours[x].add(y)
            neighbours[y].add(x)
    normals = vertex_normals(v, f)
    for _ in range(smooth):
        nxt = np.empty_like(normals)
        for i, nb in enumerate(neighbours):
            s = normals[i] + sum((normals[j] for j in nb), np.zeros(3))
            nxt[i] = s / max(np.linalg.norm(s), 1e-300)
        normals = nxt
    heights, terms = [], []
    for i, nb in enumerate(neighbours):
        if len(nb) >= 3:
            centre = np.mean([v[j] for j in nb], axis=0)
            heights.append(float(np.dot(v[i] - centre, normals[i])))
            terms.append(1.0 + 1.0 / len(nb))
    heights = np.array(heights)
    offsets = heights - np.median(heights)
    if spread == "robust":
        width = 1.4826 * np.median(np.abs(offsets))
    else:
        width = np.sqrt(sum(o * o for o in offsets) / len(offsets))
    s = width / np.sqrt(np.median(terms))
    lengths = np.array([np.linalg.norm(v[i] - v[j]) for i in range(len(v)) for j in neighbours[i] if i < j])
    ms = np.mean(lengths**2)
    clean = np.sqrt(max(ms - 2 * s**2, 0.25 * ms)) * lengths.mean() / np.sqrt(ms)
    return s / clean


def test_matches_the_loop_reference(sphere, box):
    for v, f in (sphere, box):
        noisy = add_gaussian_noise(v, f, 0.3, seed=4)
        for smooth in (0, 2):
            for spread in ("robust", "rms"):
                got = estimate_noise(noisy, f, smooth=smooth, spread=spread)
                assert got == pytest.approx(loop_estimate(noisy, f, smooth, spread), rel=1e-10)


def test_noise_levels_give_every_spread_of_one_pass(sphere, box):
    from hypermd.geometry import add_impulsive_noise
    from hypermd.geometry.noise import SPREADS

    for v, f in (sphere, box):
        for noisy in (add_gaussian_noise(v, f, 0.2, seed=5), add_impulsive_noise(v, f, 0.4, seed=5)):
            levels = noise_levels(noisy, f, smooth=1)
            assert sorted(levels) == sorted(SPREADS)
            for spread in SPREADS:  # the same numbers, bit for bit, as one estimate per spread
                assert levels[spread] == estimate_noise(noisy, f, smooth=1, spread=spread)
                assert levels[spread] == pytest.approx(loop_estimate(noisy, f, 1, spread), rel=1e-10)
    with pytest.raises(MeshError, match="16 are needed"):
        noise_levels(np.eye(3), np.array([[0, 1, 2]]))


def test_rms_spread_reads_gaussian_noise_alike_and_impulsive_noise_as_its_power(ball):
    from hypermd.geometry import add_impulsive_noise

    v, f = ball
    for level in (0.1, 0.3, 0.5):
        noisy = add_gaussian_noise(v, f, level, seed=3)
        assert estimate_noise(noisy, f, spread="rms") == pytest.approx(estimate_noise(noisy, f), rel=0.05)
    # impulsive noise on a share p of the vertices at level p: the robust spread reads the unmoved majority, the
    # root mean square every offset (about sqrt(p) p), so it tells 50 % from 30 % where the robust one hardly does
    robust, rms = {}, {}
    for p in (0.3, 0.5):
        noisy = add_impulsive_noise(v, f, p, seed=3)
        robust[p], rms[p] = estimate_noise(noisy, f), estimate_noise(noisy, f, spread="rms")
        assert rms[p] == pytest.approx(np.sqrt(p) * p, rel=0.2) and robust[p] < 0.8 * rms[p]
    assert rms[0.5] > 0.26 > rms[0.3] and robust[0.5] < 0.26
    with pytest.raises(ValueError, match="spread must be one of robust, rms, got 'mad'"):
        estimate_noise(v, f, spread="mad")


@pytest.mark.parametrize("level", [0.1, 0.2, 0.3, 0.5, 0.7])
def test_recovers_the_level_of_added_gaussian_noise(ball, level):
    v, f = ball
    estimates = [estimate_noise(add_gaussian_noise(v, f, level, seed=seed), f) for seed in (0, 1)]
    assert estimates == pytest.approx([level, level], rel=0.05)  # 0.0995-0.7192 measured: uniform, smooth, valence 5-6


def test_clean_surfaces_read_near_zero_and_noise_reads_monotone(ball, box):
    v, f = ball
    assert estimate_noise(v, f) < 0.02
    bv, bf = box
    assert estimate_noise(bv, bf) < 1e-6  # flat faces and creases: the robust spread ignores the crease vertices
    levels = [0.05, 0.1, 0.2, 0.3, 0.5, 0.7]
    estimates = [estimate_noise(add_gaussian_noise(v, f, level, seed=2), f) for level in levels]
    assert all(a < b for a, b in zip(estimates, estimates[1:]))


def test_invariant_under_similarity(ball):
    v, f = ball
    noisy = add_gaussian_noise(v, f, 0.3, seed=5)
    r = random_rotation(np.random.default_rng(3))
    moved = 37.5 * noisy @ r.T + np.array([4.0, -2.0, 1e3])
    assert estimate_noise(moved, f) == pytest.approx(estimate_noise(noisy, f), rel=1e-8)


def test_impulsive_noise_reads_low_as_documented(ball):
    # A tenth of the vertices moved by 0.5 edge lengths: the robust spread is the Gaussian part's (none), not theirs.
    v, f = ball
    rng = np.random.default_rng(0)
    moved = v.copy()
    pick = rng.choice(len(v), len(v) // 10, replace=False)
    edge = np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean()
    moved[pick] += 0.5 * edge * vertex_normals(v, f)[pick] * rng.choice([-1.0, 1.0], len(pick))[:, None]
    assert estimate_noise(moved, f) < 0.2


def test_bad_meshes_get_clear_errors(sphere):
    v, f = sphere
    with pytest.raises(MeshError, match="cannot estimate the noise: 0 vertices have three or more neighbours"):
        estimate_noise(v[:3], np.array([[0, 1, 2]]))
    bad = v.copy()
    bad[5] = np.nan
    with pytest.raises(MeshError, match="1 vertices have NaN or Inf coordinates"):
        estimate_noise(bad, f)
    with pytest.raises(MeshError, match="every edge has zero length"):
        estimate_noise(np.zeros_like(v), f)
    with pytest.raises(ValueError, match="smooth must be >= 0"):
        estimate_noise(v, f, smooth=-1)


def _model_file(path, levels):
    net = create_model("hyper_md").eval()
    defaults = {"iterations": 1, "vertex_iterations": 2, "nodes": 32, "ring": 2}
    save_model(path, net, "hyper_md", {}, defaults, meta={"data": {"noise": {"gaussian_levels": levels}}})
    return path


def test_trained_range_is_read_from_the_model_file(tmp_path):
    from hypermd import zoo

    assert trained_gaussian_range(zoo.resolve(str(_model_file(tmp_path / "m.pt", [0.3, 0.1, 0.2])))) == (0.1, 0.3)
    assert trained_gaussian_range(zoo.resolve("bnf")) is None
    net = create_model("hyper_md").eval()
    save_model(tmp_path / "bare.pt", net, "hyper_md", {}, {"iterations": 1})
    assert trained_gaussian_range(zoo.resolve(str(tmp_path / "bare.pt"))) is None


def test_cli_prints_the_estimate_and_warns_above_the_trained_range(tmp_path, ball, capsys):
    v, f = ball
    save_mesh(tmp_path / "in.obj", add_gaussian_noise(v, f, 0.6, seed=1), f)
    narrow = _model_file(tmp_path / "narrow.pt", [0.1, 0.2, 0.3])
    wide = _model_file(tmp_path / "wide.pt", [0.1, 0.7])
    assert denoise_main([str(tmp_path / "in.obj"), "-o", str(tmp_path / "a.ply"), "--model", str(narrow)]) == 0
    printed = capsys.readouterr()
    assert "input noise about 0.6" in printed.out
    assert "in.obj: its estimated noise (0.6" in printed.err and "above the Gaussian 0.1-0.3" in printed.err
    assert denoise_main([str(tmp_path / "in.obj"), "-o", str(tmp_path / "b.ply"), "--model", str(wide)]) == 0
    printed = capsys.readouterr()
    assert "input noise about 0.6" in printed.out and "warning" not in printed.err


class Shift:
    """A stand-in baseline: moves every vertex by ``d`` (so the output says which denoiser ran)."""

    def __init__(self, d, name):
        self.d, self.name = d, name

    def __call__(self, v, f):
        return v + self.d


def test_noise_route_sends_each_input_to_the_model_of_its_noise(ball, sphere):
    from hypermd.inference import BaselineDenoiser, NoiseRoute
    from hypermd.denoise import denoise

    v, f = ball
    route = NoiseRoute(BaselineDenoiser(Shift(1.0, "low")), BaselineDenoiser(Shift(2.0, "high")), below=0.26)
    assert route.label == "low<0.26|high" and route.planned_steps() == 1
    for level, shift, name in ((0.1, 1.0, "low"), (0.2, 1.0, "low"), (0.3, 2.0, "high"), (0.6, 2.0, "high")):
        noisy = add_gaussian_noise(v, f, level, seed=7)
        (out, _), report = denoise((noisy, f), route, return_report=True)
        np.testing.assert_allclose(out, noisy + shift)
        assert report.routed_to == name and report.noise_estimate == pytest.approx(estimate_noise(noisy, f))
    tiny = (v[:3], np.array([[0, 1, 2]]))
    (out, _), report = denoise(tiny, route, return_report=True)  # too small to estimate: the main model
    assert report.routed_to == "high" and report.noise_estimate is None
    # routed by the root mean square: strong impulsive noise, which the robust spread reads low, goes high
    from hypermd.geometry import add_impulsive_noise

    by_power = NoiseRoute(BaselineDenoiser(Shift(1.0, "low")), BaselineDenoiser(Shift(2.0, "high")), below=0.26, spread="rms")
    assert "(rms estimate)" in repr(by_power) and "rms" not in repr(route)
    strong = add_impulsive_noise(v, f, 0.5, seed=7)
    assert route.pick(strong, f)[0].label == "low"
    (out, _), report = denoise((strong, f), by_power, return_report=True)
    np.testing.assert_allclose(out, strong + 2.0)
    assert report.routed_to == "high" and report.noise_estimate == pytest.approx(estimate_noise(strong, f, spread="rms"))


def test_noise_route_refuses_bad_arguments():
    from hypermd.inference import BaselineDenoiser, NoiseRoute

    ok = BaselineDenoiser(Shift(0.0, "x"))
    with pytest.raises(TypeError, match="low must be a Denoiser"):
        NoiseRoute(lambda v, f: v, ok)
    for below in (0.0, -1.0, 7.0, float("nan")):
        with pytest.raises(ValueError, match="below must lie in"):
            NoiseRoute(ok, ok, below)
    with pytest.raises(ValueError, match="spread must be one of robust, rms, got 'max'"):
        NoiseRoute(ok, ok, 0.26, spread="max")


def test_cli_routes_by_the_estimate(tmp_path, ball, capsys):
    v, f = ball
    save_mesh(tmp_path / "low.obj", add_gaussian_noise(v, f, 0.1, seed=1), f)
    save_mesh(tmp_path / "high.obj", add_gaussian_noise(v, f, 0.5, seed=1), f)
    narrow = _model_file(tmp_path / "narrow.pt", [0.1, 0.2, 0.3])
    argv = ["--model", "laplacian", "--low-noise-model", str(narrow), "--low-noise-below", "0.26"]
    assert denoise_main([str(tmp_path / "low.obj"), "-o", str(tmp_path / "a.ply"), *argv]) == 0
    printed = capsys.readouterr()
    assert "model " + str(narrow) in printed.out and "routed below 0.26 to the low-noise model" in printed.out
    assert denoise_main([str(tmp_path / "high.obj"), "-o", str(tmp_path / "b.ply"), *argv]) == 0
    printed = capsys.readouterr()
    assert "model laplacian" in printed.out and "routed" not in printed.out and "warning" not in printed.err
    for extra, message in ((["--low-noise-below", "0.2"], "--low-noise-below needs --low-noise-model"),
                           (["--low-noise-model", "bnf", "--low-noise-below", "9"], "--low-noise-below must lie in (0, 5)")):
        with pytest.raises(SystemExit):
            denoise_main([str(tmp_path / "low.obj"), "-o", str(tmp_path / "c.ply"), *extra])
        assert message in capsys.readouterr().err


def test_folder_mode_records_each_file_s_estimate_and_model(tmp_path, ball):
    import csv

    v, f = ball
    (tmp_path / "in").mkdir()
    save_mesh(tmp_path / "in" / "low.obj", add_gaussian_noise(v, f, 0.1, seed=1), f)
    save_mesh(tmp_path / "in" / "high.obj", add_gaussian_noise(v, f, 0.5, seed=1), f)
    argv = [str(tmp_path / "in"), "--output-dir", str(tmp_path / "out"), "--model", "bnf", "--low-noise-model", "laplacian"]
    assert denoise_main(argv) == 0
    rows = {r["file"].rsplit("/", 1)[-1]: r for r in csv.DictReader(open(tmp_path / "out" / "summary.csv"))}
    assert rows["low.obj"]["model"] == "laplacian" and rows["high.obj"]["model"] == "bnf"
    assert float(rows["low.obj"]["noise"]) == pytest.approx(0.1, rel=0.05) and float(rows["high.obj"]["noise"]) == pytest.approx(0.5, rel=0.05)
