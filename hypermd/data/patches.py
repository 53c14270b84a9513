"""The one facet patch extractor, shared by training and denoising (one job, just over 300 lines).

A patch of facet i holds the ``N = PATCH_NODES`` facets of its vertex-sharing
``r``-ring (``PATCH_RING``) whose centroids lie nearest to the centroid of
facet i, in order of distance, the centre first; smaller rings are zero-padded
(masked). The defaults, N = 32 from the 2-ring, are what every zoo model was
trained with: on the 14 shared training meshes the 2-ring has a median of
37-41 facets, so almost every patch is full, and a 32-node patch runs about
2.5x faster on a CPU than GCN-Denoiser's 64 (which would need the 3-ring,
median 74-86). ``nodes=64, ring=3`` gives GCN-Denoiser's size.

Distances are compared after rounding the squared distance to ``2**-20`` of
the patch's largest candidate distance, ties going to the lower facet index:
regular meshes have many equidistant facets, and this rule makes the choice
independent of rounding, hence invariant under rotation, translation and
scale.

Node features (``NODE_FEATURES = 16``) in the canonical frame of
:mod:`hypermd.data.frame`: centroid (3), unit normal (3), the three vertices
minus the centroid (9, face order), area (1). Positions are divided by the
patch scale s, the largest distance of a kept facet's centroid from the
centre centroid (so centroids fill the unit ball, vertices reach slightly
beyond it), areas by s^2. A patch of one facet uses the distance of its
farthest vertex instead, and a patch collapsed to a point s = 1 (all its
positions are 0): s is never 0 and features are never NaN.

Neighbours: slot k of a node holds the node of its k-th edge-adjacent facet
(by facet index, at most 3) when that facet is in the patch, else the node
itself; padded nodes point to themselves.

Everything connectivity-dependent is precomputed once in :class:`PatchTopology`;
:func:`iter_patches` then only gathers, sorts and rotates, in chunks of
bounded memory, so it can run on every denoising iteration.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from ..geometry import face_areas, face_edge_adjacency, face_normals, facet_rings, padded_rows
from .frame import patch_frames, tie_direction

PATCH_NODES = 32
NODE_FEATURES = 16
PATCH_RING = 2
#: Squared distances are rounded to this fraction of the patch's largest one.
DISTANCE_QUANTUM = 2.0**-20
#: Candidates (facets x ring width) handled per chunk; bounds the chunk's memory.
CHUNK_ENTRIES = 1 << 19


class PatchTopology:
    """Everything about patches that depends on the faces only.

    Parameters
    ----------
    faces : (F, 3) int
    n_vertices
        V.
    nodes
        N, facets per patch.
    ring
        r of the vertex-sharing ring the nodes are chosen from.

    Attributes
    ----------
    indptr : (F + 1,) int64, indices : (nnz,) int32
        CSR rows of the r-rings, ascending facet index within each row.
    neighbor_slots : (nnz, 3) int16 (int32 for rings over 32k facets)
        For each ring entry, the positions within the same row of its edge
        neighbours (the first 3 by facet index); -1 where there is none or it
        lies outside the ring. A patch's ``neighbors`` slot k is the node of the
        k-th of them, or the node itself when that facet was not kept.
    """

    def __init__(self, faces: np.ndarray, n_vertices: int, nodes: int = PATCH_NODES, ring: int = PATCH_RING) -> None:
        if not 1 <= nodes <= 255:
            raise ValueError(f"patch nodes must lie in [1, 255] (stored as uint8), got {nodes}")
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.n_vertices = int(n_vertices)
        self.nodes = int(nodes)
        self.ring = int(ring)
        rings = facet_rings(self.faces, self.n_vertices, self.ring)
        self.indptr = rings.indptr.astype(np.int64)
        self.indices = rings.indices.astype(np.int32)  # half the memory of int64 on 1M faces
        self.lengths = np.diff(self.indptr)
        adjacent, _ = padded_rows(face_edge_adjacency(self.faces), 3)
        self.neighbor_slots = self._neighbor_slots(adjacent)

    def _neighbor_slots(self, adjacent: np.ndarray) -> np.ndarray:
        n_faces = len(self.faces)
        dtype = np.int16 if self.lengths.max(initial=0) < np.iinfo(np.int16).max else np.int32
        slots = np.empty((len(self.indices), 3), dtype=dtype)
        step = 1024  # rows per block: the block's keys stay in cache
        for r0 in range(0, n_faces, step):
            r1 = min(r0 + step, n_faces)
            a, b = self.indptr[r0], self.indptr[r1]
            local = np.repeat(np.arange(r1 - r0, dtype=np.int64), self.lengths[r0:r1])
            # Rows hold ascending indices, so (row, index) keys are sorted:
            # one searchsorted finds each edge neighbour within its row.
            keys = local * n_faces + self.indices[a:b].astype(np.int64)
            nbr = adjacent[self.indices[a:b]]
            query = local[:, None] * n_faces + nbr
            pos = np.minimum(np.searchsorted(keys, query), len(keys) - 1)
            found = (keys[pos] == query) & (nbr >= 0)
            slots[a:b] = np.where(found, pos - (self.indptr[r0:r1] - a)[local, None], -1)
        return slots


@dataclass(frozen=True)
class PatchBatch:
    """Patches of a set of facets, as the patch contract's tensors.

    Attributes
    ----------
    facets : (B,) int64
        Centre facet of each patch (mesh face index).
    features : (B, N, C) float32
    neighbors : (B, N, 3) int64
    mask : (B, N) bool
    rotation : (B, 3, 3) float64
        R of each patch frame: ``x_patch = R @ (x - c) / s``.
    """

    facets: torch.Tensor
    features: torch.Tensor
    neighbors: torch.Tensor
    mask: torch.Tensor
    rotation: torch.Tensor

    def to_patch(self, vectors: np.ndarray | torch.Tensor) -> torch.Tensor:
        """World vectors of the centre facets into the patch frames: (B, 3) -> (B, 3) float32."""
        v = torch.as_tensor(vectors, dtype=torch.float64)
        return torch.einsum("bij,bj->bi", self.rotation, v).float()

    def to_world(self, vectors: torch.Tensor, rows: slice = slice(None)) -> torch.Tensor:
        """Patch-frame vectors (predictions) of the patches ``rows`` back to world: (b, 3) -> (b, 3), by R^T."""
        return torch.einsum("bji,bj->bi", self.rotation[rows].to(vectors.dtype), vectors)


#: The node features' leading columns that are 3-vectors in the patch frame: centroid, normal and the three corners.
VECTOR_FEATURES = 15


def spin_about_normal(angle: float) -> torch.Tensor:
    """The rotation by ``angle`` (radians) about the patch frame's +z, the dominant normal: (3, 3) float64."""
    c, s = float(np.cos(angle)), float(np.sin(angle))
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)


