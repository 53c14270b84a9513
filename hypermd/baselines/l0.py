"""L0: mesh denoising via L0 minimization (He, Schaefer, ACM TOG 32(4), 2013), edge-based operator.

Minimizes, over vertex positions p (p* the noisy input),

    |p - p*|^2 + alpha |R p|^2 + beta |D p - delta|^2 + lambda |delta|_0

by alternating, while beta grows from beta_0 to beta_max by a factor mu_beta
(and alpha shrinks by mu_alpha):

* delta step: delta_e = (D p)_e where |(D p)_e|^2 >= lambda / beta, else 0;
* p step: (I + alpha R^T R + beta D^T D) p = p* + beta D^T delta, one sparse LU
  factorization (SuperLU in symmetric mode) shared by the three coordinates.

Per interior edge e = (p1, p3) with opposite vertices p2 (triangle 123) and p4
(triangle 134), D(e) is the area-based edge operator: with h_k the component of
p_k - p1 orthogonal to the edge, D(e) = (S_134 h_2 + S_123 h_4) / (S_123 + S_134),
which vanishes exactly when the two triangles are coplanar (their heights
over the shared base are then opposite, in the ratio of their areas). Its four
coefficients depend on the current geometry, so D is rebuilt every iteration.
R(e) = p1 - p2 + p3 - p4 regularizes the early iterations. Boundary and
non-manifold edges (not exactly two faces) and degenerate edge quads carry no
term.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from hypermd.geometry import edge_faces, face_areas, face_normals, mean_edge_length, normal_angles

from .registry import register_baseline

#: SuperLU settings for a symmetric positive definite system: a minimum-degree
#: ordering of A + A^T and no pivoting, about 1.6x faster than the default
#: COLAMD here (8.8k vertices: 0.13 s against 0.21 s a factorization).
SPD_LU = {"permc_spec": "MMD_AT_PLUS_A", "diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}


def edge_quads(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The four vertices and two faces around every edge with exactly two faces.

    Returns
    -------
    quads : (E2, 4) int64
        Columns p1, p2, p3, p4: edge ends p1, p3; p2 opposite in the first
        face, p4 opposite in the second.
    quad_faces : (E2, 2) int64
        The faces (p1, p2, p3) and (p1, p3, p4), as indices into ``faces``.
    """
    f = np.asarray(faces, dtype=np.int64)
    _, corner_edge, counts = edge_faces(f)
    flat = corner_edge.ravel()
    keep = np.flatnonzero(counts[flat] == 2)
    corners = keep[np.argsort(flat[keep], kind="stable")].reshape(-1, 2)
    face, k = corners // 3, corners % 3
    p1, p3 = f[face[:, 0], k[:, 0]], f[face[:, 0], (k[:, 0] + 1) % 3]
    p2, p4 = f[face[:, 0], (k[:, 0] + 2) % 3], f[face[:, 1], (k[:, 1] + 2) % 3]
    return np.stack([p1, p2, p3, p4], axis=1), face


def edge_operator(
    vertices: np.ndarray, quads: np.ndarray, quad_faces: np.ndarray, areas: np.ndarray, eps: float
) -> sp.csr_matrix:
    """The area-based edge operator D on the current geometry, (E2, V) CSR with 4 entries a row.

    Rows whose edge is shorter than ``sqrt(eps)`` or whose two faces have
    total area below ``eps`` are zero.
    """
    p1, p2, p3, p4 = (vertices[quads[:, k]] for k in range(4))
    axis = p3 - p1
    length2 = np.einsum("ij,ij->i", axis, axis)
    s123, s134 = areas[quad_faces[:, 0]], areas[quad_faces[:, 1]]
    total = s123 + s134
    ok = (length2 > eps) & (total > eps)
    t2 = np.einsum("ij,ij->i", p2 - p1, axis) / np.where(ok, length2, 1.0)
    t4 = np.einsum("ij,ij->i", p4 - p1, axis) / np.where(ok, length2, 1.0)
    w = np.where(ok, 1.0 / np.where(ok, total, 1.0), 0.0)
    coef = np.stack([-(s134 * (1 - t2) + s123 * (1 - t4)) * w, s134 * w, -(s134 * t2 + s123 * t4) * w, s123 * w], axis=1)
    rows = np.repeat(np.arange(len(quads)), 4)
    return sp.csr_matrix((coef.ravel(), (rows, quads.ravel())), shape=(len(quads), len(vertices)))


