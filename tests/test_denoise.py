import numpy as np
import pytest
import torch
import trimesh

from conftest import random_rotation, shared_mesh
from hypermd.baselines import create_baseline
from hypermd import zoo
from hypermd.denoise import denoise
from hypermd.denoise import main as denoise_main
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.inference import Schedule, default_batch_size, flat_share, refine
from hypermd.export import save_model
from hypermd.geometry import add_gaussian_noise, face_normals, load_mesh, normalize_scale, save_mesh
from hypermd.metrics import angular_error
from hypermd.models import create_model


def untrained(name: str, seed: int = 0):
    torch.manual_seed(seed)
    net = create_model(name).eval()
    net.denoise_defaults = {"iterations": 2, "vertex_iterations": 5, "nodes": 32, "ring": 2}
    return net


@pytest.mark.parametrize("name", ["gcn_denoiser", "hyper_md"])
def test_denoise_is_equivariant_under_similarity(box, name):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.2, seed=3)
    net = untrained(name)
    out, _ = denoise((noisy, f), net, device="cpu")
    r = random_rotation(np.random.default_rng(8))
    t = np.array([10.0, -4.0, 2.5])
    moved_out, faces = denoise((7.0 * noisy @ r.T + t, f), net, device="cpu")
    np.testing.assert_array_equal(faces, f)
    np.testing.assert_allclose(moved_out, 7.0 * out @ r.T + t, atol=1e-4 * 7.0)
    assert not np.allclose(out, noisy)  # it did move the vertices


@pytest.mark.parametrize(
    "schedule",
    [{}, {"network_facet_angle": 1.0, "refine_iterations": 3, "refine_flat_angle": 5.0, "refine_light_ratio": 2.0, "network_light_ratio": 1.0}],
    ids=["plain", "gate-refine-ratios"],
)
def test_denoise_handles_boundaries_components_nonmanifold_and_isolated(odd_mesh, schedule):
    # Every stage of the schedule (the facet gate, the ratios, the flat share, the refinement's neighbourhood) on a mesh
    # with a boundary, a non-manifold fin, a lone triangle (no neighbour at all) and an isolated vertex.
    v, f = odd_mesh
    (out, faces), report = denoise((v, f), untrained("hyper_md"), device="cpu", return_report=True, **schedule)
    assert out.shape == v.shape and np.isfinite(out).all()
    np.testing.assert_array_equal(faces, f)
    np.testing.assert_array_equal(out[-1], v[-1])  # isolated vertex
    if schedule:
        assert report.noise_ratio is not None and not np.isnan(report.noise_ratio)
        assert all(0 <= n <= len(f) for n in report.network_facets)


def test_denoise_trimesh_in_trimesh_out_and_input_untouched(sphere):
    v, f = sphere
    mesh = trimesh.Trimesh(add_gaussian_noise(v, f, 0.2, seed=1), f, process=False)
    before = mesh.vertices.copy()
    out, report = denoise(mesh, untrained("gcn_denoiser"), iterations=1, return_report=True)
    assert isinstance(out, trimesh.Trimesh) and out is not mesh
    np.testing.assert_array_equal(mesh.vertices, before)
    assert report.iterations == 1 and report.faces == len(f) and report.seconds > 0
    assert set(report.phases) >= {"setup", "patches", "network", "vertex update"}


def test_batch_size_changes_speed_not_result(box):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.2, seed=5)
    net = untrained("hyper_md")
    whole, _ = denoise((noisy, f), net, device="cpu", batch_size=len(f))
    parts, _ = denoise((noisy, f), net, device="cpu", batch_size=37)  # not a divisor: a ragged last batch
    np.testing.assert_allclose(parts, whole, atol=1e-6)
    assert default_batch_size(torch.device("cpu")) == 256 and default_batch_size(torch.device("cuda")) == 8192
    with pytest.raises(ValueError, match="batch_size must be >= 1, got 0"):
        denoise((noisy, f), net, device="cpu", batch_size=0)


