"""Stage-1 training on new noise every epoch (``data.fresh.patches_per_mesh=N``).

Why: the learning curve (``docs/learning_curve.md``) found the N_D data-bound. Each further noisy copy per level
in the patch cache lowered validation by about 0.14°, at every noise level. But a cache of more copies costs a
whole rebuild (its key covers every copy) and about 1.3M patches, 1.6 GB of disk, per copy of the wide protocol.
Fresh noise removes both costs. Epoch ``e`` of stage 1 trains on patches of noisy copy number
``first_copy + e`` of every training mesh at every noise level. No cache holds these copies and no earlier epoch
saw them, so E epochs see E new noisy copies per level.

How:

* A chunk (one epoch's training patches) is built one epoch ahead, beside the training, by ``workers`` spawned
  processes over the training meshes. Each process loads a clean mesh and builds its facet pipeline
  (:class:`~hypermd.data.facets.FacetContext`) once, then reuses them every epoch. Each noisy mesh gives ``N``
  category-stratified patches, made by the cache's own per-copy code
  (:func:`~hypermd.data.cache.copy_patches`). A source's paired noisy copies (a real scan with its ground truth)
  are used as they are, with a new stratified subset each epoch.
* The chunk is written as the cache's ``.npy`` fields into ``<cache_dir>/.fresh-<pid>/epoch-<e>`` and
  memory-mapped. It is drawn from exactly as the cache is: :class:`~hypermd.data.sampling.PatchBatchSampler`,
  ``samples_per_epoch`` class-balanced draws. It is deleted when the next epoch starts, and the folder goes at
  teardown (or with the next run, when its process died).
* Validation stays on the cache's held-out patches (copies ``0..copies-1``), so its numbers compare with runs
  trained on the cache.
* The builders' CPU time is added to the stage's CPU record (the learning curve's x axis), so the data's cost
  is counted.
* Deterministic and resumable. A chunk depends only on (seed, mesh, level, copy number, N). A resumed run
  rebuilds the chunk of the epoch it resumes in.

Choices (the paper and GCN-Denoiser train on a fixed set of noisy copies; this is the project's own):

* ``first_copy`` defaults to ``noise.copies``, the first copy number the cache lacks. A run that continues
  another fresh run, and should see newer noise still, sets it past that run's last copy (its summary records
  ``first_copy`` and the epochs).
* ``patches_per_mesh`` has no default: what it costs is set by the epoch's length.
  * A chunk's cost is mostly the angles of each noisy mesh: about 0.4 CPU-s for 30k faces, whatever N is.
  * Measured with ``data=mixed noise=wide`` (24 training meshes × 13 levels = 312 noisy meshes, N = 512): 160k
    patches per chunk, in 139-153 CPU-s on this 2-core machine.
  * That is as long as one 100k-sample epoch of the ``mid`` preset on one thread (152 s). So take longer epochs:
    ``data.samples_per_epoch=200000`` with N = 1024 gives the builder about half the training's time, and half
    the epochs see as many samples.
* ``workers`` 1: one core builds while one thread trains, on a 2-core machine (``threads=1``). A slower builder
  only makes the training wait, and the run log says for how long.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import shutil
import signal
import time
import zlib
from collections.abc import Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np

from ..geometry import face_normals, normalize_scale
from .cache import _join_parts, _worker_init, copy_patches, remove_dead_folders, save_copy_parts
from .cache_format import CacheSettings, PatchArrays
from .facets import FacetContext, PatchSettings
from .sampling import PatchBatchSampler, ResumePosition

__all__ = ["FreshNoise", "FreshNoiseData", "fresh_mesh_patches"]

log = logging.getLogger(__name__)

#: Largest copy number: the cache's ``copy`` field is uint16.
MAX_COPY = 65535


@dataclass(frozen=True)
class FreshNoise:
    """The ``data.fresh`` settings; ``patches_per_mesh=None`` (the default) trains stage 1 on the cache.

    Attributes
    ----------
    patches_per_mesh
        N, category-stratified patches per noisy mesh per epoch; ``None``: off.
    first_copy
        Copy number of epoch 0; ``None``: the noise protocol's ``copies``, the first number its cache lacks.
    workers
        Builder processes (each holds the training meshes it has built, with their facet pipelines).
    """

    patches_per_mesh: int | None = None
    first_copy: int | None = None
    workers: int = 1

    def __post_init__(self) -> None:
        if self.patches_per_mesh is not None and int(self.patches_per_mesh) < 1:
            raise ValueError(f"data.fresh.patches_per_mesh must be null (off) or >= 1, got {self.patches_per_mesh}")
        if self.first_copy is not None and not 0 <= int(self.first_copy) <= MAX_COPY:
            raise ValueError(f"data.fresh.first_copy must be null or in 0..{MAX_COPY}, got {self.first_copy}")
        if int(self.workers) < 1:
            raise ValueError(f"data.fresh.workers must be >= 1, got {self.workers}")

    @property
    def enabled(self) -> bool:
        return self.patches_per_mesh is not None

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | FreshNoise | None) -> FreshNoise:
        if isinstance(values, FreshNoise):
            return values
        values = dict(values or {})
        unknown = set(values) - {"patches_per_mesh", "first_copy", "workers"}
        if unknown:
            raise ValueError(f"data.fresh has unknown keys {sorted(unknown)}; it takes patches_per_mesh, first_copy, workers")
        if values.get("workers") is None:
            values.pop("workers", None)
        return cls(**values)


# Per builder process: (cache key, source index) -> (name, faces, paired noisy copies or None, context, truth, vertices)
_LOADED: dict[tuple[str, int], tuple[str, np.ndarray, list | None, FacetContext, np.ndarray, np.ndarray]] = {}


def _clean_mesh(source: object, key: str, index: int, settings: CacheSettings):
    found = _LOADED.get((key, index))
    if found is None:
        sample = source.load(index)
        vertices, normalization = normalize_scale(sample.vertices, source=source.describe(index))
        paired = [(label, normalization.apply(v)) for label, v in sample.noisy] if sample.noisy else None
        context = FacetContext(sample.faces, len(vertices), PatchSettings(settings.nodes, settings.ring))
        found = (sample.name, sample.faces, paired, context, face_normals(vertices, sample.faces), vertices)
        _LOADED[(key, index)] = found
    return found


def fresh_mesh_patches(
    source: object, key: str, index: int, settings: CacheSettings, copy: int, cap: int, part_dir: Path
) -> dict[str, Any]:
    """One training mesh's patches of noisy copy number ``copy`` at every level, written to ``part_dir`` as parts.

    ``key`` names the cache the mesh list came from (a builder keeps the meshes of one key). Returns
    ``{"index", "patches", "cpu_seconds"}``.
    """
    cpu = time.process_time()
    name, faces, paired, context, truth, vertices = _clean_mesh(source, key, index, settings)
    noisy = paired if paired is not None else settings.noise.apply(name, vertices, faces, copies=[copy])
    count = 0
    for k, (_, noisy_vertices) in enumerate(noisy):
        # a subset rule of its own (the trailing 1), never one of the cache's (seed, mesh, copy) draws
        rng = np.random.default_rng([settings.seed, zlib.crc32(name.encode()), copy, k, 1])
        parts, _ = copy_patches(context, noisy_vertices, truth, cap, rng)
        count += save_copy_parts(part_dir, index, k, copy, parts)
    return {"index": index, "patches": count, "cpu_seconds": time.process_time() - cpu}


def _builder_init() -> None:
    """Initializer of the noise builders: one torch thread, and SIGTERM and SIGINT left to the training process.

    A scheduler's stop or a Ctrl-C reaches the whole process group. Builders that died of it would break the pool
    under the training process, which then failed on the next epoch's chunk instead of stopping as an interrupted
    run does (its last checkpoint, the resume hint); the training process stops the builders itself
    (:meth:`FreshNoiseData.stop`).
    """
    _worker_init()
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class FreshNoiseData(L.LightningDataModule):
    """Stage 1's data with fresh noise: a new chunk of training patches every epoch, the base's validation.

    Parameters
    ----------
    base
        The set-up :class:`~hypermd.data.datamodule.PatchDataModule`. Its cache gives the training meshes
        (``train_sources``) and the validation patches; its batch size, balance, samples per epoch and seed
        are used as they are.
    fresh
        Defaults to the base's ``fresh``.

    Attributes
    ----------
    record : dict
        ``first_copy``, and per built epoch its copy number, patches and builder CPU seconds (the run summary).
        It is saved in the stage's checkpoints (:meth:`state_dict`), so a stage resumed in a later session
        records every epoch it trained, not only its own; the epoch it resumes in is rebuilt (the same copy,
        the same patches; a checkpoint's epoch is the last its record holds, so no earlier chunk is built
        again) and its entry is the rebuild's.
    """

    def __init__(self, base: object, fresh: FreshNoise | None = None) -> None:
        super().__init__()
        self.base = base
        self.fresh = fresh or base.fresh
        if not self.fresh.enabled:
            raise ValueError("FreshNoiseData needs data.fresh.patches_per_mesh set")
        if base.arrays is None:
            raise ValueError("FreshNoiseData needs a set-up PatchDataModule (call setup first)")
        if base.category is not None:
            raise ValueError(f"data.fresh does not combine with data.category={base.category}: it draws every category")
        self.first_copy = int(self.fresh.first_copy if self.fresh.first_copy is not None else base.settings.noise.copies)
        self.key = str(base.arrays.meta["key"])
        self.root = base.cache_dir / f".fresh-{os.getpid()}"
        self.record: dict[str, Any] = {"first_copy": self.first_copy, "patches_per_mesh": int(self.fresh.patches_per_mesh), "epochs": {}}
        self._pool: ProcessPoolExecutor | None = None
        self._pending: dict[int, list[Future]] = {}
        self._cpu_counted: set[int] = set()
        self._built: tuple[int, PatchArrays] | None = None  # the last chunk: asked again, it is not built twice
        self._resumed_in: int | None = None  # the last epoch of a loaded record (load_state_dict)
        self.position = ResumePosition()  # (epoch, batch) of a stage resumed inside an epoch

    # -- building ----------------------------------------------------------------------------------------------
    def _submit(self, epoch: int) -> None:
        if epoch in self._pending:
            return
        if self._pool is None:
            remove_dead_folders(self.base.cache_dir, ".fresh-*")  # chunks of runs that died
            context = multiprocessing.get_context("spawn")  # forking a process that ran torch threads can deadlock
            self._pool = ProcessPoolExecutor(max_workers=int(self.fresh.workers), mp_context=context, initializer=_builder_init)
        parts = self._folder(epoch) / "parts"
        shutil.rmtree(parts.parent, ignore_errors=True)
        parts.mkdir(parents=True)
        copy = self.first_copy + epoch
        if copy > MAX_COPY:
            raise ValueError(f"fresh noise of epoch {epoch} would be copy {copy}, past {MAX_COPY}: lower data.fresh.first_copy")
        settings, cap = self.base.settings, int(self.fresh.patches_per_mesh)
        self._pending[epoch] = [
            self._pool.submit(fresh_mesh_patches, self.base.source, self.key, index, settings, copy, cap, parts)
            for index in self.base.train_sources
        ]

    def _folder(self, epoch: int) -> Path:
        return self.root / f"epoch-{epoch:05d}"

    def chunk(self, epoch: int) -> PatchArrays:
        """The training patches of ``epoch`` (built now, or waited for when building ahead)."""
        if self._built is not None and self._built[0] == epoch:
            return self._built[1]
        self._submit(epoch)
        started = time.perf_counter()
        try:
            results = [future.result() for future in self._pending.pop(epoch)]
        except BrokenProcessPool:
            self.stop()
            raise RuntimeError(
                f"fresh noise of epoch {epoch}: a builder process died before its meshes were built (killed from "
                f"outside, or out of memory with data.fresh.workers={self.fresh.workers}?); the stage's last "
                "checkpoint is kept: rerun the same command with its run_dir= to resume"
            ) from None
        waited = time.perf_counter() - started
        folder = self._folder(epoch)
        total = _join_parts(folder, self.base.settings.nodes)
        meta = {"key": self.key, "epoch": epoch, "copy": self.first_copy + epoch, "patches": total, "fresh": True}
        (folder / "meta.json").write_text(json.dumps(meta))
        cpu = sum(r["cpu_seconds"] for r in results)
        log.info("fresh noise: epoch %d trains on copy %d, %d patches (%.0f CPU-s to build; waited %.0f s)", epoch, meta["copy"], total, cpu, waited)
        self.record["epochs"][str(epoch)] = {"copy": self.first_copy + epoch, "patches": total, "build_cpu_seconds": cpu, "waited_seconds": waited}
        self._built = (epoch, PatchArrays.open(folder))
        return self._built[1]

    # -- LightningDataModule -----------------------------------------------------------------------------------
    def train_dataloader(self):
        from .datamodule import PatchDataset

        trainer = self.trainer
        epoch = int(trainer.current_epoch) if trainer is not None else 0
        if self._resumed_in is not None:
            # A resumed stage's first request comes before Lightning restores its loops (the optimizer's step
            # count asks for a loader), when current_epoch still reads 0: the chunk wanted is the checkpoint's.
            epoch, self._resumed_in = max(epoch, self._resumed_in), None
        if trainer is not None and trainer.max_epochs is not None and epoch >= int(trainer.max_epochs):
            # a stage resumed after its last epoch: Lightning asks for a loader only to count its steps, so the
            # cache's (as many samples per epoch) serves without building a chunk no epoch would train on
            return self.base.train_dataloader()
        arrays = self.chunk(epoch)
        if trainer is not None and epoch not in self._cpu_counted:
            self._cpu_counted.add(epoch)
            trainer.lightning_module.add_cpu_seconds(self.record["epochs"][str(epoch)]["build_cpu_seconds"])
        last = (int(trainer.max_epochs) - 1) if trainer is not None and trainer.max_epochs is not None else epoch
        if epoch + 1 <= last:
            self._submit(epoch + 1)  # built while this epoch trains
        for old in self.root.glob("epoch-*"):
            if int(old.name.split("-")[1]) < epoch:
                shutil.rmtree(old, ignore_errors=True)
        dataset = PatchDataset(arrays, np.arange(len(arrays)), [])
        base = self.base
        sampler = PatchBatchSampler(dataset.categories, base.batch_size, base.balance, base.samples_per_epoch, base.seed)
        sampler.set_epoch(epoch)
        # every loader of the resumed epoch (the one made to count steps and the one trained on) starts there
        return base._loader(dataset, self.position.positioned(sampler, for_epoch=epoch))

    def resume_at(self, epoch: int, batch: int) -> None:
        """The epoch and batch a resumed stage continues at (:meth:`PatchDataModule.resume_at`); this module
        makes a loader per epoch, so the position applies to the loaders of that epoch."""
        self.position.resume_at(epoch, batch)

    def val_dataloader(self):
        return self.base.val_dataloader()

    def state_dict(self) -> dict[str, Any]:
        """What Lightning saves with each checkpoint: the chunks built so far (:attr:`record`)."""
        return {"record": json.loads(json.dumps(self.record))}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """The record of the session that saved the checkpoint this one resumes from.

        Each epoch entry names its own copy number, so the record stays true even where the resumed run was
        given another ``first_copy``.
        """
        earlier = state_dict.get("record") or {}
        self.record["epochs"] = {**earlier.get("epochs", {}), **self.record["epochs"]}
        if self.record["epochs"]:
            self._resumed_in = max(int(epoch) for epoch in self.record["epochs"])

    def stop(self) -> None:
        """Stop building now, for a run that is being interrupted: pending chunks are cancelled, running builders
        terminated, the chunk folder removed.

        Without it a SIGTERM or an error inside a stage-1 epoch left the builders of the next epoch's noise alive
        (and their chunk folder on disk) until the interpreter's own exit handlers reached the pool
        (``tests/test_fresh.py``: child processes still running after the interrupted run returned).
        """
        pool, self._pool = self._pool, None
        if pool is not None:
            kill = getattr(pool, "kill_workers", None)  # Python >= 3.14; the builders ignore SIGTERM (_builder_init)
            if kill is not None:
                kill()
            else:
                workers = list((getattr(pool, "_processes", None) or {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for worker in workers:
                    worker.kill()
                for worker in workers:
                    worker.join(timeout=10)
        self._pending.clear()
        self._built = None
        shutil.rmtree(self.root, ignore_errors=True)

    def teardown(self, stage: str | None = None) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:  # a stage's own end: its last chunk is built and nothing is pending; the pool ends in turn
            pool.shutdown(wait=True, cancel_futures=True)
        self.stop()  # no builder left to stop: the pending record and the chunk folder go
