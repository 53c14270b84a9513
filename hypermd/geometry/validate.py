"""Checks of mesh arrays, with errors that name the source and the problem.

What is an error and what is a documented behaviour:

* error (``MeshError``): no faces, vertices not ``(V, 3)`` / faces not
  ``(F, 3)``, NaN or Inf coordinates, coordinates beyond +-1e150
  (:data:`COORDINATE_LIMIT`: squared lengths would overflow), face indices out of range, a face that
  repeats a vertex index.
* documented behaviour (see :func:`mesh_report`): zero-area faces (their
  normal falls back to the mean vertex normal, see ``face_normals``), duplicate
  faces, non-manifold edges (every face on an edge is a neighbour of the
  others), isolated vertices (never moved by vertex updating), open boundaries
  (boundary vertices are updated by eq. 5 over the faces they have), several
  components (handled independently by every operation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import MeshError


#: Largest accepted coordinate magnitude: squares of lengths (edge lengths, diagonals) stay finite in float64.
COORDINATE_LIMIT = 1e150


def check_mesh(vertices: np.ndarray, faces: np.ndarray, source: object = "<array>") -> None:
    """Raise :class:`MeshError` if the arrays cannot describe a triangle mesh.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    source
        File name or label used in the error message.
    """
    vertices = np.asarray(vertices)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise MeshError(source, f"vertices must have shape (V, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(source, f"faces must have shape (F, 3), got {faces.shape}")
    if len(faces) == 0:
        raise MeshError(source, "mesh has no faces")
    if not np.issubdtype(faces.dtype, np.integer):
        raise MeshError(source, f"faces must hold integers, got {faces.dtype}")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise MeshError(source, f"{int(bad.sum())} vertices have NaN or Inf coordinates (first: vertex {int(np.flatnonzero(bad)[0])})")
    huge = (np.abs(vertices) > COORDINATE_LIMIT).any(axis=1)
    if huge.any():
        first = int(np.flatnonzero(huge)[0])
        raise MeshError(
            source,
            f"{int(huge.sum())} vertices have coordinates beyond +-{COORDINATE_LIMIT:g} (first: vertex {first}, "
            f"{np.abs(vertices[first]).max():g}); squared lengths would overflow float64, rescale the mesh",
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(source, f"face indices must lie in [0, {len(vertices) - 1}], found [{faces.min()}, {faces.max()}]")
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    if repeated.any():
        raise MeshError(source, f"{int(repeated.sum())} faces repeat a vertex index (first: face {int(np.flatnonzero(repeated)[0])})")


@dataclass(frozen=True)
class MeshReport:
    """Counts of the tolerated irregularities of a mesh (see module docstring)."""

    zero_area_faces: int
    duplicate_faces: int
    non_manifold_edges: int
    boundary_edges: int
    isolated_vertices: int
    components: int

    def warnings(self) -> list[str]:
        """One human-readable line per irregularity that is present."""
        names = {
            "zero_area_faces": "zero-area faces (normal taken from the vertex normals)",
            "duplicate_faces": "duplicate faces",
            "non_manifold_edges": "non-manifold edges",
            "isolated_vertices": "isolated vertices (left in place)",
        }
        return [f"{getattr(self, k)} {v}" for k, v in names.items() if getattr(self, k)]


def mesh_report(vertices: np.ndarray, faces: np.ndarray, area_eps: float = 1e-14) -> MeshReport:
    """Count zero-area and duplicate faces, non-manifold and boundary edges, isolated vertices, components.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
    area_eps
        Faces with area below ``area_eps * bbox_diagonal**2`` count as zero-area.
    """
    import scipy.sparse as sp

    from .measures import face_areas
    from .topology import edge_faces

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    diag2 = float(np.sum((v.max(0) - v.min(0)) ** 2)) or 1.0
    zero = int((face_areas(v, f) < area_eps * diag2).sum())
    dup = len(f) - len(np.unique(np.sort(f, axis=1), axis=0))
    _, edge_of_corner, counts = edge_faces(f)
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    n = len(v)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    ncomp, labels = sp.csgraph.connected_components(graph, directed=False)
    components = len(np.unique(labels[used]))
    return MeshReport(
        zero_area_faces=zero,
        duplicate_faces=int(dup),
        non_manifold_edges=int((counts > 2).sum()),
        boundary_edges=int((counts == 1).sum()),
        isolated_vertices=int((~used).sum()),
        components=int(components),
    )