def test_iteration_defaults_come_from_the_model(sphere):
    v, f = sphere
    net = untrained("gcn_denoiser")
    net.denoise_defaults = {"iterations": 3, "vertex_iterations": 4, "nodes": 32, "ring": 2}
    calls = []
    denoise((v, f), net, callback=lambda i, _: calls.append(i))
    assert calls == [1, 2, 3] and zoo.resolve(net).planned_steps() == 3
    assert zoo.resolve(net).planned_steps(iterations=5, refine_iterations=2) == 7
    assert zoo.resolve(create_baseline("bnf")).planned_steps() == 1
    with pytest.raises(ValueError, match="apply to learned models only"):
        denoise((v, f), "bnf", iterations=5)


def test_refinement_is_off_by_default_and_counts_its_steps(sphere):
    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=4)
    net = untrained("hyper_md")
    (plain, _), report = denoise((noisy, f), net, return_report=True)
    again, _ = denoise((noisy, f), net, refine_iterations=0)
    np.testing.assert_array_equal(plain, again)
    assert "refinement" not in report.phases and report.schedule["refine_iterations"] == 0
    calls = []
    (refined, _), report = denoise((noisy, f), net, refine_iterations=3, callback=lambda i, _: calls.append(i), return_report=True)
    assert calls == [1, 2, 3, 4, 5] and "refinement" in report.phases
    assert not np.allclose(refined, plain) and np.isfinite(refined).all()


def test_refinement_follows_its_guidance(box):
    # With the clean normals as guidance (a perfect network) the refinement recovers the box's flat faces
    # and sharp edges from strong noise; with the noisy normals themselves it is only a bilateral filter.
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.4, seed=6)
    schedule = Schedule(refine_iterations=10, refine_sigma_r=0.3)
    from hypermd.geometry import face_normals

    guided = refine(noisy, f, face_normals(v, f), schedule)
    self_guided = refine(noisy, f, face_normals(noisy, f), schedule)
    e_noisy, e_guided, e_self = (angular_error(x, f, v) for x in (noisy, guided, self_guided))
    assert e_guided < 0.2 * e_noisy and e_guided < 0.5 * e_self


def test_flat_angle_off_is_the_plain_refinement_and_on_changes_it(sphere, one_thread):
    # Zoo entries stored before refine_flat_angle existed must denoise exactly as they did: the default (0) is
    # GCN-Denoiser's plain loop, here rebuilt by hand from the network's steps and the unmodified filter call.
    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=4)
    net = untrained("hyper_md")
    plain, _ = denoise((noisy, f), net, refine_iterations=2)
    explicit, _ = denoise((noisy, f), net, refine_iterations=2, refine_flat_angle=0.0)
    runner = zoo.resolve(net)
    schedule = Schedule.from_mapping(runner.defaults, refine_iterations=2)
    work, normalization = normalize_scale(noisy)
    steps = runner.network_steps(work, f, schedule)
    for work, guidance, _ in steps:
        pass
    filtering = GuidedFiltering(f, len(work), radius=schedule.refine_radius)
    for _ in range(2):
        work = filtering(work, lambda n, x: guidance, schedule.refine_sigma_r, 1, schedule.refine_vertex_iterations)
    np.testing.assert_array_equal(plain, normalization.invert(work))
    np.testing.assert_array_equal(explicit, plain)
    adaptive, _ = denoise((noisy, f), net, refine_iterations=2, refine_flat_angle=5.0)
    assert np.isfinite(adaptive).all() and not np.allclose(adaptive, plain)


def test_flat_share_is_one_on_a_box_and_low_on_a_sphere(box):
    # Flat faces and 90-degree edges: every 1-ring neighbour is within 5 degrees or beyond the sharp angle.
    v, f = box
    share = flat_share(face_normals(v, f), GuidedFiltering(f, len(v)).patches, 5.0)
    np.testing.assert_array_equal(share, np.ones(len(f)))
    # A smooth sphere of 1280 faces bends by more than 5 degrees (and less than 40) across most of a 1-ring.
    m = trimesh.creation.icosphere(subdivisions=3)
    sv, sf = np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)
    share = flat_share(face_normals(sv, sf), GuidedFiltering(sf, len(sv)).patches, 5.0)
    assert share.max() <= 0.25 and share.mean() < 0.1
    # the blend strength follows it: with strength 0 the refinement keeps the mesh
    noisy = add_gaussian_noise(v, f, 0.3, seed=5)
    kept = GuidedFiltering(f, len(v))(noisy, lambda n, x: face_normals(v, f), 0.3, 2, 8, strength=np.zeros(len(f)))
    assert angular_error(kept, f, v) == pytest.approx(angular_error(noisy, f, v), rel=0.02)


