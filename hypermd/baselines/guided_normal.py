"""GNF: guided mesh normal filtering (Zhang, Deng, Zhang, Liu, Computer Graphics Forum 34(7), 2015), local scheme.

Guidance (section 4 of the paper). Every face j defines a patch P_j, the faces
sharing a vertex with j (j included). Its consistency is

    H(P) = D(P) * R(P),
    D(P) = max_{a, b in P} |n_a - n_b|,
    R(P) = max_{e in E_P} phi(e) / (eps + sum_{e in E_P} phi(e)),

where E_P are the mesh edges with both faces in P, phi(e) = |n_a - n_b| for the
two faces of e, and eps = 1e-9 (a patch without such an edge has R = 0). The
guidance normal of face i is the normalized area-weighted mean normal of the
most consistent patch (smallest H) among the patches that contain i; since
patches are symmetric (i in P_j iff j in P_i) these are P_j for j in P_i. A tie
goes to the smallest face index j.

Filtering: one joint bilateral step (:func:`~.bilateral_normal.joint_bilateral_normals`)
with that guidance over a geometric neighbourhood (faces whose centroid lies
within radius r of c_i, grown through vertex-sharing faces of the input mesh),
then eq. 5 vertex updating; the whole is iterated with the guidance recomputed
from the current mesh each time.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from hypermd.geometry import (
    VertexUpdater,
    edge_faces,
    face_areas,
    face_centroids,
    face_edge_adjacency,
    face_normals,
    normalize_rows,
    vertex_adjacency_faces,
)

from .bilateral_normal import first_order_joint_bilateral_normals, joint_bilateral_normals
from .neighbourhood import grow_within_radius, mean_adjacent_centroid_distance, rows_of
from .registry import Observer, register_baseline

#: The epsilon of R(P), as in the paper.
CONSISTENCY_EPS = 1e-9


def interior_face_pairs(faces: np.ndarray) -> np.ndarray:
    """(E2, 2) int64: the two faces of every edge that has exactly two faces (lower index first)."""
    _, corner_edge, counts = edge_faces(faces)
    flat = corner_edge.ravel()
    keep = np.flatnonzero(counts[flat] == 2)
    keep = keep[np.argsort(flat[keep], kind="stable")]
    return (keep // 3).reshape(-1, 2)


def inner_edge_indicator(patches: sp.csr_matrix, pairs: np.ndarray) -> sp.csr_matrix:
    """(F, E2) CSR: entry (j, e) is 1 where both faces of pair e lie in patch j."""
    n_faces, n_pairs = patches.shape[0], len(pairs)
    cols = np.arange(n_pairs)
    first = sp.csr_matrix((np.ones(n_pairs), (pairs[:, 0], cols)), shape=(n_faces, n_pairs))
    second = sp.csr_matrix((np.ones(n_pairs), (pairs[:, 1], cols)), shape=(n_faces, n_pairs))
    both = sp.csr_matrix((patches @ first).multiply(patches @ second))
    both.sort_indices()
    return both


def _row_max(values: np.ndarray, indptr: np.ndarray) -> np.ndarray:
    """Largest value of each CSR row (0 for an empty row); values are >= 0."""
    out = np.zeros(len(indptr) - 1)
    full = np.diff(indptr) > 0
    out[full] = np.maximum.reduceat(values, indptr[:-1][full])
    return out


def max_pairwise_distance(normals: np.ndarray, patches: sp.csr_matrix, chunk: int = 4096) -> np.ndarray:
    """D(P): the largest |n_a - n_b| over pairs of each row of ``patches``, (F,) float64.

    Rows are bucketed by length and padded with their first member (a repeated
    normal never raises the maximum), so each block is one batched Gram product.
    """
    indptr, indices = patches.indptr, patches.indices
    length = np.diff(indptr)
    smallest_dot = np.ones(len(length))
    order = np.argsort(length, kind="stable")
    order = order[length[order] > 0]
    for start in range(0, len(order), chunk):
        rows = order[start : start + chunk]
        pos = np.minimum(np.arange(int(length[rows].max()))[None, :], length[rows, None] - 1)
        g = normals[indices[indptr[rows, None] + pos]]
        smallest_dot[rows] = np.matmul(g, g.transpose(0, 2, 1)).min(axis=(1, 2))
    return np.sqrt(np.maximum(2.0 - 2.0 * smallest_dot, 0.0))


def guidance_normals(
    normals: np.ndarray, areas: np.ndarray, patches: sp.csr_matrix, inner: sp.csr_matrix, pairs: np.ndarray
) -> np.ndarray:
    """Guidance normals g of every face (module docstring).

    Parameters
    ----------
    normals : (F, 3) float
    areas : (F,) float
    patches : (F, F) CSR
        Vertex-sharing 1-ring of every face, itself included (symmetric).
    inner : (F, E2) CSR
        :func:`inner_edge_indicator` of ``patches`` and ``pairs``.
    pairs : (E2, 2) int
        :func:`interior_face_pairs`.

    Returns
    -------
    (F, 3) float64 unit normals.
    """
    jump = np.linalg.norm(normals[pairs[:, 0]] - normals[pairs[:, 1]], axis=1)
    largest = _row_max(jump[inner.indices], inner.indptr)
    consistency = max_pairwise_distance(normals, patches) * largest / (inner @ jump + CONSISTENCY_EPS)
    weighted = sp.csr_matrix((areas[patches.indices], patches.indices, patches.indptr), shape=patches.shape)
    patch_normals = normalize_rows(weighted @ normals, fallback=normals)
    # For face i, the first j in row i (ascending) whose patch attains the row's smallest H.
    rows, h = rows_of(patches), consistency[patches.indices]
    best = np.minimum.reduceat(h, patches.indptr[:-1])
    position = np.where(h == best[rows], np.arange(len(h)), len(h))
    chosen = patches.indices[np.minimum.reduceat(position, patches.indptr[:-1])]
    return patch_normals[chosen]


@register_baseline(
    "gnf",
    grid={"sigma_r": (0.25, 0.35, 0.5), "iterations": (10, 20, 40, 60)},
    bounds={"sigma_r": (0.05, 1.5), "iterations": (1, 2000)},
    steps="iterations",
)
def guided_normal_filtering(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    radius: float = 2.0,
    sigma_s: float = 1.0,
    sigma_r: float = 0.35,
    iterations: int = 20,
    vertex_iterations: int = 10,
    observe: Observer | None = None,
) -> np.ndarray:
    """Guided mesh normal filtering (local scheme), with the defaults of the authors' release.

    Source of the defaults: github.com/bldeng/GuidedDenoising (the code of
    Zhang et al.); the paper tunes sigma_r and the iteration counts per mesh.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    radius
        Radius r of the filtering neighbourhood, in units of the mean distance
        between edge-adjacent face centroids of the input mesh (2.0).
    sigma_s
        Spatial sigma, in units of the mean adjacent-centroid distance of the
        current mesh (1.0).
    sigma_r
        Range sigma on guidance differences |g_i - g_j|; the paper tunes it in
        [0.2, 0.6], 0.35 is the default of its code.
    iterations
        Outer iterations, each one guidance + filtering step then
        ``vertex_iterations`` eq. 5 steps (20 and 10 in the authors' code).
    observe
        ``observe(k, vertices)`` after iteration k; True stops there
        (:data:`~.registry.OBSERVE`: an oracle scores every count from one run).

    Returns
    -------
    (V, 3) float64
    """
    v = np.array(vertices, dtype=np.float64, copy=True)
    patches = sp.csr_matrix(vertex_adjacency_faces(faces, len(v)), dtype=np.float64)
    pairs = interior_face_pairs(faces)
    inner = inner_edge_indicator(patches, pairs)

    def consistent_patches(n: np.ndarray, v: np.ndarray) -> np.ndarray:
        return guidance_normals(n, face_areas(v, faces), patches, inner, pairs)

    filtering = GuidedFiltering(faces, len(v), radius=radius, sigma_s=sigma_s, patches=patches)
    return filtering(v, consistent_patches, sigma_r, iterations, vertex_iterations, callback=observe)


Guidance = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``guidance(normals (F, 3), vertices (V, 3)) -> (F, 3)`` unit guidance normals of the current mesh."""


class GuidedFiltering:
    """The outer loop of guided normal filtering, for any guidance (one implementation).

    Each of ``iterations`` steps: the current face normals n, the guidance g
    of the current mesh, one :func:`~.bilateral_normal.joint_bilateral_normals`
    step of n with range weights on |g_i - g_j|, then ``vertex_iterations``
    steps of eq. 5. GNF recomputes g from its most consistent patches every
    step; the learned models' refinement (:mod:`hypermd.inference`) passes the
    network's predicted normals as a fixed g, as GCN-Denoiser does.

    Parameters
    ----------
    faces : (F, 3) int
    n_vertices
        V.
    radius
        Neighbourhood radius in mean adjacent-centroid distances of the mesh
        the first call starts from (grown through vertex-sharing faces,
        :func:`~.neighbourhood.grow_within_radius`); the neighbourhood is
        built on that first call and reused.
    sigma_s
        Spatial sigma in mean adjacent-centroid distances of the current mesh.
    patches : (F, F) CSR, optional
        Vertex-sharing 1-rings, if already built.
    updater : VertexUpdater, optional
        Eq. 5 on these faces, if already built (the denoiser's facet pipeline has one).
    """

    def __init__(
        self,
        faces: np.ndarray,
        n_vertices: int,
        radius: float = 2.0,
        sigma_s: float = 1.0,
        patches: sp.csr_matrix | None = None,
        updater: VertexUpdater | None = None,
    ) -> None:
        self.faces = np.asarray(faces, dtype=np.int64)
        self.radius = float(radius)
        self.sigma_s = float(sigma_s)
        self.edge_adjacency = face_edge_adjacency(self.faces)
        self.patches = patches if patches is not None else sp.csr_matrix(vertex_adjacency_faces(self.faces, n_vertices), dtype=np.float64)
        self.updater = updater if updater is not None else VertexUpdater(self.faces, n_vertices)
        self.neighbourhood: sp.csr_matrix | None = None

    def __call__(
        self,
        vertices: np.ndarray,
        guidance: Guidance,
        sigma_r: float,
        iterations: int,
        vertex_iterations: int,
        strength: np.ndarray | None = None,
        callback: Callable[[int, np.ndarray], bool | None] | None = None,
        trend_sigma: float = 0.0,
    ) -> np.ndarray:
        """Filtered vertices (V, 3) float64 after ``iterations`` guided steps.

        ``strength`` (F,) in [0, 1], optional: each filtered normal becomes
        ``normalize(s f + (1 - s) n)`` of the filtered f and the current n
        before the vertices follow (0 keeps a facet's normal; None, the
        default, is the plain filter). ``callback(step, vertices)`` follows
        every step (1-based; the array is not reused by later steps, so it
        may be kept); a callback that returns True stops the filter after that step. ``trend_sigma`` > 0 compares each guidance normal with
        the guidance's local linear trend instead of with the facet's own
        (:func:`~.bilateral_normal.first_order_joint_bilateral_normals`, that
        width for the trend fit); 0, the default, is the plain range kernel.
        """
        if trend_sigma < 0:
            raise ValueError(f"trend_sigma must be >= 0 (0: the plain range kernel), got {trend_sigma!r}")
        v = np.array(vertices, dtype=np.float64, copy=True)
        if self.neighbourhood is None:
            reach = self.radius * mean_adjacent_centroid_distance(v, self.faces, self.edge_adjacency)
            self.neighbourhood = grow_within_radius(face_centroids(v, self.faces), self.patches, reach)
        for step in range(1, iterations + 1):
            n = face_normals(v, self.faces)
            c, a = face_centroids(v, self.faces), face_areas(v, self.faces)
            spatial = self.sigma_s * mean_adjacent_centroid_distance(v, self.faces, self.edge_adjacency)
            if trend_sigma > 0:
                filtered = first_order_joint_bilateral_normals(n, guidance(n, v), c, a, self.neighbourhood, spatial, sigma_r, trend_sigma)
            else:
                filtered = joint_bilateral_normals(n, guidance(n, v), c, a, self.neighbourhood, spatial, sigma_r)
            if strength is not None:
                filtered = normalize_rows(strength[:, None] * filtered + (1.0 - strength[:, None]) * n, fallback=filtered)
            v = self.updater(v, filtered, vertex_iterations)
            if callback is not None and callback(step, v):
                break
        return v
