"""The one facet pipeline: connectivity built once, then angles and patches of any geometry.

Training (the patch cache, :mod:`hypermd.data.cache`) and denoising
(:mod:`hypermd.inference`) both turn a mesh into network inputs the same way:

1. the mesh is scale-normalized (bounding-box diagonal 1, centred;
   :func:`hypermd.geometry.normalize_scale`) by the caller;
2. everything that depends on the faces alone is built once in a
   :class:`FacetContext`: the patch topology (rings, neighbour slots), the
   vertex-sharing 2-rings and edge adjacency of the filtered agent, and the
   vertex updater;
3. for each geometry (a noisy copy, or the current mesh of an outer
   iteration) :meth:`FacetContext.angles` gives alpha^n, alpha^g and the
   Table 1 category of every facet, and :meth:`FacetContext.patches` yields
   the patches of the chosen facets in bounded chunks.

:class:`PatchSettings` (N nodes, ring r) is stored with every checkpoint and
exported model, so a net always meets patches of the size it was trained on.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import torch

from ..geometry import FacetAngles, VertexUpdater, face_edge_adjacency, facet_angles, facet_rings, vertex_adjacency_faces
from .patches import PATCH_NODES, PATCH_RING, PatchBatch, PatchTopology, iter_patches


@dataclass(frozen=True)
class PatchSettings:
    """Patch size N and ring radius r (:class:`~hypermd.data.patches.PatchTopology`).

    The defaults are the project's one source for both: the data configs
    (``conf/data/common.yaml``) repeat them, and a test keeps the two equal.
    """

    nodes: int = PATCH_NODES
    ring: int = PATCH_RING

    def asdict(self) -> dict[str, int]:
        return {"nodes": int(self.nodes), "ring": int(self.ring)}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> PatchSettings:
        """Settings from a dict that may hold them (``denoise`` defaults, hyperparameters); defaults where absent."""
        values = values or {}
        return cls(int(values.get("nodes", PATCH_NODES)), int(values.get("ring", PATCH_RING)))


def alpha_tensor(angles: FacetAngles) -> torch.Tensor:
    """(F, 2) float32: alpha^n and alpha^g of every facet, degrees, as the hypernetwork takes them."""
    return torch.from_numpy(np.stack([angles.alpha_n, angles.alpha_g], axis=1).astype(np.float32))


class FacetContext:
    """The faces-only part of the facet pipeline, built once per connectivity.

    Parameters
    ----------
    faces : (F, 3) int
    n_vertices
        V.
    patch
        Patch settings of the net.

    Attributes
    ----------
    topology : PatchTopology
    updater : VertexUpdater
        Eq. 5 vertex updating on these faces (shared with the agent).
    """

    def __init__(self, faces: np.ndarray, n_vertices: int, patch: PatchSettings | None = None) -> None:
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.n_vertices = int(n_vertices)
        self.patch = patch or PatchSettings()
        self.topology = PatchTopology(self.faces, self.n_vertices, nodes=self.patch.nodes, ring=self.patch.ring)
        self.updater = VertexUpdater(self.faces, self.n_vertices)
        self._agent_connectivity: dict[str, Any] | None = None
        self._vertex_rings: sp.csr_matrix | None = None

    @property
    def vertex_rings(self) -> sp.csr_matrix:
        """The facets sharing a vertex with each facet, itself included: (F, F) float64 CSR, built on first use.

        The network's facet gate reads it, and so does the guided refinement: pass it as
        :class:`~hypermd.baselines.guided_normal.GuidedFiltering`'s ``patches`` (the same matrix it would build).
        """
        if self._vertex_rings is None:
            self._vertex_rings = sp.csr_matrix(vertex_adjacency_faces(self.faces, self.n_vertices), dtype=np.float64)
        return self._vertex_rings

    def angles(self, vertices: np.ndarray) -> FacetAngles:
        """alpha^n, alpha^g and category of every facet of the geometry ``vertices`` (section 3.2)."""
        if self._agent_connectivity is None:  # built on first use: GCN-Denoiser never needs it
            self._agent_connectivity = {
                "rings2": self._rings2(),
                "adjacency": face_edge_adjacency(self.faces),
                "updater": self.updater,
            }
        return facet_angles(vertices, self.faces, **self._agent_connectivity)

    def _rings2(self) -> sp.csr_matrix:
        """The vertex-sharing 2-rings of alpha^g: the patch topology's own rows when its ring is 2 (built once)."""
        if self.patch.ring != 2:
            return facet_rings(self.faces, self.n_vertices, 2)
        t = self.topology
        marks = np.ones(len(t.indices), dtype=np.int8)
        return sp.csr_matrix((marks, t.indices, t.indptr), shape=(len(self.faces), len(self.faces)))

    def patches(self, vertices: np.ndarray, facets: np.ndarray | None = None) -> Iterator[PatchBatch]:
        """Patches of ``facets`` (default all) on ``vertices``, chunk by chunk (:func:`~hypermd.data.patches.iter_patches`)."""
        return iter_patches(self.topology, vertices, facets)


__all__ = ["FacetContext", "PatchSettings", "alpha_tensor"]
