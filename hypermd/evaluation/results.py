"""One small JSON per (test set, case, method) in the run directory: what makes ``evaluate`` resumable.

Layout under the run directory::

    results/<testset>/<case>/<method key>.json
    meshes/<testset>/<case>/<method key>.ply      (the denoised mesh; ``noisy.ply`` is the input)

A record is reused when its file exists and its ``identity`` (method, input,
metric settings) equals the current one; anything else is computed again and
overwritten. Keys of a record: ``testset``, ``mesh``, ``level``, ``kind``,
``method`` (key), ``label``, ``oracle``, ``arch``, ``faces``, the metrics of
:data:`hypermd.metrics.METRIC_NAMES`, ``seconds``, ``iterations``, ``device``,
``params``, ``tuning``, ``tuning_seconds``, ``category_sum`` and
``category_count`` (E_a summed and facets counted per Table 1 category 1..12,
categories of the noisy input), ``mesh_file`` (relative to the run directory),
``identity`` and, for a record computed by ``jobs=N`` worker processes
(N >= 2, side by side), ``jobs``: N.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_write
from ..geometry.agent import N_CATEGORIES
from .methods import Method
from .testsets import Case

MESH_SUFFIX = ".ply"  # binary, compact; coordinates are stored as float32 (records score the stored mesh)


def result_path(run_dir: Path, case: Case, method: Method | str) -> Path:
    """Where the record of ``method`` (or of a method key, e.g. a searched baseline's ``NAME+grid``) on ``case`` is."""
    key = method if isinstance(method, str) else method.key
    return run_dir / "results" / case.testset / case.name / f"{key}.json"


def mesh_path(run_dir: Path, case: Case, method: Method) -> Path:
    return run_dir / "meshes" / case.testset / case.name / f"{method.key}{MESH_SUFFIX}"


def canonical(value: Any) -> Any:
    """``value`` as JSON gives it back (tuples become lists, NumPy scalars plain numbers)."""
    return json.loads(json.dumps(value, default=_plain))


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def read_record(path: Path) -> dict[str, Any] | None:
    """The stored record at ``path``, whatever its identity; None when missing or unreadable."""
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) else None


def load_result(path: Path, identity: dict[str, Any]) -> dict[str, Any] | None:
    """The stored record at ``path`` if it was made with ``identity``; None when missing, unreadable or stale."""
    record = read_record(path)
    return record if record is not None and record.get("identity") == canonical(identity) else None


def save_result(path: Path, record: dict[str, Any]) -> None:
    """Write a record atomically (:func:`hypermd.atomic.atomic_write`: an interrupted run never leaves half a JSON)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps(record, indent=1, default=_plain) + "\n")


def category_errors(angles: np.ndarray, category: np.ndarray) -> tuple[list[float], list[int]]:
    """Per Table 1 category 1..12: the sum of the facets' angle errors and their number.

    Parameters
    ----------
    angles : (F,) float
        Angle errors of the denoised facets, degrees.
    category : (F,) int
        Categories 1..12 of the noisy input's facets.
    """
    sums = np.bincount(category, weights=angles, minlength=N_CATEGORIES + 1)[1:]
    counts = np.bincount(category, minlength=N_CATEGORIES + 1)[1:]
    return [float(x) for x in sums], [int(x) for x in counts]