def spin_features(features: torch.Tensor, angle: float) -> torch.Tensor:
    """Node features (B, N, 16) of the same patches in their frame turned by ``angle`` about +z.

    The features of the frame ``Rz(angle) R`` instead of ``R``: every vector
    column (the first :data:`VECTOR_FEATURES`) is rotated, the area is kept, padded nodes
    stay zero. Equal (to float32 rounding) to extracting the patches with that
    frame, without extracting them again. The frame's +x is where the patch
    is least determined (on flat patches it is the tie-break direction of
    :mod:`hypermd.data.frame`), so a turn about +z is the one view change that
    keeps the patch in the distribution the network was trained on.
    """
    spin = spin_about_normal(angle).to(features.dtype)
    out = features.clone()
    b, n, _ = features.shape
    vectors = features[:, :, :VECTOR_FEATURES].reshape(b, n, VECTOR_FEATURES // 3, 3)
    out[:, :, :VECTOR_FEATURES] = (vectors @ spin.T).reshape(b, n, VECTOR_FEATURES)
    return out


def _chunks(lengths: np.ndarray, facets: np.ndarray, nodes: int) -> Iterator[np.ndarray]:
    """Facets grouped by ring length (little padding), each group within CHUNK_ENTRIES."""
    order = facets[np.argsort(lengths[facets], kind="stable")]
    width = np.maximum(lengths[order], nodes)
    start = 0
    while start < len(order):
        # Widths ascend: the second guess uses the widest row of the first one.
        guess = min(len(order), start + max(1, CHUNK_ENTRIES // int(width[start])))
        stop = start + max(1, CHUNK_ENTRIES // int(width[guess - 1]))
        yield order[start:stop]
        start = stop


def iter_patches(
    topology: PatchTopology, vertices: np.ndarray, facets: np.ndarray | None = None
) -> Iterator[PatchBatch]:
    """Patches of ``facets`` on the geometry ``vertices``, chunk by chunk.

    Chunks come in order of ring length, not of ``facets``; each says which
    facets it holds. Memory per chunk is bounded by ``CHUNK_ENTRIES``.

    Parameters
    ----------
    topology
        Built from the faces of the mesh.
    vertices : (V, 3) float
    facets : (P,) int, optional
        Centre facets; all facets when omitted.

    Yields
    ------
    PatchBatch
    """
    v = np.asarray(vertices, dtype=np.float64)
    faces = topology.faces
    tri = v[faces]  # (F, 3, 3)
    centroid = tri.mean(axis=1)
    # Per-facet attributes that need no centre-relative subtraction can be
    # float32; centroids stay float64 so that offsets on a far-translated mesh
    # and the distance ranking keep full precision. The attribute rows are six
    # 3-vectors (a slot for the centroid offset, the normal, three corners
    # minus the centroid, the area padded with zeros) so one batched product
    # rotates a whole gathered patch in place.
    attributes = np.zeros((len(faces), 18), dtype=np.float32)
    attributes[:, 3:6] = face_normals(v, faces)
    attributes[:, 6:15] = (tri - centroid[:, None]).reshape(-1, 9)
    attributes[:, 15] = face_areas(v, faces)
    mesh = _MeshTensors(
        centroid=torch.from_numpy(centroid),
        attributes=torch.from_numpy(attributes),
        indices=torch.from_numpy(topology.indices),
        neighbor_slots=torch.from_numpy(topology.neighbor_slots),
    )
    chosen = np.arange(len(faces)) if facets is None else np.asarray(facets, dtype=np.int64)
    with torch.inference_mode():
        for rows in _chunks(topology.lengths, chosen, topology.nodes):
            yield _extract_chunk(topology, mesh, rows)


@dataclass(frozen=True)
class _MeshTensors:
    centroid: torch.Tensor  # (F, 3) float64
    attributes: torch.Tensor  # (F, 18) float32: offset slot, normal, corners minus centroid, area, 0, 0
    indices: torch.Tensor  # (nnz,) int32 ring members
    neighbor_slots: torch.Tensor  # (nnz, 3) int16 or int32


def _gather(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table[index]`` for any index shape (``index_select`` is the fast CPU gather)."""
    return table.index_select(0, index.reshape(-1)).view(*index.shape, *table.shape[1:])


def _extract_chunk(topology: PatchTopology, mesh: _MeshTensors, rows_np: np.ndarray) -> PatchBatch:
    n = topology.nodes
    rows = torch.from_numpy(rows_np)
    length = torch.from_numpy(topology.lengths[rows_np])
    width = max(int(length.max()), n)
    b = len(rows)
    pos = torch.arange(width)
    outside = pos[None, :] >= length[:, None]  # (b, W) padding of short rings
    entry = torch.from_numpy(topology.indptr[rows_np])[:, None] + torch.minimum(pos[None, :], length[:, None] - 1)
    cand = _gather(mesh.indices, entry).long()  # (b, W)

    # Rank candidates by rounded squared distance, then by facet index (ring order).
    diff = _gather(mesh.centroid, cand).sub_(_gather(mesh.centroid, rows)[:, None])  # (b, W, 3) float64
    # (einsum, not square().sum(-1): torch reduces a trailing axis of 3 slowly on CPU)
    d2 = torch.einsum("bwi,bwi->bw", diff, diff).masked_fill_(outside, 0.0)
    d2_max = d2.amax(dim=1, keepdim=True).clamp_min_(torch.finfo(d2.dtype).tiny)
    key = torch.round(d2 / (d2_max * DISTANCE_QUANTUM)).mul_(width).add_(pos)  # exact in float64
    key.masked_fill_(cand == rows[:, None], -1.0).masked_fill_(outside, float("inf"))
    # Keys are unique; NumPy's SIMD sort is several times faster than torch.topk here.
    slot = torch.from_numpy(np.argsort(key.numpy(), axis=1)[:, :n])  # (b, N)
    mask = slot < length[:, None]
    kept = torch.where(mask, cand.gather(1, slot), rows[:, None])

    # Node position of each kept ring slot, then the edge neighbours' positions.
    node_of_slot = torch.full((b, width), -1, dtype=torch.int64)
    node_of_slot.scatter_(1, slot, torch.arange(n).expand(b, n))
    nbr_slot = _gather(mesh.neighbor_slots, entry.gather(1, slot)).long()  # (b, N, 3)
    nbr = node_of_slot.gather(1, nbr_slot.clamp_min(0).view(b, -1)).view(b, n, 3)
    own = torch.arange(n).view(1, n, 1)
    neighbors = torch.where((nbr_slot >= 0) & (nbr >= 0) & mask[:, :, None], nbr, own)

    # Padded nodes repeat the centre; they get zero vote weight and are zeroed at the end.
    offsets = diff.gather(1, slot[:, :, None].expand(b, n, 3))  # (b, N, 3) float64
    attrs = _gather(mesh.attributes, kept)  # (b, N, 18) float32
    attrs[:, :, 0:3] = offsets
    centre_reach = attrs[:, 0, 6:15].view(b, 3, 3).norm(dim=-1).amax(dim=1).double()
    scale = d2.gather(1, slot).amax(dim=1).sqrt()
    scale = torch.where(scale > 0, scale, torch.where(centre_reach > 0, centre_reach, 1.0))
    rotation = patch_frames(
        offsets / scale[:, None, None],
        attrs[:, :, 3:6].double(),
        attrs[:, :, 15].double(),
        mask,
        tie_direction(attrs[:, 0, 6:12].view(b, 2, 3).double()),
    )
    # Rotate centroid, normal and the three corners of every node in one product.
    rotated = torch.bmm(attrs.view(b, 6 * n, 3), rotation.float().transpose(1, 2)).view(b, n, 18)
    rotated[:, :, 15] = attrs[:, :, 15]
    inv = (1.0 / scale).float()
    factor = torch.ones(b, 1, NODE_FEATURES)
    factor[:, 0, 0:3] = inv[:, None]
    factor[:, 0, 6:15] = inv[:, None]
    factor[:, 0, 15] = inv**2
    features = (rotated[:, :, :NODE_FEATURES] * factor).mul_(mask[:, :, None])
    return PatchBatch(facets=rows, features=features, neighbors=neighbors, mask=mask, rotation=rotation)


def extract_patches(topology: PatchTopology, vertices: np.ndarray, facets: np.ndarray | None = None) -> PatchBatch:
    """All patches of ``facets`` (default: every facet) in one batch, in the order given.

    Convenient for small meshes; large ones should use :func:`iter_patches`
    (the full batch costs ``P * N * 4 * (C + 3)`` bytes).
    """
    parts = list(iter_patches(topology, vertices, facets))
    wanted = torch.arange(len(topology.faces)) if facets is None else torch.as_tensor(facets, dtype=torch.int64)
    if not parts:
        empty = torch.empty(0, dtype=torch.int64)
        n = topology.nodes
        return PatchBatch(
            empty,
            torch.zeros(0, n, NODE_FEATURES),
            torch.zeros(0, n, 3, dtype=torch.int64),
            torch.zeros(0, n, dtype=torch.bool),
            torch.zeros(0, 3, 3, dtype=torch.float64),
        )
    got = torch.cat([p.facets for p in parts])
    # Positions of the requested facets among the produced ones (duplicates allowed).
    order = torch.argsort(got, stable=True)
    where = order[torch.searchsorted(got[order], wanted)]
    return PatchBatch(
        facets=wanted,
        features=torch.cat([p.features for p in parts])[where],
        neighbors=torch.cat([p.neighbors for p in parts])[where],
        mask=torch.cat([p.mask for p in parts])[where],
        rotation=torch.cat([p.rotation for p in parts])[where],
    )
