"""Synthetic noisy copies of clean training meshes."""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...geometry import add_gaussian_noise, add_impulsive_noise

NOISE_KINDS = ("gaussian", "impulsive")


def noise_seed(seed: int, mesh: str, kind: str, level: float, copy: int = 0) -> int:
    """The one seed rule of every synthetic noisy copy: training, schedule tuning and evaluation.

    It depends on the base seed, the mesh name, the noise kind and level and
    the copy number only, so adding meshes or levels never changes the others'
    noise. (The first Gaussian copy keeps the evaluation's original rule,
    ``crc32("seed:mesh:level")``, so its test cases are the ones already reported.)
    """
    if kind not in NOISE_KINDS:
        raise ValueError(f"noise kind must be one of {NOISE_KINDS}, got {kind!r}")
    if kind == "gaussian" and copy == 0:
        return zlib.crc32(f"{seed}:{mesh}:{level:g}".encode())
    return zlib.crc32(f"{seed}:{mesh}:{kind}{level:g}#{copy}".encode())


def noisy_copy(vertices: np.ndarray, faces: np.ndarray, kind: str, level: float, seed: int, direction: str = "normal") -> np.ndarray:
    """One noisy copy (V, 3) float64: Gaussian sigma ``level`` mean edge lengths, or impulsive noise on a ``level`` share of the vertices."""
    if kind == "gaussian":
        return add_gaussian_noise(vertices, faces, level, direction, seed)
    if kind == "impulsive":
        return add_impulsive_noise(vertices, faces, level, direction=direction, seed=seed)
    raise ValueError(f"noise kind must be one of {NOISE_KINDS}, got {kind!r}")


@dataclass(frozen=True)
class NoiseProtocol:
    """The paper's noise: Gaussian and impulsive levels, ``copies`` noisy copies of each.

    Attributes
    ----------
    gaussian_levels
        sigma in mean edge lengths (paper: 0.1, 0.2, 0.3).
    impulsive_fractions
        Shares of displaced vertices (paper: 10, 20, 30 %), sigma = fraction
        mean edge lengths as in GCN-Denoiser's generator.
    copies
        Noisy copies per level, each with its own seed.
    direction
        ``"normal"`` or ``"random"`` (see :mod:`hypermd.geometry.noise`).
    seed
        Base seed; each copy's seed also depends on the mesh name, the kind,
        the level and the copy number (:func:`noise_seed`), so adding meshes
        or levels never changes the others' noise.
    """

    gaussian_levels: Sequence[float] = (0.1, 0.2, 0.3)
    impulsive_fractions: Sequence[float] = (0.1, 0.2, 0.3)
    copies: int = 1
    direction: str = "normal"
    seed: int = 0
    _levels: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        levels = [("gaussian", float(x)) for x in self.gaussian_levels]
        levels += [("impulsive", float(x)) for x in self.impulsive_fractions]
        if not levels or self.copies < 1:
            raise ValueError("the noise protocol needs at least one level and copies >= 1")
        object.__setattr__(self, "_levels", tuple(levels))

    def describe(self) -> dict:
        """JSON-able form (part of the cache key)."""
        levels = [list(x) for x in self._levels]
        return {"levels": levels, "copies": self.copies, "direction": self.direction, "seed": self.seed}

    def apply(
        self, name: str, vertices: np.ndarray, faces: np.ndarray, copies: Sequence[int] | None = None
    ) -> list[tuple[str, np.ndarray]]:
        """Noisy copies ``(label, (V, 3) float64)`` of a (scale-normalized) mesh, level by level.

        ``copies`` picks the copy numbers of every level (default ``range(self.copies)``); a number past
        ``self.copies`` is a copy no cache of this protocol holds (fresh noise, :mod:`hypermd.data.fresh`).
        """
        numbers = range(self.copies) if copies is None else [int(c) for c in copies]
        if any(c < 0 for c in numbers):
            raise ValueError(f"copy numbers must be non-negative, got {list(numbers)}")
        out = []
        for kind, level in self._levels:
            for copy in numbers:
                seed = noise_seed(self.seed, name, kind, level, copy)
                out.append((f"{kind}{level:g}#{copy}", noisy_copy(vertices, faces, kind, level, seed, self.direction)))
        return out
