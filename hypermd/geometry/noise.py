"""Synthetic noise: Gaussian and impulsive, seeded and reproducible.

Magnitudes are given in mean edge lengths l (the paper: Gaussian sigma = 0.1,
0.2, 0.3 l; impulsive noise on 10, 20, 30 % of the vertices). Directions:

* ``"normal"``: along the area-weighted vertex normal, as GCN-Denoiser's
  generator does (a signed N(0, sigma) offset per vertex);
* ``"random"``: along an independent uniformly random unit direction per
  vertex, with the same N(0, sigma) signed magnitude, so both directions give
  the same distribution of displacement lengths.

Impulsive noise displaces a random subset of ``round(fraction * V)`` vertices
(chosen without replacement) by the same rule; GCN-Denoiser uses
sigma = fraction * l, which is the default when ``level`` is omitted.
Isolated vertices are displaced like the others (they have no normal: +z).
"""

from __future__ import annotations

import numpy as np

from .measures import mean_edge_length, vertex_normals

DIRECTIONS = ("normal", "random")


def _directions(vertices: np.ndarray, faces: np.ndarray, n: int, direction: str, rng: np.random.Generator) -> np.ndarray:
    if direction == "normal":
        return vertex_normals(vertices, faces)
    if direction == "random":
        d = rng.standard_normal((n, 3))
        return d / np.linalg.norm(d, axis=1, keepdims=True)
    raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")


def add_gaussian_noise(
    vertices: np.ndarray, faces: np.ndarray, level: float, direction: str = "normal", seed: int | None = 0
) -> np.ndarray:
    """Displace every vertex by N(0, (level * mean edge length)^2) along ``direction``.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    level
        sigma in mean edge lengths (>= 0).
    direction
        ``"normal"`` or ``"random"`` (see module docstring).
    seed
        Seed of ``numpy.random.default_rng``; the same seed gives the same noise.

    Returns
    -------
    (V, 3) float64 noisy vertices (the input is not modified).
    """
    if not level >= 0:
        raise ValueError(f"noise level must be >= 0, got {level}")
    rng = np.random.default_rng(seed)
    v = np.asarray(vertices, dtype=np.float64)
    sigma = level * mean_edge_length(v, faces)
    dirs = _directions(v, faces, len(v), direction, rng)
    return v + dirs * (sigma * rng.standard_normal(len(v)))[:, None]


def add_impulsive_noise(
    vertices: np.ndarray,
    faces: np.ndarray,
    fraction: float,
    level: float | None = None,
    direction: str = "normal",
    seed: int | None = 0,
) -> np.ndarray:
    """Displace a random ``fraction`` of the vertices by N(0, (level * l)^2) along ``direction``.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    fraction
        Share of vertices hit, in [0, 1].
    level
        sigma in mean edge lengths; defaults to ``fraction`` (GCN-Denoiser's generator).
    direction, seed
        As in :func:`add_gaussian_noise`.

    Returns
    -------
    (V, 3) float64
    """
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"impulsive fraction must lie in [0, 1], got {fraction}")
    level = fraction if level is None else level
    if not level >= 0:
        raise ValueError(f"noise level must be >= 0, got {level}")
    rng = np.random.default_rng(seed)
    v = np.array(vertices, dtype=np.float64, copy=True)
    hit = rng.choice(len(v), size=int(round(fraction * len(v))), replace=False)
    sigma = level * mean_edge_length(v, faces)
    dirs = _directions(v, faces, len(v), direction, rng)[hit]
    v[hit] += dirs * (sigma * rng.standard_normal(len(hit)))[:, None]
    return v


#: Smallest number of vertices with three or more neighbours :func:`estimate_noise` needs for a robust spread.
MIN_ESTIMATE_VERTICES = 16


#: How :func:`estimate_noise` measures the spread of the umbrella heights: ``"robust"`` (the median absolute
#: deviation, the Gaussian level) or ``"rms"`` (the root mean square, the noise's total power).
SPREADS = ("robust", "rms")


def check_spread(value: object, what: str = "spread") -> str:
    """``value`` if it is one of :data:`SPREADS`, else a ValueError naming ``what`` (the one check behind
    :func:`estimate_noise`, :class:`~hypermd.inference.NoiseRoute` and a zoo route's ``spread``)."""
    if value not in SPREADS:
        raise ValueError(f"{what} must be one of {', '.join(SPREADS)}, got {value!r}")
    return str(value)


