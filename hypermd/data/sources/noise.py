"""Synthetic noisy copies of clean training meshes."""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...geometry import add_gaussian_noise, add_impulsive_noise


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
        Base seed; each copy's seed also depends on the mesh name, the level
        and the copy number, so adding meshes never changes the others' noise.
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

    def apply(self, name: str, vertices: np.ndarray, faces: np.ndarray) -> list[tuple[str, np.ndarray]]:
        """Noisy copies ``(label, (V, 3) float64)`` of a (scale-normalized) mesh."""
        out = []
        for k, (kind, level) in enumerate(self._levels):
            for copy in range(self.copies):
                seq = np.random.SeedSequence([self.seed, zlib.crc32(name.encode()), k, copy])
                seed = int(seq.generate_state(1)[0])
                if kind == "gaussian":
                    noisy = add_gaussian_noise(vertices, faces, level, self.direction, seed)
                else:
                    noisy = add_impulsive_noise(vertices, faces, level, direction=self.direction, seed=seed)
                out.append((f"{kind}{level:g}#{copy}", noisy))
        return out
