"""The customized M_NI of Hyper-MD (paper section 3.2): coarse-grained candidates plus fine-grained offsets.

Coarse-grained base (:class:`CandidateBank`): one copy of M_NI per Table 1
category, stacked as ``(n, O, I)`` weights. The copies are made from the
stage-1 M_NI with its eval-mode BatchNorm folded into the linear layers, so a
candidate is a plain chain of linear layers, LeakyReLU and dropout. That makes
stages 2 and 3 sound without per-category BatchNorm statistics: at the copy
the candidates compute exactly the stage-1 head in eval mode, stage 2 fine-tunes
their weights (a category's batch share may be a handful of facets, too few for
batch statistics), and stage 3 adds offsets to the same weights the base uses.
A batch is sorted by candidate once and each layer is one matmul per non-empty
group, so all candidates train together in one step.

Fine-grained offsets (:class:`HyperNet`, N_M): the angles (alpha^n, alpha^g),
divided by 90 degrees, go through two fully connected layers, then one branch
per M_NI layer l predicts features ``f = [h_1..h_r, 1]``; its linear output
layer maps them to the offsets ``dW_l = sum_k f_k U_k`` and
``db_l = sum_k f_k beta_k``. The offsets are linear in ``f``, so for a facet
with input x::

    (W_c + dW_l) x = W_c x + sum_k f_k (U_k x)

``U x`` for all k is one ``(B, I) @ (I, (r + 1) O)`` product: no per-facet
weight matrix is ever built. ``U`` and ``beta`` start at zero, so stage 3 starts
exactly from the coarse candidates.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .denoiser import NormalHead

ANGLES = ("n", "g")
"""Inputs N_M can take, in the column order of the batch's ``alpha``."""


class HyperNet(nn.Module):
    """N_M: angles -> per-layer branch features, and the offsets they define.

    Parameters
    ----------
    shapes
        ``(O, I)`` of every M_NI layer.
    angles
        Subset of :data:`ANGLES` fed to the network (ablations omit one).
    width
        Of the two trunk layers.
    rank
        r, features per branch (a constant 1 is appended).
    negative_slope
        Of the LeakyReLU.
    angle_scale
        Degrees mapped to 1.
    """

    def __init__(
        self,
        shapes: Sequence[tuple[int, int]],
        angles: Sequence[str],
        width: int,
        rank: int,
        negative_slope: float,
        angle_scale: float = 90.0,
    ) -> None:
        super().__init__()
        unknown = [a for a in angles if a not in ANGLES]
        if unknown or not angles:
            raise ValueError(f"angles must be a non-empty subset of {ANGLES}, got {tuple(angles)}")
        self.columns = [ANGLES.index(a) for a in angles]
        self.angle_scale = angle_scale
        self.trunk = nn.Sequential(
            nn.Linear(len(self.columns), width),
            nn.LeakyReLU(negative_slope),
            nn.Linear(width, width),
            nn.LeakyReLU(negative_slope),
        )
        self.branches = nn.ModuleList(
            nn.Sequential(nn.Linear(width, rank), nn.LeakyReLU(negative_slope)) for _ in shapes
        )
        self.weight_basis = nn.ParameterList(nn.Parameter(torch.zeros(rank + 1, o, i)) for o, i in shapes)
        self.bias_basis = nn.ParameterList(nn.Parameter(torch.zeros(rank + 1, o)) for o, _ in shapes)

    def forward(self, alpha: Tensor) -> list[Tensor]:
        """Branch features of every layer.

        Parameters
        ----------
        alpha : (B, 2) float
            alpha^n, alpha^g in degrees.

        Returns
        -------
        list of (B, r + 1) float
            ``[h_1..h_r, 1]`` per M_NI layer.
        """
        trunk = self.trunk(alpha[:, self.columns] / self.angle_scale)
        one = trunk.new_ones(trunk.shape[0], 1)
        return [torch.cat([branch(trunk), one], dim=1) for branch in self.branches]

    def offset(self, layer: int, x: Tensor, features: Tensor) -> Tensor:
        """``dW_l x + db_l`` for every facet.

        Parameters
        ----------
        layer
            l, the M_NI layer.
        x : (B, I) float
            Its input.
        features : (B, r + 1) float
            The layer's branch features from :meth:`forward`.

        Returns
        -------
        (B, O) float
        """
        basis = self.weight_basis[layer]
        k, o, _ = basis.shape
        per_basis = F.linear(x, basis.view(k * o, -1)).view(-1, k, o)  # U_k x for all k
        return torch.bmm(features.unsqueeze(1), per_basis).squeeze(1) + features @ self.bias_basis[layer]


