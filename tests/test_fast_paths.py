"""The fast network paths against a slow, readable reference, for every registered model.

The reference builds every edge feature ``W [x_i, x_j - x_i]`` explicitly,
normalizes the real edges with the layer's own ``nn.BatchNorm1d`` (so training
uses batch statistics and updates the running ones exactly as PyTorch does),
takes the max over the K neighbours, finds dynamic neighbours by brute-force
distances, and runs every facet through its own hyper-network weight matrix.
"""

import copy

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from conftest import SMALL, make_batch, plain_network_normals
from hypermd.models import EdgeConv, create_model, decode_normal, knn_indices, list_models


pytestmark = pytest.mark.usefixtures("one_thread")


def contract_batch(real_counts, n=16, c=16, seed=0, dtype=torch.float64):
    """:func:`conftest.make_batch` in float64 (the fast paths are compared to references exactly)."""
    return make_batch(real_counts, n, c, seed, dtype)


def brute_force_knn(x, mask, k):
    """k nearest real nodes by explicit squared distances, the node itself first; self fills missing slots."""
    b, n, _ = x.shape
    k = min(k, n)
    out = torch.empty(b, n, k, dtype=torch.long)
    for p in range(b):
        real = mask[p].nonzero().squeeze(1).tolist()
        for i in range(n):
            others = sorted((j for j in real if j != i), key=lambda j: float((x[p, i] - x[p, j]).pow(2).sum()))
            chosen = [i] + others[: k - 1]
            out[p, i] = torch.tensor(chosen + [i] * (k - len(chosen)))
    return out


def reference_edgeconv(layer: EdgeConv, x, neighbors, mask):
    """Concatenated edge features, the layer's BatchNorm on the real edges, LeakyReLU, max over neighbours."""
    b, n, c = x.shape
    k = neighbors.shape[-1]
    centre = x.unsqueeze(2).expand(b, n, k, c)
    neighbour = torch.stack([x[p][neighbors[p]] for p in range(b)])
    edges = torch.cat([centre, neighbour - centre], dim=-1) @ layer.linear.weight.T  # (B, N, K, O)
    normalized = torch.zeros_like(edges)
    normalized[mask] = layer.norm(edges[mask].reshape(-1, layer.out_channels)).view(-1, k, layer.out_channels)
    return F.leaky_relu(normalized, layer.negative_slope).amax(dim=2)


def reference_extract(denoiser, features, neighbors, mask, knn=brute_force_knn):
    h, outputs = features, []
    for layer in denoiser.static:
        h = reference_edgeconv(layer, h, neighbors, mask)
        outputs.append(h)
    for layer in denoiser.dynamic:
        h = reference_edgeconv(layer, h, knn(h.detach(), mask, denoiser.config.knn), mask)
        outputs.append(h)
    fused = torch.cat(outputs, dim=-1) @ denoiser.fusion.weight.T
    normalized = torch.zeros_like(fused)
    normalized[mask] = denoiser.fusion_norm(fused[mask])
    fused = F.leaky_relu(normalized, denoiser.config.negative_slope)
    pooled = []
    for p in range(len(mask)):
        rows = fused[p][mask[p]]
        pooled.append(torch.cat([rows.amax(dim=0), rows.mean(dim=0)]))
    return torch.stack(pooled)


def reference_head(model, h, alpha, category):
    """M_NI; with candidates, every facet through its own matrices ``W_c + sum_k f_k U_k``."""
    if model.candidates is None:
        return model.denoiser.head(h)
    bank, hyper = model.candidates, model.hypernet
    index = category - 1 if model.uses_candidates else torch.zeros_like(category)
    rows = []
    for i in range(len(h)):
        features = hyper(alpha[i : i + 1]) if hyper is not None else None
        x = h[i]
        for layer, (weight, bias) in enumerate(zip(bank.weights, bank.biases)):
            w, b = weight[index[i]], bias[index[i]]
            if features is not None:
                f = features[layer][0]
                w = w + torch.einsum("k,koi->oi", f, hyper.weight_basis[layer])
                b = b + f @ hyper.bias_basis[layer]
            x = w @ x + b
            if layer < len(bank.weights) - 1:
                x = F.dropout(F.leaky_relu(x, bank.negative_slope), bank.dropout[layer], bank.training)
        rows.append(x)
    return torch.stack(rows)


