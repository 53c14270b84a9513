import copy

import pytest
import torch
import torch.nn.functional as F

from conftest import SMALL, make_batch
from hypermd.models import (
    EdgeConv,
    HyperMD,
    create_model,
    decode_normal,
    knn_indices,
    list_models,
    masked_batch_norm,
)


pytestmark = pytest.mark.usefixtures("one_thread")


def naive_edge_features(layer, x, neighbors):
    """(B, N, K, O): W [x_i, x_j - x_i] for every edge, concatenated the slow way."""
    b, n, c = x.shape
    k = neighbors.shape[-1]
    xi = x.unsqueeze(2).expand(b, n, k, c)
    xj = torch.stack([x[i][neighbors[i]] for i in range(b)])
    return torch.cat([xi, xj - xi], dim=-1) @ layer.linear.weight.T


def naive_edgeconv(layer, x, neighbors, mask):
    """Concatenating EdgeConv, BatchNorm over the real edges, written out."""
    edges = naive_edge_features(layer, x, neighbors)
    norm = layer.norm
    if layer.training:
        real = edges[mask].reshape(-1, edges.shape[-1])
        mean, var = real.mean(0), real.var(0, unbiased=False)
    else:
        mean, var = norm.running_mean, norm.running_var
    y = (edges - mean) / torch.sqrt(var + norm.eps) * norm.weight + norm.bias
    return F.leaky_relu(y, layer.negative_slope).amax(dim=2)


@pytest.mark.parametrize("training", [True, False])
def test_split_edgeconv_matches_concatenating_edgeconv(training):
    torch.manual_seed(0)
    batch = make_batch([16, 11, 5], n=16, c=6, dtype=torch.float64)
    x, mask = batch["features"], batch["mask"]
    x.requires_grad_(True)
    for neighbors in (batch["neighbors"], knn_indices(x, mask, 8)):
        layer = EdgeConv(6, 10).double()
        with torch.no_grad():
            layer.norm.weight.uniform_(-2.0, 2.0)  # negative BN scales too: the max must still commute
            layer.norm.bias.normal_()
            layer.norm.running_mean.normal_()
            layer.norm.running_var.uniform_(0.5, 2.0)
        layer.train(training)
        reference = copy.deepcopy(layer)
        fast = layer(x, neighbors, mask)
        slow = naive_edgeconv(reference, x, neighbors, mask)
        torch.testing.assert_close(fast[mask], slow[mask])
        weights = torch.randn_like(slow)[mask]
        grads = torch.autograd.grad((fast[mask] * weights).sum(), [x, layer.linear.weight, layer.norm.weight])
        expected = torch.autograd.grad((slow[mask] * weights).sum(), [x, reference.linear.weight, reference.norm.weight])
        for got, want in zip(grads, expected):
            torch.testing.assert_close(got, want)
        if training:  # running statistics over the real edges (unbiased variance, as nn.BatchNorm1d)
            edges = naive_edge_features(reference, x, neighbors)[mask].reshape(-1, 10).detach()
            m = layer.norm.momentum
            torch.testing.assert_close(layer.norm.running_mean, (1 - m) * reference.norm.running_mean + m * edges.mean(0))
            torch.testing.assert_close(layer.norm.running_var, (1 - m) * reference.norm.running_var + m * edges.var(0))


def test_knn_matches_brute_force_and_skips_padding():
    batch = make_batch([16, 9, 3], n=16, c=5, seed=1)
    x, mask = batch["features"], batch["mask"]
    x = torch.where(mask.unsqueeze(-1), x, x[:, :1])  # padded copies of the centre: nearest of all, never chosen
    index = knn_indices(x, mask, 8)
    assert index.shape == (3, 16, 8)
    for b in range(3):
        real = mask[b].nonzero().squeeze(1).tolist()
        for i in real:
            chosen = set(index[b, i].tolist())
            assert i in chosen
            assert chosen <= set(real)
            dist = sorted(real, key=lambda j: float((x[b, i] - x[b, j]).pow(2).sum()))
            assert chosen == set(dist[: min(8, len(real))])
    assert (index[2, 0] == 0).sum() == 8 - 2  # 3 real nodes: self fills the 5 missing slots


