"""The training losses: the paper's MSE and the E_a-aligned per-patch distance, against plain loops."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F

from hypermd.lit.base import DISTANCE_EPS, distance_loss, loss_function
from hypermd.lit.stages import DenoiserStage
from hypermd.models import decode_normal


def _unit(rows: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return F.normalize(torch.randn(rows, 3, generator=g, dtype=torch.float64), dim=1)


def test_distance_loss_matches_a_loop_over_rows():
    out, target = torch.rand(17, 3, dtype=torch.float64), torch.rand(17, 3, dtype=torch.float64)
    rows = []
    for o, t in zip(out.tolist(), target.tolist()):
        d2 = sum((a - b) ** 2 for a, b in zip(o, t))
        rows.append(math.sqrt(d2 + DISTANCE_EPS**2) - DISTANCE_EPS)
    assert distance_loss(out, target).item() == pytest.approx(sum(rows) / len(rows), rel=1e-12)


def test_distance_loss_of_unit_normals_is_sin_half_angle_and_linear_in_it():
    # in (0, 1) space two unit normals theta apart are sin(theta / 2) apart: the loss follows E_a, MSE its square
    n, m = _unit(64, 0), _unit(64, 1)
    theta = torch.arccos((n * m).sum(1).clamp(-1, 1))
    out, target = (n + 1) / 2, (m + 1) / 2
    expected = (torch.sqrt(torch.sin(theta / 2) ** 2 + DISTANCE_EPS**2) - DISTANCE_EPS).mean()
    assert distance_loss(out, target).item() == pytest.approx(expected.item(), rel=1e-10)
    assert loss_function("distance", 1.0)(out, target).item() == distance_loss(out, target).item()
    assert loss_function("mse")(out, target).item() == pytest.approx((torch.sin(theta / 2) ** 2).mean().item() / 3, rel=1e-10)


@pytest.mark.parametrize("power", [1.0, 1.5, 2.0])
def test_distance_loss_power_matches_a_loop_and_two_is_mse_up_to_its_factor(power):
    out, target = torch.rand(11, 3, dtype=torch.float64), torch.rand(11, 3, dtype=torch.float64)
    rows = []
    for o, t in zip(out.tolist(), target.tolist()):
        d2 = sum((a - b) ** 2 for a, b in zip(o, t))
        rows.append((d2 + DISTANCE_EPS**2) ** (power / 2) - DISTANCE_EPS**power)
    assert distance_loss(out, target, power).item() == pytest.approx(sum(rows) / len(rows), rel=1e-12)
    if power == 2.0:
        assert distance_loss(out, target, 2.0).item() == pytest.approx(3 * F.mse_loss(out, target).item(), rel=1e-12)


def test_distance_loss_is_zero_and_has_a_finite_gradient_at_a_perfect_prediction():
    target = (_unit(8, 2) + 1) / 2
    out = target.clone().requires_grad_(True)
    loss = distance_loss(out, target)
    loss.backward()
    assert loss.item() == 0.0
    assert torch.isfinite(out.grad).all() and out.grad.abs().max().item() == 0.0


def test_a_stage_trains_with_the_loss_it_was_given_and_keeps_it_in_its_hyperparameters():
    torch.manual_seed(0)
    stage = DenoiserStage(model="gcn_denoiser", model_kwargs={"preset": "cpu"}, loss="distance")
    assert stage.hparams.loss == "distance"
    batch = {
        "features": torch.randn(4, 32, 16),
        "neighbors": torch.randint(0, 32, (4, 32, 3)),
        "mask": torch.ones(4, 32, dtype=torch.bool),
        "target": _unit(4, 3).float(),
        "category": torch.zeros(4, dtype=torch.long),
    }
    stage.eval()
    with torch.no_grad():
        out = stage.predict(batch)
        got = stage._step(batch, "val")
    assert got.item() == pytest.approx(distance_loss(out, (batch["target"] + 1) / 2).item(), rel=1e-6)
    assert torch.isfinite(decode_normal(out)).all()


def test_a_stage_refuses_an_unknown_loss_or_power():
    with pytest.raises(ValueError, match="loss must be one of"):
        DenoiserStage(model="gcn_denoiser", model_kwargs={"preset": "cpu"}, loss="cosine")
    with pytest.raises(ValueError, match=r"loss_power must lie in \[1, 2\].*got 3"):
        DenoiserStage(model="gcn_denoiser", model_kwargs={"preset": "cpu"}, loss="distance", loss_power=3)