def test_schedule_is_range_checked_with_the_valid_range():
    for kwargs, message in [
        ({"iterations": -1}, "iterations must be an integer >= 0, got -1"),
        ({"refine_iterations": 1.5}, "refine_iterations must be an integer >= 0"),
        ({"refine_sigma_r": 0.0}, "refine_sigma_r must lie in \\(0, 2\\]"),
        ({"refine_radius": float("nan")}, "refine_radius must lie in"),
        ({"refine_flat_angle": 40.0}, "refine_flat_angle must lie in \\[0, 40\\) degrees, got 40.0"),
        ({"refine_flat_angle": -1.0}, "refine_flat_angle must lie in"),
        ({"refine_trend_sigma": 2.5}, "refine_trend_sigma must lie in \\[0, 2\\] \\(0: the plain range kernel\\), got 2.5"),
    ]:
        with pytest.raises(ValueError, match=message):
            Schedule(**kwargs)
    with pytest.raises(ValueError, match="unknown schedule settings \\['sigma'\\]"):
        Schedule.from_mapping({}, sigma=0.3)
    assert Schedule.from_mapping({"iterations": 3, "nodes": 32}, iterations=None).iterations == 3


def test_baseline_by_name_lowers_error(box):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=2)
    out, _ = denoise((noisy, f), "bnf")
    assert angular_error(out, f, v) < 0.5 * angular_error(noisy, f, v)


def test_cli_runs_model_file_and_refuses_bad_input(tmp_path, sphere, capsys):
    v, f = sphere
    save_mesh(tmp_path / "in.obj", add_gaussian_noise(v, f, 0.2, seed=1), f)
    net = untrained("hyper_md")
    save_model(tmp_path / "model.pt", net, "hyper_md", {}, net.denoise_defaults)
    assert denoise_main([str(tmp_path / "in.obj"), "-o", str(tmp_path / "out.ply"), "--model", str(tmp_path / "model.pt"), "--iterations", "2"]) == 0
    printed = capsys.readouterr()
    assert "2 iterations" in printed.out and "0/2" in printed.err and "2/2" in printed.err  # the bar knows its length from the start
    out, faces = load_mesh(tmp_path / "out.ply")
    np.testing.assert_array_equal(faces, f)
    for argv, message in [
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "in.obj"), "--model", "bnf"], "refusing to overwrite"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--model", "no_such_model"], "unknown zoo model"),
        ([str(tmp_path / "missing.obj"), "-o", str(tmp_path / "x.obj"), "--model", "bnf"], "no such file"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--model", "bnf", "--device", "cuda:7"], "CUDA"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--refine-sigma-r", "3"], "--refine-sigma-r must lie in (0, 2], got 3.0"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--refine-flat-angle", "45"], "--refine-flat-angle must lie in [0, 40) degrees, got 45.0"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--refine-flat-angle", "nan"], "--refine-flat-angle must lie in [0, 40) degrees"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--refine-trend-sigma", "-0.5"], "--refine-trend-sigma must lie in [0, 2]"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--vertex-iterations", "-1"], "--vertex-iterations must lie in [0, 1000], got -1"),
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.obj"), "--model", "bnf", "--iterations", "3"], "apply to learned models only"),
    ]:
        with pytest.raises(SystemExit) as info:
            denoise_main(argv)
        assert info.value.code == 2
        assert message in capsys.readouterr().err


@pytest.mark.parametrize("flag, field, value", [("--refine-flat-angle", "refine_flat_angle", 5.0), ("--refine-trend-sigma", "refine_trend_sigma", 0.3)])
def test_cli_refinement_option_reaches_the_schedule(tmp_path, sphere, flag, field, value):
    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.2, seed=1)
    save_mesh(tmp_path / "in.obj", noisy, f)
    net = untrained("hyper_md")
    save_model(tmp_path / "model.pt", net, "hyper_md", {}, net.denoise_defaults)
    base = [str(tmp_path / "in.obj"), "--model", str(tmp_path / "model.pt"), "--refine-iterations", "2"]
    assert denoise_main([*base, "-o", str(tmp_path / "set.ply"), flag, str(value)]) == 0
    assert denoise_main([*base, "-o", str(tmp_path / "plain.ply")]) == 0
    (given, _), (plain, _) = load_mesh(tmp_path / "set.ply"), load_mesh(tmp_path / "plain.ply")
    read, _ = load_mesh(tmp_path / "in.obj")
    expected, _ = denoise((read, f), str(tmp_path / "model.pt"), refine_iterations=2, **{field: value})
    np.testing.assert_allclose(given, expected, atol=1e-6)
    assert not np.allclose(given, plain, atol=1e-4)


