"""The patch cache's format: what a cache holds (:data:`FIELDS`), what decides it (:class:`CacheSettings`,
:func:`cache_key`) and how it is read (:class:`PatchArrays`, memory-mapped).

A cache directory ``<root>/patches-<key>`` holds one ``.npy`` file per field
and ``meta.json``. Storage per patch with N = 32 nodes: features float16
(N, 16), neighbours uint8 (N, 3), and a few scalars, 1,150 bytes in all
(:func:`bytes_per_patch`). :mod:`hypermd.data.cache` builds caches.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import frame, patches
from .sources import NoiseProtocol


#: Bump when the meaning of stored arrays changes (2: noisy copies seeded by ``noise_seed``).
CACHE_FORMAT = 2
#: name -> (dtype, trailing shape given N)
FIELDS = {
    "features": (np.float16, lambda n: (n, patches.NODE_FEATURES)),
    "neighbors": (np.uint8, lambda n: (n, 3)),
    "size": (np.uint8, lambda n: ()),
    "target": (np.float32, lambda n: (3,)),
    "alpha": (np.float32, lambda n: (2,)),
    "category": (np.uint8, lambda n: ()),
    "mesh": (np.uint16, lambda n: ()),
    "copy": (np.uint16, lambda n: ()),
    "facet": (np.int32, lambda n: ()),
}


def bytes_per_patch(nodes: int = patches.PATCH_NODES) -> int:
    """Bytes one patch takes on disk."""
    return sum(np.dtype(d).itemsize * int(np.prod(shape(nodes), dtype=np.int64)) for d, shape in FIELDS.values())


@dataclass(frozen=True)
class CacheSettings:
    """Everything besides the source that decides what a cache holds.

    Attributes
    ----------
    noise
        Synthetic noise for meshes without paired noisy copies.
    nodes, ring
        Patch size N and ring radius r of :class:`~hypermd.data.patches.PatchTopology`.
    faces_per_mesh
        Cap on the patches stored per noisy mesh (category-stratified,
        :func:`~hypermd.data.sampling.stratified_subset`); ``None`` keeps all.
    seed
        Seed of the capped subsets.
    """

    noise: NoiseProtocol
    nodes: int = patches.PATCH_NODES
    ring: int = patches.PATCH_RING
    faces_per_mesh: int | None = None
    seed: int = 0

    def describe(self) -> dict:
        return {
            "format": CACHE_FORMAT,
            "noise": self.noise.describe(),
            "nodes": self.nodes,
            "ring": self.ring,
            "faces_per_mesh": self.faces_per_mesh,
            "seed": self.seed,
            "extractor": {
                "quantum": patches.DISTANCE_QUANTUM,
                "tie": frame.FRAME_TIE,
                "decay": frame.FRAME_DECAY,
            },
        }


def cache_key(source: object, settings: CacheSettings) -> str:
    """Hex SHA-256 of the settings and the source fingerprint."""
    text = json.dumps({"source": source.fingerprint(), "settings": settings.describe()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class PatchArrays:
    """A loaded cache: memory-mapped arrays (``fields[name]``, first axis P) and metadata."""

    path: Path
    fields: dict[str, np.ndarray]
    meta: dict

    def __len__(self) -> int:
        return len(self.fields["category"])

    @property
    def nbytes(self) -> int:
        """Bytes on disk of the cache files."""
        return sum(p.stat().st_size for p in self.path.iterdir())

    @classmethod
    def open(cls, path: str | os.PathLike) -> PatchArrays:
        path = Path(path)
        meta = json.loads((path / "meta.json").read_text())
        fields = {name: np.load(path / f"{name}.npy", mmap_mode="r") for name in FIELDS}
        return cls(path, fields, meta)
