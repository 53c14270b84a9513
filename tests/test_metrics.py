import json
import math

import numpy as np
import pytest
import torch
import trimesh

from conftest import shared_mesh
from hypermd.geometry import MeshError, add_gaussian_noise, load_mesh
from hypermd.metrics import (
    NormalAngleError,
    normal_angle_degrees,
    angular_error,
    angular_error_to,
    check_pair,
    mesh_errors,
    surface_error,
    vertex_error,
)
from hypermd.score import main as score_main


def independent_ea(v, f, gt):
    """E_a through trimesh's own face normals and math.acos, one face at a time."""
    a = trimesh.Trimesh(v, f, process=False).face_normals
    b = trimesh.Trimesh(gt, f, process=False).face_normals
    return sum(math.degrees(math.acos(max(-1.0, min(1.0, float(x @ y))))) for x, y in zip(a, b)) / len(f)


def test_ea_matches_independent_computation(sphere):
    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=1)
    assert math.isclose(angular_error(noisy, f, v), independent_ea(noisy, f, v), rel_tol=1e-9)
    assert angular_error(v, f, v) == 0.0


def test_ea_against_one_ground_truth_is_angular_error(sphere):
    v, f = sphere
    e_a = angular_error_to(f, v)
    for seed in (1, 2):
        noisy = add_gaussian_noise(v, f, 0.2 * seed, seed=seed)
        assert math.isclose(e_a(noisy), independent_ea(noisy, f, v), rel_tol=1e-9)
        assert e_a(noisy) == angular_error(noisy, f, v)
    assert e_a(v) == 0.0


def test_ev_is_nearest_vertex_over_gt_diagonal(sphere):
    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=2)
    diag = np.linalg.norm(v.max(0) - v.min(0))
    brute = np.mean([np.min(np.linalg.norm(v - p, axis=1)) for p in noisy]) / diag
    assert math.isclose(vertex_error(noisy, v), brute, rel_tol=1e-12)
    # scaling both meshes together changes nothing
    assert math.isclose(vertex_error(7 * noisy, 7 * v), brute, rel_tol=1e-9)


def test_surface_error_ignores_tangential_drift():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    slid = v + np.array([0.2, 0.1, 0.0]) * np.array([[1], [0], [0], [-1]])
    assert surface_error(slid, v, f) < 1e-12 < vertex_error(slid, v)


def test_flipped_share_and_median():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    flipped = v.copy()
    flipped[3, 2] = 0.0
    flipped[3] = [0.2, 0.2, 0.0]  # face 1 turns over
    e = mesh_errors(flipped, f, v)
    assert e.flipped == 0.5 and math.isclose(e.E_a, 90.0)
    assert math.isclose(e.median_angle, 90.0)


def test_pair_check_refuses_mismatch(sphere):
    v, f = sphere
    with pytest.raises(MeshError, match="vertices"):
        check_pair(v[:-1], f, v, f)
    with pytest.raises(MeshError, match="face for face"):
        check_pair(v, f[:, [1, 0, 2]], v, f)


def test_normal_angle_error_per_category():
    metric = NormalAngleError()
    target = torch.tensor([[0.0, 0.0, 1.0]] * 3)
    pred = torch.tensor([[0.0, 0.0, 2.0], [0.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
    metric.update(pred, target, torch.tensor([1, 1, 12]))
    out = metric.compute()
    assert math.isclose(out["angle"].item(), (0 + 45 + 90) / 3, rel_tol=1e-9)
    assert math.isclose(out["angle/cat01"].item(), 22.5, rel_tol=1e-9)
    assert math.isclose(out["angle/cat12"].item(), 90.0, rel_tol=1e-9)
    assert "angle/cat05" not in out


def test_normal_angle_degrees_matches_arccos_and_resolves_small_angles():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(200, 3)), rng.normal(size=(200, 3)) * rng.uniform(0.1, 5.0, size=(200, 1))
    ua, ub = a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)
    reference = np.degrees(np.arccos(np.clip((ua * ub).sum(1), -1.0, 1.0)))
    got = normal_angle_degrees(torch.from_numpy(a).float(), torch.from_numpy(b))
    assert got.dtype == torch.float64 and got.shape == (200,)
    np.testing.assert_allclose(got.numpy(), reference, atol=1e-4)
    # 1e-6 rad apart: arccos of the float64 dot product loses it, atan2 keeps it
    tiny = normal_angle_degrees(torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64), torch.tensor([[1.0, 1e-6, 0.0]], dtype=torch.float64))
    assert math.isclose(tiny.item(), math.degrees(1e-6), rel_tol=1e-6)


def test_score_cli_json_and_refusal(tmp_path, sphere, capsys):
    from hypermd.geometry import save_mesh

    v, f = sphere
    save_mesh(tmp_path / "gt.obj", v, f)
    save_mesh(tmp_path / "noisy.obj", add_gaussian_noise(v, f, 0.3, seed=1), f)
    assert score_main([str(tmp_path / "noisy.obj"), str(tmp_path / "gt.obj"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    noisy, _ = load_mesh(tmp_path / "noisy.obj")
    assert math.isclose(out["E_a"], independent_ea(noisy, f, v), rel_tol=1e-9)
    save_mesh(tmp_path / "other.obj", v[:-1], f[np.all(f < len(v) - 1, axis=1)])
    with pytest.raises(SystemExit) as info:
        score_main([str(tmp_path / "other.obj"), str(tmp_path / "gt.obj")])
    assert info.value.code == 2
    assert "do not correspond" in capsys.readouterr().err


@pytest.mark.slow
def test_score_cli_on_published_block(capsys):
    noisy_path, clean_path = shared_mesh("test", "noisy", "block.obj"), shared_mesh("test", "clean", "block.obj")
    assert score_main([str(noisy_path), str(clean_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    v, f = load_mesh(noisy_path)
    gt, _ = load_mesh(clean_path)
    assert math.isclose(out["E_a"], independent_ea(v, f, gt), rel_tol=1e-9)
    assert 20 < out["E_a"] < 45  # sigma = 0.4 mean edge lengths
