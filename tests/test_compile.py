"""The compiled EdgeConv training path against the slow reference, its fallback, and the eval path it leaves alone.

Compiling takes seconds per layer shape on one thread, so the fast tests
compile one small layer; N_D's whole stage-1 step (float64 against the
reference, float32 against eager) is a slow test.
"""

import copy
import warnings
from pathlib import Path

import pytest
import torch
import torch.nn.functional as F
from conftest import SMALL, make_batch
from hydra import compose, initialize_config_dir
from test_fast_paths import randomize, reference_edgeconv, reference_extract

from hypermd.fit import _module
from hypermd.lit import STAGES
from hypermd.models import EdgeConv, create_model
from hypermd.models import edgeconv as edgeconv_module
from hypermd.models.compile import CompiledOrEager, compile_training

CONF = str(Path(__file__).resolve().parents[1] / "conf")

pytestmark = pytest.mark.usefixtures("one_thread")

# float32 compiled against float32 eager: the same projections and maxima, statistics summed in another
# order; through six layers, BatchNorm and the head a gradient moves by up to ~1e-6 of values ~1e-3.
F32 = {"rtol": 1e-3, "atol": 1e-5}


@pytest.fixture
def fresh_dynamo():
    """Forget earlier compilations: one process compiles at most 8 shapes of a function, then runs it eager."""
    torch._dynamo.reset()
    yield
    torch._dynamo.reset()


def padded_layer_inputs(k: int, dtype: torch.dtype = torch.float32, seed: int = 0):
    """A K-neighbour layer (both signs of BatchNorm scale) and its input with padding and repeated neighbours (ties in the max)."""
    g = torch.Generator().manual_seed(seed)
    b, n, c = 4, 12, 5
    mask = torch.arange(n).unsqueeze(0) < torch.tensor([[12], [7], [3], [10]])
    x = torch.randn(b, n, c, generator=g, dtype=dtype)
    neighbors = torch.randint(0, 3, (b, n, k), generator=g)
    neighbors[..., 0] = torch.arange(n)
    neighbors = torch.where(mask.unsqueeze(-1), neighbors, torch.arange(n).view(1, n, 1))
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        layer = EdgeConv(c, 6).to(dtype).train()
    with torch.no_grad():
        layer.norm.weight.uniform_(-2.0, 2.0, generator=g)
        layer.norm.bias.normal_(generator=g)
    return layer, x, neighbors, mask


def layer_results(layer, x, neighbors, mask, forward):
    """Real outputs, the gradients of a fixed weighted sum (input, W, gamma, beta) and the running statistics."""
    x = x.clone().requires_grad_(True)
    out = forward(layer, x, neighbors, mask)[mask]
    weights = torch.randn(out.shape, generator=torch.Generator().manual_seed(1), dtype=out.dtype)
    grads = torch.autograd.grad((out * weights).sum(), [x, layer.linear.weight, layer.norm.weight, layer.norm.bias])
    return [out.detach(), *grads, layer.norm.running_mean.clone(), layer.norm.running_var.clone()]


@pytest.mark.usefixtures("fresh_dynamo")
def test_compiled_edgeconv_training_matches_reference():
    """One compiled layer (float64: the numbers of the edge-building reference to rounding; float32 in the slow test)."""
    layer, x, neighbors, mask = padded_layer_inputs(k=8, dtype=torch.float64)
    reference = copy.deepcopy(layer)
    compile_training(layer)
    got = layer_results(layer, x, neighbors, mask, EdgeConv.__call__)
    want = layer_results(reference, x, neighbors, mask, reference_edgeconv)
    for a, w in zip(got, want):
        torch.testing.assert_close(a, w)
    assert int(layer.norm.num_batches_tracked) == 1
    assert not edgeconv_module._COMPILED_STATISTICS.failed


