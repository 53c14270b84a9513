"""Run every method on one test case, reusing stored results; draw the case's pictures.

For a case with ground truth, each new record holds the metrics of
:func:`hypermd.metrics.mesh_errors` of the denoised mesh (the very mesh saved
under ``meshes/``), the seconds and iterations of the run, and E_a per Table 1
category: categories come from :func:`hypermd.geometry.facet_angles` of the
*noisy input* (computed once per case), errors from the denoised facets.
A scan has no ground truth: its records hold the time only, ``noisy`` is
skipped (the input is drawn anyway) and oracle-tuned baselines run with their
default parameters.

A method that fails on a case raises :class:`CaseError` (the failure was one
of bad input: a mesh, value or file error) or :class:`CaseFailure` (anything
else), both naming the case and the method, whether it ran here or in a
worker process of ``jobs=N`` (:mod:`hypermd.evaluation.jobs`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .. import zoo
from .._cli import BAD_INPUT, describe
from ..baselines import create_baseline
from ..geometry import facet_angles, load_mesh, save_mesh
from ..metrics import angular_error, face_angle_errors, mesh_errors
from .methods import Method, run_method
from .pictures import crop, render_panels
from .results import canonical, category_errors, load_result, mesh_path, read_record, result_path, save_result
from .testsets import Case

log = logging.getLogger("hypermd.evaluate")

#: How far (degrees) a restored mesh's E_a may lie from its record's before :func:`restore_meshes` warns.
RESTORE_TOLERANCE = 0.01


class CaseError(ValueError):
    """A method failed on a case because of its input (a mesh, value or file error); the message names both."""


class CaseFailure(RuntimeError):
    """A method crashed on a case (a bug, or a worker process that died); the message names both."""


def failure(where: str, exc: BaseException) -> Exception:
    """``exc`` as a :class:`CaseError` or :class:`CaseFailure` whose one-line message starts with ``where`` (case and method)."""
    if isinstance(exc, (CaseError, CaseFailure)):
        return exc
    kind = CaseError if isinstance(exc, BAD_INPUT) else CaseFailure
    return kind(f"{where}: {type(exc).__name__}: {describe(exc)}")


def unit_name(testset: str, case: str, method: str) -> str:
    """How an error names one result: ``case TESTSET/CASE, method LABEL``."""
    return f"case {testset}/{case}, method {method}"


def case_methods(case: Case, methods: Sequence[Method]) -> list[Method]:
    """The methods that apply to a case (a scan has no ``noisy`` row)."""
    return [m for m in methods if case.clean is not None or m.kind != "noisy"]


def evaluate_case(
    case: Case, methods: Sequence[Method], run_dir: Path, surface: bool = False, device: str | None = None, progress: Any = None
) -> tuple[list[dict[str, Any]], list[str]]:
    """Records of every applicable method on ``case``, computing only those not stored yet.

    Returns
    -------
    records
        One per method, in ``methods`` order.
    computed
        Keys of the methods run now (the others were reused).
    """
    records, computed = [], []
    category = None
    for method in case_methods(case, methods):
        identity = {"method": method.identity, "input": case.identity, "surface": surface}
        path = result_path(run_dir, case, method)
        record = load_result(path, identity)
        if record is None:
            if category is None and case.clean is not None:
                category = facet_angles(case.vertices, case.faces).category
            if progress is not None:
                progress.set_postfix_str(f"{case.testset}/{case.name} {method.label}")
            record = compute_result(case, method, run_dir, identity, category, surface, device)
            computed.append(method.key)
        records.append(record)
        if progress is not None:
            progress.update(1)
    return records, computed


def compute_result(
    case: Case, method: Method, run_dir: Path, identity: dict, category: Any, surface: bool, device: str | None, jobs: int | None = None
) -> dict[str, Any]:
    """Run ``method`` on ``case``, save its mesh and record (atomically) and return the record.

    ``jobs``: the size of the worker pool the record was computed in (stored
    as the record's ``jobs``, so that tables can say its seconds were measured
    side by side); None when it ran alone. A failure is raised as :func:`failure`.
    """
    try:
        record = _run(case, method, run_dir, identity, category, surface, device)
        if jobs is not None:
            record["jobs"] = jobs
        save_result(result_path(run_dir, case, method), record)
    except Exception as exc:
        raise failure(unit_name(case.testset, case.name, method.label), exc) from exc
    return record


def grid_prior(case: Case, method: Method, run_dir: Path, surface: bool) -> list[dict[str, Any]]:
    """Settings a searched baseline has already run on this input, from the case's stored records: the ``tune=grid``
    result of the same grid and the searched one of an earlier search (other bounds or cap, same grid); [] if none.

    A setting's E_a depends only on the baseline, the setting and the input, so the scores are reused (settings that
    broke the filter, whose E_a is None, are not); the two records are read before the search overwrites the second.
    """
    grid_identity = method.grid_identity()
    if grid_identity is None:
        return []
    same = canonical({"method": grid_identity, "input": case.identity, "surface": surface})
    grid = load_result(result_path(run_dir, case, f"{method.spec}+grid"), same)
    earlier = read_record(result_path(run_dir, case, method))
    if earlier is not None:  # the same grid, input and surface; another search (bounds, cap) or none
        identity = dict(earlier.get("identity") or {})
        identity["method"] = {k: v for k, v in (identity.get("method") or {}).items() if k != "search"}
        earlier = earlier if identity == same else None
    trials = [t for record in (grid, earlier) if record for t in record.get("tuning", [])]
    return [t for t in trials if isinstance(t.get("E_a"), (int, float))]


def _run(case: Case, method: Method, run_dir: Path, identity: dict, category: Any, surface: bool, device: str | None) -> dict[str, Any]:
    prior = grid_prior(case, method, run_dir, surface)
    outcome = run_method(method, case.vertices, case.faces, case.clean, device, prior=prior)
    target = mesh_path(run_dir, case, method)
    stored = _store_mesh(target, outcome.vertices, case.faces)
    record: dict[str, Any] = {
        "testset": case.testset,
        "mesh": case.mesh,
        "level": case.level,
        "kind": case.kind,
        "method": method.key,
        "label": method.label,
        "oracle": method.oracle and case.clean is not None,
        "arch": method.arch,
        "faces": len(case.faces),
        "seconds": outcome.seconds,
        "iterations": outcome.iterations,
        "device": outcome.device,
        "params": outcome.params,
        "tuning": outcome.tuning,
        "tuning_seconds": sum(t["seconds"] for t in outcome.tuning),
        "mesh_file": str(target.relative_to(run_dir)),
        "identity": identity,
    }
    if case.clean is not None:
        record.update(mesh_errors(stored, case.faces, case.clean, surface=surface).as_dict())
        sums, counts = category_errors(face_angle_errors(stored, case.faces, case.clean), category)
        record.update(category_sum=sums, category_count=counts)
    log.debug("%s/%s %s: %.2f s", case.testset, case.name, method.label, outcome.seconds)
    return record


def _store_mesh(target: Path, vertices: Any, faces: Any) -> Any:
    """Save a denoised mesh at ``target`` and return its vertices as stored: scores are of the mesh as saved (PLY keeps
    float32 coordinates), so that re-scoring a saved file gives the table's value."""
    target.parent.mkdir(parents=True, exist_ok=True)
    save_mesh(target, vertices, faces)
    return load_mesh(target)[0]