@pytest.mark.slow
def test_default_zoo_model_denoises_published_block():
    noisy_path, clean_path = shared_mesh("test", "noisy", "block.obj"), shared_mesh("test", "clean", "block.obj")
    v, f = load_mesh(noisy_path)
    gt, _ = load_mesh(clean_path)
    out, _ = denoise((v, f))
    assert angular_error(out, f, gt) < 0.5 * angular_error(v, f, gt)


def _loop_noise_ratio(input_normals, guidance, faces):
    # Slow reference: every ordered pair of distinct facets sharing a vertex, by explicit loops.
    def deg(a, b):
        return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))

    at_vertex = {}
    for i, face in enumerate(faces):
        for vertex in face:
            at_vertex.setdefault(int(vertex), set()).add(i)
    bends = []
    for i, face in enumerate(faces):
        ring = set().union(*(at_vertex[int(x)] for x in face)) - {i}
        bends += [deg(guidance[i], guidance[j]) for j in sorted(ring)]
    moved = [deg(a, b) for a, b in zip(input_normals, guidance)]
    return np.median(moved) / np.median(bends)


def test_noise_ratio_matches_a_loop_and_is_inf_on_flat_guidance(sphere, box):
    from hypermd.inference import noise_ratio

    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=2)
    patches = GuidedFiltering(f, len(v)).patches
    ratio = noise_ratio(face_normals(noisy, f), face_normals(v, f), patches)
    np.testing.assert_allclose(ratio, _loop_noise_ratio(face_normals(noisy, f), face_normals(v, f), f), rtol=1e-12)
    assert 1.0 < ratio < 100.0
    # More noise, the same surface: a larger ratio.
    assert noise_ratio(face_normals(add_gaussian_noise(v, f, 0.6, seed=2), f), face_normals(v, f), patches) > ratio
    # A box's guidance is piecewise flat: most 1-ring pairs do not bend, the median bend is 0.
    bv, bf = box
    flat = noise_ratio(face_normals(add_gaussian_noise(bv, bf, 0.3, seed=2), bf), face_normals(bv, bf), GuidedFiltering(bf, len(bv)).patches)
    assert flat == float("inf")


def test_schedule_store_into_writes_only_what_a_reader_needs():
    stored = {"iterations": 3, "vertex_iterations": 10, "refine_iterations": 8, "nodes": 32}
    chosen = Schedule(iterations=2, vertex_iterations=10, refine_iterations=8, refine_flat_angle=5.0)
    out = chosen.store_into(stored)
    # Patch settings kept, fields already stored updated, non-default ones added, default ones not added.
    assert out == {"iterations": 2, "vertex_iterations": 10, "refine_iterations": 8, "nodes": 32, "refine_flat_angle": 5.0}
    assert Schedule.from_mapping(out) == chosen and stored["iterations"] == 3  # runs exactly `chosen`; input untouched
    # A field the mapping sets is written even at its default, so an explicit value is never left stale.
    assert Schedule(refine_flat_angle=0.0).store_into({"refine_flat_angle": 5.0})["refine_flat_angle"] == 0.0
    assert Schedule().store_into(None) == {}


def test_schedule_refine_steps_and_light_ratio_range():
    on = Schedule(refine_iterations=16, refine_light_ratio=2.75, refine_light_iterations=2)
    assert on.refine_steps(1.0) == 2 and on.refine_steps(2.75) == 16 and on.refine_steps(float("inf")) == 16
    assert on.refine_steps(None) == 16  # not measured: the full count
    assert Schedule(refine_iterations=16).refine_steps(0.1) == 16  # 0: off
    assert Schedule(refine_iterations=1, refine_light_ratio=3.0, refine_light_iterations=4).refine_steps(1.0) == 1
    with pytest.raises(ValueError, match=r"refine_light_ratio must lie in \[0, 100\] \(0: off\), got -1"):
        Schedule(refine_light_ratio=-1)
    with pytest.raises(ValueError, match="refine_light_iterations must be an integer >= 0"):
        Schedule(refine_light_iterations=-2)


