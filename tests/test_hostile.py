"""Hostile inputs for the five CLIs (denoise, noise, score, prepare, fit): the exact outcome of each.

Every case is generated here (tiny meshes, tiny or untrained nets) and ends
either in one line ``error: <file>: <problem>`` on stderr with exit code 2 and
no traceback, or in a correct output. Plus the training-side checks: a
truncated or corrupt stage-1 store entry / final.ckpt / last.ckpt is
detected, reported and retrained, never loaded; and the writers round-trip.
"""

from __future__ import annotations

import argparse
import gzip
import io
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from conftest import compose_fit

from hypermd import atomic
from hypermd.denoise import main as denoise_main
from hypermd.export import ModelFileError, load_model, save_model
from hypermd.geometry import add_gaussian_noise, load_mesh, save_mesh
from hypermd.metrics import mesh_errors
from hypermd.models import create_model
from hypermd.noise import main as noise_main
from hypermd.score import main as score_main

ROOT = Path(__file__).resolve().parents[1]
CONF = str(ROOT / "conf")


# ----------------------------------------------------------------- helpers


def tiny_mesh() -> tuple[np.ndarray, np.ndarray]:
    """An 80-face jittered icosphere."""
    m = trimesh.creation.icosphere(subdivisions=1)
    rng = np.random.default_rng(5)
    return np.asarray(m.vertices) + 0.02 * rng.standard_normal(m.vertices.shape), np.asarray(m.faces, dtype=np.int64)


@pytest.fixture
def mesh_file(tmp_path) -> Path:
    v, f = tiny_mesh()
    path = tmp_path / "in.obj"
    save_mesh(path, v, f)
    return path