def randomize(model, seed=0):
    """Non-trivial BatchNorm (negative scales too), candidates and offset bases."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.normal_(0.0, 0.3, generator=g)
                m.running_var.uniform_(0.5, 1.5, generator=g)
                m.weight.uniform_(-1.5, 1.5, generator=g)
                m.bias.normal_(0.0, 0.1, generator=g)
        if model.candidates is not None:
            for p in model.candidates.parameters():
                p.add_(torch.randn(p.shape, generator=g, dtype=p.dtype) * 0.1)
        if model.hypernet is not None:
            for p in [*model.hypernet.weight_basis, *model.hypernet.bias_basis]:
                p.normal_(0.0, 0.05, generator=g)
    return model


@pytest.mark.parametrize("name", list_models())
def test_eval_matches_reference_for_every_model(name):
    model = randomize(create_model(name, **SMALL)).double().eval()
    batch = contract_batch([16, 11, 5, 16, 9], seed=1)
    with torch.no_grad():
        h = model.extract(batch["features"], batch["neighbors"], batch["mask"])
        fast = model.head_forward(h, batch["alpha"], batch["category"])
        h_ref = reference_extract(model.denoiser, batch["features"], batch["neighbors"], batch["mask"])
        slow = reference_head(model, h_ref, batch["alpha"], batch["category"])
    torch.testing.assert_close(h, h_ref)
    torch.testing.assert_close(fast, slow)
    torch.testing.assert_close(model(batch), slow)


@pytest.mark.parametrize("real", [[16, 12, 7, 16], [16, 16, 16]], ids=["padded", "full"])
@pytest.mark.parametrize("name", list_models())
def test_stage1_training_matches_reference_outputs_gradients_and_running_stats(name, real):
    model = randomize(create_model(name, **SMALL)).double()
    model.set_stage(1)
    model.train()
    reference = copy.deepcopy(model)
    batch = contract_batch(real, seed=2)
    target = (batch["target"] + 1.0) / 2.0
    features = batch["features"].clone().requires_grad_(True)
    features_ref = batch["features"].clone().requires_grad_(True)
    with torch.random.fork_rng():
        torch.manual_seed(3)  # dropout masks: the same draws in both
        out = model.denoiser.head(model.extract(features, batch["neighbors"], batch["mask"]))
    with torch.random.fork_rng():
        torch.manual_seed(3)
        ref = reference.denoiser.head(reference_extract(reference.denoiser, features_ref, batch["neighbors"], batch["mask"]))
    torch.testing.assert_close(out, ref)
    F.mse_loss(out, target).backward()
    F.mse_loss(ref, target).backward()
    torch.testing.assert_close(features.grad, features_ref.grad)
    for (key, p), (_, q) in zip(model.denoiser.named_parameters(), reference.denoiser.named_parameters()):
        torch.testing.assert_close(p.grad, q.grad, msg=key)
    for (key, x), (_, y) in zip(model.denoiser.named_buffers(), reference.denoiser.named_buffers()):
        torch.testing.assert_close(x, y, msg=key)
    model.set_stage(None)


@pytest.mark.parametrize("name", [n for n in list_models() if n not in ("gcn_denoiser", "hyper_md_no_hypernet")])
def test_head_stage_training_matches_reference(name):
    model = randomize(create_model(name, **SMALL)).double()
    stage = max(model.needs_stages)
    model.set_stage(stage)
    model.train()
    reference = copy.deepcopy(model)
    g = torch.Generator().manual_seed(4)
    h = torch.randn(40, model.denoiser.feature_width, generator=g, dtype=torch.float64)
    alpha = torch.rand(40, 2, generator=g, dtype=torch.float64) * 90.0
    category = torch.randint(1, 13, (40,), generator=g)
    for m in (model, reference):
        m.candidates.dropout = (0.0,) * len(m.candidates.dropout)  # per-facet rows draw dropout differently
    out = model.head_forward(h, alpha, category)
    ref = reference_head(reference, h, alpha, category)
    torch.testing.assert_close(out, ref)
    weights = torch.randn(out.shape, generator=g, dtype=torch.float64)
    (out * weights).sum().backward()
    (ref * weights).sum().backward()
    for p, q in zip(model.stage_parameters(stage), reference.stage_parameters(stage)):
        torch.testing.assert_close(p.grad, q.grad)


@pytest.mark.parametrize("k", [3, 8])
@pytest.mark.parametrize("negative_scale", [False, True])
def test_training_edgeconv_with_duplicate_neighbours_and_padding(k, negative_scale):
    """Duplicated slots (ties in the max) and padded nodes: gradients still equal the reference."""
    g = torch.Generator().manual_seed(k)
    b, n, c = 4, 12, 5
    mask = torch.arange(n).unsqueeze(0) < torch.tensor([[12], [7], [3], [10]])
    x = torch.randn(b, n, c, generator=g, dtype=torch.float64).requires_grad_(True)
    neighbors = torch.randint(0, 3, (b, n, k), generator=g)  # among the first 3 nodes: many repeats
    neighbors[..., 0] = torch.arange(n)
    neighbors = torch.where(mask.unsqueeze(-1), neighbors, torch.arange(n).view(1, n, 1))
    layer = EdgeConv(c, 6).double().train()
    with torch.no_grad():
        layer.norm.weight.uniform_(-2.0, -0.5, generator=g) if negative_scale else layer.norm.weight.uniform_(0.5, 2.0, generator=g)
        layer.norm.bias.normal_(generator=g)
    reference = copy.deepcopy(layer)
    fast = layer(x, neighbors, mask)[mask]
    slow = reference_edgeconv(reference, x, neighbors, mask)[mask]
    torch.testing.assert_close(fast, slow)
    weights = torch.randn(slow.shape, generator=g, dtype=torch.float64)
    got = torch.autograd.grad((fast * weights).sum(), [x, layer.linear.weight, layer.norm.weight, layer.norm.bias])
    want = torch.autograd.grad((slow * weights).sum(), [x, reference.linear.weight, reference.norm.weight, reference.norm.bias])
    for a, w in zip(got, want):
        torch.testing.assert_close(a, w)
    torch.testing.assert_close(layer.norm.running_var, reference.norm.running_var)
    torch.testing.assert_close(layer.norm.running_mean, reference.norm.running_mean)
    assert int(layer.norm.num_batches_tracked) == int(reference.norm.num_batches_tracked) == 1


def test_state_dict_keys_unchanged():
    """The zoo's files load by key: the fast paths add no parameters or buffers."""
    model = create_model("hyper_md")
    keys = set(model.state_dict())
    assert "denoiser.static.0.linear.weight" in keys and "denoiser.static.0.norm.running_var" in keys
    assert not any("fast" in k or "cache" in k for k in keys)


