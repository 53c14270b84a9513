"""BNF: bilateral normal filtering (Zheng, Fu, Au, Tai, IEEE TVCG 17(10), 2011), local scheme.

Each face normal becomes the normalized, bilaterally weighted mean of its
neighbours' normals (Zheng et al., eq. 7):

    n'_i = normalize( sum_{j in N(i)} A_j W_s(|c_i - c_j|) W_r(|g_i - g_j|) n_j ),
    W(x) = exp(-x^2 / (2 sigma^2)),

with areas A, centroids c and, for BNF, the guidance g = n itself.
:func:`joint_bilateral_normals` is that one step for any guidance; GNF calls it
with its patch guidance. The vertices then follow the normals by eq. 5
(:class:`hypermd.geometry.VertexUpdater`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from hypermd.geometry import (
    VertexUpdater,
    face_areas,
    face_centroids,
    face_edge_adjacency,
    face_normals,
    normalize_rows,
    vertex_adjacency_faces,
)

from .neighbourhood import mean_adjacent_centroid_distance, rows_of, squared_distances
from .registry import Observer, register_baseline


def joint_bilateral_normals(
    normals: np.ndarray,
    guidance: np.ndarray,
    centroids: np.ndarray,
    areas: np.ndarray,
    neighbourhood: sp.csr_matrix,
    sigma_s: float,
    sigma_r: float,
) -> np.ndarray:
    """One joint bilateral filtering step of face normals.

    Parameters
    ----------
    normals : (F, 3) float
        Normals n to filter.
    guidance : (F, 3) float
        Normals g that the range weight compares (``normals`` itself for BNF).
    centroids : (F, 3) float
    areas : (F,) float
    neighbourhood : (F, F) CSR
        Row ``i`` lists N(i).
    sigma_s
        Spatial standard deviation, in the units of ``centroids``.
    sigma_r
        Range standard deviation on |g_i - g_j| (in [0, 2]).

    Returns
    -------
    (F, 3) float64 unit normals; a face whose weights all vanish (no
    neighbours, zero areas) keeps its normal.
    """
    spatial = squared_distances(centroids, neighbourhood) / sigma_s**2
    exponent = spatial + squared_distances(guidance, neighbourhood) / sigma_r**2
    weights = np.take(areas, neighbourhood.indices) * np.exp(-0.5 * exponent)
    w = sp.csr_matrix((weights, neighbourhood.indices, neighbourhood.indptr), shape=neighbourhood.shape)
    return normalize_rows(w @ normals, fallback=normals)


def _row_sums(values: np.ndarray, indptr: np.ndarray) -> np.ndarray:
    """Sums of ``values`` (nnz, ...) over each CSR row given by ``indptr`` (an empty row sums to 0)."""
    nnz = len(values)
    summing = sp.csr_matrix((np.ones(nnz), np.arange(nnz), indptr), shape=(len(indptr) - 1, nnz))
    return (summing @ values.reshape(nnz, -1)).reshape(len(indptr) - 1, *values.shape[1:])


#: Ridge of the guidance trend fit, per unit weight, in units of sigma_s^2 (:func:`first_order_joint_bilateral_normals`).
TREND_RIDGE = 0.1


def first_order_joint_bilateral_normals(
    normals: np.ndarray,
    guidance: np.ndarray,
    centroids: np.ndarray,
    areas: np.ndarray,
    neighbourhood: sp.csr_matrix,
    sigma_s: float,
    sigma_r: float,
    sigma_trend: float,
    block: int = 8192,
) -> np.ndarray:
    """One joint bilateral step whose range weight compares the guidance with its local linear trend.

    :func:`joint_bilateral_normals` weighs neighbour j of facet i by
    ``W_r(|g_j - g_i|)``: a range kernel of order zero, which takes a smoothly
    curved surface for an edge as soon as the guidance turns by about
    ``sigma_r`` across the neighbourhood, so curved regions are barely
    filtered at the small sigma that keeps creases. Here the range distance is
    the guidance's deviation from its linear trend about i,

        r_ij = g_j - g_i - J_i (c_j - c_i),

    where ``J_i`` (3 x 3) is the weighted least-squares fit of
    ``g_j - g_i ~ J (c_j - c_i)`` over N(i), with weights
    ``A_j W_s(|c_i - c_j|) W_t(|g_j - g_i|)`` (``W_t`` of width
    ``sigma_trend`` keeps the facets across a crease out of the fit) and a
    ridge of :data:`TREND_RIDGE` sigma_s^2 per unit weight (the offsets span a
    plane; the ridge fixes the normal direction and damps a fit on few
    facets). A guidance that bends smoothly then weighs its neighbours as a
    flat one does, while a step (a crease) or detail finer than the
    neighbourhood still stands out. The filtered normal is the normalized
    ``sum_j A_j W_s W_r(|r_ij|) n_j``, as in eq. 7. With a constant guidance
    (J = 0) it is :func:`joint_bilateral_normals` exactly.

    Why it exists, and why no zoo entry uses it: on the published test pairs the default loses to BNF† on the facets
    whose clean 1-ring spans 5-20 degrees (``benchmarks/error_classes.py``, ``docs/error_classes.md``), which the
    order-zero kernel filters little at the default's sigma_r. Measured on the default's 24 held-out *training*
    cases, its own refinement with this kernel instead (``benchmarks/refine_trend.py``, ``runs/refine_trend/``;
    never the test set): the filleted CAD part gains (cad_flange 1.615 -> 1.276 degrees at sigma_trend 0.5, sigma_r
    0.2, no flat blend; cad 1.455 -> 1.365 at 0.3 / 0.1), but every organic mesh loses (dragon 16.39 -> 16.76-19.31,
    nefertiti 7.18 -> 7.24-7.79, organic_blob 1.44 -> 1.49-1.73; likely because a linear trend also absorbs detail
    at the neighbourhood's scale, which the filter then averages away). Mean 5.46-6.07 against 5.391 for the plain
    kernel, over the 8 settings tried. An option for CAD inputs with filleted or cylindrical surfaces
    (``--refine-trend-sigma``).

    Parameters
    ----------
    normals, guidance, centroids, areas, neighbourhood, sigma_s, sigma_r
        As :func:`joint_bilateral_normals`.
    sigma_trend
        Width of ``W_t`` on |g_j - g_i| for the trend fit, > 0.
    block
        Facets per block of rows (memory: about 200 bytes per neighbourhood entry of a block; the result does
        not depend on it). A step costs about 5.6x :func:`joint_bilateral_normals`' (0.81 against 0.14 s on a
        100k-face mesh, 13 neighbours per facet, one thread).

    Returns
    -------
    (F, 3) float64 unit normals; a face whose weights all vanish keeps its normal.
    """
    out = np.empty((len(normals), 3))
    for lo in range(0, len(normals), block):
        part = neighbourhood[lo : lo + block]  # the rows of a block of facets: temporaries of (entries, 3, 3) stay bounded
        rows, cols, indptr = rows_of(part) + lo, part.indices, part.indptr
        offset = centroids[cols] - centroids[rows]
        turn = guidance[cols] - guidance[rows]
        spatial = np.take(areas, cols) * np.exp(-0.5 * np.einsum("ij,ij->i", offset, offset) / sigma_s**2)
        fit = spatial * np.exp(-0.5 * np.einsum("ij,ij->i", turn, turn) / sigma_trend**2)
        gram = _row_sums(fit[:, None, None] * offset[:, :, None] * offset[:, None, :], indptr)
        gram += (TREND_RIDGE * sigma_s**2 * _row_sums(fit, indptr))[:, None, None] * np.eye(3)
        cross = _row_sums(fit[:, None, None] * turn[:, :, None] * offset[:, None, :], indptr)
        trend = np.zeros_like(gram)
        solvable = np.linalg.det(gram) > 0  # a facet with no weight (zero areas) has no trend
        trend[solvable] = cross[solvable] @ np.linalg.inv(gram[solvable])
        residual = turn - np.einsum("kij,kj->ki", trend[rows - lo], offset)
        weights = spatial * np.exp(-0.5 * np.einsum("ij,ij->i", residual, residual) / sigma_r**2)
        out[lo : lo + block] = _row_sums(weights[:, None] * normals[cols], indptr)
    return normalize_rows(out, fallback=normals)


@register_baseline(
    "bnf",
    grid={"sigma_r": (0.25, 0.35, 0.5), "outer_iterations": (5, 10, 20, 40)},
    bounds={"sigma_r": (0.05, 1.5), "outer_iterations": (1, 2000)},
    steps="outer_iterations",
)
def bilateral_normal_filtering(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    sigma_s: float = 1.0,
    sigma_r: float = 0.35,
    outer_iterations: int = 20,
    normal_iterations: int = 1,
    vertex_iterations: int = 10,
    observe: Observer | None = None,
) -> np.ndarray:
    """Bilateral normal filtering (local scheme) followed by vertex updating.

    ``outer_iterations`` times: take the face normals of the current mesh,
    filter them ``normal_iterations`` times (centroids and areas held), then
    run ``vertex_iterations`` steps of eq. 5.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    sigma_s
        Spatial sigma (Zheng et al.'s sigma_c), in units of the mean distance
        between edge-adjacent face centroids of the current mesh; 1.0, the
        paper's choice of sigma_c = that mean distance.
    sigma_r
        Range sigma on normal differences |n_i - n_j| (Zheng et al.'s sigma_s),
        tuned per mesh in the paper; 0.35 is the default of the
        re-implementation in the GNF authors' release
        (github.com/bldeng/GuidedDenoising).
    outer_iterations, normal_iterations, vertex_iterations
        The usual schedule (that release's defaults) is 1 outer iteration of
        20 normal iterations then 10 vertex updates. Our default interleaves
        instead, 20 times 1 normal iteration and 10 vertex updates: the lead's
        measurement with a reference C++ build found it clearly better (1.8
        against 2.7 degrees mean normal error on a 20k-face CAD part), and so
        do we on the published noisy block (5.7 against 7.1).
        ``outer_iterations=1, normal_iterations=20`` gives the usual one.
    observe
        ``observe(k, vertices)`` after outer iteration k; True stops there
        (:data:`~.registry.OBSERVE`: an oracle scores every count from one run).

    Notes
    -----
    N(i) is the faces sharing a vertex with face i, i itself excluded (the
    paper's vertex-based neighbourhood). Boundary vertices are updated like
    the others (that release keeps them fixed); the one eq. 5 of the project
    serves every method.

    Returns
    -------
    (V, 3) float64
    """
    v = np.array(vertices, dtype=np.float64, copy=True)
    neighbours = sp.csr_matrix(vertex_adjacency_faces(faces, len(v)) - sp.identity(len(faces), format="csr"))
    neighbours.eliminate_zeros()
    neighbours.sort_indices()
    edge_adjacency = face_edge_adjacency(faces)
    updater = VertexUpdater(faces, len(v))
    for step in range(1, outer_iterations + 1):
        n = face_normals(v, faces)
        c, a = face_centroids(v, faces), face_areas(v, faces)
        spatial = sigma_s * mean_adjacent_centroid_distance(v, faces, edge_adjacency)
        for _ in range(normal_iterations):
            n = joint_bilateral_normals(n, n, c, a, neighbours, spatial, sigma_r)
        v = updater(v, n, vertex_iterations)
        if observe is not None and observe(step, v):
            break
    return v
