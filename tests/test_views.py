"""Patch views (Schedule.views): each facet's prediction averaged over the patch frame turned about its normal."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from conftest import plain_network_normals, random_rotation
import hypermd.data.patches as patches_module
from hypermd.data.facets import FacetContext, PatchSettings
from hypermd.data.patches import spin_about_normal, spin_features
from hypermd.denoise import denoise
from hypermd.denoise import main as denoise_main
from hypermd.geometry import add_gaussian_noise
from hypermd.inference import Schedule
from hypermd.inference.network import NetworkNormals
from hypermd.models import create_model


def small_net(name: str = "hyper_md", seed: int = 0):
    torch.manual_seed(seed)
    net = create_model(name).eval()
    net.denoise_defaults = {"iterations": 2, "vertex_iterations": 5, "nodes": 32, "ring": 2}
    return net


def turned_frames(monkeypatch, angle: float) -> None:
    """Make the extractor build every patch in the frame Rz(angle) R instead of R."""
    original = patches_module.patch_frames
    monkeypatch.setattr(patches_module, "patch_frames", lambda *a, **k: spin_about_normal(angle) @ original(*a, **k))


def test_spin_features_equal_extracting_in_the_turned_frame(sphere, monkeypatch):
    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=2)
    context = FacetContext(f, len(noisy), PatchSettings())
    canonical = next(iter(context.patches(noisy)))
    for angle in (math.pi, 0.7, -2.0):
        with monkeypatch.context() as m:
            turned_frames(m, angle)
            turned = next(iter(context.patches(noisy)))
        torch.testing.assert_close(spin_features(canonical.features, angle), turned.features, atol=1e-6, rtol=0)
        assert torch.equal(turned.features[~turned.mask], torch.zeros_like(turned.features[~turned.mask]))
    np.testing.assert_array_equal(spin_features(canonical.features, 0.0).numpy(), canonical.features.numpy())


def reference_views(network, vertices, views, monkeypatch):
    """Slow reference: the plain one-view loop with every patch extracted again in each turned frame; the mean of the
    views' world normals, normalized (a facet the net skips keeps its current normal in every view, hence in the mean)."""
    total = np.zeros((len(network.context.faces), 3))
    for j in range(views):
        with monkeypatch.context() as m:
            turned_frames(m, 2.0 * math.pi * j / views)
            total += plain_network_normals(network, vertices)
    return total / np.linalg.norm(total, axis=1, keepdims=True)


@pytest.mark.parametrize("views", [2, 3, 4])
def test_views_are_the_mean_of_the_turned_frame_predictions(box, views, monkeypatch):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.25, seed=4)
    net = small_net("hyper_md")
    context = FacetContext(f, len(noisy), PatchSettings())
    fast = NetworkNormals(net, context, torch.device("cpu"), batch_size=100, views=views)(noisy)
    single = NetworkNormals(net, context, torch.device("cpu"), views=1)
    slow = reference_views(single, noisy, views, monkeypatch)
    assert np.abs(fast - slow).max() < 1e-4
    one = single(noisy)
    assert np.degrees(np.arccos(np.clip((fast * one).sum(1), -1, 1))).mean() > 0.01  # the extra views changed something
    np.testing.assert_allclose(np.linalg.norm(fast, axis=1), 1.0, atol=1e-9)


def test_denoise_with_views_stays_equivariant_and_finite(box):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.2, seed=3)
    net = small_net("gcn_denoiser", seed=1)
    (out, _), report = denoise((noisy, f), net, device="cpu", views=2, return_report=True)
    assert report.schedule["views"] == 2 and np.isfinite(out).all()
    r = random_rotation(np.random.default_rng(5))
    moved, _ = denoise((3.0 * noisy @ r.T + 1.5, f), net, device="cpu", views=2)
    np.testing.assert_allclose(moved, 3.0 * out @ r.T + 1.5, atol=3e-4)
    single, _ = denoise((noisy, f), net, device="cpu")
    assert not np.allclose(single, out)


def test_views_out_of_range_are_refused(box, tmp_path, capsys):
    for bad in (0, 9, -1, True, 2.0):
        with pytest.raises(ValueError, match=rf"views must be an integer in 1\.\.8, got {bad!r}"):
            Schedule(views=bad)
    assert Schedule(views=np.int64(4)).views == 4
    context = FacetContext(box[1], len(box[0]), PatchSettings())
    with pytest.raises(ValueError, match="views must be an integer >= 1, got 0"):
        NetworkNormals(small_net(), context, torch.device("cpu"), views=0)
    with pytest.raises(SystemExit):
        denoise_main([str(tmp_path / "in.obj"), "-o", str(tmp_path / "out.obj"), "--views", "0"])
    assert "--views must be an integer in 1..8, got 0" in capsys.readouterr().err


def test_views_heldout_benchmark_refuses_models_it_cannot_compare(capsys):
    from conftest import load_benchmark

    bench = load_benchmark("views_heldout")
    with pytest.raises(SystemExit):
        bench.main(["no_such.model"])
    assert "'no_such.model' is not a zoo model" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["hyper_md.shared_cpu"])  # retuned before searches were saved
    assert "hyper_md.shared_cpu: no saved schedule search; run python -m hypermd.publish --retune" in capsys.readouterr().err
