"""Dense EdgeConv on fixed-size facet patches, with padding masked out.

A patch is ``(B, N, C)`` node features, a ``(B, N)`` mask of real nodes and,
for every node, the indices ``(B, N, K)`` of its K neighbours in the patch:
the static graph of the patch contract (K = 3 edge-adjacent facets, missing
slots pointing at the node itself) or a kNN graph in feature space
(:func:`knn_indices`). Fixed-size dense patches need no sparse graph library:
a neighbour lookup is one ``index_select`` on the flattened nodes.

EdgeConv (Wang et al. 2019, as in GCN-Denoiser)::

    x'_i = max_{j in N(i)} LeakyReLU(BN(W [x_i, x_j - x_i]))

with W a bias-free linear map. Split ``W = [W1 | W2]``:
``W [x_i, x_j - x_i] = (W1 - W2) x_i + W2 x_j``, so both terms are per-node
projections (one ``(N, C) @ (C, 2 O)`` product) gathered afterwards, O(N) matmul
work instead of O(N K).

BatchNorm acts on the edge features, before the max, with statistics over the
real edges (the K edges of every real node), exactly as in the concatenating
EdgeConv. It cannot move to the nodes as a per-node BatchNorm (node statistics
are not edge statistics), but the edge statistics follow from per-node
moments: an edge is ``q_i + p_j``, so its mean and variance are sums over the
nodes of q, of p weighted by in-degree, and of the cross term ``q_i . sum_j
p_j`` (see :meth:`EdgeConv._batch_statistics_forward`). With the statistics
BatchNorm is a per-channel affine map ``a e + b``; because LeakyReLU is
increasing, ``max_j LeakyReLU(a (q_i + p_j) + b) = LeakyReLU(a q_i + b + |a|
max_j sign(a) p_j)``, so neither training nor inference builds the ``(M, K,
O)`` edge tensor through BatchNorm and LeakyReLU: training gathers the
projections once for their max and sum over the slots (a custom autograd
function, :class:`_SlotMaxSum`, whose backward is one scatter), and inference
folds the running statistics into the projections and takes the max slot by
slot. (Measured on 256 patches of 32 nodes, one thread: a K = 8 layer's
training step 2.2-2.7x faster than building the edges, K = 3 1.0-1.15x.)

Padded nodes are never a kNN neighbour and never enter BatchNorm statistics
(nor, in :mod:`.denoiser`, pooling); real nodes of a contract patch only have
real static neighbours, so padding never reaches a real node, and what a layer
leaves at padded nodes is unspecified.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .compile import CompiledOrEager


def fold_batch_norm(norm: nn.BatchNorm1d) -> tuple[Tensor, Tensor]:
    """The eval-mode BatchNorm as ``x * scale + shift``.

    Parameters
    ----------
    norm
        A BatchNorm with running statistics and affine parameters.

    Returns
    -------
    scale, shift : (O,) float
        ``weight / sqrt(running_var + eps)`` and ``bias - scale * running_mean``.
    """
    scale = norm.weight * torch.rsqrt(norm.running_var + norm.eps)
    return scale, norm.bias - scale * norm.running_mean


def real_rows(mask: Tensor) -> Tensor:
    """Flat indices ``b * N + i`` of the real nodes, ``(M,) int64``, for ``mask`` ``(B, N) bool``."""
    return mask.reshape(-1).nonzero().squeeze(1)


def masked_batch_norm(x: Tensor, mask: Tensor, norm: nn.BatchNorm1d) -> Tensor:
    """Apply ``norm`` to the real nodes of ``x``, statistics over those rows only.

    Parameters
    ----------
    x : (B, N, O) float
    mask : (B, N) bool
        True for real nodes.
    norm
        Applied in its own mode (batch statistics in training).

    Returns
    -------
    (B, N, O) float
        Normalized real rows; padded rows are zero.
    """
    flat = x.reshape(-1, x.shape[-1])
    if bool(mask.all()):  # no padding (most batches): the rows as they are, no gather and scatter
        return norm(flat).view_as(x)
    real = real_rows(mask)
    return torch.zeros_like(flat).index_copy(0, real, norm(flat.index_select(0, real))).view_as(x)


@torch.no_grad()
def knn_indices(x: Tensor, mask: Tensor, k: int) -> Tensor:
    """The k nearest real nodes of every node in feature space, itself included.

    Parameters
    ----------
    x : (B, N, C) float
    mask : (B, N) bool
    k
        Neighbours per node, the node itself included (clipped to N).

    Returns
    -------
    (B, N, k) int64
        Indices in [0, N). Padded nodes are never chosen; when a patch has
        fewer than k real nodes the missing slots hold the node itself.
    """
    n = x.shape[1]
    k = min(k, n)
    # Row i ranks j by |x_j|^2 - 2 x_i.x_j (|x_i|^2 is common to the row); an infinite
    # |x_j|^2 rules out padded j within the same batched product.
    sq = x.pow(2).sum(-1).masked_fill(~mask, float("inf"))
    score = torch.baddbmm(sq.unsqueeze(1), x, x.transpose(1, 2), alpha=-2.0)
    # Distance 0 to itself can lose to a duplicate node through rounding; make self explicit.
    score.diagonal(dim1=1, dim2=2).fill_(float("-inf"))
    if score.is_cpu and score.dtype == torch.float32 and n <= 256:
        index = _cpu_smallest(score, k)
    elif score.is_cpu and score.dtype in (torch.float32, torch.float64):
        # On CPU, NumPy's introselect is about 3x faster than torch.topk on rows this short
        # (256 x 64 x 64 scores: 3.9 ms against 10.7 ms; a fifth off the cpu preset's forward pass).
        index = torch.from_numpy(np.argpartition(score.numpy(), k - 1, axis=-1)[..., :k])
    else:
        index = score.topk(k, dim=-1, largest=False, sorted=False).indices
    if x.is_cpu and bool(mask.all()):  # full patches (k <= N): every chosen node is real
        return index
    chosen_real = mask.gather(1, index.reshape(mask.shape[0], -1)).view(index.shape)
    itself = torch.arange(n, device=x.device).view(1, n, 1)
    return torch.where(chosen_real, index, itself)


def _cpu_smallest(score: Tensor, k: int) -> Tensor:
    """The columns ``np.argpartition(score, k - 1)[..., :k]`` picks, any order: ``(..., n) -> (..., k)`` int64, n <= 256.

    Each float32 score becomes an int32 key that orders as the float does (its bit
    pattern with negative values' magnitude bits flipped, -0.0 made +0.0), with its
    low ``b = ceil(log2 n)`` bits replaced by the column; NumPy's SIMD partition of the
    keys is faster than ``argpartition`` of the floats (int32 keys: about 1.8x faster
    than the int64 keys of full precision on 256 x 32 x 32 scores, one thread). The
    dropped bits only coarsen the order (a floor, so monotone): where the k-th and
    (k+1)-th smallest *coarse* values differ, the k smallest keys are exactly the k
    smallest scores. Where they are equal (an exact kNN tie, equal float32 distances
    to two nodes, or two scores within 2^-(23-b) relative of each other) the keys
    would keep the lower column but argpartition may keep another one, so those rows
    are redone with ``argpartition`` itself: the result is always the one of the plain path.
    """
    n = score.shape[-1]
    if k >= n:  # every column
        return torch.arange(n, dtype=torch.int64).expand(score.shape).clone()
    shift = max(1, (n - 1).bit_length())
    low = (1 << shift) - 1
    bits = (score + 0.0).contiguous().view(torch.int32)
    ordered = bits ^ ((bits >> 31) & 0x7FFFFFFF)
    keys = (ordered & ~low) | torch.arange(n, dtype=torch.int32)
    part = torch.from_numpy(np.partition(keys.numpy(), k, axis=-1))  # [:k] the k smallest, [k] the next
    index = (part[..., :k] & low).long()
    value = part >> shift
    tied = value[..., :k].amax(dim=-1) == value[..., k]
    if bool(tied.any()):
        rows = tied.nonzero(as_tuple=True)
        index[rows] = torch.from_numpy(np.argpartition(score[rows].numpy(), k - 1, axis=-1)[..., :k])
    return index


class _SlotMaxSum(torch.autograd.Function):
    """``max_s p[slots[s]]`` and ``sum_s p[slots[s]]`` for ``p`` (R, O) and slots (K, R): both (R, O).

    Autograd through ``gathered.max(dim=0)`` is slow on CPU (the arg-max reduction alone
    costs 30x ``amax``) and materializes expanded gradients; here the forward takes ``amax``
    and ``sum`` of the slot-major gathered tensor, and the backward adds, per gathered entry,
    the sum's gradient plus the max's gradient where the entry attains the max, split evenly
    among the entries that tie (as ``amax``; ties come from a neighbour listed twice, whose
    shares then add up again), in one ``index_add_`` over the K R rows.
    """

    @staticmethod
    def forward(ctx, p: Tensor, slots: Tensor) -> tuple[Tensor, Tensor]:
        k, r = slots.shape
        gathered = p.index_select(0, slots.reshape(-1)).view(k, r, -1)
        peak = gathered.amax(dim=0)
        total = gathered.sum(dim=0)
        ctx.save_for_backward(slots, gathered, peak)
        return peak, total

    @staticmethod
    def backward(ctx, grad_peak: Tensor, grad_total: Tensor) -> tuple[Tensor, None]:
        slots, gathered, peak = ctx.saved_tensors
        k, r, o = gathered.shape
        # 1.0 where an entry attains the max; eq straight into a float tensor is 4x faster
        # on CPU than a bool result converted.
        hits = torch.eq(gathered, peak.unsqueeze(0), out=torch.empty_like(gathered))
        hits.mul_((grad_peak / hits.sum(dim=0)).unsqueeze(0))
        hits.add_(grad_total.contiguous().unsqueeze(0))
        grad = torch.zeros(r, o, dtype=gathered.dtype, device=gathered.device)
        return grad.index_add_(0, slots.reshape(-1), hits.view(k * r, o)), None


class EdgeConv(nn.Module):
    """``x'_i = max_j LeakyReLU(BN(W [x_i, x_j - x_i]))`` over given neighbours.

    Parameters
    ----------
    in_channels, out_channels
        C and O.
    negative_slope
        Of the LeakyReLU (GCN-Denoiser: 0.2).

    Shapes
    ------
    x : (B, N, C) float, neighbors : (B, N, K) int64 in [0, N), mask : (B, N) bool
    -> (B, N, O) float, unspecified at padded nodes.
    """

    def __init__(self, in_channels: int, out_channels: int, negative_slope: float = 0.2) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.negative_slope = negative_slope
        # Acts on [x_i, x_j - x_i]; stored whole so it reads like the paper's layer.
        self.linear = nn.Linear(2 * in_channels, out_channels, bias=False)
        self.norm = nn.BatchNorm1d(out_channels)

    #: Training through :data:`_COMPILED_STATISTICS` (:func:`hypermd.models.compile.compile_training`).
    compile_training: bool = False

    def forward(self, x: Tensor, neighbors: Tensor, mask: Tensor) -> Tensor:
        b, n, _ = x.shape
        k = neighbors.shape[-1]
        o = self.out_channels
        w_self, w_neighbor = self.linear.weight.split(self.in_channels, dim=1)
        weight = torch.cat([w_self - w_neighbor, w_neighbor])  # (2 O, C): [q_i ; p_j]
        rows = neighbors + n * torch.arange(b, device=x.device).view(b, 1, 1)
        if self.norm.training or self.norm.running_mean is None:
            statistics = _COMPILED_STATISTICS if self.compile_training else EdgeConv._batch_statistics_forward
            return statistics(self, x, rows.view(b * n, k), mask, weight)
        # Padded nodes get unspecified values here: no real node reads them, and
        # kNN, BatchNorm statistics and pooling all skip them.
        scale, shift = fold_batch_norm(self.norm)
        bias = torch.cat([shift, torch.zeros_like(shift)])
        q, p = F.linear(x.reshape(b * n, -1), weight * scale.repeat(2).unsqueeze(1), bias).split(o, dim=-1)
        # Slot-major: one gather of (K, B N, O) and a max over the leading axis, which
        # reduces K contiguous blocks elementwise (a (B, N, K, O) gather would need the
        # slow strided reduction; a slot-by-slot loop costs K gathers and K - 1 maxima).
        slots = rows.view(b * n, k).t().reshape(-1)
        nearest = p.index_select(0, slots).view(k, b * n, o).amax(dim=0)
        return F.leaky_relu(q + nearest, self.negative_slope).view(b, n, o)

    def _batch_statistics_forward(self, x: Tensor, rows: Tensor, mask: Tensor, weight: Tensor) -> Tensor:
        """Training: BatchNorm with the statistics of the real edges, without building the edges.

        ``rows`` is ``(B N, K)``, flat neighbour rows. Edge ``(i, j)`` is ``q_i + p_j``; over the
        E = M K real edges (M real nodes i, every slot j of theirs, ``c_j`` of them ending at j)::

            mean = (K sum_i q_i + sum_j c_j p_j) / E
            E[(e - t)^2] = (K sum_i dq_i^2 + sum_j c_j dp_j^2 + 2 sum_i dq_i . sum_{s} dp_{j_s(i)}) / E

        with ``dq = q - t_q``, ``dp = p - t_p`` for a constant shift ``t = t_q + t_p`` (the
        detached means, so nothing cancels), and ``var = E[(e - t)^2] - (mean - t)^2``, an
        identity for any constant t. The weighted sums over rows are small matrix products.
        The normalized edge is ``a q_i + b + a p_j`` (``a = gamma / sqrt(var + eps)``), and
        since LeakyReLU is increasing its max over j is ``LeakyReLU(a q_i + b + |a| max_j
        sign(gamma) p_j)``; the ``p`` half of the projection is computed already multiplied by
        ``sign(gamma)``. Autograd differentiates these formulas, statistics included, so the
        gradients are those of BatchNorm over the edge tensor.
        """
        b, n, _ = x.shape
        k = rows.shape[1]
        o = self.out_channels
        norm = self.norm
        sign = torch.where(norm.weight < 0, -1.0, 1.0).to(x.dtype).detach()
        weight = torch.cat([weight[:o], weight[o:] * sign.unsqueeze(1)])
        y = F.linear(x.reshape(b * n, -1), weight)  # (B N, 2 O): [q | sign p]
        q, signed_p = y.split(o, dim=-1)
        real = mask.reshape(-1).to(y.dtype)
        nodes = real.sum()
        edges = nodes * k
        # In-degree from real nodes: every slot of node i counts real_i (no data-dependent branch or
        # gather, so torch.compile traces the layer as one graph).
        degree = torch.zeros(b * n, dtype=y.dtype, device=y.device)
        degree.index_add_(0, rows.reshape(-1), real.unsqueeze(1).expand(b * n, k).reshape(-1))
        peak, total = _SlotMaxSum.apply(signed_p, rows.t().contiguous())  # max and sum of sign p over the slots
        # Weighted column sums as broadcast products: their backward is one contiguous product,
        # where a (2, B N) @ (B N, O) matmul's would be a slow skinny matmul.
        weights = torch.stack([real * k, degree], dim=1)  # (B N, 2): per-row edge weights of q and of p
        q_weight, p_weight = weights[:, :1], weights[:, 1:]
        q_sum = (q * q_weight).sum(0)  # K sum_i q_i
        signed_p_sum = (signed_p * p_weight).sum(0)  # sum_j c_j sign p_j
        mean = (q_sum + signed_p_sum * sign) / edges
        t_q, t_p = (q_sum / edges).detach(), (signed_p_sum / edges).detach()  # t_p: of sign p
        dq = q - t_q
        dp = signed_p - t_p
        cross = (dq * (total - k * t_p) * q_weight).sum(0) * sign  # K sum_i dq_i . sum_s dp_{j_s(i)}
        moment = ((dq * dq * q_weight).sum(0) + (dp * dp * p_weight).sum(0) + 2.0 / k * cross) / edges
        offset = mean - (t_q + t_p * sign)
        var = moment - offset * offset
        if norm.training and norm.track_running_stats:
            with torch.no_grad():
                norm.num_batches_tracked.add_(1)
                momentum = norm.momentum if norm.momentum is not None else 1.0 / float(norm.num_batches_tracked)
                unbiased = var * (edges / (edges - 1).clamp_min(1))
                norm.running_mean.mul_(1.0 - momentum).add_(mean.detach(), alpha=momentum)
                norm.running_var.mul_(1.0 - momentum).add_(unbiased.detach(), alpha=momentum)
        scale = norm.weight * torch.rsqrt(var + norm.eps)
        shift = norm.bias - scale * mean
        out = torch.addcmul(torch.addcmul(shift, q, scale), peak, scale.abs())
        return F.leaky_relu(out, self.negative_slope).view(b, n, o)


# One compiled function for every layer: layers of equal shapes share its graphs.
_COMPILED_STATISTICS = CompiledOrEager(EdgeConv._batch_statistics_forward)