def test_light_refinement_below_the_ratio_runs_the_light_steps(sphere, one_thread):
    from hypermd.inference import noise_ratio

    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=4)
    net = untrained("hyper_md")
    (off, _), off_report = denoise((noisy, f), net, refine_iterations=4, return_report=True)
    assert off_report.noise_ratio is None and off_report.schedule["refine_iterations"] == 4
    (light, _), report = denoise((noisy, f), net, refine_iterations=4, refine_light_ratio=100.0, refine_light_iterations=1, return_report=True)
    one, _ = denoise((noisy, f), net, refine_iterations=1)
    np.testing.assert_array_equal(light, one)
    assert report.schedule["refine_iterations"] == 1 and not np.allclose(light, off)
    # The ratio reported is the input's, from the network's last prediction (rebuilt by hand here).
    runner = zoo.resolve(net)
    work, _ = normalize_scale(noisy)
    for out, guidance, _ in runner.network_steps(work, f, Schedule.from_mapping(runner.defaults)):
        pass
    expected = noise_ratio(face_normals(work, f), guidance, GuidedFiltering(f, len(v)).patches)
    np.testing.assert_allclose(report.noise_ratio, expected, rtol=1e-9)
    # Above the ratio the full count runs, exactly as without the gate.
    (full, _), report = denoise((noisy, f), net, refine_iterations=4, refine_light_ratio=expected * 0.99, return_report=True)
    np.testing.assert_array_equal(full, off)
    assert report.schedule["refine_iterations"] == 4


def test_guided_filtering_callback_sees_every_step_as_separate_calls_give_it(box):
    # The vertices after step k of one run must be those of k one-step calls with the same refiner (the neighbourhood
    # is built once, from the first call's mesh), and the arrays handed out must not change under later steps.
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=2)
    guidance = face_normals(v, f)
    seen = {}
    whole = GuidedFiltering(f, len(v))(noisy, lambda n, x: guidance, 0.2, 4, 5, None, seen.__setitem__)
    assert sorted(seen) == [1, 2, 3, 4]
    np.testing.assert_array_equal(seen[4], whole)
    stepwise, work = GuidedFiltering(f, len(v)), noisy
    for k in range(1, 5):
        work = stepwise(work, lambda n, x: guidance, 0.2, 1, 5)
        np.testing.assert_array_equal(seen[k], work)
    assert not np.array_equal(seen[1], seen[4])


def test_guided_refinement_is_the_denoisers_refinement(sphere, one_thread):
    from hypermd.inference import guided_refinement, noise_ratio

    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=4)
    net = untrained("hyper_md")
    runner = zoo.resolve(net)
    work, normalization = normalize_scale(noisy)
    inputs = face_normals(work, f)
    for out, guidance, _ in runner.network_steps(work, f, Schedule.from_mapping(runner.defaults)):
        pass
    ratio = noise_ratio(inputs, guidance, GuidedFiltering(f, len(v)).patches)
    for light_ratio in (0.0, ratio * 0.99, ratio * 1.01):
        options = dict(refine_iterations=4, refine_light_ratio=light_ratio, refine_light_iterations=1, refine_flat_angle=5.0)
        (expected, _), report = denoise((noisy, f), net, return_report=True, **options)
        schedule = Schedule.from_mapping(runner.defaults, **options)
        steps_seen = []
        got, taken, measured = guided_refinement(out, f, guidance, schedule, None, inputs, callback=lambda k, _: steps_seen.append(k))
        np.testing.assert_allclose(normalization.invert(got), expected, atol=1e-12)
        assert taken == report.schedule["refine_iterations"] == (1 if light_ratio > ratio else 4)
        assert steps_seen == list(range(1, taken + 1))
        assert (measured is None) == (light_ratio == 0.0)
        if light_ratio:
            np.testing.assert_allclose(measured, ratio, rtol=1e-9)
    # A ratio given is used as it is, without the input's normals; a gating schedule without either is refused.
    gating = Schedule.from_mapping(runner.defaults, refine_iterations=4, refine_light_ratio=2.0, refine_light_iterations=1)
    assert guided_refinement(out, f, guidance, gating, ratio=1.0)[1:] == (1, 1.0)
    assert guided_refinement(out, f, guidance, gating, ratio=3.0)[1] == 4
    with pytest.raises(ValueError, match="input_normals"):
        guided_refinement(out, f, guidance, gating)
    # No refinement: the vertices come back untouched and nothing is measured.
    none = Schedule.from_mapping(runner.defaults, refine_iterations=0, refine_light_ratio=2.0)
    back, taken, measured = guided_refinement(out, f, guidance, none)
    assert back is out and taken == 0 and measured is None


