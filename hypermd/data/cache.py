"""On-disk patch cache: built once per data configuration, memory-mapped when read.

The cache directory ``<root>/patches-<key>`` holds one ``.npy`` file per
field (:data:`FIELDS`) and ``meta.json``. The key is a SHA-256 of the data
settings, the extractor's constants and the source's fingerprint (mesh file
contents, or the synthetic generator's parameters and version), so any change
builds a new cache and an unchanged configuration reuses the old one.

Building is atomic and resumable: meshes are processed in parallel worker
processes, each writing its patches into the build folder
``<root>/.patches-<key>.partial`` next to the cache; the parent marks each
finished mesh (``done/<index>.json``, its summary, written after all its parts);
the parts are then joined and the folder is renamed into place. A build that is
interrupted (an exception, Ctrl-C, a SIGTERM, a killed process) never leaves a
directory under the final name, and keeps its build folder: the next build of
the same configuration (the same key, hence the same meshes and settings) takes
the marked meshes as they are, deletes the parts of unmarked ones (a mesh cut
off halfway) and builds only the rest. The build folder is held by an advisory
lock (``fcntl.flock``, released by the OS when its process dies): a second
build of the same configuration running at the same time builds in a private
folder ``.patches-<key>.tmp-<pid>`` instead (removed at its end, or by a later
build once its process is gone), and so does a platform without ``fcntl``. A
build folder belongs to one configuration; one whose configuration is never
built again stays until deleted by hand (``.patches-*.partial`` folders are
safe to delete while no build runs).

What a cache holds and how it is read is :mod:`hypermd.data.cache_format`.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import time
import warnings
import zlib
from concurrent.futures import ProcessPoolExecutor, as_completed
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO

import numpy as np
from tqdm.auto import tqdm

from ..geometry import MeshError, face_normals, normalize_scale
from ..geometry.agent import N_CATEGORIES
from .cache_format import CACHE_FORMAT, FIELDS, CacheSettings, PatchArrays, bytes_per_patch, cache_key
from .facets import FacetContext, PatchSettings, alpha_tensor
from .sampling import stratified_subset

__all__ = ["CACHE_FORMAT", "FIELDS", "CacheSettings", "PatchArrays", "build_cache", "build_mesh_patches", "bytes_per_patch", "cache_key", "copy_patches", "save_copy_parts"]

def _seed_for(seed: int, name: str, copy: int) -> np.random.Generator:
    return np.random.default_rng([seed, zlib.crc32(name.encode()), copy])


def copy_patches(context: FacetContext, noisy_vertices: np.ndarray, truth: np.ndarray, cap: int | None, rng: np.random.Generator) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The stored fields of one noisy copy's patches, ``cap`` category-stratified facets (``None``: all).

    Returns the arrays of every field but ``mesh`` and ``copy`` (the caller's), and the category histogram
    (12,) of all the copy's facets, before the cap.
    """
    angles = context.angles(noisy_vertices)
    histogram = np.bincount(angles.category, minlength=N_CATEGORIES + 1)[1:]
    chosen = stratified_subset(angles.category, cap, rng)
    alpha = alpha_tensor(angles).numpy()
    parts: dict[str, list[np.ndarray]] = {name: [] for name in FIELDS if name not in ("mesh", "copy")}
    for batch in context.patches(noisy_vertices, chosen):
        f = batch.facets.numpy()
        parts["features"].append(batch.features.numpy().astype(np.float16))
        parts["neighbors"].append(batch.neighbors.numpy().astype(np.uint8))
        parts["size"].append(batch.mask.sum(dim=1).numpy().astype(np.uint8))
        parts["target"].append(batch.to_patch(truth[f]).numpy())
        parts["alpha"].append(alpha[f])
        parts["category"].append(angles.category[f].astype(np.uint8))
        parts["facet"].append(f.astype(np.int32))
    return {name: np.concatenate(chunks).astype(FIELDS[name][0]) for name, chunks in parts.items()}, histogram


def save_copy_parts(part_dir: Path, index: int, slot: int, copy: int, parts: dict[str, np.ndarray]) -> int:
    """Write one noisy copy's fields (:func:`copy_patches`), with its mesh and copy numbers, as the parts
    ``<index>-<slot>.<field>.npy`` that :func:`_join_parts` joins in name order; returns the patch count."""
    n = len(parts["category"])
    fields = {**parts, "mesh": np.full(n, index, dtype=np.uint16), "copy": np.full(n, copy, dtype=np.uint16)}
    for name, values in fields.items():
        np.save(part_dir / f"{index:05d}-{slot:04d}.{name}.npy", values)
    return n


