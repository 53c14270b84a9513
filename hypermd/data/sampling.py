"""Facet sampling: category-stratified subsets and per-epoch (balanced) batches.

Flat facets of weak noise (category 1) dominate every mesh, so both the cap on
stored patches per noisy mesh and the training batches can spread their
samples evenly over the 12 Table 1 categories.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..geometry.agent import N_CATEGORIES

BALANCE_MODES = ("none", "category")


def stratified_subset(category: np.ndarray, cap: int | None, rng: np.random.Generator) -> np.ndarray:
    """At most ``cap`` facets, spread as evenly as possible over the categories.

    Each category gets ``min(count, q)`` facets for the largest quota ``q``
    that fits; the remainder goes, one each, to random categories that still
    have facets. Facets within a category are drawn without replacement.

    Parameters
    ----------
    category : (F,) int
        Category of each facet, 1..12.
    cap
        Largest subset size; ``None`` (or ``cap >= F``) keeps every facet.
    rng
        Source of randomness (the choice is reproducible from its seed).

    Returns
    -------
    (P,) int64
        Ascending facet indices, ``P = min(cap, F)``.
    """
    category = np.asarray(category)
    n = len(category)
    if cap is None or cap >= n:
        return np.arange(n, dtype=np.int64)
    counts = np.bincount(category, minlength=N_CATEGORIES + 1)
    present = np.flatnonzero(counts)
    sizes = counts[present]
    # Largest q with sum(min(sizes, q)) <= cap, by scanning the sorted sizes.
    srt = np.sort(sizes)
    below = np.concatenate([[0], np.cumsum(srt)])  # facets held by categories smaller than q
    quota = 0
    for k, s in enumerate(srt):
        room = (cap - below[k]) // (len(srt) - k)
        if room < s:
            quota = room
            break
    else:
        quota = srt[-1]
    take = np.minimum(sizes, quota)
    spare = cap - int(take.sum())
    open_ = np.flatnonzero(sizes > take)
    take[rng.choice(open_, size=min(spare, len(open_)), replace=False)] += 1
    chosen = [
        rng.choice(np.flatnonzero(category == c), size=int(t), replace=False) for c, t in zip(present, take) if t > 0
    ]
    return np.sort(np.concatenate(chosen)).astype(np.int64)


class PatchBatchSampler:
    """Batches of dataset positions for one epoch (a ``torch`` sampler yielding index arrays).

    Parameters
    ----------
    categories : (P,) int
        Category of every patch of the dataset.
    batch_size
        Patches per batch; the last, incomplete batch is dropped unless it is
        the only one.
    balance
        ``"none"``: a random permutation (with repeats when ``samples`` exceeds
        P); ``"category"``: each sample draws a category uniformly among those
        present, then a patch of it uniformly.
    samples
        Patches per epoch; default P.
    seed
        The epoch's draw depends on ``(seed, epoch)`` only (Lightning calls
        :meth:`set_epoch`), so runs are reproducible and workers agree.

    Notes
    -----
    A run resumed inside an epoch (:meth:`start_at`) draws that epoch's order again and yields it from the
    first batch not yet trained on, so the resumed run sees exactly the batches the uninterrupted one would.
    Lightning alone cannot: it restores its loops' counters but iterates a plain sampler from the start,
    training again on the batches before the checkpoint and never on as many after it.
    """

    def __init__(
        self, categories: np.ndarray, batch_size: int, balance: str = "none", samples: int | None = None, seed: int = 0
    ) -> None:
        if balance not in BALANCE_MODES:
            raise ValueError(f"balance must be one of {BALANCE_MODES}, got {balance!r}")
        self.categories = np.asarray(categories)
        if len(self.categories) == 0:
            raise ValueError("cannot sample from an empty patch set")
        self.batch_size = int(batch_size)
        self.balance = balance
        self.samples = len(self.categories) if samples is None else int(samples)
        self.seed = int(seed)
        self.epoch = 0
        self._start: tuple[int, int] | None = None  # (epoch, batch) of a resumed epoch's first iteration
        present = np.unique(self.categories)
        self._members = [np.flatnonzero(self.categories == c) for c in present]

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def start_at(self, epoch: int, batch: int) -> None:
        """Resume inside ``epoch``: its next iteration starts at ``batch`` (those before it were trained on).

        Also sets the epoch, so a loader whose workers draw indices before Lightning's ``set_epoch`` (the
        iterator is made when the trainer counts its steps) draws this epoch's order, not epoch 0's. Only
        the first iteration of that epoch is shortened; ``len()`` stays the whole epoch's, as Lightning's
        restored batch counter expects.
        """
        epoch, batch = int(epoch), int(batch)
        if epoch < 0 or not 0 <= batch <= len(self):
            raise ValueError(f"cannot start epoch {epoch} at batch {batch}: an epoch here has {len(self)} batches")
        if batch == len(self):  # saved at the epoch's last batch: the next epoch starts whole
            epoch, batch = epoch + 1, 0
        self.epoch = epoch
        self._start = (epoch, batch) if batch else None

    def draw(self) -> np.ndarray:
        """The epoch's ``samples`` dataset positions, (samples,) int64."""
        rng = np.random.default_rng([self.seed, self.epoch])
        if self.balance == "none":
            reps = -(-self.samples // len(self.categories))
            return np.concatenate([rng.permutation(len(self.categories)) for _ in range(reps)])[: self.samples]
        group = rng.integers(len(self._members), size=self.samples)
        sizes = np.array([len(m) for m in self._members])
        offset = (rng.random(self.samples) * sizes[group]).astype(np.int64)
        flat = np.concatenate(self._members)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        return flat[starts[group] + offset]

    def __len__(self) -> int:
        full = self.samples // self.batch_size
        return full if full > 0 else 1

    def __iter__(self) -> Iterator[np.ndarray]:
        order = self.draw()
        first = 0
        if self._start is not None and self._start[0] == self.epoch:
            first = self._start[1]
        self._start = None
        for k in range(first, len(self)):
            # Sorted positions read the memory-mapped arrays front to back.
            yield np.sort(order[k * self.batch_size : (k + 1) * self.batch_size])


class ResumePosition:
    """Where a resumed stage's training loaders start, for the data modules that make them.

    The stage's module calls :meth:`resume_at` as its checkpoint loads (``StageModule.on_load_checkpoint``);
    each loader's sampler goes through :meth:`positioned` as it is made. Lightning restores the module before
    it makes a loader (single-device strategies), but a sampler made earlier is positioned too.
    """

    def __init__(self) -> None:
        self.at: tuple[int, int] | None = None  # (epoch, batch)
        self._made: list[tuple[PatchBatchSampler, int | None]] = []

    def resume_at(self, epoch: int, batch: int) -> None:
        self.at = (int(epoch), int(batch))
        for sampler, for_epoch in self._made:
            self._apply(sampler, for_epoch)

    def positioned(self, sampler: PatchBatchSampler, for_epoch: int | None = None) -> PatchBatchSampler:
        """``sampler`` started at the position; ``for_epoch``: a loader of that epoch only (one per epoch)."""
        self._made = [(sampler, for_epoch)]
        self._apply(sampler, for_epoch)
        return sampler

    def _apply(self, sampler: PatchBatchSampler, for_epoch: int | None) -> None:
        if self.at is not None and for_epoch in (None, self.at[0]):
            sampler.start_at(*self.at)
