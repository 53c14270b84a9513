"""The one LightningDataModule of all three training stages.

``prepare_data`` builds (or finds) the patch cache; ``setup`` memory-maps it,
splits it by mesh into training and validation sets and, when ``category`` is
given, keeps only the patches of that Table 1 category (stage 2 does not need
it: it trains all 12 candidates at once on cached features). Batches are the
patch contract's dicts (:mod:`hypermd.data.patches`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader

from ..geometry import MeshError, normalize_scale
from ..geometry.agent import N_CATEGORIES
from . import patches
from .cache import CacheSettings, PatchArrays, build_cache
from .fresh import FreshNoise
from .sampling import BALANCE_MODES, PatchBatchSampler, ResumePosition
from .sources import MeshSource, NoiseProtocol, holdable


class PatchDataset:
    """Patches of one split, read from the memory-mapped cache.

    ``dataset[i]`` gives one patch (unbatched contract dict), ``dataset[idx]``
    with an integer array gives a batch dict; positions are in ``[0, len)``.

    Attributes
    ----------
    index : (P,) int64
        Rows of the cache arrays, ascending.
    categories : (P,) int64
        Category of every patch, 1..12.
    alpha : (P, 2) float32
        alpha^n and alpha^g of every patch, degrees.
    meshes : list of str
        Names of the meshes of this split.
    """

    def __init__(self, arrays: PatchArrays, index: np.ndarray, meshes: Sequence[str]) -> None:
        self.path = arrays.path
        self.index = np.asarray(index, dtype=np.int64)
        self.categories = np.asarray(arrays.fields["category"][self.index], dtype=np.int64)
        self.alpha = np.asarray(arrays.fields["alpha"][self.index], dtype=np.float32)
        self.meshes = list(meshes)
        self.nodes = int(arrays.fields["features"].shape[1])
        self._fields: dict[str, np.ndarray] | None = arrays.fields

    def __getstate__(self) -> dict:
        # Memory maps are reopened in each DataLoader worker, not pickled.
        return {**self.__dict__, "_fields": None}

    def _arrays(self) -> dict[str, np.ndarray]:
        if self._fields is None:
            self._fields = PatchArrays.open(self.path).fields
        return self._fields

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, position: int | np.ndarray) -> dict[str, torch.Tensor]:
        single = np.ndim(position) == 0
        rows = self.index[np.atleast_1d(np.asarray(position, dtype=np.int64))]
        f = self._arrays()
        size = torch.from_numpy(np.asarray(f["size"][rows], dtype=np.int64))
        batch = {
            "features": torch.from_numpy(np.asarray(f["features"][rows], dtype=np.float32)),
            "neighbors": torch.from_numpy(np.asarray(f["neighbors"][rows], dtype=np.int64)),
            "mask": torch.arange(self.nodes)[None, :] < size[:, None],
            "target": torch.from_numpy(np.asarray(f["target"][rows], dtype=np.float32)),
            "alpha": torch.from_numpy(np.asarray(f["alpha"][rows], dtype=np.float32)),
            "category": torch.from_numpy(np.asarray(f["category"][rows], dtype=np.int64)),
        }
        return {k: v[0] for k, v in batch.items()} if single else batch


def split_meshes(n_meshes: int, val_fraction: float, seed: int) -> np.ndarray:
    """Validation mesh indices (sorted): ``round(val_fraction * n)``, at least 1 when asked, never all."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must lie in [0, 1), got {val_fraction}")
    n_val = int(round(val_fraction * n_meshes))
    if val_fraction > 0:
        n_val = max(n_val, 1)
    n_val = min(n_val, n_meshes - 1)
    return np.sort(np.random.default_rng(seed).permutation(n_meshes)[:n_val])


def validation_positions(source: MeshSource, indices: Sequence[int], val_fraction: float, seed: int) -> list[int]:
    """Which of the usable meshes ``indices`` (source indices, in order) the split holds out: positions into
    ``indices``, sorted. :func:`split_meshes` draws among the meshes the source lets go
    (:func:`~hypermd.data.sources.holdable`), so train-only meshes appended to a source leave its split unchanged."""
    candidates = [k for k, index in enumerate(indices) if holdable(source, int(index))]
    return [candidates[k] for k in split_meshes(len(candidates), val_fraction, seed)]