def call(main, argv, capsys) -> tuple[int, str, str]:
    """Run a CLI main in-process: (exit code, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_refused(result, names, *problem):
    """Exit 2, one ``error:`` line naming ``names`` (a path or option) and every piece of ``problem``, no traceback."""
    code, _, err = result
    assert code == 2, err
    assert "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert line.startswith("error: "), err
    for name in [names] if isinstance(names, (str, Path)) else names:
        assert str(name) in line, line
    for piece in problem:
        assert piece in line, line


def sealed_net_file(tmp_path: Path, name: str = "net.pt") -> Path:
    torch.manual_seed(0)
    net = create_model("gcn_denoiser")
    return save_model(tmp_path / name, net, "gcn_denoiser", {}, {"iterations": 1, "vertex_iterations": 2})


def flip(path: Path, at: int | None = None) -> Path:
    data = bytearray(path.read_bytes())
    at = len(data) // 2 if at is None else at
    data[at] ^= 0x10
    path.write_bytes(bytes(data))
    return path


def stage1_checkpoint(path: Path) -> Path:
    """A sealed stage-1 checkpoint as fit writes it (via the same plugin)."""
    torch.manual_seed(0)
    net = create_model("gcn_denoiser")
    payload = {
        "state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
        "hyper_parameters": {"model": "gcn_denoiser", "model_kwargs": {}},
        "hypermd_stage": 1,
    }
    atomic.SealedCheckpointIO().save_checkpoint(payload, path)
    return path


# ------------------------------------------------------- hostile mesh files

M = 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n'
HOSTILE_FILES = {
    # name: (file name, bytes, pieces of the expected message)
    "random bytes .obj": ("r.obj", np.random.default_rng(0).bytes(3000), ["binary data, not a text OBJ"]),
    "random bytes .off": ("r.off", np.random.default_rng(1).bytes(3000), ["binary data, not a text OFF"]),
    "random bytes .stl": ("r.stl", np.random.default_rng(2).bytes(3000), ["binary STL header promises"]),
    "random bytes .ply": ("r.ply", np.random.default_rng(3).bytes(3000), ["not a PLY file"]),
    "PLY bytes named .obj": ("p.obj", trimesh.creation.icosahedron().export(file_type="ply"), ["PLY data but is named .obj"]),
    "gzip bytes named .obj": ("g.obj", gzip.compress(trimesh.creation.icosahedron().export(file_type="obj").encode()), ["gzip-compressed"]),
    "zip bytes named .off": ("z.off", b"PK\x03\x04" + bytes(200), ["zip archive"]),
    "lying STL header": ("l.stl", None, ["promises 1000 triangles", "truncated"]),
    "STL shorter than its header": ("s.stl", b"\x00" * 40, ["too short for a binary STL"]),
    "OFF without header": ("h.off", b"3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", ["not an OFF file"]),
    "0-based OBJ": ("zero.obj", (M + "f 0 1 2\nf 1 2 3\n").encode(), ["line 5", "face index 0"]),
    "0-based OBJ with slashes": ("zs.obj", (M + "f 1/1 2/2 3/3\nf 0/1 2/1 3/1\n").encode(), ["line 6", "face index 0"]),
    "empty file": ("e.obj", b"", ["file is empty"]),
    "NaN coordinate": ("n.obj", ("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").encode(), ["NaN or Inf"]),
    "face index past the end": ("o.obj", (M + "f 1 2 9\n").encode(), ["line 5", "face index 9 but the file has 4 vertices"]),
    "face repeats a vertex": ("d.obj", (M + "f 1 1 2\n").encode(), ["repeat a vertex index"]),
    "no faces": ("nf.obj", M.encode(), ["no triangle faces"]),
    "1e300 coordinates": ("big.obj", ("v 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nf 1 2 3\n").encode(), ["beyond +-1e+150"]),
    "all vertices coincide": ("same.obj", ("v 1 1 1\nv 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\nf 2 3 4\n").encode(), ["all vertices coincide"]),
}


def hostile(tmp_path: Path, case: str) -> tuple[Path, list[str]]:
    name, data, problem = HOSTILE_FILES[case]
    if data is None:  # a valid binary STL whose header claims 1000 triangles
        stl = bytearray(trimesh.creation.icosahedron().export(file_type="stl"))
        stl[80:84] = (1000).to_bytes(4, "little")
        data = bytes(stl)
    path = tmp_path / name
    path.write_bytes(data)
    return path, problem


@pytest.mark.parametrize("case", sorted(HOSTILE_FILES))
def test_noise_refuses_hostile_file(tmp_path, case, capsys):
    path, problem = hostile(tmp_path, case)
    result = call(noise_main, [path, "-o", tmp_path / "out.obj", "--gaussian", "0.1"], capsys)
    assert_refused(result, path, *problem)
    assert not (tmp_path / "out.obj").exists()


@pytest.mark.parametrize("case", ["random bytes .obj", "0-based OBJ", "lying STL header", "all vertices coincide", "1e300 coordinates"])
def test_denoise_refuses_hostile_file(tmp_path, case, capsys):
    path, problem = hostile(tmp_path, case)
    result = call(denoise_main, [path, "-o", tmp_path / "out.obj", "--model", "bnf"], capsys)
    assert_refused(result, path, *problem)


def test_latin1_obj_loads(tmp_path, capsys):
    """Not UTF-8 (a Latin-1 comment): trimesh decodes it with charset_normalizer, a declared dependency."""
    v, f = tiny_mesh()
    body = "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in v.tolist()) + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f)
    path = tmp_path / "latin.obj"
    path.write_bytes("# café\n".encode("latin-1") + body.encode())
    assert call(noise_main, [path, "-o", tmp_path / "out.obj", "--gaussian", "0"], capsys)[0] == 0
    out, faces = load_mesh(tmp_path / "out.obj")
    assert np.array_equal(out, v) and np.array_equal(faces, f)


# --------------------------------------------------------- numeric options


@pytest.mark.parametrize(
    "extra, option, valid",
    [
        (["--gaussian", "inf"], "--gaussian", "[0, 10]"),
        (["--gaussian", "1e300"], "--gaussian", "[0, 10]"),
        (["--gaussian", "nan"], "--gaussian", "[0, 10]"),
        (["--gaussian", "-0.1"], "--gaussian", "[0, 10]"),
        (["--impulsive", "1.5"], "--impulsive", "[0, 1]"),
        (["--impulsive", "0.1", "--sigma", "inf"], "--sigma", "[0, 10]"),
        (["--gaussian", "0.1", "--seed", "-1"], "--seed", "[0, 4294967295]"),
        (["--gaussian", "0.1", "--seed", str(2**40)], "--seed", "[0, 4294967295]"),
    ],
)
def test_noise_numeric_ranges(mesh_file, tmp_path, extra, option, valid, capsys):
    result = call(noise_main, [mesh_file, "-o", tmp_path / "out.obj", *extra], capsys)
    assert_refused(result, option, "must lie in", valid)


@pytest.mark.parametrize(
    "extra, option, valid",
    [
        (["--iterations", "-1"], "--iterations", "[0, 1000]"),
        (["--vertex-iterations", "-1"], "--vertex-iterations", "[0, 1000]"),
        (["--iterations", str(10**9)], "--iterations", "[0, 1000]"),
        (["--device", "meta"], "--device meta", "cannot run"),
        (["--device", "banana"], "--device 'banana'", "banana"),
    ],
)
def test_denoise_option_ranges(mesh_file, tmp_path, extra, option, valid, capsys):
    result = call(denoise_main, [mesh_file, "-o", tmp_path / "out.obj", "--model", "bnf", *extra], capsys)
    assert_refused(result, option, valid)


# --------------------------------------------------------- output locations


@pytest.mark.parametrize("main", [noise_main, denoise_main], ids=["noise", "denoise"])
@pytest.mark.parametrize("where", ["input itself", "existing directory", "under a regular file", "missing folder", "bad suffix", "unwritable folder"])
def test_output_location_checked_before_work(mesh_file, tmp_path, where, main, capsys, monkeypatch):
    before = mesh_file.read_bytes()
    (tmp_path / "plain.txt").write_text("x")
    (tmp_path / "adir.obj").mkdir()
    out, problem = {
        "input itself": (mesh_file, "refusing to overwrite the input"),
        "existing directory": (tmp_path / "adir.obj", "is an existing directory"),
        "under a regular file": (tmp_path / "plain.txt" / "out.obj", "is a regular file, not a folder"),
        "missing folder": (tmp_path / "nope" / "out.obj", "does not exist"),
        "bad suffix": (tmp_path / "out.xyz", "unsupported output format"),
        "unwritable folder": (tmp_path / "out.obj", "cannot write into folder"),
    }[where]
    if where == "unwritable folder":  # as root chmod does not stop writing; make the probe the writer uses fail as it would
        import tempfile

        def denied(*args, **kwargs):
            raise PermissionError(13, "Permission denied")

        monkeypatch.setattr(tempfile, "mkstemp", denied)
    extra = ["--gaussian", "0.1"] if main is noise_main else ["--model", "bnf"]
    result = call(main, [mesh_file, "-o", out, *extra], capsys)
    assert_refused(result, out, problem)
    assert result[1] == ""  # nothing was done
    assert mesh_file.read_bytes() == before


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="a read-only folder does not stop root")
def test_read_only_folder_really_refused(mesh_file, tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        assert_refused(call(noise_main, [mesh_file, "-o", folder / "o.obj", "--gaussian", "0.1"], capsys), folder / "o.obj", "cannot write")
    finally:
        folder.chmod(0o700)


# ----------------------------------------------------- scales and precision


@pytest.mark.parametrize("scale", [1e-30, 1e30])
def test_extreme_scales_survive_noise_and_denoise(tmp_path, scale, capsys):
    v, f = tiny_mesh()
    path = tmp_path / "in.obj"
    save_mesh(path, v * scale, f)
    assert call(noise_main, [path, "-o", tmp_path / "noisy.obj", "--gaussian", "0.2", "--seed", "3"], capsys)[0] == 0
    noisy, _ = load_mesh(tmp_path / "noisy.obj")
    reference = add_gaussian_noise(v * scale, f, 0.2, seed=3)
    np.testing.assert_array_equal(noisy, reference)  # nothing lost in the file
    assert np.all(np.isfinite(noisy)) and np.all(noisy != 0)
    model = sealed_net_file(tmp_path)
    for label, options in (("bnf", []), (model, ["--iterations", "1"])):  # a baseline has no iterations to set
        out_path = tmp_path / "out.obj"
        assert call(denoise_main, [tmp_path / "noisy.obj", "-o", out_path, "--model", label, *options], capsys)[0] == 0
        out, _ = load_mesh(out_path)
        assert np.all(np.isfinite(out)) and np.all(out != 0)
        moved = np.linalg.norm(out - noisy, axis=1).max() / scale
        assert 0 < moved < 2  # it did something, of the size of the mesh (radius 1) in its own units


@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply", ".stl"])
def test_writers_round_trip_bit_for_bit(tmp_path, suffix):
    rng = np.random.default_rng(1)
    v = rng.standard_normal((40, 3))
    f = np.array([[i, i + 1, i + 2] for i in range(38)])
    for exponent in range(-30, 31, 3):
        w = v * 10.0**exponent
        save_mesh(tmp_path / f"m{suffix}", w, f)
        back, faces = load_mesh(tmp_path / f"m{suffix}")
        if suffix == ".stl":  # STL stores float32 and a triangle soup
            assert np.array_equal(back, w.astype(np.float32).astype(np.float64)[f].reshape(-1, 3)), exponent
        else:
            assert np.array_equal(back, w) and np.array_equal(faces, f), exponent


def test_stl_refuses_coordinates_float32_cannot_hold(tmp_path):
    v, f = tiny_mesh()
    with pytest.raises(ValueError, match="STL stores float32"):
        save_mesh(tmp_path / "m.stl", v * 1e40, f)


# ----------------------------------------------------- model files by path


def test_model_file_with_a_flipped_byte_is_refused_however_named(mesh_file, tmp_path, capsys):
    good = sealed_net_file(tmp_path)
    ok = call(denoise_main, [mesh_file, "-o", tmp_path / "ok.obj", "--model", good, "--iterations", "1"], capsys)
    assert ok[0] == 0, ok[2]
    for name in ("flipped.pt", "flipped.weights"):
        bad = flip(sealed_net_file(tmp_path, name))
        assert_refused(call(denoise_main, [mesh_file, "-o", tmp_path / "x.obj", "--model", bad], capsys), bad, "does not match its seal")


def test_every_single_byte_flip_and_truncation_of_a_sealed_file_is_refused(tmp_path):
    path = tmp_path / "small.pt"
    atomic.save_torch({"w": torch.arange(4.0), "meta": {"a": "b"}}, path)
    data = path.read_bytes()
    assert atomic.load_torch(path)["meta"] == {"a": "b"}
    for at in range(len(data)):
        broken = bytearray(data)
        broken[at] ^= 0x01
        assert atomic.seal_state(bytes(broken)) not in ("sealed", "unsealed"), at
    for length in range(len(data)):
        assert atomic.seal_state(data[:length]) not in ("sealed", "unsealed"), length


def test_truncated_unsealed_and_pickled_model_files(mesh_file, tmp_path, capsys):
    good = sealed_net_file(tmp_path)
    cut = tmp_path / "cut.pt"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 3])
    assert_refused(call(denoise_main, [mesh_file, "-o", tmp_path / "x.obj", "--model", cut], capsys), cut, "not a readable hypermd model file")
    plain = tmp_path / "plain.pt"
    torch.save(torch.load(good, weights_only=True), plain)  # same content, no seal
    assert_refused(call(denoise_main, [mesh_file, "-o", tmp_path / "x.obj", "--model", plain], capsys), plain, "no integrity seal")
    missing = tmp_path / "missing.pt"
    assert_refused(call(denoise_main, [mesh_file, "-o", tmp_path / "x.obj", "--model", missing], capsys), missing, "no such model file")
    with pytest.raises(ModelFileError, match="no integrity seal"):
        load_model(plain)


def test_checkpoint_by_path_is_verified(mesh_file, tmp_path, capsys):
    ckpt = stage1_checkpoint(tmp_path / "final.ckpt")
    ok = call(denoise_main, [mesh_file, "-o", tmp_path / "ok.obj", "--model", ckpt, "--iterations", "1"], capsys)
    assert ok[0] == 0, ok[2]
    assert_refused(call(denoise_main, [mesh_file, "-o", tmp_path / "x.obj", "--model", flip(ckpt)], capsys), ckpt, "does not match its seal")


def test_debug_shows_the_traceback(tmp_path, capsys, monkeypatch):
    path, _ = hostile(tmp_path, "all vertices coincide")
    with pytest.raises(ValueError, match="all vertices coincide"):
        denoise_main([str(path), "-o", str(tmp_path / "o.obj"), "--model", "bnf", "--debug"])
    monkeypatch.delenv("HYPERMD_DEBUG", raising=False)
    assert call(denoise_main, [path, "-o", tmp_path / "o.obj", "--model", "bnf"], capsys)[0] == 2
    monkeypatch.setenv("HYPERMD_DEBUG", "1")
    with pytest.raises(ValueError, match="all vertices coincide"):
        noise_main([str(path), "-o", str(tmp_path / "o.obj"), "--gaussian", "0.1"])


# ------------------------------------------------------------------- score


def test_score_refuses_degenerate_ground_truth(mesh_file, tmp_path, capsys):
    v, f = tiny_mesh()
    gt = tmp_path / "gt.obj"
    save_mesh(gt, np.ones_like(v), f)
    assert_refused(call(score_main, [mesh_file, gt, "--json"], capsys), gt, "all vertices coincide")


def test_score_refuses_mismatched_and_unreadable(mesh_file, tmp_path, capsys):
    v, f = tiny_mesh()
    other = tmp_path / "other.obj"
    save_mesh(other, v[:-1], f[np.all(f < len(v) - 1, axis=1)])
    code, _, err = call(score_main, [mesh_file, other], capsys)
    assert code == 2 and "Traceback" not in err and str(other) in err
    path, problem = hostile(tmp_path, "gzip bytes named .obj")
    assert_refused(call(score_main, [path, mesh_file], capsys), path, *problem)


@pytest.mark.parametrize("scale", [1.0, 1e-30, 1e30])
def test_score_is_finite_and_scale_free(tmp_path, scale, capsys):
    v, f = tiny_mesh()
    save_mesh(tmp_path / "gt.obj", v * scale, f)
    save_mesh(tmp_path / "noisy.obj", add_gaussian_noise(v, f, 0.2, seed=1) * scale, f)
    code, out, err = call(score_main, [tmp_path / "noisy.obj", tmp_path / "gt.obj", "--json"], capsys)
    assert code == 0, err
    errors = json.loads(out)
    assert all(np.isfinite(errors[k]) for k in ("E_a", "E_v", "E_surface"))
    unscaled = mesh_errors(add_gaussian_noise(v, f, 0.2, seed=1), f, v)
    assert errors["E_v"] == pytest.approx(unscaled.E_v, rel=1e-9) and errors["E_a"] == pytest.approx(unscaled.E_a, rel=1e-6)
    assert errors["E_v"] > 0 and errors["E_a"] > 1


# ---------------------------------------------------- Hydra apps: prepare, fit


def hydra_cli(module: str, overrides: list[str], tmp_path: Path, monkeypatch, capsys) -> tuple[int, str, str]:
    """Run ``python -m hypermd.<module> overrides...`` in-process: the module runs as ``__main__``, as from a shell."""
    import runpy

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [f"hypermd.{module}", *overrides])
    try:
        runpy.run_module(f"hypermd.{module}", run_name="__main__", alter_sys=False)
        code = 0
    except SystemExit as exc:
        code = exc.code
    finally:
        logging.getLogger().handlers.clear()  # Hydra's job logging points at files of tmp_path
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture
def hostile_folder(tmp_path) -> Path:
    folder = tmp_path / "meshes"
    folder.mkdir()
    for case in ("random bytes .obj", "0-based OBJ", "all vertices coincide"):
        path, _ = hostile(tmp_path, case)
        path.rename(folder / path.name)
    return folder


def test_prepare_missing_folder(tmp_path, monkeypatch, capsys):
    missing = tmp_path / "no_meshes"
    result = hydra_cli("prepare", ["data=folder", f"data.source.path={missing}", f"data.cache_dir={tmp_path / 'c'}"], tmp_path, monkeypatch, capsys)
    assert_refused(result, missing, "does not exist")


def test_prepare_folder_of_hostile_meshes(tmp_path, hostile_folder, monkeypatch, capsys):
    overrides = ["data=folder", f"data.source.path={hostile_folder}", f"data.cache_dir={tmp_path / 'c'}", "data.progress=false", "data.build_workers=1"]
    assert_refused(hydra_cli("prepare", overrides, tmp_path, monkeypatch, capsys), hostile_folder, "no usable meshes", "every mesh was skipped")


def test_prepare_cache_under_a_regular_file(tmp_path, monkeypatch, capsys):
    v, f = tiny_mesh()
    folder = tmp_path / "good"
    folder.mkdir()
    save_mesh(folder / "a.obj", v, f)
    (tmp_path / "plain").write_text("x")
    overrides = ["data=folder", f"data.source.path={folder}", f"data.cache_dir={tmp_path / 'plain' / 'cache'}", "data.progress=false"]
    code, _, err = hydra_cli("prepare", overrides, tmp_path, monkeypatch, capsys)
    assert code == 2 and "Traceback" not in err and err.startswith("error: ") and "plain" in err


@pytest.mark.parametrize(
    "overrides, where, problem",
    [
        (["stage=5"], "model 'hyper_md'", "cannot run [5]"),
        (["stage=2"], "stage 2", "give init_from"),
        (["stage=2", "init_from=MISSING"], "init_from=", "cannot be read"),
        (["stage=2", "init_from=FLIPPED"], "init_from=", "does not match its seal"),
        (["stage=2", "init_from=CUT"], "init_from=", "truncated"),
        (["run_dir=UNDER_FILE"], "plain", "Not a directory"),
    ],
)
def test_fit_fails_fast(tmp_path, monkeypatch, capsys, overrides, where, problem):
    ckpt = stage1_checkpoint(tmp_path / "s1.ckpt")
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(ckpt.read_bytes()[:1000])
    flipped = flip(stage1_checkpoint(tmp_path / "flipped.ckpt"))
    (tmp_path / "plain").write_text("x")
    values = {"MISSING": tmp_path / "none.ckpt", "FLIPPED": flipped, "CUT": cut, "UNDER_FILE": tmp_path / "plain" / "run"}
    overrides = [o.split("=")[0] + "=" + str(values.get(o.split("=")[1], o.split("=")[1])) for o in overrides]
    base = ["trainer=smoke", f"stage1_store={tmp_path / 'store'}", f"hydra.run.dir={tmp_path / 'hydra'}"]
    if not any(o.startswith("run_dir=") for o in overrides):
        base.append(f"run_dir={tmp_path / 'run'}")
    assert_refused(hydra_cli("fit", base + overrides, tmp_path, monkeypatch, capsys), where, problem)


@pytest.mark.parametrize("override, named", [("model=nope", "nope"), ("no_such_key=1", "no_such_key")])
def test_fit_config_errors_exit_2_without_traceback(tmp_path, monkeypatch, capsys, override, named):
    """Hydra's own composition errors: its few lines, no traceback, exit code 2."""
    code, _, err = hydra_cli("fit", [override], tmp_path, monkeypatch, capsys)
    assert code == 2 and "Traceback" not in err and named in err