def estimate_noise(vertices: np.ndarray, faces: np.ndarray, smooth: int = 2, spread: str = "robust") -> float:
    """The Gaussian noise level of a mesh, in mean edge lengths of the clean mesh, from the mesh alone.

    What the ``level`` of :func:`add_gaussian_noise` with ``direction="normal"`` was, estimated without the clean
    mesh: a user's scan can be checked against the range a model was trained on, and a denoiser can be picked by it.

    How. Each vertex's umbrella vector (the vertex minus the mean of its edge neighbours) is projected on a
    smoothed vertex normal (the area-weighted one averaged ``smooth`` times with its neighbours' and itself,
    so that the noise does not tilt it). For independent normal offsets of spread s, the projection of a vertex of
    valence k has spread s * sqrt(1 + 1/k); a smooth surface adds a slowly varying offset (its curvature), which the
    robust spread (1.4826 x the median absolute deviation from the median) ignores, as it does creases and
    impulses. So s = spread / sqrt(1 + 1/k) (k: the median valence term). The noise also lengthens the edges: offsets
    across an edge add 2 s^2 to its squared length on average, so the clean mean edge length is taken as the noisy
    one scaled by sqrt(1 - 2 s^2 / mean squared length) (at least half of it), and the estimate is s over it.
    Nothing is fitted: the formula has no free constant.

    Measured on the 14 shared training meshes with this module's noise (seed 1; never the test set), the estimate
    at sigma = 0 / 0.1 / 0.3 / 0.5 / 0.7: CAD parts (cad, casting, joint, mechanical1-2, partLp) 0.006-0.026 /
    0.108-0.123 / 0.300-0.321 / 0.466-0.514 / 0.616-0.715; smooth organic ones (feline, godzilla, horse, nefertiti)
    0.028-0.054 / 0.109-0.117 / 0.296-0.305 / 0.480-0.510 / 0.660-0.718; detailed ones (armadillo, buddha, dragon,
    rocker-arm) 0.066-0.123 / 0.124-0.168 / 0.293-0.328 / 0.456-0.495 / 0.598-0.671. Fine detail at the scale of an
    edge is read as noise of about 0.1 (the floor of a clean dragon), and impulsive noise, which moves few vertices,
    reads low: the estimate is of Gaussian noise. Within 10 % of sigma at 0.3 and 0.5 on every mesh; at 0.1 up to 23 %
    high (partLp) and up to 68 % on the detailed meshes; at 0.7 up to 15 % low (buddha).

    ``spread="rms"`` takes the root mean square of the heights about their median instead of the robust spread:
    every displaced vertex counts, so impulsive noise on a share p of the vertices at level p reads as its total
    power (about sqrt(p) p: 0.17-0.22 at 30 %, 0.34-0.40 at 50 % on the training meshes, where the robust spread
    reads 0.09-0.17 and 0.21-0.26), Gaussian noise about as the robust spread does, and creases add a little (CAD
    parts at Gaussian 0.1: 0.14-0.18). ``runs/noise_route/impulsive_stats.txt`` has the table.

    Raises
    ------
    MeshError
        Fewer than :data:`MIN_ESTIMATE_VERTICES` vertices with three or more neighbours (no spread to measure), or
        all edges of zero length.
    """
    check_spread(spread)
    return noise_levels(vertices, faces, smooth)[spread]


def noise_levels(vertices: np.ndarray, faces: np.ndarray, smooth: int = 2) -> dict[str, float]:
    """:func:`estimate_noise` by every spread of :data:`SPREADS` from one pass over the mesh: ``{"robust": ..., "rms": ...}``.

    The umbrella heights are computed once (a route by one spread that also reports the other, as the denoise
    CLI does, measures the mesh once). Raises what :func:`estimate_noise` raises.
    """
    import scipy.sparse as sp

    from .errors import MeshError
    from .measures import unique_edges

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if smooth < 0:
        raise ValueError(f"smooth must be >= 0, got {smooth}")
    if not np.isfinite(v).all():
        raise MeshError("<array>", f"cannot estimate the noise: {int((~np.isfinite(v)).any(axis=1).sum())} vertices have NaN or Inf coordinates")
    edges = unique_edges(f) if len(f) else np.zeros((0, 2), np.int64)
    n = len(v)
    both = np.concatenate([edges, edges[:, ::-1]])
    adjacency = sp.csr_matrix((np.ones(len(both)), (both[:, 0], both[:, 1])), shape=(n, n))
    valence = np.asarray(adjacency.sum(axis=1)).ravel()
    inner = valence >= 3
    if inner.sum() < MIN_ESTIMATE_VERTICES:
        raise MeshError("<array>", f"cannot estimate the noise: {int(inner.sum())} vertices have three or more neighbours, {MIN_ESTIMATE_VERTICES} are needed")
    lengths = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    mean_square = float((lengths**2).mean())
    if mean_square <= 0.0:
        raise MeshError("<array>", "cannot estimate the noise: every edge has zero length")
    normals = vertex_normals(v, f)
    for _ in range(smooth):
        normals = adjacency @ normals + normals
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    umbrella = v - (adjacency @ v) / np.maximum(valence, 1.0)[:, None]
    height = np.einsum("ij,ij->i", umbrella, normals)[inner]
    offset = height - np.median(height)
    widths = {"robust": 1.4826 * float(np.median(np.abs(offset))), "rms": float(np.sqrt(np.mean(offset**2)))}
    valence_term = float(np.sqrt(np.median(1.0 + 1.0 / valence[inner])))

    def level(width: float) -> float:
        s = width / valence_term
        clean_rms = np.sqrt(max(mean_square - 2.0 * s**2, 0.25 * mean_square))
        return float(s / (clean_rms * lengths.mean() / np.sqrt(mean_square)))

    return {spread: level(widths[spread]) for spread in SPREADS}
