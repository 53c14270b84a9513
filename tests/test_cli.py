import subprocess
import sys

import numpy as np
import pytest

from hypermd.geometry import load_mesh, mean_edge_length, save_mesh
from hypermd.noise import main as noise_main


def run(*args):
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True)


def test_noise_cli_writes_seeded_noise(tmp_path, sphere):
    v, f = sphere
    save_mesh(tmp_path / "clean.obj", v, f)
    for name in ("a", "b"):
        assert noise_main([str(tmp_path / "clean.obj"), "-o", str(tmp_path / f"{name}.obj"), "--gaussian", "0.2", "--seed", "4"]) == 0
    a, fa = load_mesh(tmp_path / "a.obj")
    b, _ = load_mesh(tmp_path / "b.obj")
    np.testing.assert_array_equal(fa, f)
    np.testing.assert_allclose(a, b)
    d = np.linalg.norm(a - v, axis=1)
    assert 0.05 < d.mean() / mean_edge_length(v, f) < 0.4


def test_noise_cli_impulsive(tmp_path, sphere):
    v, f = sphere
    save_mesh(tmp_path / "clean.ply", v, f)
    assert noise_main([str(tmp_path / "clean.ply"), "-o", str(tmp_path / "i.ply"), "--impulsive", "0.1", "--sigma", "0.5"]) == 0
    out, _ = load_mesh(tmp_path / "i.ply")
    assert np.any(np.abs(out - v) > 1e-6, axis=1).sum() == round(0.1 * len(v))


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--gaussian", "-1"], "must lie in [0, 10]"),
        (["--impulsive", "2"], "[0, 1]"),
        (["--gaussian", "0.1", "--sigma", "0.3"], "--sigma needs --impulsive"),
        ([], "one of the arguments"),
    ],
)
def test_noise_cli_bad_arguments(tmp_path, sphere, extra, message, capsys):
    v, f = sphere
    save_mesh(tmp_path / "clean.obj", v, f)
    with pytest.raises(SystemExit) as info:
        noise_main([str(tmp_path / "clean.obj"), "-o", str(tmp_path / "x.obj"), *extra])
    assert info.value.code == 2
    assert message in capsys.readouterr().err


def test_noise_cli_never_overwrites_input(tmp_path, sphere):
    v, f = sphere
    path = tmp_path / "clean.obj"
    save_mesh(path, v, f)
    before = path.read_bytes()
    result = run("hypermd.noise", str(path), "-o", str(path), "--gaussian", "0.1")
    assert result.returncode == 2 and "refusing to overwrite" in result.stderr
    assert result.stderr.count("\n") == 1
    assert path.read_bytes() == before


def test_cli_missing_and_bad_files(tmp_path, cli):
    """In process (the entry points' subprocess runs are above): one line, exit code 2, no traceback."""
    from hypermd.score import main as score

    (tmp_path / "bad.obj").write_text("hello\n")
    for main, args, where in (
        (noise_main, (str(tmp_path / "none.obj"), "-o", str(tmp_path / "o.obj"), "--gaussian", "0.1"), "none.obj"),
        (score, (str(tmp_path / "bad.obj"), str(tmp_path / "bad.obj")), "bad.obj"),
    ):
        code, _, err = cli(main, args)
        assert code == 2 and err.startswith("error: ") and where in err and "Traceback" not in err, err
        assert err.count("\n") == 1
    assert not (tmp_path / "o.obj").exists()
    code, out, _ = cli(noise_main, ["--help"])
    assert code == 0 and "--gaussian" in out
    assert "GROUND_TRUTH" in cli(score, ["--help"])[1].upper()