def restore_meshes(
    case: Case, methods: Sequence[Method], records: Sequence[dict[str, Any]], run_dir: Path, device: str | None = None
) -> list[str]:
    """Recompute the denoised meshes that reused records of ``case`` lost (``restore_meshes=true``); their labels.

    A run folder whose records were committed without their meshes (a fresh
    clone of ``runs/evaluate/wide``) can reuse every result for the tables but
    not draw a case's pictures. This runs each such method on the case again
    (an oracle-tuned baseline at its record's chosen setting only, not its
    grid or search again) and saves the mesh where the record says; the record itself (its seconds,
    metrics and tuning) is kept, as measured. The restored mesh is scored: an
    E_a more than :data:`RESTORE_TOLERANCE` degrees from the record's is
    reported with a warning naming the case and method (the pictures then
    show a mesh the tables did not measure; a model file or library change
    since the record, or another torch build). A failure raises as
    :func:`compute_result` does.
    """
    by_key = {m.key: m for m in case_methods(case, methods)}
    restored = []
    for record in records:
        target = run_dir / record["mesh_file"]
        if target.exists():
            continue
        method = by_key[record["method"]]
        where = unit_name(case.testset, case.name, method.label)
        try:
            if method.oracle and record.get("tuning"):  # the record's chosen setting alone, not its grid or search again
                chosen = zoo.resolve(create_baseline(method.spec, **record["params"]))
                vertices = chosen.run(case.vertices, case.faces)[0]
            else:
                vertices = run_method(method, case.vertices, case.faces, case.clean, device).vertices
            stored = _store_mesh(target, vertices, case.faces)
        except Exception as exc:
            raise failure(where, exc) from exc
        if case.clean is not None:
            e_a = angular_error(stored, case.faces, case.clean)
            if abs(e_a - record["E_a"]) > RESTORE_TOLERANCE:
                log.warning("%s: the restored mesh has E_a %.4f, its record %.4f (kept): the pictures show a mesh "
                            "the tables did not measure", where, e_a, record["E_a"])
        log.info("%s: denoised mesh restored", where)
        restored.append(record["label"])
    return restored