def held_out_meshes(source: MeshSource, val_fraction: float, seed: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The clean meshes a data split holds out for validation, ``(name, vertices, faces)``, without building a cache.

    The same split as :meth:`PatchDataModule.setup`: the meshes the cache
    builder can use (those that load and normalize), split by
    :func:`split_meshes`. Schedule tuning (:mod:`hypermd.tune`) runs on these.
    """
    usable, indices = [], []
    for index in range(len(source)):
        if not holdable(source, index):
            continue  # never held out, so not loaded (the split counts only the holdable meshes)
        try:
            sample = source.load(index)
            normalize_scale(sample.vertices, source=source.describe(index))
        except MeshError:
            continue
        usable.append((sample.name, sample.vertices, sample.faces))
        indices.append(index)
    return [usable[k] for k in validation_positions(source, indices, val_fraction, seed)]


class PatchDataModule(L.LightningDataModule):
    """Facet patches of a mesh source, for every training stage.

    Parameters
    ----------
    source
        Mesh source (:mod:`hypermd.data.sources`).
    noise
        Synthetic noise for meshes without noisy partners; the paper's protocol by default.
    cache_dir
        Root of the patch caches.
    faces_per_mesh
        Cap on patches stored per noisy mesh (category-stratified); ``None`` keeps all.
    nodes, ring
        Patch size N and ring radius r.
    category
        ``None`` for all patches, or 1..12 to keep only that category.
    batch_size
        Patches per batch.
    val_fraction
        Share of the meshes (not patches) held out for validation.
    balance
        ``"none"`` or ``"category"`` (uniform over the categories present).
    samples_per_epoch
        Training patches drawn per epoch; default all training patches.
    val_max_patches
        Cap on the validation patches: a fixed seeded random subset of them,
        the same every epoch (validating on all of them every epoch can cost
        more than the epoch when many noise levels are held out); ``None`` keeps all.
    num_workers
        DataLoader worker processes.
    build_workers
        Processes over meshes when building the cache.
    seed
        Seed of the split, the cache's capped subsets and the sampling.
    progress
        Show a progress bar while building.
    fresh
        ``data.fresh`` (:class:`~hypermd.data.fresh.FreshNoise`): with ``patches_per_mesh`` set, stage 1
        trains on new noisy copies every epoch (:class:`~hypermd.data.fresh.FreshNoiseData`, wrapped by
        ``fit``); the cache still gives the validation patches and the later stages' features.

    Attributes
    ----------
    train_sources : list of int
        After ``setup``: the source indices of the training split's meshes.
    """

    def __init__(
        self,
        source: object,
        noise: NoiseProtocol | None = None,
        cache_dir: str | os.PathLike = "~/.cache/hypermd",
        faces_per_mesh: int | None = None,
        nodes: int = patches.PATCH_NODES,
        ring: int = patches.PATCH_RING,
        category: int | None = None,
        batch_size: int = 256,
        val_fraction: float = 0.2,
        balance: str = "category",
        samples_per_epoch: int | None = None,
        val_max_patches: int | None = None,
        num_workers: int = 0,
        build_workers: int = 2,
        seed: int = 0,
        progress: bool = True,
        fresh: Mapping[str, Any] | FreshNoise | None = None,
    ) -> None:
        super().__init__()
        if category is not None and not 1 <= category <= N_CATEGORIES:
            raise ValueError(f"category must be None or in 1..{N_CATEGORIES}, got {category}")
        if balance not in BALANCE_MODES:
            raise ValueError(f"balance must be one of {BALANCE_MODES}, got {balance!r}")
        self.source = source
        self.settings = CacheSettings(
            noise=noise if noise is not None else NoiseProtocol(),
            nodes=nodes,
            ring=ring,
            faces_per_mesh=faces_per_mesh,
            seed=seed,
        )
        self.cache_dir = Path(os.path.expanduser(str(cache_dir)))
        self.category = category
        self.batch_size = int(batch_size)
        self.val_fraction = float(val_fraction)
        self.balance = balance
        self.samples_per_epoch = samples_per_epoch
        if val_max_patches is not None and val_max_patches < 1:
            raise ValueError(f"val_max_patches must be None or >= 1, got {val_max_patches}")
        self.val_max_patches = val_max_patches
        self.num_workers = int(num_workers)
        self.build_workers = int(build_workers)
        self.seed = int(seed)
        self.progress = progress
        self.fresh = FreshNoise.from_mapping(fresh)
        self.train_sources: list[int] = []
        self.arrays: PatchArrays | None = None
        self.train_dataset: PatchDataset | None = None
        self.val_dataset: PatchDataset | None = None
        self.position = ResumePosition()  # where a resumed stage's training loader starts (resume_at)

    def prepare_data(self) -> tuple[Path, bool]:
        """Build the cache if it is missing; returns its path and whether it was reused."""
        return build_cache(self.source, self.settings, self.cache_dir, self.build_workers, self.progress)

    def setup(self, stage: str | None = None) -> None:
        if self.arrays is not None:
            return
        path, _ = self.prepare_data()
        self.arrays = PatchArrays.open(path)
        meshes = self.arrays.meta["meshes"]
        val = set(validation_positions(self.source, [m["index"] for m in meshes], self.val_fraction, self.seed))
        mesh_of_patch = np.asarray(self.arrays.fields["mesh"])
        cache_index = np.array([m["index"] for m in meshes])
        keep = np.ones(len(mesh_of_patch), dtype=bool)
        if self.category is not None:
            keep &= np.asarray(self.arrays.fields["category"]) == self.category
        is_val = np.isin(mesh_of_patch, cache_index[sorted(val)])
        names = [m["name"] for m in meshes]
        self.train_sources = [int(m["index"]) for k, m in enumerate(meshes) if k not in val]
        self.train_dataset = PatchDataset(
            self.arrays, np.flatnonzero(keep & ~is_val), [n for k, n in enumerate(names) if k not in val]
        )
        val_rows = np.flatnonzero(keep & is_val)
        if self.val_max_patches is not None and len(val_rows) > self.val_max_patches:
            rng = np.random.default_rng([self.seed, len(val_rows)])
            val_rows = np.sort(rng.choice(val_rows, self.val_max_patches, replace=False))
        self.val_dataset = PatchDataset(self.arrays, val_rows, [names[k] for k in sorted(val)])
        if len(self.train_dataset) == 0:
            what = "" if self.category is None else f" of category {self.category}"
            raise ValueError(f"no training patches{what} in the cache {path}")

    def train_dataloader(self) -> DataLoader:
        sampler = PatchBatchSampler(
            self.train_dataset.categories, self.batch_size, self.balance, self.samples_per_epoch, self.seed
        )
        return self._loader(self.train_dataset, self.position.positioned(sampler))

    def resume_at(self, epoch: int, batch: int) -> None:
        """A stage resumed from a checkpoint saved after ``batch`` batches of ``epoch``: the training loader
        continues there (:class:`~hypermd.data.sampling.ResumePosition`)."""
        self.position.resume_at(epoch, batch)

    def held_out_meshes(self) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """The validation split's clean meshes (:func:`held_out_meshes`)."""
        return held_out_meshes(self.source, self.val_fraction, self.seed)

    def val_dataloader(self) -> DataLoader:
        """Every validation patch once, in dataset order (the last batch may be short)."""
        n = len(self.val_dataset)
        batches = [np.arange(s, min(s + self.batch_size, n)) for s in range(0, n, self.batch_size)]
        return self._loader(self.val_dataset, batches)

    def _loader(self, dataset: PatchDataset, batches: object) -> DataLoader:
        # The sampler yields whole index arrays; dataset[array] builds the batch in one read.
        return DataLoader(
            dataset,
            batch_size=None,
            sampler=batches,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
        )
