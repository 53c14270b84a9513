"""A wider N_D grown from a trained narrower one starts as the same function, and its new units train."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
import trimesh

from hypermd.data.patches import PatchTopology, extract_patches
from hypermd.export import load_net_weights
from hypermd.geometry import add_gaussian_noise
from hypermd.models import create_model, decode_normal, model_config
from hypermd.models.denoiser import Denoiser
from hypermd.models.presets import PRESETS
from hypermd.models.widen import WIDEN_GAIN, check_widenable, widen_denoiser, widen_state, widths_of

NARROW = model_config("cpu", static_widths=(16, 16, 24), dynamic_widths=(16, 16, 16), fusion_width=32, head_widths=(64, 32, 16))
WIDE = model_config("cpu", static_widths=(24, 16, 32), dynamic_widths=(32, 24, 32), fusion_width=48, head_widths=(96, 32, 24))


def _degrees(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.rad2deg(torch.atan2(torch.linalg.cross(a, b).norm(dim=-1), (a * b).sum(-1)))


@pytest.fixture(scope="module")
def patches() -> dict[str, torch.Tensor]:
    """Contract patches of a noisy subdivided box and sphere (sharp edges and curved faces; some padded)."""
    box = trimesh.creation.box(extents=(1.0, 0.7, 0.4))
    v, f = box.vertices, box.faces
    for _ in range(3):
        v, f = trimesh.remesh.subdivide(v, f)
    sphere = trimesh.creation.icosphere(subdivisions=2)
    batches = []
    for vertices, faces in ((v, f), (sphere.vertices, sphere.faces)):
        noisy = add_gaussian_noise(np.asarray(vertices), np.asarray(faces), 0.3, seed=0)
        topology = PatchTopology(np.asarray(faces), len(vertices), nodes=32, ring=2)
        batches.append(extract_patches(topology, noisy))
    return {key: torch.cat([getattr(b, key) for b in batches]) for key in ("features", "neighbors", "mask")}


@pytest.fixture(scope="module")
def trained() -> Denoiser:
    """A narrow N_D with non-trivial BatchNorm statistics and weights (a few Adam steps on random targets)."""
    torch.manual_seed(1)
    net = Denoiser(NARROW)
    opt = torch.optim.Adam(net.parameters(), 1e-2)
    gen = torch.Generator().manual_seed(2)
    box = trimesh.creation.box()
    v, f = trimesh.remesh.subdivide(box.vertices, box.faces)
    jitter = 0.01 * torch.randn(len(v), 3, generator=gen, dtype=torch.float64).numpy()
    batch = extract_patches(PatchTopology(np.asarray(f), len(v), nodes=32, ring=2), np.asarray(v) + jitter)
    data = {"features": batch.features, "neighbors": batch.neighbors, "mask": batch.mask}
    for _ in range(5):
        loss = (net(data) - torch.rand(len(batch.facets), 3, generator=gen)).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return net.eval()


def test_widths_of_reads_every_preset_back():
    for name, config in PRESETS.items():
        state = Denoiser(config).state_dict()
        widths = widths_of(state)
        assert dataclasses.replace(config, **widths) == config, name
        assert widths_of({f"denoiser.{k}": v for k, v in state.items()}, "denoiser.") == widths
    with pytest.raises(ValueError, match="no N_D weights"):
        widths_of({"x": torch.zeros(1)})


@pytest.mark.parametrize("mode", ["eval", "train"])
def test_gain_zero_reproduces_the_narrow_net(trained, patches, mode):
    # train mode with dropout off: BatchNorm's batch statistics of the old units are the narrow net's
    narrow = Denoiser(dataclasses.replace(NARROW, head_dropout=(0.0, 0.0, 0.0)))
    narrow.load_state_dict(trained.state_dict())
    wide = widen_denoiser(narrow, dataclasses.replace(WIDE, head_dropout=(0.0, 0.0, 0.0)), gain=0.0)
    narrow.train(mode == "train")
    wide.train(mode == "train")
    with torch.no_grad():
        a, b = narrow(patches), wide(patches)
    assert torch.allclose(a, b, atol=1e-5, rtol=0), (a - b).abs().max()
    assert bool(patches["mask"].all(dim=1).logical_not().any())  # padded patches were among them


def test_default_gain_is_close_and_the_new_units_train(trained, patches):
    wide = widen_denoiser(trained, WIDE)
    assert not wide.training
    with torch.no_grad():
        angle = _degrees(decode_normal(trained(patches)), decode_normal(wide(patches)))
    # only kNN choices move (the output layer reads the new units with zero weights)
    assert float(angle.mean()) < 0.05 and float(angle.max()) < 5.0, (float(angle.mean()), float(angle.max()))
    # Training reaches every new unit: at first only the output layer's zero columns get a gradient (the gradient of
    # everything behind a new unit passes through them); after one Adam step, every new unit's BatchNorm scale does.
    wide.train()
    opt = torch.optim.Adam(wide.parameters(), 1e-3)
    wide(patches).pow(2).mean().backward()
    assert float(wide.head.linears[-1].weight.grad[:, 16:].abs().sum(dim=0).min()) > 0
    assert float(wide.static[0].norm.weight.grad[16:].abs().max()) == 0
    opt.step()
    opt.zero_grad()
    wide(patches).pow(2).mean().backward()
    new_scales = [layer.norm.weight.grad[old:] for layer, old in zip([*wide.static, *wide.dynamic], (16, 16, 24, 16, 16, 16))]
    new_scales += [wide.fusion_norm.weight.grad[32:], wide.head.norms[0].weight.grad[64:], wide.head.norms[2].weight.grad[16:]]
    assert all(float(g.abs().min()) > 0 for g in new_scales if len(g))
    reading = wide.dynamic[1].linear.weight.grad[:16, 16:32]  # old units' zero weights on new inputs
    assert float(reading.abs().sum()) > 0


def test_old_units_ignore_the_new_inputs_and_new_units_start_small(trained):
    wide = widen_denoiser(trained, WIDE, gain=0.25, seed=3)
    w = wide.dynamic[1].linear.weight  # reads dynamic[0]: 16 old of 32 channels, in both halves [x_i, x_j - x_i]
    assert torch.equal(w[:16, 16:32], torch.zeros(16, 16)) and torch.equal(w[:16, 48:], torch.zeros(16, 16))
    assert torch.equal(w[:16, :16], trained.dynamic[1].linear.weight[:, :16])
    assert torch.equal(w[:16, 32:48], trained.dynamic[1].linear.weight[:, 16:])
    assert bool((w[16:] != 0).all())  # new rows keep the wider layer's random init
    assert torch.equal(wide.dynamic[1].norm.weight[16:], torch.full((8,), 0.25))
    assert torch.equal(wide.dynamic[1].norm.running_var[:16], trained.dynamic[1].norm.running_var)
    # fusion reads the concatenation of all six blocks: old channels sit at each block's start
    f = wide.fusion.weight
    starts = np.cumsum([0, 24, 16, 32, 32, 24])
    for start, old_start, width in zip(starts, np.cumsum([0, 16, 16, 24, 16, 16]), (16, 16, 24, 16, 16, 16)):
        assert torch.equal(f[:32, start : start + width], trained.fusion.weight[:, old_start : old_start + width])
    # the head's first layer reads [max, mean] of 48: the old 32 at 0 and at 48
    h = wide.head.linears[0].weight
    assert torch.equal(h[:64, :32], trained.head.linears[0].weight[:, :32])
    assert torch.equal(h[:64, 48:80], trained.head.linears[0].weight[:, 32:])
    assert torch.equal(h[:64, 32:48], torch.zeros(64, 16)) and torch.equal(h[:64, 80:], torch.zeros(64, 16))
    assert torch.equal(wide.head.linears[-1].bias, trained.head.linears[-1].bias)
    assert torch.equal(widen_denoiser(trained, WIDE, gain=0.25, seed=3).state_dict()["fusion.weight"], f)  # reproducible
    assert not torch.equal(widen_denoiser(trained, WIDE, gain=0.25, seed=4).state_dict()["fusion.weight"], f)


def test_the_same_widths_widen_to_the_same_net(trained, patches):
    same = widen_denoiser(trained, NARROW)
    assert all(torch.equal(a, b) for a, b in zip(same.state_dict().values(), trained.state_dict().values()))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"static_widths": (16, 16)}, "static_widths has 3 layers against 2"),
        ({"head_widths": (64, 32, 16, 8), "head_dropout": (0.1, 0.1, 0.0, 0.0)}, "head_widths has 3 layers against 4"),
        ({"dynamic_widths": (16, 8, 16)}, r"dynamic_widths \(16, 16, 16\) -> \(16, 8, 16\) narrows a layer"),
        ({"fusion_width": 16}, "fusion_width 32 -> 16 narrows it"),
        ({"knn": 12}, r"knn differs \(8 against 12\)"),
        ({"in_channels": 12}, "in_channels differs"),
    ],
)
def test_what_cannot_be_widened_is_refused_by_name(overrides, message):
    with pytest.raises(ValueError, match=message):
        check_widenable(NARROW, dataclasses.replace(NARROW, **overrides))


def test_gain_must_not_be_negative(trained):
    with pytest.raises(ValueError, match="gain=-1"):
        widen_denoiser(trained, WIDE, gain=-1.0)


def _stage1_file(tmp_path, config_kwargs: dict) -> tuple:
    """A stage-1 checkpoint as fit writes it: the module's state (``net.`` keys) and the stage."""
    net = create_model("hyper_md", **config_kwargs)
    torch.manual_seed(5)
    with torch.no_grad():
        for p in net.denoiser.parameters():
            p.add_(0.01 * torch.randn_like(p))
    path = tmp_path / "stage1.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "hypermd_stage": 1}, path)
    return path, net