def test_denoise_degenerate_mesh_real_entry_has_no_traceback(tmp_path):
    path, _ = hostile(tmp_path, "all vertices coincide")
    done = subprocess.run(
        [sys.executable, "-m", "hypermd.denoise", str(path), "-o", str(tmp_path / "o.obj"), "--model", "bnf"],
        capture_output=True,
        text=True,
        timeout=300,
        env={k: v for k, v in os.environ.items() if k != "HYPERMD_DEBUG"},
    )
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: {path}: all vertices coincide: the bounding box has zero diagonal"


# ------------------------------------------- training side: never load a bad file


@pytest.fixture(scope="module")
def mesh_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fit_meshes")
    for i, sub in enumerate((2, 3)):
        m = trimesh.creation.icosphere(subdivisions=sub)
        save_mesh(folder / f"s{i}.obj", m.vertices * (1 + i), m.faces)
    save_mesh(folder / "box.obj", *trimesh.remesh.subdivide(*trimesh.remesh.subdivide(trimesh.creation.box().vertices, trimesh.creation.box().faces)))
    return folder


def fit_cfg(tmp_path: Path, mesh_folder: Path, *overrides: str):
    return compose_fit(
        tmp_path / "cache", tmp_path / "store", tmp_path / "run",
        "model=gcn_denoiser", "data=folder", f"data.source.path={mesh_folder}", "data.faces_per_mesh=128",
        "data.noise.gaussian_levels=[0.2]", "data.noise.impulsive_fractions=[]", "data.batch_size=64", *overrides,
    )


