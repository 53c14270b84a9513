"""BMF: bilateral mesh denoising (Fleishman, Drori, Cohen-Or, SIGGRAPH 2003).

Each vertex v with normal n moves along n by the bilaterally weighted mean
offset of its neighbours q (the paper's DenoisePoint):

    t = |q - v|,  h = n . (q - v),
    W_c = exp(-t^2 / (2 sigma_c^2)),  W_s = exp(-h^2 / (2 sigma_s^2)),
    v' = v + n * sum(W_c W_s h) / sum(W_c W_s).

The neighbours are the vertices within rho = 2 sigma_c of v (grown through mesh
edges, v itself included); n is the area-weighted vertex normal; sigma_s is, as
in the paper, the standard deviation of the offsets h over the neighbourhood
(here per vertex). All vertices move at once; the whole is iterated.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from hypermd.geometry import mean_edge_length, unique_edges, vertex_normals

from .neighbourhood import grow_within_radius, rows_of
from .registry import Observer, register_baseline

#: Floor of sigma_s, relative to the mean edge length: a flat neighbourhood has
#: zero offset spread and would otherwise divide 0 by 0.
SIGMA_S_FLOOR = 1e-12


def vertex_adjacency(faces: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """(V, V) CSR: 1 where two vertices share an edge."""
    e = unique_edges(faces)
    rows, cols = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))


def bilateral_offsets(
    vertices: np.ndarray, normals: np.ndarray, neighbourhood: sp.csr_matrix, sigma_c: float, floor: float
) -> np.ndarray:
    """One DenoisePoint for every vertex: the signed offset along its normal, (V,) float64.

    Parameters
    ----------
    vertices : (V, 3) float
    normals : (V, 3) float
    neighbourhood : (V, V) CSR
        Row ``i`` lists the neighbours of vertex ``i``, ``i`` included.
    sigma_c
        Spatial sigma, absolute.
    floor
        Smallest sigma_s, absolute.
    """
    n_vertices = len(vertices)
    rows, cols, length = rows_of(neighbourhood), neighbourhood.indices, np.diff(neighbourhood.indptr)
    t2, h = np.zeros(len(rows)), np.zeros(len(rows))
    for k in range(3):  # one coordinate at a time: contiguous 1-D gathers are the fast ones
        column = np.ascontiguousarray(vertices[:, k])
        d = np.take(column, cols) - np.repeat(column, length)
        t2 += d * d
        h += d * np.repeat(normals[:, k], length)
    count = np.bincount(rows, minlength=n_vertices)
    mean = np.bincount(rows, h, minlength=n_vertices) / count
    spread = np.bincount(rows, h * h, minlength=n_vertices) / count - mean * mean
    sigma_s = np.maximum(np.sqrt(np.maximum(spread, 0.0)), floor)
    w = np.exp(-0.5 * (t2 / sigma_c**2 + h * h / np.repeat(sigma_s, length) ** 2))
    # Each row holds its own vertex (h = 0, weight 1), so the denominator is >= 1.
    return np.bincount(rows, w * h, minlength=n_vertices) / np.bincount(rows, w, minlength=n_vertices)


@register_baseline(
    "bmf",
    grid={"sigma_c": (0.75, 1.0, 1.25, 1.5), "iterations": (3, 5, 10)},
    bounds={"sigma_c": (0.25, 4.0), "iterations": (1, 40)},
    steps="iterations",
)
def bilateral_mesh_filtering(
    vertices: np.ndarray, faces: np.ndarray, *, sigma_c: float = 1.0, iterations: int = 5, observe: Observer | None = None
) -> np.ndarray:
    """Bilateral mesh denoising.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    sigma_c
        Spatial sigma, in mean edge lengths of the input mesh. The paper picks
        it interactively per mesh (the neighbourhood radius is 2 sigma_c); 1.0
        makes the neighbourhood about the 2-ring of a regular mesh.
    iterations
        Passes over all vertices (the paper applies a few; 5 is the default of
        the re-implementation in the GNF authors' release,
        github.com/bldeng/GuidedDenoising, which instead takes sigma_c per
        vertex as its shortest edge; a global sigma_c as in the paper did as
        well on the published noisy block).
    observe
        ``observe(k, vertices)`` after pass k; True stops there (:data:`~.registry.OBSERVE`).

    Returns
    -------
    (V, 3) float64
    """
    v = np.array(vertices, dtype=np.float64, copy=True)
    scale = mean_edge_length(v, faces)
    if scale <= 0:
        return v
    adjacency = vertex_adjacency(faces, len(v))
    spatial = sigma_c * scale
    for step in range(1, iterations + 1):
        normals = vertex_normals(v, faces)
        neighbourhood = grow_within_radius(v, adjacency, 2.0 * spatial)
        v = v + normals * bilateral_offsets(v, normals, neighbourhood, spatial, SIGMA_S_FLOOR * scale)[:, None]
        if observe is not None and observe(step, v):
            break
    return v