class CandidateBank(nn.Module):
    """n BatchNorm-folded copies of M_NI, applied grouped by candidate.

    Parameters
    ----------
    head
        The M_NI whose layout (and, via :meth:`copy_from`, weights) the candidates take.
    n
        Number of candidates.
    """

    def __init__(self, head: NormalHead, n: int) -> None:
        super().__init__()
        self.n = n
        self.dropout = head.dropout
        self.negative_slope = head.negative_slope
        self.weights = nn.ParameterList(nn.Parameter(torch.empty(n, *lin.weight.shape)) for lin in head.linears)
        self.biases = nn.ParameterList(nn.Parameter(torch.empty(n, lin.out_features)) for lin in head.linears)
        self.copy_from(head)

    @property
    def shapes(self) -> list[tuple[int, int]]:
        """``(O, I)`` of every layer."""
        return [tuple(w.shape[1:]) for w in self.weights]

    @torch.no_grad()
    def copy_from(self, head: NormalHead) -> None:
        """Set every candidate to ``head`` in eval mode (BatchNorm folded)."""
        for weight, bias, (w, b) in zip(self.weights, self.biases, head.folded_layers()):
            weight.copy_(w.expand_as(weight))
            bias.copy_(b.expand_as(bias))

    def forward(self, x: Tensor, index: Tensor, hypernet: HyperNet | None = None, alpha: Tensor | None = None) -> Tensor:
        """Each facet through its candidate, plus N_M's offsets when ``hypernet`` is given.

        Parameters
        ----------
        x : (B, I) float
            Pooled M_FE features.
        index : (B,) int64
            Candidate of each facet, in [0, n).
        hypernet
            N_M, whose offsets are added when given.
        alpha : (B, 2) float
            alpha^n, alpha^g in degrees; needed with ``hypernet``.

        Returns
        -------
        (B, 3) float
        """
        counts = torch.bincount(index, minlength=self.n)
        if counts.numel() > self.n:
            raise ValueError(f"candidate index {int(index.max())} out of range for {self.n} candidates")
        order = torch.argsort(index, stable=True)
        x = x[order]
        features = hypernet(alpha[order]) if hypernet is not None else None
        groups = [(c, size) for c, size in enumerate(counts.tolist()) if size]
        last = len(self.weights) - 1
        for layer, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            chunks = x.split([size for _, size in groups])
            y = torch.cat([F.linear(chunk, weight[c], bias[c]) for (c, _), chunk in zip(groups, chunks)])
            if features is not None:
                y = y + hypernet.offset(layer, x, features[layer])
            if layer < last:
                y = F.dropout(F.leaky_relu(y, self.negative_slope), self.dropout[layer], self.training)
            x = y
        return x[torch.argsort(order)]

    @torch.no_grad()
    def export(self, c: int) -> nn.Sequential:
        """Candidate ``c`` (0-based) as a standalone plain module (a copy: training it leaves the bank alone)."""
        modules: list[nn.Module] = []
        last = len(self.weights) - 1
        for layer, (weight, bias) in enumerate(zip(self.weights, self.biases)):
            linear = nn.Linear(weight.shape[2], weight.shape[1])
            linear.weight.copy_(weight[c])
            linear.bias.copy_(bias[c])
            modules.append(linear)
            if layer < last:
                modules += [nn.LeakyReLU(self.negative_slope), nn.Dropout(self.dropout[layer])]
        return nn.Sequential(*modules)