def test_load_net_weights_refuses_other_widths_by_name_and_widens_when_asked(tmp_path):
    fields = ("static_widths", "dynamic_widths", "fusion_width", "head_widths")
    narrow_kwargs = {f: getattr(NARROW, f) for f in fields}
    wide_kwargs = {f: getattr(WIDE, f) for f in fields}
    path, narrow = _stage1_file(tmp_path, {"preset": "cpu", **narrow_kwargs})
    wide = create_model("hyper_md", preset="cpu", **wide_kwargs)
    with pytest.raises(ValueError, match=r"stage1.ckpt: its N_D has other widths than the model: static_widths \(16, 16, 24\) \(model: \(24, 16, 32\)\).*init_widen=true"):
        load_net_weights(wide, path)
    assert load_net_weights(wide, path, widen=True) == 1
    expected = widen_state(narrow.denoiser.state_dict(), wide.denoiser.config, WIDEN_GAIN)
    assert all(torch.equal(wide.denoiser.state_dict()[k], v) for k, v in expected.items())
    # a checkpoint of the model's own widths loads as before, with or without widen
    same = create_model("hyper_md", preset="cpu", **narrow_kwargs)
    assert load_net_weights(same, path, widen=True) == 1
    assert all(torch.equal(same.denoiser.state_dict()[k], v) for k, v in narrow.denoiser.state_dict().items())
    # narrowing is refused with the file's name
    with pytest.raises(ValueError, match=r"stage1.ckpt: cannot widen: fusion_width 32 -> 16 narrows it"):
        load_net_weights(create_model("hyper_md", preset="cpu", **{**narrow_kwargs, "fusion_width": 16}), path, widen=True)


def test_widening_the_mid_preset_to_large_keeps_it():
    torch.manual_seed(0)
    mid = Denoiser(PRESETS["mid"]).eval()
    large = widen_denoiser(mid, PRESETS["large"], gain=0.0)
    assert sum(p.numel() for p in large.parameters()) > 3 * sum(p.numel() for p in mid.parameters())
    nodes = 32
    features = torch.randn(8, nodes, 16)
    neighbors = torch.randint(0, nodes, (8, nodes, 3))
    mask = torch.ones(8, nodes, dtype=torch.bool)
    batch = {"features": features, "neighbors": neighbors, "mask": mask}
    with torch.no_grad():
        assert torch.allclose(mid(batch), large(batch), atol=1e-4, rtol=0)
