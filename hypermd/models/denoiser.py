"""The denoising network N_D (paper section 3.1): feature extraction M_FE and normal inference M_NI.

M_FE: static EdgeConv layers over the patch graph, dynamic EdgeConv layers over
a kNN graph of their input features, concatenation of all their outputs, a
linear fusion layer (bias-free linear, BatchNorm, LeakyReLU, per node) and
masked max + mean pooling. M_NI: fully connected layers (linear, BatchNorm,
LeakyReLU, dropout), then a linear layer to a 3-vector.

Output space: M_NI's output is trained against ``(target + 1) / 2`` (MSE, as in
the paper, or the per-patch distance: :mod:`hypermd.lit.base`), so it lives in (0, 1) space; the last layer is linear without a
sigmoid, since a sigmoid would flatten the gradient of nearly axis-aligned
normals whose components sit at 0 or 1. :func:`decode_normal` maps back.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .edgeconv import EdgeConv, fold_batch_norm, knn_indices, masked_batch_norm
from .presets import ModelConfig


def decode_normal(out: Tensor, fallback: Tensor | None = None) -> Tensor:
    """Unit normals from network outputs in (0, 1) space.

    Parameters
    ----------
    out : (..., 3) float
        Network output; ``2 out - 1`` is the unnormalized normal.
    fallback : (..., 3) float, optional
        Used where ``2 out - 1`` is (numerically) zero, e.g. the noisy normal;
        the patch frame's +z axis when omitted.

    Returns
    -------
    (..., 3) float
        Unit vectors, never NaN.
    """
    n = 2.0 * out - 1.0
    length = n.norm(dim=-1, keepdim=True)
    if fallback is None:
        fallback = torch.zeros_like(n)
        fallback[..., 2] = 1.0
    degenerate = length <= torch.finfo(n.dtype).eps
    return torch.where(degenerate, fallback, n / length.clamp_min(torch.finfo(n.dtype).tiny))


class NormalHead(nn.Module):
    """M_NI: ``(B, D) -> (B, 3)`` through fully connected layers.

    Parameters
    ----------
    in_features
        D, the pooled feature width.
    hidden
        Widths of the hidden layers (linear without bias, BatchNorm, LeakyReLU, dropout).
    dropout
        One rate per hidden layer.
    negative_slope
        Of the LeakyReLU.
    """

    def __init__(self, in_features: int, hidden: Sequence[int], dropout: Sequence[float], negative_slope: float) -> None:
        super().__init__()
        widths = [in_features, *hidden]
        # The hidden biases would be cancelled by the BatchNorm that follows.
        self.linears = nn.ModuleList(nn.Linear(i, o, bias=False) for i, o in zip(widths, widths[1:]))
        self.linears.append(nn.Linear(widths[-1], 3))
        self.norms = nn.ModuleList(nn.BatchNorm1d(o) for o in hidden)
        self.dropout = tuple(float(p) for p in dropout)
        self.negative_slope = negative_slope

    def forward(self, h: Tensor) -> Tensor:
        for linear, norm, p in zip(self.linears, self.norms, self.dropout):
            h = F.dropout(F.leaky_relu(norm(linear(h)), self.negative_slope), p, self.training)
        return self.linears[-1](h)

    @torch.no_grad()
    def folded_layers(self) -> list[tuple[Tensor, Tensor]]:
        """Every layer as ``(weight (O, I), bias (O,))`` with its eval-mode BatchNorm folded in."""
        layers = []
        for linear, norm in zip(self.linears, self.norms):
            scale, shift = fold_batch_norm(norm)
            layers.append((linear.weight * scale.unsqueeze(1), shift.clone()))
        last = self.linears[-1]
        layers.append((last.weight.clone(), last.bias.clone()))
        return layers


class Denoiser(nn.Module):
    """N_D = M_NI(M_FE(patch)); outputs in (0, 1) space.

    Parameters
    ----------
    config
        Widths; see :class:`~hypermd.models.presets.ModelConfig`.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        slope = config.negative_slope
        widths = [config.in_channels, *config.static_widths, *config.dynamic_widths]
        layers = [EdgeConv(i, o, slope) for i, o in zip(widths, widths[1:])]
        self.static = nn.ModuleList(layers[: len(config.static_widths)])
        self.dynamic = nn.ModuleList(layers[len(config.static_widths) :])
        self.fusion = nn.Linear(sum(widths[1:]), config.fusion_width, bias=False)
        self.fusion_norm = nn.BatchNorm1d(config.fusion_width)
        self.head = NormalHead(2 * config.fusion_width, config.head_widths, config.head_dropout, slope)

    @property
    def feature_width(self) -> int:
        """D, the width of :meth:`extract`'s output."""
        return 2 * self.config.fusion_width

    def extract(self, features: Tensor, neighbors: Tensor, mask: Tensor) -> Tensor:
        """M_FE: pooled patch features.

        Parameters
        ----------
        features : (B, N, C) float
        neighbors : (B, N, K) int64
            Static graph; real nodes must only name real nodes (the patch contract).
        mask : (B, N) bool
            Real nodes; node 0 (the centre) must be real.

        Returns
        -------
        (B, D) float
            ``[max, mean]`` over the real nodes of the fused node features.
        """
        h = features
        outputs = []
        for layer in self.static:
            h = layer(h, neighbors, mask)
            outputs.append(h)
        for layer in self.dynamic:
            h = layer(h, knn_indices(h, mask, self.config.knn), mask)
            outputs.append(h)
        fused = self._fuse(torch.cat(outputs, dim=-1), mask)
        real = mask.unsqueeze(-1)
        if not self.training and fused.is_cpu and bool(mask.all()):
            # A batch of full patches (almost every batch of a mesh): nothing to mask.
            return torch.cat([fused.amax(dim=1), fused.sum(dim=1) / real.sum(dim=1)], dim=-1)
        peak = fused.masked_fill(~real, float("-inf")).amax(dim=1)
        mean = fused.masked_fill(~real, 0.0).sum(dim=1) / real.sum(dim=1)
        return torch.cat([peak, mean], dim=-1)

    def _fuse(self, x: Tensor, mask: Tensor) -> Tensor:
        if self.training:
            fused = masked_batch_norm(self.fusion(x), mask, self.fusion_norm)
        else:
            scale, shift = fold_batch_norm(self.fusion_norm)
            fused = F.linear(x, self.fusion.weight * scale.unsqueeze(1), shift)
        return F.leaky_relu(fused, self.config.negative_slope)

    def forward(self, batch: Mapping[str, Tensor]) -> Tensor:
        """``(B, 3)`` prediction in (0, 1) space from a patch batch (keys features, neighbors, mask)."""
        return self.head(self.extract(batch["features"], batch["neighbors"], batch["mask"]))