def test_masked_batch_norm_uses_real_rows_only():
    batch = make_batch([16, 4, 9])
    x, mask = batch["features"] + 7.0 * ~batch["mask"].unsqueeze(-1), batch["mask"]
    norm, reference = torch.nn.BatchNorm1d(16), torch.nn.BatchNorm1d(16)
    out = masked_batch_norm(x, mask, norm)
    torch.testing.assert_close(out[mask], reference(x[mask]))
    assert (out[~mask] == 0).all()
    torch.testing.assert_close(norm.running_var, reference.running_var)


def randomize(model, scale=0.05, seed=0):
    """Non-trivial BN statistics, candidates and offset bases (offsets start at zero otherwise)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.normal_(0.0, 0.3, generator=g)
                m.running_var.uniform_(0.5, 1.5, generator=g)
                m.weight.uniform_(0.5, 1.5, generator=g)
                m.bias.normal_(0.0, 0.1, generator=g)
        if model.candidates is not None:
            for p in model.candidates.parameters():
                p.add_(torch.randn(p.shape, generator=g, dtype=p.dtype) * 0.1)
        if model.hypernet is not None:
            for p in [*model.hypernet.weight_basis, *model.hypernet.bias_basis]:
                p.normal_(0.0, scale, generator=g)
    return model


def extract(model, batch):
    return model.extract(batch["features"], batch["neighbors"], batch["mask"])


@pytest.mark.parametrize("training", [False, True])
def test_padding_does_not_change_the_output(training):
    model = randomize(create_model("hyper_md", **SMALL)).double()
    batch = make_batch([16, 12, 7, 16], dtype=torch.float64)
    perturbed = dict(batch)
    pad = ~batch["mask"]
    g = torch.Generator().manual_seed(5)
    noise = 50.0 * torch.randn(batch["features"].shape, generator=g, dtype=torch.float64)
    perturbed["features"] = torch.where(pad.unsqueeze(-1), noise, batch["features"])
    anywhere = torch.randint(0, 16, batch["neighbors"].shape, generator=g)
    perturbed["neighbors"] = torch.where(pad.unsqueeze(-1), anywhere, batch["neighbors"])
    a, b = copy.deepcopy(model).train(training), copy.deepcopy(model).train(training)
    if training:  # dropout aside: M_FE output and the BatchNorm statistics it updates
        torch.testing.assert_close(extract(a, batch), extract(b, perturbed))
        for (name, x), (_, y) in zip(a.named_buffers(), b.named_buffers()):
            torch.testing.assert_close(x, y, msg=name)
    else:
        torch.testing.assert_close(a(batch), b(perturbed))


@pytest.mark.parametrize("training", [False, True])
def test_permuting_non_centre_nodes_does_not_change_the_output(training):
    model = randomize(create_model("hyper_md", **SMALL)).double().train(training)
    batch = make_batch([16, 10, 13], dtype=torch.float64, seed=3)
    n = 16
    perm = torch.cat([torch.tensor([0]), 1 + torch.randperm(n - 1, generator=torch.Generator().manual_seed(2))])
    inverse = torch.argsort(perm)
    permuted = dict(batch)
    permuted["features"] = batch["features"][:, perm]
    permuted["mask"] = batch["mask"][:, perm]
    permuted["neighbors"] = inverse[batch["neighbors"][:, perm]]
    a, b = copy.deepcopy(model), copy.deepcopy(model)
    if training:
        torch.testing.assert_close(extract(a, batch), extract(b, permuted))
    else:
        torch.testing.assert_close(a(batch), b(permuted))


def test_hyper_head_matches_per_facet_weights():
    model = randomize(create_model("hyper_md", **SMALL)).double().eval()
    g = torch.Generator().manual_seed(0)
    h = torch.randn(40, model.denoiser.feature_width, generator=g, dtype=torch.float64)
    alpha = torch.rand(40, 2, generator=g, dtype=torch.float64) * 90.0
    category = torch.arange(40) % 12 + 1
    fast = model.head_forward(h, alpha, category)
    base = model.head_forward(h, None, category, offsets=False)  # the candidates alone: no alpha needed
    bank, hyper = model.candidates, model.hypernet
    for i in range(40):
        features = hyper(alpha[i : i + 1])
        x, y = h[i], h[i]
        for layer, (weight, bias) in enumerate(zip(bank.weights, bank.biases)):
            f = features[layer][0]
            w = weight[category[i] - 1] + torch.einsum("k,koi->oi", f, hyper.weight_basis[layer])  # the facet's own matrix
            b = bias[category[i] - 1] + f @ hyper.bias_basis[layer]
            x = w @ x + b
            y = weight[category[i] - 1] @ y + bias[category[i] - 1]
            if layer < len(bank.weights) - 1:
                x, y = F.leaky_relu(x, bank.negative_slope), F.leaky_relu(y, bank.negative_slope)
        torch.testing.assert_close(fast[i], x)
        torch.testing.assert_close(base[i], y)
    assert not torch.allclose(fast, base)  # the randomized offsets do change the output


def test_grouped_candidates_match_a_loop_over_categories():
    model = randomize(create_model("hyper_md_no_fine", **SMALL)).double().eval()
    g = torch.Generator().manual_seed(1)
    h = torch.randn(30, model.denoiser.feature_width, generator=g, dtype=torch.float64)
    category = torch.randint(1, 12, (30,), generator=g)  # category 12 absent
    weights = torch.randn(30, 3, generator=g, dtype=torch.float64)
    out = model.head_forward(h, None, category)
    grads = torch.autograd.grad((out * weights).sum(), list(model.candidates.weights))
    for c in range(1, 13):
        rows = category == c
        head = model.candidate_head(c).double().eval()
        if not rows.any():
            assert all(grad[c - 1].abs().sum() == 0 for grad in grads)
            continue
        torch.testing.assert_close(out[rows], head(h[rows]))
        # Candidates train independently in one step: each gradient comes from its own facets.
        (head(h[rows]) * weights[rows]).sum().backward()
        torch.testing.assert_close(grads[0][c - 1], head[0].weight.grad)
        torch.testing.assert_close(grads[-1][c - 1], head[-1].weight.grad)


def test_candidates_start_as_the_folded_base_head_and_offsets_start_at_zero():
    model = create_model("hyper_md", **SMALL).double()
    randomize(model)
    with torch.no_grad():
        for p in [*model.hypernet.weight_basis, *model.hypernet.bias_basis]:
            p.zero_()
    model.init_candidates_from_base()
    model.eval()
    h = torch.randn(25, model.denoiser.feature_width, dtype=torch.float64)
    alpha = torch.rand(25, 2, dtype=torch.float64) * 60.0
    category = torch.arange(25) % 12 + 1
    torch.testing.assert_close(model.head_forward(h, alpha, category), model.denoiser.head(h))
    fresh = create_model("hyper_md", **SMALL).eval()
    h = torch.randn(8, fresh.denoiser.feature_width)
    torch.testing.assert_close(fresh.head_forward(h, alpha[:8].float(), category[:8]), fresh.denoiser.head(h))


def test_stages_freeze_and_keep_frozen_modules_in_eval():
    model = create_model("hyper_md", **SMALL)
    batch = make_batch([16, 14, 9, 16])
    for stage in model.needs_stages:
        model.set_stage(stage)
        model.train()
        trainable = {id(p) for p in model.stage_parameters(stage)}
        assert all(p.requires_grad == (id(p) in trainable) for p in model.parameters())
        stats = {k: v.clone() for k, v in model.denoiser.named_buffers()}
        out = model.denoiser(batch) if stage == 1 else model(batch)
        out.sum().backward()
        assert all((p.grad is not None) == (id(p) in trainable) for p in model.parameters())
        if stage > 1:
            assert not model.denoiser.training and model.candidates.training == (stage == 2)
            for k, v in model.denoiser.named_buffers():
                torch.testing.assert_close(v, stats[k], msg=k)  # frozen BatchNorm keeps its running stats
        model.zero_grad(set_to_none=True)
    model.set_stage(None)
    model.train()
    assert all(p.requires_grad for p in model.parameters()) and model.denoiser.training
    with pytest.raises(ValueError, match="stage 2"):
        create_model("hyper_md_no_coarse", **SMALL).stage_parameters(2)
    with pytest.raises(ValueError, match="no candidates"):
        create_model("gcn_denoiser", **SMALL).init_candidates_from_base()
    with pytest.raises(ValueError, match="1..12"):
        model.candidate_head(13)
    with pytest.raises(ValueError, match="needs alpha"):
        model.head_forward(torch.randn(2, model.denoiser.feature_width), None, torch.tensor([1, 2]))
    with pytest.raises(ValueError, match="out of range"):
        model.head_forward(torch.randn(2, model.denoiser.feature_width), torch.zeros(2, 2), torch.tensor([1, 13]))


def test_decode_normal():
    n = F.normalize(torch.randn(50, 3), dim=-1)
    torch.testing.assert_close(decode_normal((n + 1) / 2), n)
    out = torch.rand(50, 3)
    assert torch.allclose(decode_normal(out).norm(dim=-1), torch.ones(50))
    degenerate = torch.full((2, 3), 0.5)
    torch.testing.assert_close(decode_normal(degenerate), torch.tensor([[0.0, 0.0, 1.0]] * 2))
    fallback = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    torch.testing.assert_close(decode_normal(degenerate, fallback), fallback)
    assert not decode_normal(torch.tensor([[0.5, 0.5, 0.5 + 1e-30]])).isnan().any()


@pytest.mark.parametrize("preset", ["cpu", "paper"])
@pytest.mark.parametrize("name", list_models())
def test_every_model_trains_every_stage(name, preset):
    torch.manual_seed(0)
    model = create_model(name, preset=preset)
    batch = make_batch([64, 50] if preset == "paper" else [16, 11, 16], n=64 if preset == "paper" else 16)
    out = model(batch)
    assert out.shape == (len(batch["mask"]), 3) and torch.isfinite(out).all()
    for stage in model.needs_stages:
        model.set_stage(stage)
        model.train()
        out = model.denoiser(batch) if stage == 1 else model(batch)
        F.mse_loss(out, (batch["target"] + 1) / 2).backward()
        grads = [p.grad for p in model.stage_parameters(stage)]
        assert all(g is not None and torch.isfinite(g).all() for g in grads)
        assert any(g.abs().sum() > 0 for g in grads)
        model.zero_grad(set_to_none=True)


def test_head_retrained_control_is_one_candidate_started_as_the_stage1_head():
    # before stage 2 its prediction is N_D's; stage 2 trains that one candidate only; no angles or category needed
    torch.manual_seed(0)
    net = randomize(create_model("gcn_denoiser_head_retrained", **SMALL)).double().eval()
    assert net.needs_stages == (1, 2) and net.candidates.n == 1 and net.hypernet is None
    net.init_candidates_from_base()
    h = torch.randn(7, net.denoiser.head.linears[0].in_features, dtype=torch.float64)
    torch.testing.assert_close(net.head_forward(h), net.denoiser.head(h))
    assert {id(p) for p in net.stage_parameters(2)} == {id(p) for p in net.candidates.parameters()}
    with pytest.raises(ValueError, match="retrains_head"):
        HyperMD(net.config, uses_candidates=True, uses_offsets=False, retrains_head=True)