def case_pictures(
    case: Case,
    records: Sequence[dict[str, Any]],
    run_dir: Path,
    cap: int | None,
    error_max: float,
    redraw: bool,
    force: bool = False,
) -> list[Path]:
    """Before/after renders (and, with ground truth, per-facet error heatmaps) of one case.

    Written to ``pictures/<testset>/<case>_shaded.png`` and ``..._errors.png``;
    existing pictures are kept unless ``redraw`` (some result of the case is new)
    or a result's mesh is newer than them (computed by an invocation that drew
    no pictures, e.g. ``pictures=false``).

    A reused result whose denoised mesh is not in the run folder (records
    committed without their meshes, e.g. a fresh clone of a run) cannot be
    drawn: the case's existing pictures are then kept as they are, with a
    warning naming those methods, unless ``force`` (``redraw_pictures=true``)
    or the pictures do not exist yet; then they are drawn without those
    methods, also with a warning. :func:`restore_meshes` (``restore_meshes=true``)
    recomputes the lost meshes first; deleting such a record recomputes it, mesh
    included.
    """
    folder = run_dir / "pictures" / case.testset
    shaded, errors = folder / f"{case.name}_shaded.png", folder / f"{case.name}_errors.png"
    wanted = [shaded] if case.clean is None else [shaded, errors]
    meshes = [run_dir / r["mesh_file"] for r in records]
    newest = max((m.stat().st_mtime_ns for m in meshes if m.exists()), default=0)
    if not redraw and all(p.exists() and p.stat().st_mtime_ns >= newest for p in wanted):
        return wanted
    lost = [r for r, m in zip(records, meshes, strict=True) if not m.exists()]
    if lost:
        methods, where = ", ".join(r["label"] for r in lost), f"{case.testset}/{case.name}"
        if not force and all(p.exists() for p in wanted):
            log.warning("%s: pictures kept as they were: no denoised mesh in %s for %s", where, run_dir, methods)
            return wanted
        log.warning("%s: pictures drawn without %s (no denoised mesh in %s)", where, methods, run_dir)
        records = [r for r in records if r not in lost]
        if not records:
            return []
    outputs = [(r, load_mesh(run_dir / r["mesh_file"])[0]) for r in records]
    keep = crop(case.vertices if case.clean is None else case.clean, case.faces, cap)
    if case.clean is None:
        panels = [("scan", case.vertices)] + [(r["label"], v) for r, v in outputs]
        return [render_panels(shaded, case.faces, panels, keep)]
    panels = [("clean", case.clean), ("noisy input", case.vertices)] + [(r["label"], v) for r, v in outputs if r["method"] != "noisy"]
    render_panels(shaded, case.faces, panels, keep)
    heat = [(f"{r['label']}\nE_a {r['E_a']:.2f}", v) for r, v in outputs]
    values = [face_angle_errors(v, case.faces, case.clean) for _, v in outputs]
    render_panels(errors, case.faces, heat, keep, values=values, error_max=error_max)
    return wanted
