"""Stages 2 and 3 train heads on frozen M_FE features, computed once per patch.

M_FE is frozen after stage 1, so running it again for every epoch of every
candidate (what made the paper's stage 2 cost 32 hours) is wasted work: each
training and validation patch goes through M_FE once, in eval mode, and the
pooled ``(D,)`` features are kept in memory with the patch's target, angles and
category. A feature batch is a dict with ``"h"`` (B, D) plus the contract's
``"target"``, ``"alpha"`` and ``"category"``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import lightning as L
import numpy as np
import torch
from torch import Tensor
from torch.utils.data import DataLoader, Dataset
from tqdm.auto import tqdm

from ..data.sampling import PatchBatchSampler, ResumePosition

FEATURE_KEYS = ("h", "target", "alpha", "category")


class FeatureDataset(Dataset):
    """In-memory feature rows: ``dataset[i]`` is a dict of the :data:`FEATURE_KEYS`."""

    def __init__(self, tensors: Mapping[str, Tensor]) -> None:
        self.tensors = {k: tensors[k] for k in FEATURE_KEYS}
        lengths = {len(t) for t in self.tensors.values()}
        if len(lengths) != 1:
            raise ValueError(f"feature tensors differ in length: { {k: len(t) for k, t in self.tensors.items()} }")

    def __len__(self) -> int:
        return len(self.tensors["h"])

    def __getitem__(self, index: int) -> dict[str, Tensor]:
        return {k: t[index] for k, t in self.tensors.items()}

    def __getitems__(self, indices: list[int]) -> dict[str, Tensor]:
        """A whole batch by one index per tensor (the DataLoader's batched fetch)."""
        index = torch.as_tensor(indices)
        return {k: t[index] for k, t in self.tensors.items()}


def _as_batch(batch: dict[str, Tensor]) -> dict[str, Tensor]:
    """Collate for :meth:`FeatureDataset.__getitems__`, which already returns a batch."""
    return batch


class patch_batches:  # noqa: N801  (a function before; an iterable with a length now, so progress bars get a total)
    """Contract batches of (a random subset of at most ``max_patches`` of) a ``PatchDataset``, in index order.

    ``dataset[int_array]`` reads a whole batch at once (memory-mapped cache).
    Iterable more than once; ``len()`` is the number of batches.
    """

    def __init__(self, dataset: Any, batch_size: int = 1024, max_patches: int | None = None, seed: int = 0) -> None:
        index = np.arange(len(dataset))
        if max_patches is not None and len(index) > max_patches:
            index = np.sort(np.random.default_rng(seed).choice(len(index), size=max_patches, replace=False))
        self.dataset, self.index, self.batch_size = dataset, index, batch_size

    def __len__(self) -> int:
        return -(-len(self.index) // self.batch_size)

    @property
    def patches(self) -> int:
        """Patches over all batches (what :func:`extract_features` preallocates for)."""
        return len(self.index)

    def __iter__(self) -> Iterator[Mapping[str, Tensor]]:
        for start in range(0, len(self.index), self.batch_size):
            yield self.dataset[self.index[start : start + self.batch_size]]


@torch.inference_mode()
def extract_features(net: torch.nn.Module, loader: Iterable[Mapping[str, Tensor]], description: str = "M_FE features") -> FeatureDataset:
    """Run ``net.extract`` once over every patch batch of ``loader`` (in order).

    Parameters
    ----------
    net
        A registered model; it runs in eval mode and its mode is restored after.
    loader
        Contract patch batches that say how many patches they hold in all (``loader.patches``):
        :func:`patch_batches` of ``PatchDataModule.train_dataset``, for instance.

    Raises
    ------
    TypeError
        A loader without ``patches``.
    ValueError
        A loader that yields more or fewer patches than it announced.

    Notes
    -----
    The rows are written into tensors allocated once, at the first batch. Collecting per-batch pieces and
    concatenating them (what this did before) needs twice the features' memory at the end and, worse, leaves
    the allocator's heap fragmented: the small pieces kept alive between each batch's freed activations pin it,
    so glibc returned none of it. Measured with the ``mid`` preset over 100k patches (100 MB of features), the
    process's anonymous memory grew by 836 MB with the pieces (90 MB after ``malloc_trim``) and by 164 MB
    preallocated; a fit over the 1.28M training patches of the zoo's data held 8.2 GB of anonymous memory
    in stage 3 with the pieces, for 1.3 GB of features.
    """
    total = getattr(loader, "patches", None)
    if total is None:
        raise TypeError(f"extract_features needs batches that announce their patch count (.patches), e.g. patch_batches; got {type(loader).__name__}")
    was_training = net.training
    net.eval()
    out: dict[str, Tensor] = {}
    filled = 0
    device = next(net.parameters()).device
    for batch in tqdm(loader, desc=description, leave=False, total=len(loader)):
        h = net.extract(batch["features"].to(device).float(), batch["neighbors"].to(device).long(), batch["mask"].to(device))
        rows = {"h": h.float().cpu(), **{key: batch[key] for key in FEATURE_KEYS[1:]}}
        if not out:
            out = {key: torch.empty((total, *value.shape[1:]), dtype=value.dtype) for key, value in rows.items()}
        n = len(rows["h"])
        if filled + n > total:
            raise ValueError(f"the loader yielded more than the {total} patches it announced")
        for key, value in rows.items():
            out[key][filled : filled + n] = value
        filled += n
    net.train(was_training)
    if filled != total:
        raise ValueError(f"the loader yielded {filled} patches, not the {total} it announced")
    return FeatureDataset(out)


class FeatureDataModule(L.LightningDataModule):
    """Train/val loaders over cached features.

    Each training epoch is a permutation drawn from ``(seed, epoch)`` alone
    (:class:`~hypermd.data.sampling.PatchBatchSampler` without balancing; the last incomplete batch is
    dropped unless it is the only one), not from a generator carried from epoch to epoch, so a stage resumed
    in a later session, inside an epoch or at its end, trains on the batches the uninterrupted run would
    (:meth:`resume_at`).
    """

    def __init__(self, train: FeatureDataset, val: FeatureDataset, batch_size: int = 1024, seed: int = 0) -> None:
        super().__init__()
        self.train_set, self.val_set = train, val
        self.batch_size = batch_size
        self.seed = seed
        self.position = ResumePosition()

    def train_dataloader(self) -> DataLoader:
        sampler = PatchBatchSampler(self.train_set.tensors["category"].numpy(), self.batch_size, "none", seed=self.seed)
        return DataLoader(self.train_set, batch_size=None, sampler=self.position.positioned(sampler), collate_fn=_as_batch)

    def resume_at(self, epoch: int, batch: int) -> None:
        """Continue the training loader at ``batch`` of ``epoch`` (as ``PatchDataModule.resume_at``)."""
        self.position.resume_at(epoch, batch)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(self.val_set, batch_size=4 * self.batch_size, shuffle=False, collate_fn=_as_batch)
