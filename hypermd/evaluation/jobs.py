"""``evaluate jobs=N``: the missing (case, method) results computed by N local worker processes.

Each result is one unit of work, independent of every other: a worker gets the
test-set entry of the case (its files, not its arrays) with the settings that
make its noise (seed, noise direction, ``kinds``, ``max_faces``) and the
method's spec with the settings that build it (``tune``, ``tuned_methods``,
``grids``, ``iterations``); it rebuilds the case with
:func:`~hypermd.evaluation.testsets.load_cases` and the method with
:func:`~hypermd.evaluation.methods.resolve_methods` (so zoo models load in
the worker, once per worker), checks that both have the identity the parent
computed, and runs :func:`~hypermd.evaluation.runner.compute_result`, the very
function of the serial path, which saves the mesh and the record atomically.
An oracle-tuned baseline is one unit (its grid runs inside it). The parent
then runs the serial loop, which finds every record stored and only reuses
them for the tables and pictures.

Workers are started with the ``spawn`` method (safe with torch and CUDA), as
``min(jobs, missing results)`` processes; with fewer than two missing results
nothing is spawned and the serial path computes them in-process. Each worker
takes a share of the parent's torch threads: ``torch.set_num_threads(max(1,
T // workers))`` with T = ``torch.get_num_threads()`` of the parent (1 under
``OMP_NUM_THREADS=1``). Records and meshes equal the serial run's except the
times (``seconds``, ``tuning_seconds``, the tuning trace's seconds) and the
record's ``jobs``: the number of worker processes, which the time tables
mention, since results computed side by side share the cores. Where the
parent has more threads than a worker, the outputs are bit for bit the serial
run's only if the method's kernels do not depend on the thread count (not
promised by torch; ``hyper_md.wide_cpu`` on a 6800-face mesh gave the same
bits with 1 and 2 threads). A worker starts in a few seconds (importing
torch and Lightning), so ``jobs`` pays off on runs of more than a few results.

A failing unit raises the serial path's error (:class:`~hypermd.evaluation.runner.CaseError`
or :class:`~hypermd.evaluation.runner.CaseFailure`, naming the case and the
method); the units not started yet are cancelled, those running finish and are
stored, so a rerun resumes. A worker that dies (killed, out of memory) is
reported as a :class:`~hypermd.evaluation.runner.CaseFailure` naming the
results that were running.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .methods import Method, resolve_methods
from .results import canonical, load_result, result_path
from .runner import CaseFailure, case_methods, compute_result, failure, unit_name
from .testsets import Case, MeshEntry, load_cases

AUTO = "auto"


def parse_jobs(value: Any) -> int:
    """The number of processes ``jobs`` asks for: a whole number >= 1, or ``auto`` (the CPU cores this process may use).

    Raises
    ------
    ValueError
        Anything else (0, negative, fractional, a word), in one line.
    """
    if isinstance(value, str) and value.strip().lower() == AUTO:
        return available_cores()
    number = int(value) if isinstance(value, str) and value.strip().isdigit() else value
    if isinstance(number, bool) or not isinstance(number, int) or number < 1:
        raise ValueError(f"jobs must be a whole number >= 1 (1: in this process) or 'auto' (one per CPU core), got {value!r}")
    return number


def available_cores() -> int:
    """CPU cores this process may run on (its affinity where the OS tells it, else ``os.cpu_count()``)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Settings:
    """What every unit of one run shares: how cases and methods are built and where results go."""

    run_dir: Path
    seed: int
    direction: str
    kinds: Mapping[str, str] | None
    max_faces: int | None
    tune: str
    tuned: Sequence[str] | None
    grids: Mapping[str, Mapping[str, Sequence[Any]]] | None
    iterations: int | None
    surface: bool
    device: str | None
    workers: int


@dataclass(frozen=True)
class Unit:
    """One missing result: the case (entry and the index of its level) and the method, with the identity the parent expects."""

    entry: MeshEntry
    index: int
    case: str
    spec: str
    key: str
    label: str
    identity: dict

    @property
    def name(self) -> str:
        return unit_name(self.entry.testset, self.case, self.label)


def missing_units(entries: Sequence[MeshEntry], methods: Sequence[Method], settings: Settings) -> tuple[list[Unit], int]:
    """The results not stored yet, in the serial loop's order, and how many progress steps the others make (stored or skipped)."""
    units: list[Unit] = []
    settled = 0
    for entry in entries:
        cases = load_cases(entry, settings.seed, settings.direction, settings.kinds, settings.max_faces)
        if not cases:  # over max_faces: the serial loop counts it as skipped
            settled += len(entry.levels) * len([m for m in methods if entry.clean is not None or m.kind != "noisy"])
        for index, case in enumerate(cases):
            for method in case_methods(case, methods):
                identity = {"method": method.identity, "input": case.identity, "surface": settings.surface}
                if load_result(result_path(settings.run_dir, case, method), identity) is None:
                    units.append(Unit(entry, index, case.name, method.spec, method.key, method.label, canonical(identity)))
                else:
                    settled += 1
    return units, settled