def build_mesh_patches(source: object, index: int, settings: CacheSettings, part_dir: Path) -> dict:
    """Patches of all noisy copies of one mesh, written to ``part_dir`` as ``.npy`` parts.

    Returns a summary dict; ``{"skipped": message}`` for a mesh that cannot be used. Its
    ``cpu_seconds`` is the CPU time of this mesh in the process that built it (loading included:
    for the cascade's source, that is the first network's pass).
    """
    cpu = time.process_time()
    try:
        sample = source.load(index)
        vertices, normalization = normalize_scale(sample.vertices, source=source.describe(index))
    except MeshError as exc:
        return {"index": index, "skipped": str(exc)}
    faces = sample.faces
    n_vertices = len(vertices)
    if sample.noisy:
        noisy = [(label, normalization.apply(v)) for label, v in sample.noisy]
    else:
        noisy = settings.noise.apply(sample.name, vertices, faces)
    context = FacetContext(faces, n_vertices, PatchSettings(settings.nodes, settings.ring))
    truth = face_normals(vertices, faces)
    count = 0
    histogram = np.zeros(N_CATEGORIES, dtype=np.int64)  # of all facets, before the cap
    for copy, (_, noisy_vertices) in enumerate(noisy):
        parts, counts = copy_patches(context, noisy_vertices, truth, settings.faces_per_mesh, _seed_for(settings.seed, sample.name, copy))
        histogram += counts
        count += save_copy_parts(part_dir, index, copy, copy, parts)
    return {
        "index": index,
        "name": sample.name,
        "faces": len(faces),
        "copies": [label for label, _ in noisy],
        "patches": count,
        "facet_categories": histogram.tolist(),
        "cpu_seconds": time.process_time() - cpu,
    }


def _worker_init() -> None:
    import torch

    # One process per core already; intra-op threads would only compete.
    torch.set_num_threads(1)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0: only asks whether the process exists
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def remove_dead_folders(root: Path, pattern: str) -> None:
    """Remove the folders ``root/pattern`` whose name ends in ``-<pid>`` of a process that no longer runs."""
    for tmp in root.glob(pattern):
        pid = tmp.name.rsplit("-", 1)[-1]
        if not pid.isdigit() or not _pid_alive(int(pid)):
            shutil.rmtree(tmp, ignore_errors=True)