def test_compile_failure_falls_back_to_eager_with_one_warning(monkeypatch):
    def broken(fn, **kwargs):
        def call(*args):
            raise RuntimeError("no C++ compiler\nsecond line")

        return call

    monkeypatch.setattr(torch, "compile", broken)
    monkeypatch.setattr(edgeconv_module, "_COMPILED_STATISTICS", CompiledOrEager(EdgeConv._batch_statistics_forward))
    layer, x, neighbors, mask = padded_layer_inputs(k=3)
    eager = copy.deepcopy(layer)
    compile_training(layer)
    with pytest.warns(UserWarning, match=r"torch.compile failed \(RuntimeError: no C\+\+ compiler\); training runs eager"):
        out = layer(x, neighbors, mask)
    torch.testing.assert_close(out[mask], eager(x, neighbors, mask)[mask], rtol=0, atol=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once: later calls are eager and silent
        layer(x, neighbors, mask)


def test_eval_path_is_untouched_by_the_compile_switch(monkeypatch):
    def never(*args):
        raise AssertionError("the compiled training path ran in eval mode")

    monkeypatch.setattr(edgeconv_module, "_COMPILED_STATISTICS", never)
    model = randomize(create_model("hyper_md", **SMALL)).eval()
    plain = copy.deepcopy(model)
    assert compile_training(model) == len(SMALL["static_widths"]) + len(SMALL["dynamic_widths"])
    batch = make_batch([16, 11, 5, 16], seed=1)
    with torch.no_grad():
        got = model.head_forward(model.extract(batch["features"], batch["neighbors"], batch["mask"]), batch["alpha"], batch["category"])
        want = plain.head_forward(plain.extract(batch["features"], batch["neighbors"], batch["mask"]), batch["alpha"], batch["category"])
    assert torch.equal(got, want)
    compile_training(model, enabled=False)
    assert not any(getattr(m, "compile_training", False) for m in model.modules())


def test_stage_module_switch():
    on = STAGES[1]("hyper_md", dict(SMALL), compiled=True)
    off = STAGES[1]("hyper_md", dict(SMALL))
    assert all(layer.compile_training for layer in [*on.net.denoiser.static, *on.net.denoiser.dynamic])
    assert not any(layer.compile_training for layer in [*off.net.denoiser.static, *off.net.denoiser.dynamic])
    assert set(on.state_dict()) == set(off.state_dict())


def stage1_results(model, batch, extract):
    """Stage-1 outputs, every N_D gradient and buffer after one forward and MSE backward (dropout off)."""
    model.denoiser.head.dropout = (0.0,) * len(model.denoiser.head.dropout)
    features = batch["features"].to(next(model.parameters()).dtype)
    out = model.denoiser.head(extract(model.denoiser, features, batch["neighbors"], batch["mask"]))
    F.mse_loss(out, ((batch["target"] + 1.0) / 2.0).to(out.dtype)).backward()
    grads = [p.grad for p in model.denoiser.parameters()]
    return [out.detach(), *grads, *model.denoiser.buffers()]


@pytest.mark.parametrize("override, expected", [([], False), (["compile=true"], True)])
def test_fit_config_key_reaches_the_stage_module(override, expected):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("fit", overrides=["run_dir=/tmp/x", *override])
    module = _module(cfg, 1)
    assert module.hparams.compiled is expected
    assert all(layer.compile_training is expected for layer in module.net.denoiser.static)


@pytest.mark.usefixtures("fresh_dynamo")
@pytest.mark.slow  # compiles every layer shape of the net in two dtypes, about a minute on one thread
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("real", [[16, 12, 7, 16], [16, 16, 16]], ids=["padded", "full"])
def test_compiled_stage1_matches_reference_and_eager(real, dtype):
    with torch.random.fork_rng():
        torch.manual_seed(0)
        model = randomize(create_model("hyper_md", **SMALL)).to(dtype)
    model.set_stage(1)
    model.train()
    other = copy.deepcopy(model)
    compile_training(model)
    batch = make_batch(real, seed=2)
    got = stage1_results(model, batch, type(model.denoiser).extract)
    if dtype == torch.float64:
        want, tolerance = stage1_results(other, batch, reference_extract), {}
    else:
        want, tolerance = stage1_results(other, batch, type(model.denoiser).extract), F32
    for a, w in zip(got, want):
        torch.testing.assert_close(a.to(w.dtype), w, **tolerance)
    model.set_stage(None)