def test_schedule_network_light_ratio_gates_and_range():
    on = Schedule(iterations=3, network_light_ratio=1.5)
    assert on.network_gated and on.network_stops(1.0) and not on.network_stops(1.5) and not on.network_stops(float("inf"))
    assert not Schedule(iterations=3).network_stops(0.0)  # 0: off
    assert not Schedule(iterations=1, network_light_ratio=1.5).network_gated  # nothing left to skip
    assert not Schedule(iterations=2, network_light_ratio=9.0, network_light_iterations=2).network_stops(0.1)
    with pytest.raises(ValueError, match=r"network_light_ratio must lie in \[0, 100\] \(0: off\), got 101"):
        Schedule(network_light_ratio=101)
    with pytest.raises(ValueError, match="network_light_iterations must be an integer >= 1, got 0"):
        Schedule(network_light_iterations=0)


def test_network_stops_early_below_its_light_ratio(sphere, one_thread):
    from hypermd.inference import noise_ratio

    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=5)
    net = untrained("hyper_md")
    steps: list[int] = []
    (full, _), full_report = denoise((noisy, f), net, iterations=3, refine_iterations=2, return_report=True)
    # Gated on every input: one network iteration, then the refinement from there, exactly as iterations=1 runs it.
    (light, _), report = denoise(
        (noisy, f), net, iterations=3, refine_iterations=2, network_light_ratio=100.0, return_report=True,
        callback=lambda i, _: steps.append(i),
    )
    (one, _) = denoise((noisy, f), net, iterations=1, refine_iterations=2)
    np.testing.assert_array_equal(light, one)
    assert report.iterations == report.schedule["iterations"] == 1 and full_report.iterations == 3
    assert steps == [1, 2, 3] and not np.allclose(light, full)  # 1 network iteration, then 2 refinement steps
    # The ratio reported is the gate's: the input against the first prediction (rebuilt by hand here).
    runner = zoo.resolve(net)
    work, _ = normalize_scale(noisy)
    first, guidance, _ = next(iter(runner.network_steps(work, f, Schedule.from_mapping(runner.defaults, iterations=1))))
    expected = noise_ratio(face_normals(work, f), guidance, GuidedFiltering(f, len(v)).patches)
    np.testing.assert_allclose(report.noise_ratio, expected, rtol=1e-9)
    # At or above the ratio every iteration runs, exactly as without the gate.
    (kept, _), report = denoise((noisy, f), net, iterations=3, refine_iterations=2, network_light_ratio=expected, return_report=True)
    np.testing.assert_array_equal(kept, full)
    assert report.iterations == 3 and report.noise_ratio == pytest.approx(expected, rel=1e-9)


def test_ring_spread_is_the_largest_angle_to_a_vertex_neighbour(box):
    from hypermd.geometry import normal_angles, vertex_adjacency_faces
    from hypermd.inference.network import ring_spread

    v, f = box
    rng = np.random.default_rng(3)
    normals = face_normals(add_gaussian_noise(v, f, 0.4, seed=2), f)
    rings = vertex_adjacency_faces(f, len(v))
    spread = ring_spread(normals, rings)
    for i in rng.choice(len(f), 40, replace=False):  # the slow loop: every facet sharing a vertex with facet i
        others = [j for j in range(len(f)) if j != i and set(f[i]) & set(f[j])]
        assert spread[i] == pytest.approx(normal_angles(normals[others], np.repeat(normals[i : i + 1], len(others), 0)).max(), abs=1e-5)
    np.testing.assert_allclose(ring_spread(face_normals(v, f), rings).max(), 90.0, atol=1e-6)  # the clean box's edges