def _claim_build_folder(root: Path, name: str) -> tuple[Path, IO[str]] | None:
    """The resumable build folder of cache ``name`` with its lock held (keep the handle open while building), or None
    when another live build holds it, or the platform has no ``fcntl``."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover (not on Linux or macOS)
        return None
    folder = root / f".{name}.partial"
    try:
        (folder / "parts").mkdir(parents=True, exist_ok=True)
        (folder / "done").mkdir(exist_ok=True)
        handle = open(folder / "lock", "a")
    except OSError:  # renamed away by a build that finished just now
        return None
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return folder, handle


def _finished_meshes(folder: Path) -> dict[int, dict]:
    """The summaries of the meshes an earlier build of ``folder`` finished; the parts of every other mesh are deleted."""
    finished: dict[int, dict] = {}
    for marker in (folder / "done").glob("*.json"):
        try:
            finished[int(marker.stem)] = json.loads(marker.read_text())
        except (ValueError, OSError):  # a marker cut off while written is not a finished mesh
            marker.unlink(missing_ok=True)
    for part in (folder / "parts").glob("*.npy"):
        index = part.name.split("-", 1)[0]
        if not index.isdigit() or int(index) not in finished:
            part.unlink()
    return finished


def _mark_finished(folder: Path, summary: dict) -> None:
    """Record one finished mesh (written whole, then renamed: a marker is never half there)."""
    marker = folder / "done" / f"{summary['index']:05d}.json"
    staged = marker.with_suffix(".json.tmp")
    staged.write_text(json.dumps(summary))
    os.replace(staged, marker)


def _join_parts(tmp: Path, nodes: int) -> int:
    """Concatenate the per-copy parts into one file per field (streamed, never all in RAM)."""
    parts = tmp / "parts"
    stems = sorted({p.name.split(".")[0] for p in parts.glob("*.category.npy")})
    total = sum(len(np.load(parts / f"{s}.category.npy", mmap_mode="r")) for s in stems)
    for name, (dtype, shape) in FIELDS.items():
        out = np.lib.format.open_memmap(tmp / f"{name}.npy", mode="w+", dtype=dtype, shape=(total, *shape(nodes)))
        at = 0
        for s in stems:
            part = parts / f"{s}.{name}.npy"
            block = np.load(part, mmap_mode="r")
            out[at : at + len(block)] = block
            at += len(block)
            del block
            part.unlink()
        out.flush()
        del out
    parts.rmdir()
    return total


def build_cache(
    source: object, settings: CacheSettings, root: str | os.PathLike, workers: int = 2, progress: bool = True
) -> tuple[Path, bool]:
    """Build (or find) the cache of ``source`` under ``root``.

    Parameters
    ----------
    source
        A mesh source (:mod:`hypermd.data.sources`).
    settings
        Noise, patch and cap settings.
    root
        Cache root directory (created when missing).
    workers
        Processes over meshes; 1 builds in this process.
    progress
        Show a tqdm bar over meshes.

    Returns
    -------
    path : Path
        The cache directory.
    reused : bool
        True when an existing cache was found.

    Raises
    ------
    ValueError
        When no mesh of the source yields patches.
    """
    root = Path(os.path.expanduser(str(root)))
    key = cache_key(source, settings)
    name = f"patches-{key[:16]}"
    final = root / name
    if (final / "meta.json").is_file():
        return final, True
    root.mkdir(parents=True, exist_ok=True)
    remove_dead_folders(root, f".{name}.tmp-*")
    claimed = _claim_build_folder(root, name)
    if claimed is not None and (final / "meta.json").is_file():  # a concurrent build finished while we claimed
        claimed[1].close()
        shutil.rmtree(claimed[0], ignore_errors=True)
        return final, True
    # the private folder: where a claimed build folder goes to be joined, or, when another build of this configuration
    # is running (or there is no fcntl), where this build is made from scratch
    staging = root / f".{name}.tmp-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    if claimed is None:
        folder, lock = staging, None
        (folder / "parts").mkdir(parents=True)
        (folder / "done").mkdir()
        finished: dict[int, dict] = {}
    else:
        folder, lock = claimed
        finished = _finished_meshes(folder)
    started = time.perf_counter()
    try:
        todo = [i for i in range(len(source)) if i not in finished]
        new = _run_workers(source, settings, folder / "parts", workers, progress, todo, lambda s: _mark_finished(folder, s), len(finished))
        summaries = sorted([*finished.values(), *new], key=lambda s: s["index"])
        for s in summaries:
            if "skipped" in s:
                warnings.warn(f"skipping mesh {s['skipped']}", stacklevel=2)
        used = [s for s in summaries if "skipped" not in s]
        if not used or sum(s["patches"] for s in used) == 0:
            raise ValueError(f"no usable meshes in {source!r}: every mesh was skipped ({len(summaries)} tried)")
        if folder != staging:  # out of the resumable name first: a build claiming it now starts a new folder
            os.replace(folder, staging)
        (staging / "lock").unlink(missing_ok=True)
        shutil.rmtree(staging / "done")
        total = _join_parts(staging, settings.nodes)
        cpu_seconds = sum(s.pop("cpu_seconds", 0.0) for s in summaries)  # (kept out of the per-mesh records)
        meta = {
            "key": key,
            "settings": settings.describe(),
            "source": source.fingerprint(),
            "meshes": used,
            "skipped": [s["skipped"] for s in summaries if "skipped" in s],
            "patches": total,
            "build_seconds": time.perf_counter() - started,  # this session's (a resumed build's earlier ones are not here)
            # CPU time over the meshes, in whichever processes built them (what a reuse of the cache saves), earlier
            # sessions of a resumed build included
            "build_cpu_seconds": cpu_seconds,
            "resumed_meshes": len(finished),
        }
        # meta.json last: a directory without it is never loaded.
        (staging / "meta.json").write_text(json.dumps(meta, indent=1))
        try:
            staging.rename(final)
        except OSError:
            if not (final / "meta.json").is_file():  # not a concurrent build that finished first
                raise
            return final, True
        return final, False
    finally:
        # the private folder goes whatever happened; the resumable one stays for the next build unless it was used
        shutil.rmtree(staging, ignore_errors=True)
        if lock is not None:
            lock.close()


def _run_workers(
    source: object,
    settings: CacheSettings,
    part_dir: Path,
    workers: int,
    progress: bool,
    indices: Sequence[int],
    finished: Callable[[dict], None],
    already: int = 0,
) -> list[dict]:
    """Build the meshes ``indices``, calling ``finished`` with each one's summary (in this process) as it completes."""
    n = len(indices)
    bar = tqdm(total=already + n, initial=already, desc="building patch cache", unit="mesh", disable=not progress)
    try:
        out = []
        if workers <= 1 or n <= 1:
            for i in indices:
                out.append(build_mesh_patches(source, i, settings, part_dir))
                finished(out[-1])
                bar.update()
            return out
        ctx = multiprocessing.get_context("spawn")  # forking a process that ran torch threads can deadlock
        pool = ProcessPoolExecutor(max_workers=min(workers, n), mp_context=ctx, initializer=_worker_init)
        try:
            futures = [pool.submit(build_mesh_patches, source, i, settings, part_dir) for i in indices]
            for future in as_completed(futures):
                out.append(future.result())
                finished(out[-1])
                bar.update()
            return out
        finally:
            # On an error or Ctrl-C do not wait for the meshes still queued.
            pool.shutdown(wait=True, cancel_futures=True)
    finally:
        bar.close()
