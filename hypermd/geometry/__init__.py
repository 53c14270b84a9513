"""Pure array geometry: NumPy arrays in and out, never imports Lightning.

torch serves only as a CPU kernel inside (batched small matrix products).

Conventions: vertices ``(V, 3) float64``, faces ``(F, 3) int64``, angles in
degrees, neighbourhoods as ``scipy.sparse.csr_matrix`` rows.
"""

from .agent import (
    FacetAngles,
    alpha_g,
    alpha_n,
    categories,
    facet_angles,
    filtered_agent,
    mean_filter_normals,
)
from .errors import MeshError
from .io import SUPPORTED_SUFFIXES, load_mesh, save_mesh
from .measures import (
    bbox_diagonal,
    face_areas,
    face_centroids,
    face_normals,
    mean_edge_length,
    normal_angles,
    normalize_rows,
    unique_edges,
    vertex_normals,
)
from .noise import add_gaussian_noise, add_impulsive_noise, estimate_noise, noise_levels
from .normalize import Normalization, fit_normalization, normalize_scale
from .topology import (
    edge_faces,
    face_edge_adjacency,
    facet_rings,
    padded_rows,
    sparsity_pattern,
    vertex_adjacency_faces,
    vertex_face_incidence,
)
from .update import VertexUpdater, update_vertices
from .validate import MeshReport, check_mesh, mesh_report

__all__ = [name for name in dir() if not name.startswith("_")]
