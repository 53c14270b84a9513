"""A route by noise level: one of two denoisers per input, picked by the input's estimated noise.

Why (``docs/noise_range.md``): a network trained on the paper's narrow noise range (Gaussian 0.1-0.3) is better
at low noise than one trained on the wide range (0.1-0.7), and worse above it; N_M's per-facet adaptation to α^n
does not recover that. On the held-out *training* meshes (``runs/noise_route/route.py``: 30 cases, Gaussian
0.1 / 0.2 / 0.3 / 0.5 and impulsive 0.3; the test set never read) a route between two 300k heads on
:func:`~hypermd.geometry.estimate_noise` with the threshold chosen on five meshes and scored on the sixth is
better than the wide-range head alone on all six (5.466° against 5.536°); every fold chose 0.24-0.26 by the
geometric mean of the per-case ratios, so :data:`DEFAULT_BELOW` is 0.26: inputs estimated below it (Gaussian
0.1-0.2, and impulsive noise, which reads low) go to the low-noise model.

That estimate is the robust (Gaussian) level. Impulsive noise past 30 % of the vertices, which it reads low, is
worse on the low-noise model (``runs/noise_route/impulsive.py``); ``spread="rms"`` routes by the noise's root mean
square instead, which reads it as its power and sends it to the high-noise model (the zoo's default route,
``docs/noise_range.md``).

The estimate is of the input as given, before any scaling (it is scale-free), and goes into the report
(``noise_estimate``), as does the model that ran (``routed_to``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from ..geometry import MeshError, estimate_noise
from ..geometry.noise import check_spread
from .denoisers import Callback, Denoiser
from .schedule import DenoiseReport

#: Estimated noise (clean mean edge lengths) below which :class:`NoiseRoute` runs its low-noise model.
DEFAULT_BELOW = 0.26


def check_below(value: Any, what: str = "below") -> float:
    """A route's threshold as a float in (0, 5) mean edge lengths, else a ValueError naming ``what``.

    The one check behind :class:`NoiseRoute`, a zoo entry's ``route`` and ``denoise --low-noise-below``.
    """
    try:
        below = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number of mean edge lengths, got {value!r}") from None
    if not 0.0 < below < 5.0:  # NaN fails this too
        raise ValueError(f"{what} must lie in (0, 5) mean edge lengths, got {below:g}")
    return below


class NoiseRoute:
    """Run ``low`` on inputs whose estimated Gaussian noise is below ``below``, else ``high``.

    Parameters
    ----------
    low, high
        Two :class:`~hypermd.inference.Denoiser` (e.g. ``zoo.resolve("hyper_md.paper_mid_300k")`` and the zoo's
        default). Schedule overrides given to :meth:`run` go to whichever runs.
    below
        The threshold, in mean edge lengths of the clean mesh (:func:`~hypermd.geometry.estimate_noise`).
    label
        How messages name the route; default ``"LOW<T|HIGH"``.
    spread
        How the estimate measures the noise (:func:`~hypermd.geometry.estimate_noise`): ``"robust"`` (the
        Gaussian level; impulsive noise reads low) or ``"rms"`` (the total power; strong impulsive noise reads
        high, so it goes to ``high``).

    An input too small to estimate (fewer than 16 vertices with three neighbours) goes to ``high``.
    """

    def __init__(
        self, low: Denoiser, high: Denoiser, below: float = DEFAULT_BELOW, label: str | None = None, spread: str = "robust"
    ) -> None:
        for name, d in (("low", low), ("high", high)):
            if not isinstance(d, Denoiser):
                raise TypeError(f"{name} must be a Denoiser (hypermd.zoo.resolve gives one), got {type(d).__name__}")
        below = check_below(below)
        self.low, self.high, self.below, self.spread = low, high, below, check_spread(spread)
        self.label = label or f"{low.label}<{below:g}|{high.label}"
        self.kind = "model" if "model" in (low.kind, high.kind) else "baseline"

    def __repr__(self) -> str:
        by = "" if self.spread == "robust" else f" ({self.spread} estimate)"
        return f"NoiseRoute({self.low!r} below {self.below:g}{by}, else {self.high!r})"

    def pick(self, vertices: np.ndarray, faces: np.ndarray) -> tuple[Denoiser, float | None]:
        """The denoiser an input goes to, and its noise estimate (None: too small to estimate)."""
        try:
            noise = estimate_noise(vertices, faces, spread=self.spread)
        except MeshError:
            return self.high, None
        return self.route_for(noise), noise

    def route_for(self, noise: float | None) -> Denoiser:
        """The denoiser for an input of estimated ``noise`` (None: too small to estimate, the main model)."""
        return self.low if noise is not None and noise < self.below else self.high

    def planned_steps(self, **overrides: Any) -> int:
        """The larger of the two plans (which one runs is known only from the input)."""
        return max(self.low.planned_steps(**overrides), self.high.planned_steps(**overrides))

    def run(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        device: str | torch.device | None = None,
        batch_size: int | None = None,
        callback: Callback | None = None,
        **overrides: Any,
    ) -> tuple[np.ndarray, DenoiseReport]:
        """The chosen denoiser's output and report, with ``noise_estimate`` and ``routed_to`` filled in (the
        estimate's time is the report's ``noise estimate`` phase, and part of its ``seconds``)."""
        start = time.perf_counter()
        chosen, noise = self.pick(vertices, faces)
        estimated = time.perf_counter() - start
        out, report = chosen.run(vertices, faces, device=device, batch_size=batch_size, callback=callback, **overrides)
        report.add("noise estimate", estimated)
        report.seconds += estimated
        report.noise_estimate = noise
        report.routed_to = chosen.label
        return out, report