def zoo_names():
    try:
        from hypermd import zoo

        return zoo.list()
    except Exception:  # noqa: BLE001  (no zoo in this checkout)
        return []


@pytest.mark.parametrize("name", zoo_names())
def test_zoo_weights_give_the_reference_normals(name):
    """Saved zoo weights on real patches: fast normals equal the plain path within 1e-5 per component."""
    from hypermd import zoo
    from hypermd.data.patches import PatchTopology, iter_patches
    from hypermd.data.synthetic import generate_shape
    from hypermd.geometry import add_gaussian_noise, facet_angles, normalize_scale

    net = zoo.load(name).eval()
    defaults = getattr(net, "denoise_defaults", {}) or {}
    _, clean, faces = generate_shape(1, seed=0, min_faces=2000, max_faces=2600)
    clean, _ = normalize_scale(clean)
    vertices = add_gaussian_noise(clean, faces, 0.3, seed=1)
    topology = PatchTopology(faces, len(vertices), nodes=int(defaults.get("nodes", 32)), ring=int(defaults.get("ring", 2)))
    chunk = next(iter_patches(topology, vertices, np.arange(0, len(faces), 7)))
    angles = facet_angles(vertices, faces)
    alpha = torch.from_numpy(np.stack([angles.alpha_n, angles.alpha_g], 1).astype(np.float32))[chunk.facets]
    category = torch.from_numpy(angles.category)[chunk.facets].long()
    # float64: float32 rounding differences between the two formulations can flip a near-tie of the feature-space
    # kNN, and one other neighbour moves a normal by 1e-4 (seen with the wide_cpu weights); in float64 they cannot.
    net = net.double()
    features, alpha = chunk.features.double(), alpha.double()
    with torch.inference_mode():
        h = net.extract(features, chunk.neighbors, chunk.mask)
        fast = decode_normal(net.head_forward(h, alpha, category))
        # The same neighbour choice (knn_indices is checked against brute force elsewhere): only the layers differ.
        h_ref = reference_extract(net.denoiser, features, chunk.neighbors, chunk.mask, knn=knn_indices)
        slow = decode_normal(reference_head(net, h_ref, alpha, category))
    assert (fast - slow).abs().max() <= 1e-5


def test_cpu_smallest_keys_select_the_argpartition_set():
    """The packed-key partition of knn_indices picks the same k columns as argpartition: distinct scores, +-inf, ties."""
    from hypermd.models.edgeconv import _cpu_smallest

    g = torch.Generator().manual_seed(3)
    for n, k in [(32, 8), (17, 5), (256, 9), (4, 4)]:
        score = torch.randn(6, n, n, generator=g) * 10.0
        score.diagonal(dim1=1, dim2=2).fill_(float("-inf"))
        score[:, :, -1] = float("inf")  # a padded column
        score[0, 0, 1] = -0.0
        tied = score.round() / 4.0
        near = tied * (1.0 + 2.0**-20 * torch.randint(0, 2, score.shape, generator=g))  # distinct floats, equal coarse keys
        for scores in (score, tied, near):  # distinct scores; many exact ties (and -0.0 / 0.0); near ties
            chosen = _cpu_smallest(scores, k).sort(dim=-1).values
            expected = torch.from_numpy(np.argpartition(scores.numpy(), k - 1, axis=-1)[..., :k]).sort(dim=-1).values
            assert torch.equal(chosen, expected)