def test_fit_detects_truncated_store_entry_and_corrupt_checkpoints(tmp_path, mesh_folder, caplog):
    from hypermd.fit import stage1_key, train

    cfg = fit_cfg(tmp_path, mesh_folder)
    first = train(cfg)
    run = tmp_path / "run"
    final = run / "stage1" / "final.ckpt"
    stored = tmp_path / "store" / f"{stage1_key(cfg)}.ckpt"
    assert atomic.seal_state(final.read_bytes()) == "sealed" and atomic.seal_state(stored.read_bytes()) == "sealed"
    assert atomic.seal_state((run / "model.pt").read_bytes()) == "sealed"
    assert "seconds" in first["stages"]["stage1"]

    # a store entry cut in half (a kill during the copy) must not become a new run's final.ckpt
    stored.write_bytes(stored.read_bytes()[: stored.stat().st_size // 2])
    cfg2 = fit_cfg(tmp_path, mesh_folder, f"run_dir={tmp_path / 'run2'}")
    with caplog.at_level(logging.WARNING, logger="hypermd.fit"):
        second = train(cfg2)
    assert "seconds" in second["stages"]["stage1"]  # trained, not "reused"
    assert any("store entry" in r.message and "truncated" in r.message and "training it again" in r.message for r in caplog.records)
    assert stored.with_name(stored.name + ".corrupt").exists()
    assert atomic.check_torch_file(stored) is None  # rebuilt from the retrained stage

    # a final.ckpt with a flipped byte is not a finished stage: reported, moved aside, trained again
    final2 = tmp_path / "run2" / "stage1" / "final.ckpt"
    flip(final2)
    caplog.clear()
    cfg3 = fit_cfg(tmp_path, mesh_folder, f"run_dir={tmp_path / 'run2'}", "reuse_stage1=false")
    with caplog.at_level(logging.WARNING, logger="hypermd.fit"):
        third = train(cfg3)
    assert "seconds" in third["stages"]["stage1"]
    assert any("final checkpoint" in r.message and "does not match its seal" in r.message for r in caplog.records)
    assert atomic.check_torch_file(final2) is None


def test_fit_restarts_a_stage_whose_last_ckpt_weights_only_refuses(tmp_path, mesh_folder, caplog):
    from hypermd.fit import train

    stage_dir = tmp_path / "run" / "stage1"
    stage_dir.mkdir(parents=True)
    buffer = io.BytesIO()
    torch.save({"state_dict": {}, "evil": argparse.Namespace(a=1)}, buffer)  # a pickled object weights_only refuses
    (stage_dir / "last.ckpt").write_bytes(buffer.getvalue())
    cfg = fit_cfg(tmp_path, mesh_folder, "reuse_stage1=false")
    with caplog.at_level(logging.WARNING, logger="hypermd.fit"):
        summary = train(cfg)
    assert "seconds" in summary["stages"]["stage1"]
    assert any("last checkpoint" in r.message and "restarting that stage" in r.message for r in caplog.records)
    assert (stage_dir / "last.ckpt.corrupt").exists()
    assert atomic.check_torch_file(stage_dir / "final.ckpt") is None
