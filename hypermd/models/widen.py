"""Start a wider N_D from a trained narrower one, computing (almost) the same function.

A stage 1 at new widths would otherwise restart from random weights and spend
most of its budget relearning what the narrower net knows (the learning curve
of ``docs/learning_curve.md``: the ``mid`` preset needed about 640 CPU-minutes
to reach its plateau). Growing it keeps that: a function-preserving widening in
the spirit of Net2WiderNet (Chen et al. 2016), with zero-initialised rather
than duplicated units, because N_D's dynamic EdgeConvs pick their neighbours
by distances in feature space, and a duplicated channel would count twice in
those distances.

The recipe, for every layer (EdgeConv, fusion, hidden layers of M_NI):

* the old units keep their weights, BatchNorm parameters and running
  statistics, and read the old inputs only: their weights on every new input
  channel are zero (for an EdgeConv both halves of ``W [x_i, x_j - x_i]``);
* a new unit keeps the wider layer's own random initialisation (it reads old
  and new inputs alike, which breaks the symmetry between new units), and its
  BatchNorm scale starts at ``gain`` with zero shift, so its output is small;
* the output layer of M_NI reads the new hidden units with zero weights.

With ``gain = 0`` every new unit outputs exactly zero, so the wider net equals
the narrow one (up to float rounding) in training and in evaluation mode, and
the kNN graphs are the same. But then nothing would ever train the new units:
a new unit's scale gets a gradient only through the weights that read it, and
those only through its output. With a small ``gain`` (default 1e-2) the new
units output small values: the output layer's zero columns that read them get
a gradient at once, and after that first Adam step every new unit gets one
(Adam's normalised steps grow them at the learning rate's pace, however small
the gradient). The price is a perturbation of order ``gain`` squared in the
kNN distances (a few neighbour choices flip) and none in the output layer,
which starts reading the new units with zero weights. ``tests/test_widen.py``
bounds the perturbation and checks the gradients.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import torch
from torch import Tensor, nn

from .denoiser import Denoiser
from .presets import ModelConfig

#: BatchNorm scale of the new units (see the module docstring).
WIDEN_GAIN = 1e-2

_SAME_FIELDS = ("in_channels", "knn", "negative_slope")
_WIDTH_FIELDS = ("static_widths", "dynamic_widths", "fusion_width", "head_widths")


def widths_of(state: Mapping[str, Tensor], prefix: str = "") -> dict[str, object]:
    """The widths of the N_D whose weights ``state`` holds (keys ``prefix + 'static.0.linear.weight'`` ...).

    Returns
    -------
    dict
        ``static_widths``, ``dynamic_widths``, ``fusion_width``, ``head_widths``: the
        :class:`~hypermd.models.presets.ModelConfig` fields that set the tensor shapes.

    Raises
    ------
    ValueError
        The state holds no N_D under ``prefix``.
    """

    def rows(group: str, leaf: str) -> tuple[int, ...]:
        out: list[int] = []
        while f"{prefix}{group}.{len(out)}.{leaf}" in state:
            out.append(int(state[f"{prefix}{group}.{len(out)}.{leaf}"].shape[0]))
        return tuple(out)

    if f"{prefix}fusion.weight" not in state:
        raise ValueError(f"no N_D weights under {prefix!r} (no {prefix}fusion.weight)")
    head = rows("head.linears", "weight")
    return {
        "static_widths": rows("static", "linear.weight"),
        "dynamic_widths": rows("dynamic", "linear.weight"),
        "fusion_width": int(state[f"{prefix}fusion.weight"].shape[0]),
        "head_widths": head[:-1],  # the last linear layer is the 3-vector output
    }


def check_widenable(narrow: ModelConfig, wide: ModelConfig) -> None:
    """Refuse a pair of configs that :func:`widen_denoiser` cannot map (one line naming the field)."""
    for field in _SAME_FIELDS:
        if getattr(narrow, field) != getattr(wide, field):
            raise ValueError(f"cannot widen: {field} differs ({getattr(narrow, field)} against {getattr(wide, field)})")
    for field in ("static_widths", "dynamic_widths", "head_widths"):
        a, b = getattr(narrow, field), getattr(wide, field)
        if len(a) != len(b):
            raise ValueError(f"cannot widen: {field} has {len(a)} layers against {len(b)} ({a} -> {b}); widening keeps the depth")
        if any(x > y for x, y in zip(a, b)):
            raise ValueError(f"cannot widen: {field} {a} -> {b} narrows a layer")
    if narrow.fusion_width > wide.fusion_width:
        raise ValueError(f"cannot widen: fusion_width {narrow.fusion_width} -> {wide.fusion_width} narrows it")


def _grow_norm(old: nn.BatchNorm1d, new: nn.BatchNorm1d, gain: float) -> None:
    o = old.num_features
    new.weight[:o] = old.weight
    new.bias[:o] = old.bias
    new.running_mean[:o] = old.running_mean
    new.running_var[:o] = old.running_var
    new.weight[o:] = gain
    new.bias[o:] = 0.0
    new.running_mean[o:] = 0.0
    new.running_var[o:] = 1.0
    new.num_batches_tracked.copy_(old.num_batches_tracked)


def _grow_linear(old: Tensor, new: Tensor, old_columns: Tensor) -> None:
    """Old rows read the old input columns only; new rows keep their initialisation."""
    o = old.shape[0]
    new[:o] = 0.0
    new[:o, old_columns] = old


def _positions(old_widths: tuple[int, ...], new_widths: tuple[int, ...]) -> Tensor:
    """Where the old channels of concatenated blocks sit in the wider concatenation."""
    starts = torch.tensor([0, *new_widths[:-1]]).cumsum(0)
    return torch.cat([start + torch.arange(width) for start, width in zip(starts.tolist(), old_widths)])


@torch.no_grad()
def widen_denoiser(narrow: Denoiser, config: ModelConfig, gain: float = WIDEN_GAIN, seed: int = 0) -> Denoiser:
    """A :class:`~hypermd.models.denoiser.Denoiser` at ``config``'s widths that starts as ``narrow``.

    Parameters
    ----------
    narrow
        The trained N_D (not modified).
    config
        The wider widths; the same depth, input channels, K and slope (dropout rates may differ).
    gain
        BatchNorm scale of every new unit; 0 reproduces ``narrow`` exactly (and leaves the new units untrainable).
    seed
        Of the new units' random initialisation (the wider layers' default init), so a widening is reproducible.

    Returns
    -------
    Denoiser, in ``narrow``'s training/evaluation mode.

    Raises
    ------
    ValueError
        ``config`` changes the depth, C, K or the slope, or narrows a layer.
    """
    check_widenable(narrow.config, config)
    if not gain >= 0.0:
        raise ValueError(f"gain={gain}: must be >= 0")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        wide = Denoiser(config)
    wide.to(next(narrow.parameters()).device)
    old_layers = [*narrow.static, *narrow.dynamic]
    new_layers = [*wide.static, *wide.dynamic]
    for old, new in zip(old_layers, new_layers):
        c, wide_c = old.in_channels, new.in_channels
        columns = torch.cat([torch.arange(c), wide_c + torch.arange(c)])  # the x_i half, then the x_j - x_i half
        _grow_linear(old.linear.weight, new.linear.weight, columns)
        _grow_norm(old.norm, new.norm, gain)
    old_blocks = (*narrow.config.static_widths, *narrow.config.dynamic_widths)
    new_blocks = (*config.static_widths, *config.dynamic_widths)
    _grow_linear(narrow.fusion.weight, wide.fusion.weight, _positions(old_blocks, new_blocks))
    _grow_norm(narrow.fusion_norm, wide.fusion_norm, gain)
    f, wide_f = narrow.config.fusion_width, config.fusion_width
    columns = _positions((f, f), (wide_f, wide_f))  # [max, mean] pooling
    for index, (old, new) in enumerate(zip(narrow.head.linears, wide.head.linears)):
        _grow_linear(old.weight, new.weight, columns)
        if index < len(narrow.head.norms):
            _grow_norm(narrow.head.norms[index], wide.head.norms[index], gain)
        columns = torch.arange(old.weight.shape[0])
    out_old, out_new = narrow.head.linears[-1], wide.head.linears[-1]
    out_new.bias.copy_(out_old.bias)
    wide.train(narrow.training)
    return wide


def widen_state(state: Mapping[str, Tensor], config: ModelConfig, gain: float = WIDEN_GAIN, seed: int = 0) -> dict[str, Tensor]:
    """:func:`widen_denoiser` on a bare N_D state dict (keys as in ``Denoiser.state_dict()``); returns the wide one."""
    widths = widths_of(state)
    depth = len(widths["head_widths"])
    # the narrow net's dropout does not shape any tensor; a depth mismatch is refused by check_widenable
    dropout = config.head_dropout if depth == len(config.head_widths) else (0.0,) * depth
    narrow = Denoiser(dataclasses.replace(config, **widths, head_dropout=dropout))
    narrow.load_state_dict(dict(state))
    return widen_denoiser(narrow, config, gain, seed).state_dict()
