"""Opt-in ``torch.compile`` of the EdgeConv training path, falling back to eager if compilation fails.

Stage-1 training spends most of its non-matmul time in the EdgeConv batch
statistics: some 40 elementwise passes per layer over ``(B N, O)`` tensors in
eager mode, forward and autograd. Inductor fuses them into a few loops:
1.3-1.6x the eager stage-1 patches/s on one CPU thread (``docs/speed.md``,
"Stage-1 training: torch.compile"). Only the training
path is compiled, so eval and inference run the same eager code whichever
way a net was trained.

``dynamic=False``: a batch shape compiles once (seconds per distinct layer
shape on one CPU thread, 30-40 s for the ``cpu`` preset's three; layers of
equal shapes share a graph) and a new shape, e.g. a short last batch,
compiles again. Past 8 shapes in one process dynamo runs the function eager
(with its own warning).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import torch
from torch import nn


class CompiledOrEager:
    """``fn`` through ``torch.compile``, or ``fn`` itself once compiling has failed (one warning).

    The backward graph is compiled together with the forward one, so a toolchain
    failure (no C++ compiler, an unsupported operator) surfaces in the forward call,
    where it can still be caught, rather than in ``loss.backward()``.
    """

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn
        self.compiled: Callable[..., Any] | None = None  # built on first use: importing dynamo takes a second
        self.failed = False

    def __call__(self, *args: Any) -> Any:
        if self.failed:
            return self.fn(*args)
        try:
            if self.compiled is None:
                self.compiled = torch.compile(self.fn, dynamic=False)
            with torch._functorch.config.patch(force_non_lazy_backward_lowering=True):
                return self.compiled(*args)
        except Exception as error:  # noqa: BLE001  (any compiler failure: run eager instead)
            self.failed = True
            first = str(error).strip().splitlines()[0] if str(error).strip() else ""
            warnings.warn(f"torch.compile failed ({type(error).__name__}: {first[:200]}); training runs eager", stacklevel=2)
            return self.fn(*args)


def compile_training(net: nn.Module, enabled: bool = True) -> int:
    """Switch the compiled training path of every EdgeConv in ``net`` on (or off); returns how many layers.

    A switch, not a copy: the layers keep their parameters and state-dict keys,
    and eval-mode calls stay eager either way.
    """
    from .edgeconv import EdgeConv  # edgeconv imports this module

    layers = [m for m in net.modules() if isinstance(m, EdgeConv)]
    for layer in layers:
        layer.compile_training = enabled
    return len(layers)