def test_network_facet_gate_runs_later_passes_on_the_unsettled_facets(sphere, one_thread):
    from hypermd.inference.network import ring_spread

    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=5)
    net = untrained("hyper_md")
    (full, _), full_report = denoise((noisy, f), net, iterations=2, refine_iterations=0, return_report=True)
    (off, _) = denoise((noisy, f), net, iterations=2, refine_iterations=0, network_facet_angle=0.0)
    np.testing.assert_array_equal(off, full)  # 0: every facet, the plain path
    assert full_report.network_facets == [len(f), len(f)]
    # Rebuilt by hand: the first pass, its vertex update, then the second pass on the facets past the angle only.
    runner = zoo.resolve(net)
    work, normalization = normalize_scale(noisy)
    steps = runner.network_steps(work, f, Schedule.from_mapping(runner.defaults, iterations=2))
    first = steps.network(work)
    moved = steps.context.updater(work, first, steps.schedule.vertex_iterations)
    second = steps.network(moved)
    angle = float(np.percentile(ring_spread(first, steps.context.vertex_rings), 50))
    through = ring_spread(first, steps.context.vertex_rings) > angle
    (gated, _), report = denoise((noisy, f), net, iterations=2, refine_iterations=0, network_facet_angle=angle, return_report=True)
    assert report.network_facets == [len(f), int(through.sum())] and 0 < through.sum() < len(f)
    # (up to float32 rounding: the second pass's batches hold other patches than the full pass's)
    expected = steps.context.updater(moved, np.where(through[:, None], second, first), steps.schedule.vertex_iterations)
    np.testing.assert_allclose(gated, normalization.invert(expected), atol=1e-6)
    assert not np.allclose(gated, full, atol=1e-6)
    # An earlier run's iteration 1 is taken as it is (tuning shares it among gate angles), and must fit the mesh.
    resumed = runner.network_steps(work, f, Schedule.from_mapping(runner.defaults, iterations=2, network_facet_angle=angle), first=(moved, first))
    outputs = [w for w, _, _ in resumed]
    np.testing.assert_array_equal(outputs[0], moved)
    np.testing.assert_allclose(normalization.invert(outputs[1]), gated, atol=1e-9)
    assert resumed.report.network_facets == [len(f), int(through.sum())]
    with pytest.raises(ValueError, match=r"first: an earlier iteration 1 of this mesh .* got shapes \(3, 3\) and"):
        runner.network_steps(work, f, Schedule.from_mapping(runner.defaults, iterations=2), first=(moved[:3], first))
    # A subset needs the normals the other facets keep.
    with pytest.raises(ValueError, match=f"needs previous normals of all {len(f)} facets"):
        steps.network(moved, facets=np.arange(3))
    with pytest.raises(ValueError, match=r"network_facet_angle must lie in \[0, 180\) degrees \(0: off\), got 180"):
        Schedule(network_facet_angle=180)


def test_network_facets_counts_every_chunk(sphere, one_thread, monkeypatch):
    # A mesh of many patch chunks: the report counts the facets of all of them, in a full and in a gated pass.
    import hypermd.data.patches as patches_module

    v, f = sphere
    monkeypatch.setattr(patches_module, "CHUNK_ENTRIES", 700)  # about ten facets per chunk
    net = untrained("hyper_md")
    (_, _), report = denoise((add_gaussian_noise(v, f, 0.3, seed=5), f), net, iterations=2, refine_iterations=0, return_report=True)
    assert report.network_facets == [len(f), len(f)]
    runner = zoo.resolve(net)
    work, _ = normalize_scale(add_gaussian_noise(v, f, 0.3, seed=5))
    steps = runner.network_steps(work, f, Schedule.from_mapping(runner.defaults, iterations=2))
    first = steps.network(work)
    subset = np.arange(0, len(f), 3)
    steps.network(work, steps.report, subset, first)
    assert steps.report.network_facets[-1] == len(subset)


def test_cli_refuses_a_network_light_count_of_zero(tmp_path, sphere, capsys):
    v, f = sphere
    save_mesh(tmp_path / "in.obj", v, f)
    with pytest.raises(SystemExit):
        denoise_main([str(tmp_path / "in.obj"), "-o", str(tmp_path / "out.ply"), "--network-light-iterations", "0"])
    assert "--network-light-iterations" in capsys.readouterr().err
    assert not (tmp_path / "out.ply").exists()