@pytest.mark.parametrize("real", [[16, 16, 16], [16, 11, 3, 1]])
def test_float32_knn_matches_brute_force(real):
    batch = contract_batch(real, seed=5, dtype=torch.float32)
    x = batch["features"] + 0.01 * torch.arange(16, dtype=torch.float32).view(1, 16, 1)
    for k in (1, 3, 8, 16):
        fast = knn_indices(x, batch["mask"], k).sort(dim=-1).values
        slow = brute_force_knn(x, batch["mask"], k).sort(dim=-1).values
        assert torch.equal(fast[batch["mask"]], slow[batch["mask"]])


@pytest.mark.parametrize("name", ["hyper_md", "gcn_denoiser"])
def test_eval_of_full_patches_matches_reference(name):
    """A batch without padding takes the unmasked pooling of Denoiser.extract."""
    model = randomize(create_model(name, **SMALL)).double().eval()
    batch = contract_batch([16, 16, 16, 16], seed=2)
    with torch.no_grad():
        h = model.extract(batch["features"], batch["neighbors"], batch["mask"])
        h_ref = reference_extract(model.denoiser, batch["features"], batch["neighbors"], batch["mask"])
    torch.testing.assert_close(h, h_ref)


@pytest.mark.parametrize("name", zoo_names())
@pytest.mark.parametrize("batch_size", [None, 64])
def test_network_normals_match_the_plain_loop(name, batch_size):
    """The whole network phase of a denoise (zoo weights, a noisy mesh): the plain loop's normals, bit for bit at 256."""
    from hypermd import zoo
    from hypermd.data.facets import FacetContext, PatchSettings
    from hypermd.data.synthetic import generate_shape
    from hypermd.geometry import add_gaussian_noise, normalize_scale
    from hypermd.inference import network as network_module

    net = zoo.load(name).eval()
    _, clean, faces = generate_shape(2, seed=0, min_faces=2000, max_faces=2600)
    clean, _ = normalize_scale(clean)
    vertices = add_gaussian_noise(clean, faces, 0.3, seed=1)
    context = FacetContext(faces, len(vertices), PatchSettings.from_mapping(getattr(net, "denoise_defaults", {})))
    network = network_module.NetworkNormals(net, context, torch.device("cpu"), batch_size)
    fast = network(vertices)
    slow = plain_network_normals(network, vertices, network.batch_size)
    assert np.abs(fast - slow).max() <= 1e-5
    if batch_size is None:
        assert np.array_equal(fast, slow)  # the same passes: the same rounding


def test_choose_threads(monkeypatch):
    from hypermd.inference.network import choose_threads, torch_threads

    assert choose_threads(3) == 3
    for bad in (0, -1, 1.5, True, 65):
        with pytest.raises(ValueError):
            choose_threads(bad)
    monkeypatch.setattr(torch, "get_num_threads", lambda: 2)
    monkeypatch.setattr("os.getloadavg", lambda: (50.0, 50.0, 50.0))
    assert choose_threads() == 1  # an overloaded machine: one thread
    monkeypatch.setattr("os.getloadavg", lambda: (0.0, 0.0, 0.0))
    assert 1 <= choose_threads() <= 2  # never more than torch's own setting
    monkeypatch.undo()
    before = torch.get_num_threads()
    with torch_threads(1) as chosen:
        assert chosen == 1 and torch.get_num_threads() == 1
    assert torch.get_num_threads() == before


def test_threads_option_of_denoise_and_the_cli(tmp_path, capsys):
    """denoise(threads=) gives the same mesh as the automatic choice; the CLI refuses --threads out of 1..64."""
    from hypermd.data.synthetic import generate_shape
    from hypermd.denoise import denoise, main
    from hypermd.geometry import add_gaussian_noise, normalize_scale, save_mesh

    if not zoo_names():
        pytest.skip("no zoo in this checkout")
    _, clean, faces = generate_shape(1, seed=0, min_faces=2000, max_faces=2600)
    clean, _ = normalize_scale(clean)
    noisy = add_gaussian_noise(clean, faces, 0.3, seed=1)
    one, _ = denoise((noisy, faces), iterations=1, threads=1)
    auto, _ = denoise((noisy, faces), iterations=1)
    assert np.array_equal(one, auto)
    path = tmp_path / "in.obj"
    save_mesh(path, noisy, faces)
    for bad in ("0", "65"):
        try:
            code = main([str(path), "-o", str(tmp_path / "out.obj"), "--threads", bad])
        except SystemExit as exc:
            code = exc.code
        assert code == 2
        assert "--threads must lie in [1, 64]" in capsys.readouterr().err