def compute_units(
    units: Sequence[Unit], settings: Settings, progress: Any = None, work: Callable[[Settings, Unit], Any] | None = None
) -> dict[tuple[str, str], list[str]]:
    """Compute ``units`` in ``settings.workers`` spawned processes; returns the method keys computed per (test set, case).

    ``progress`` (a tqdm bar) advances once per finished unit; ``work`` replaces
    the worker's function (tests). Errors: see the module docstring.
    """
    context = multiprocessing.get_context("spawn")
    threads = _threads_per_worker(settings.workers)
    done: dict[tuple[str, str], list[str]] = {}
    succeeded: set[int] = set()
    pool = ProcessPoolExecutor(settings.workers, mp_context=context, initializer=_start_worker, initargs=(threads,))
    try:
        order = {pool.submit(work or _work, settings, unit): i for i, unit in enumerate(units)}
        pending = set(order)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=order.get):
                unit = units[order[future]]
                error = future.exception()
                if isinstance(error, BrokenProcessPool):
                    raise _died(units, succeeded, settings.workers) from None
                if error is not None:
                    raise error
                succeeded.add(order[future])
                done.setdefault((unit.entry.testset, unit.case), []).append(unit.key)
                if progress is not None:
                    progress.set_postfix_str(f"{unit.entry.testset}/{unit.case} {unit.label}")
                    progress.update(1)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # running units finish and are stored; the rest never start
    return done


def _died(units: Sequence[Unit], succeeded: set[int], workers: int) -> CaseFailure:
    """The error for a pool whose worker died: units are handed out in order, so the first unfinished ones were running."""
    running = [u.name for i, u in enumerate(units) if i not in succeeded][:workers]
    return CaseFailure(f"a worker process of jobs={workers} died (killed, or out of memory?) while computing one of: {'; '.join(running)}")


def _threads_per_worker(workers: int) -> int:
    import torch

    return max(1, torch.get_num_threads() // workers)


def _start_worker(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


#: Per worker process: methods resolved so far (a zoo model loads once per worker), and the cases of the latest entries.
_METHODS: dict[str, Method] = {}
_CASES: dict[tuple, list[tuple[Case, Any]]] = {}
_CASES_KEPT = 2


def _work(settings: Settings, unit: Unit) -> str:
    """Compute one unit in a worker (the serial path's :func:`compute_result`); returns its method key."""
    try:
        case, category = _case(settings, unit)
        method = _method(settings, unit.spec)
        identity = {"method": method.identity, "input": case.identity, "surface": settings.surface}
        if canonical(identity) != unit.identity or method.key != unit.key:
            raise CaseFailure(f"{unit.name}: the worker rebuilt another method or input than the parent's (changed files during the run?)")
    except Exception as exc:
        raise failure(unit.name, exc) from exc
    compute_result(case, method, settings.run_dir, identity, category, settings.surface, settings.device, jobs=settings.workers)
    return unit.key


def _case(settings: Settings, unit: Unit) -> tuple[Case, Any]:
    from ..geometry import facet_angles

    kinds = tuple(sorted(settings.kinds.items())) if settings.kinds else None
    key = (unit.entry, settings.seed, settings.direction, kinds, settings.max_faces)
    if key not in _CASES:
        cases = load_cases(unit.entry, settings.seed, settings.direction, settings.kinds, settings.max_faces)
        # the serial path's categories: of the noisy input, computed once per case
        _CASES[key] = [(c, None if c.clean is None else facet_angles(c.vertices, c.faces).category) for c in cases]
        while len(_CASES) > _CASES_KEPT:
            del _CASES[next(iter(_CASES))]
    return _CASES[key][unit.index]


def _method(settings: Settings, spec: str) -> Method:
    """The method of ``spec`` alone, built as :func:`resolve_methods` built it among all of the run's methods."""
    if spec not in _METHODS:
        tuned = None if settings.tuned is None or spec in settings.tuned else []
        grids = {spec: settings.grids[spec]} if settings.grids and spec in settings.grids else None
        _METHODS[spec] = resolve_methods([spec], settings.tune, tuned, grids, settings.iterations)[0]
    return _METHODS[spec]