def mean_dihedral_angle(vertices: np.ndarray, faces: np.ndarray, quad_faces: np.ndarray) -> float:
    """Mean unsigned dihedral angle (radians, 0 for coplanar faces) over the edges with two faces."""
    if len(quad_faces) == 0:
        return 0.0
    n = face_normals(vertices, faces)
    return float(np.radians(normal_angles(n[quad_faces[:, 0]], n[quad_faces[:, 1]])).mean())


@register_baseline("l0", grid={"lambda_scale": (0.05, 0.1, 0.2, 0.4, 0.8, 1.6)}, bounds={"lambda_scale": (0.005, 12.8)})
def l0_minimization(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    lambda_scale: float = 0.2,
    alpha_scale: float = 0.1,
    beta0: float = 1e-3,
    beta_max: float = 1e3,
    mu_beta: float = np.sqrt(2.0),
    mu_alpha: float = 0.5,
) -> np.ndarray:
    """Mesh denoising via L0 minimization.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    lambda_scale
        lambda = lambda_scale * l^2 * gamma, with l the mean edge length and
        gamma the mean *unsigned* dihedral angle (radians) of the input mesh:
        a signed mean lets concave and convex edges cancel. 0.2, the value of
        the re-implementation in the GNF authors' release
        (github.com/bldeng/GuidedDenoising), which the lead's reference build
        confirmed; the paper tunes lambda per mesh.
    alpha_scale
        Initial alpha = alpha_scale * gamma (0.1, as in the paper and that
        release), multiplied by ``mu_alpha`` (0.5) every iteration.
    beta0, beta_max, mu_beta
        beta runs from 1e-3 to 1e3 by factors of sqrt(2) (the paper's values):
        40 iterations, each one sparse factorization of a (V, V) matrix, so
        L0 is by far the slowest baseline.

    Returns
    -------
    (V, 3) float64
    """
    target = np.array(vertices, dtype=np.float64, copy=True)
    quads, quad_faces = edge_quads(faces)
    scale2 = mean_edge_length(target, faces) ** 2
    if len(quads) == 0 or scale2 <= 0:
        return target
    gamma = mean_dihedral_angle(target, faces, quad_faces)
    lam, alpha, beta = lambda_scale * scale2 * gamma, alpha_scale * gamma, beta0
    signs = np.tile([1.0, -1.0, 1.0, -1.0], len(quads))
    reg = sp.csr_matrix((signs, (np.repeat(np.arange(len(quads)), 4), quads.ravel())), shape=(len(quads), len(target)))
    reg_normal = (reg.T @ reg).tocsc()
    identity = sp.identity(len(target), format="csc")
    # Quads with an edge under 1e-6 l or an area under 1e-12 l^2 (slivers) would
    # give unbounded coefficients; they carry no term.
    eps = 1e-12 * scale2
    p = target.copy()
    while beta < beta_max:
        d = edge_operator(p, quads, quad_faces, face_areas(p, faces), eps)
        dp = d @ p
        delta = np.where((np.einsum("ij,ij->i", dp, dp) >= lam / beta)[:, None], dp, 0.0)
        system = (identity + alpha * reg_normal + beta * (d.T @ d)).tocsc()
        p = spla.splu(system, **SPD_LU).solve(target + beta * (d.T @ delta))
        beta *= mu_beta
        alpha *= mu_alpha
    return p