def _noisy_sphere_and_model(tmp_path, sphere, *options: str) -> tuple[list[str], np.ndarray, np.ndarray]:
    """A noisy sphere file and an untrained hyper_md model file: the CLI's argv for them with ``options``, the mesh as read back, the faces."""
    v, f = sphere
    save_mesh(tmp_path / "in.obj", add_gaussian_noise(v, f, 0.2, seed=1), f)
    net = untrained("hyper_md")
    save_model(tmp_path / "model.pt", net, "hyper_md", {}, net.denoise_defaults)
    argv = [str(tmp_path / "in.obj"), "--model", str(tmp_path / "model.pt"), *options, "-o", str(tmp_path / "out.ply")]
    return argv, load_mesh(tmp_path / "in.obj")[0], f


def test_cli_light_ratio_reaches_the_schedule_and_prints_the_ratio(tmp_path, sphere, capsys):
    argv, read, f = _noisy_sphere_and_model(tmp_path, sphere, "--refine-iterations", "3")
    assert denoise_main([*argv, "--refine-light-ratio", "100", "--refine-light-iterations", "1"]) == 0
    printed = capsys.readouterr().out
    assert " + 1 refinement steps (noise ratio " in printed
    expected, _ = denoise((read, f), str(tmp_path / "model.pt"), refine_iterations=1)
    np.testing.assert_allclose(load_mesh(tmp_path / "out.ply")[0], expected, atol=1e-6)
    with pytest.raises(SystemExit):
        denoise_main([*argv, "--refine-light-ratio", "101"])
    assert "error: --refine-light-ratio must lie in [0, 100] (0: off), got 101.0" in capsys.readouterr().err


def test_cli_facet_gate_reaches_the_schedule_and_prints_the_share(tmp_path, sphere, capsys):
    argv, read, f = _noisy_sphere_and_model(tmp_path, sphere, "--iterations", "2")
    assert denoise_main([*argv, "--network-facet-angle", "179"]) == 0  # nothing spreads that far: the second pass runs on none
    assert "2 iterations (later iterations on 0% of the facets) x " in capsys.readouterr().out
    (expected, _), report = denoise((read, f), str(tmp_path / "model.pt"), iterations=2, network_facet_angle=179.0, return_report=True)
    assert report.network_facets == [len(f), 0]
    np.testing.assert_allclose(load_mesh(tmp_path / "out.ply")[0], expected, atol=1e-6)
    assert denoise_main(argv) == 0
    assert "2 iterations x " in capsys.readouterr().out  # ungated: no share printed
    with pytest.raises(SystemExit):
        denoise_main([*argv, "--network-facet-angle", "-1"])
    assert "error: --network-facet-angle must lie in [0, 180) degrees (0: off), got -1.0" in capsys.readouterr().err


@pytest.mark.parametrize("stop", [0.0, 100.0])
def test_readme_step_by_step_denoise_is_denoise(tmp_path, sphere, one_thread, stop):
    # The README's "step by step" block, run on a model file with a gated, refining schedule, with and without the
    # network's early stop (100: it stops after 2 of 3 passes on the untrained net's output): it must give denoise's output exactly,
    # as the README says.
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "guided_refinement" in b)
    v, f = sphere
    save_mesh(tmp_path / "noisy.obj", add_gaussian_noise(v, f, 0.3, seed=5), f)
    net = untrained("hyper_md")
    defaults = {
        **net.denoise_defaults, "iterations": 3, "refine_iterations": 3, "refine_light_ratio": 50.0, "network_facet_angle": 4.0,
        "cascade": False, "network_light_ratio": stop, "network_light_iterations": 2,
    }
    save_model(tmp_path / "model.pt", net, "hyper_md", {}, defaults)
    code = re.sub(r'zoo\.resolve\("[^"]+"\)', f"zoo.resolve({str(tmp_path / 'model.pt')!r})", block)
    code = code.replace('load_mesh("noisy.obj")', f"load_mesh({str(tmp_path / 'noisy.obj')!r})")
    assert code.count(str(tmp_path)) == 2
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    expected, _ = denoise(load_mesh(tmp_path / "noisy.obj"), str(tmp_path / "model.pt"))
    np.testing.assert_array_equal(scope["v_out"], expected)
    assert scope["steps"] in (scope["schedule"].refine_light_iterations, 3) and scope["ratio"] is not None
    assert len(scope["report"].network_facets) == (2 if stop else 3)
