"""One clean mesh per ``(index, seed)``: a family's recipe, sized to a face range, checked, moved and turned.

``h`` comes from a target face count drawn log-uniformly inside
``[min_faces, max_faces]``: a build at a guessed ``h`` is rescaled by
``sqrt(F / target)``, bisecting once the range is bracketed, until the count
lands in the range (the count depends on the base mesh only). The result is
moved to a random size and orientation and checked (closed, oriented
outward, edge- and vertex-manifold, one component, no degenerate or
duplicate face, and on organic shapes no dihedral angle above
``ORGANIC_MAX_DIHEDRAL``); a failed check raises ``RuntimeError``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from .cad import CAD_FAMILIES
from .checks import defect
from .creased import CREASED_FAMILIES
from .organic import ORGANIC_FAMILIES, ORGANIC_MAX_DIHEDRAL
from .planar import ROOT3
from .surfaces import Recipe

#: Bump whenever the output for a given ``(index, seed, min_faces, max_faces)`` changes.
GENERATOR_VERSION = "1"


def generate_shape(
    index: int, seed: int = 0, min_faces: int = 5000, max_faces: int = 50000
) -> tuple[str, np.ndarray, np.ndarray]:
    """One clean mesh, deterministic in ``(index, seed, min_faces, max_faces)``.

    Parameters
    ----------
    index, seed
        Non-negative. Even ``index``: CAD-like, odd: organic; families take turns (see :mod:`hypermd.data.synthetic`).
    min_faces, max_faces
        Face-count range; needs ``2000 <= min_faces`` (coarser tubes would crease) and
        ``max_faces >= 1.25 * min_faces`` (the count moves in steps with the spacing).

    Returns
    -------
    name : str
        ``"{kind}_{family}_{index:06d}_s{seed}"``, kind ``cad`` or ``organic``.
    vertices : (V, 3) float64
        Centred, bounding-box diagonal drawn log-uniformly in [0.5, 2], randomly rotated.
    faces : (F, 3) int64
        ``min_faces <= F <= max_faces``, oriented outward.
    """
    _check_arguments(index, seed, min_faces, max_faces)
    rng = np.random.default_rng([seed, index])
    kind, families = ("cad", CAD_FAMILIES) if index % 2 == 0 else ("organic", ORGANIC_FAMILIES)
    family = list(families)[(index // 2) % len(families)]
    name = f"{kind}_{family}_{index:06d}_s{seed}"
    max_dihedral = 180.0 if kind == "cad" else ORGANIC_MAX_DIHEDRAL
    return _sized(name, families[family](rng), rng, min_faces, max_faces, max_dihedral)


def generate_creased_shape(
    index: int, seed: int = 0, min_faces: int = 5000, max_faces: int = 50000
) -> tuple[str, np.ndarray, np.ndarray]:
    """One clean curved-and-creased mesh (:mod:`.creased`), deterministic in ``(index, seed, min_faces, max_faces)``.

    Not a training shape: :func:`generate_shape` never draws these families. ``index`` cycles through
    :data:`.creased.CREASED_FAMILIES`; sizing, checks and placement as :func:`generate_shape`'s (a CAD shape's:
    the creases are sharp). The name is ``"creased_{family}_{index:06d}_s{seed}"``.
    """
    _check_arguments(index, seed, min_faces, max_faces)
    # a generator stream of its own ([seed, index, 1]): these never coincide with a training shape's draws
    rng = np.random.default_rng([seed, index, 1])
    family = list(CREASED_FAMILIES)[index % len(CREASED_FAMILIES)]
    name = f"creased_{family}_{index:06d}_s{seed}"
    return _sized(name, CREASED_FAMILIES[family](rng), rng, min_faces, max_faces, 180.0)


def _check_arguments(index: int, seed: int, min_faces: int, max_faces: int) -> None:
    if index < 0 or seed < 0:
        raise ValueError(f"index and seed must be non-negative, got index={index}, seed={seed}")
    if min_faces < 2000 or max_faces < 1.25 * min_faces:
        raise ValueError(f"need 2000 <= min_faces and max_faces >= 1.25 * min_faces, got [{min_faces}, {max_faces}]")


def _sized(
    name: str, recipe: Recipe, rng: np.random.Generator, min_faces: int, max_faces: int, max_dihedral: float
) -> tuple[str, np.ndarray, np.ndarray]:
    """``recipe`` at the spacing that lands its face count in the range, checked, then scaled, centred and turned."""
    target = math.exp(rng.uniform(math.log(1.1 * min_faces), math.log(max_faces / 1.1)))
    size = math.exp(rng.uniform(math.log(0.5), math.log(2.0)))
    rotation = Rotation.random(random_state=rng)
    h = math.sqrt(4 * 2.0 / (ROOT3 * target))  # shapes are about unit size, area about 2
    fine, coarse = 0.0, math.inf  # spacings known to give too many / too few faces
    for _ in range(12):
        v, f = recipe.mesh(h)
        if min_faces <= len(f) <= max_faces:
            break
        if len(f) > max_faces:
            fine = h
        else:
            coarse = h
        # the count jumps with h (rounded sample counts), so bisect once the range is bracketed
        h = math.sqrt(fine * coarse) if fine and coarse < math.inf else h * math.sqrt(len(f) / target)
    else:
        raise RuntimeError(f"{name}: no resolution gave {min_faces}..{max_faces} faces (last {len(f)})")
    if recipe.detail is not None:
        v = recipe.detail(v, f, h)
    problem = defect(v, f, max_dihedral)
    if problem:
        raise RuntimeError(f"{name}: generated mesh is invalid: {problem}")
    v = v - (v.min(axis=0) + v.max(axis=0)) / 2
    v = rotation.apply(v * size / np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    return name, np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64)


def generate_shapes(
    count: int, seed: int = 0, min_faces: int = 5000, max_faces: int = 50000
) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """``generate_shape(i, seed, min_faces, max_faces)`` for ``i`` in ``range(count)``, lazily."""
    for index in range(count):
        yield generate_shape(index, seed, min_faces, max_faces)
