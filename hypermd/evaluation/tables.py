"""The paper's tables from result records, as Markdown and CSV.

Every mesh weighs the same (as in the paper): a cell is the mean over the
meshes of a kind at one noise level; ``ave`` is the mean of the level means.

* Table 2 (synthetic test sets): E_a and E_v per noise level and averaged,
  simple vs complex meshes; E_v x1e-3 for simple, x1e-4 for complex.
* Table 3 (ablations): the Hyper-MD family's E_a and E_v (level averages).
* Table 4: seconds per mesh and per iteration of every method (with a note
  when some results were computed side by side by ``jobs=N`` workers; likewise the scans' times).
* Categories: E_a of the denoised facets per Table 1 category of the noisy input (facets pooled).
* Pairs (published noisy/clean pairs): E_a and E_v per mesh.
* Noise levels: E_a per synthetic test set and level, and their mean (the high-noise table with ``testsets=high_noise``).
* Grid edges: oracle-tuned choices that sit at the smallest or largest value
  of a grid axis, where a wider grid might have done better (the row
  understates the method there); after ``tune=search``, of the values it tried.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..geometry.agent import N_CATEGORIES
from ..models import table3_rows
from .layout import E_V_SCALE, E_V_UNIT, Table, _kinds, _mean, _notes, _of, category_name, level_average, level_mean
from .methods import Method
from .testsets import KINDS

def table2(records: Sequence[Mapping], methods: Sequence[Method], testset: str, levels: Sequence[float]) -> Table:
    """Table 2's layout for one synthetic test set."""
    mine = _of(records, testset=testset)
    columns = ["method"]
    for kind in _kinds(mine):
        columns += [f"{kind} E_a {level:g}" for level in levels] + [f"{kind} E_a ave"]
        columns += [f"{kind} E_v {E_V_UNIT[kind]} {level:g}" for level in levels] + [f"{kind} E_v {E_V_UNIT[kind]} ave"]
    rows = []
    for m in methods:
        rec = _of(mine, method=m.key)
        if not rec:
            continue
        row: list[Any] = [m.label]
        for kind in _kinds(mine):
            part = _of(rec, kind=kind)
            for metric, scale in (("E_a", 1.0), ("E_v", E_V_SCALE[kind])):
                row += [level_mean(_of(part, level=level), metric, scale) for level in levels] + [level_average(part, metric, levels, scale)]
        rows.append(row)
    counts = ", ".join(f"{len({r['mesh'] for r in _of(mine, kind=k)})} {k}" for k in _kinds(mine))
    note = f"Meshes: {counts}; Gaussian noise levels in mean edge lengths; E_a in degrees; E_v in bounding-box diagonals."
    return Table(f"table2_{testset}", f"Table 2 layout: {testset}", columns, rows, _notes(methods, [note]))


def noise_table(records: Sequence[Mapping], methods: Sequence[Method], testsets: Mapping[str, Sequence[float]]) -> Table:
    """E_a per synthetic test set and noise level (mean over meshes), and the mean over those columns.

    With ``testsets=high_noise`` this is the high-noise table (Gaussian 0.5, 0.7, impulsive 50 %).
    """
    cases = [(t, level) for t, levels in testsets.items() for level in levels]
    columns = ["method", *[f"{t} {level:g}" for t, level in cases], "mean"]
    rows = []
    for m in methods:
        cells = [level_mean(_of(records, method=m.key, testset=t, level=level), "E_a") for t, level in cases]
        if any(c is not None for c in cells):
            rows.append([m.label, *cells, None if any(c is None for c in cells) else _mean(cells)])
    note = "E_a in degrees, mean over the test meshes of each column; `mean` is the mean of the columns."
    return Table("noise_levels", "E_a by noise level (synthetic test sets)", columns, rows, _notes(methods, [note]))


def table3(records: Sequence[Mapping], methods: Sequence[Method], testset: str, levels: Sequence[float | None]) -> Table:
    """Table 3's layout (ablations) for one test set: the Hyper-MD family's level-averaged errors."""
    mine = _of(records, testset=testset)
    kinds = _kinds(mine)
    columns = ["variant", "method"] + [c for k in kinds for c in (f"{k} E_a", f"{k} E_v {E_V_UNIT[k]}")]
    ablations = table3_rows()  # registry name -> row label, declared with each model
    family = sorted((m for m in methods if m.arch in ablations), key=lambda m: list(ablations).index(m.arch))
    rows = []
    for m in family:
        rec = _of(mine, method=m.key)
        if rec:
            cells = [level_average(_of(rec, kind=k), metric, levels, scale) for k in kinds for metric, scale in (("E_a", 1.0), ("E_v", E_V_SCALE[k]))]
            rows.append([ablations[m.arch], m.label, *cells])
    note = "Rows: the methods whose architecture is Hyper-MD or one of its ablations (zoo models and .pt files)."
    return Table(f"table3_{testset}", f"Table 3 layout (ablations): {testset}", columns, rows, [note])


def table4(records: Sequence[Mapping], methods: Sequence[Method]) -> Table:
    """Table 4: denoising time per mesh and per iteration, over every scored case of every test set."""
    columns = ["method", "meshes", "mean faces", "s / mesh", "iterations", "s / iteration", "s / 100k faces", "tuning s / mesh", "device"]
    rows = []
    for m in methods:
        rec = _of(records, method=m.key)
        if m.kind == "noisy" or not rec:
            continue
        faces = round(float(np.mean([r["faces"] for r in rec])))
        seconds = _mean([r["seconds"] for r in rec])
        iterations = _mean([float(r["iterations"]) for r in rec])
        per_iteration = _mean([r["seconds"] / max(r["iterations"], 1) for r in rec])
        per_faces = _mean([1e5 * r["seconds"] / r["faces"] for r in rec])
        tuning = _mean([r["tuning_seconds"] for r in rec]) if m.oracle else None
        devices = ", ".join(sorted({r["device"] for r in rec}))
        rows.append([m.label, len(rec), faces, seconds, iterations, per_iteration, per_faces, tuning, devices])
    note = "Seconds of one denoising run (an oracle-tuned baseline: its chosen setting; the whole grid under 'tuning')."
    timed = [r for m in methods if m.kind != "noisy" for r in _of(records, method=m.key)]
    return Table("table4", "Table 4 layout: denoising time", columns, rows, _notes(methods, [note, *side_by_side(timed)]))


def category_table(records: Sequence[Mapping], methods: Sequence[Method], testset: str) -> Table:
    """E_a per Table 1 category (categories of the noisy input), facets pooled over the test set's cases."""
    mine = _of(records, testset=testset)
    columns = ["method"] + [category_name(c) for c in range(1, N_CATEGORIES + 1)] + ["all"]
    rows = []
    counts = None
    for m in methods:
        rec = _of(mine, method=m.key)
        if not rec:
            continue
        sums = np.sum([r["category_sum"] for r in rec], axis=0)
        counts = np.sum([r["category_count"] for r in rec], axis=0)
        cells = [float(s / c) if c else None for s, c in zip(sums, counts)]
        rows.append([m.label, *cells, float(sums.sum() / max(counts.sum(), 1))])
    if counts is not None:
        rows.append(["share of facets %", *[float(100.0 * c / max(counts.sum(), 1)) for c in counts], 100.0])
    note = "E_a (degrees) of the denoised facets of each category; facets of all cases pooled."
    return Table(f"categories_{testset}", f"E_a per facet category (Table 1): {testset}", columns, rows, _notes(methods, [note]))


def pair_tables(records: Sequence[Mapping], methods: Sequence[Method], testset: str) -> list[Table]:
    """Per mesh x method E_a and E_v of a test set of published noisy/clean pairs."""
    mine = _of(records, testset=testset)
    meshes = sorted({(r["kind"], r["mesh"]) for r in mine}, key=lambda km: (KINDS.index(km[0]), km[1]))
    tables = []
    for metric in ("E_a", "E_v"):
        scale = {k: (E_V_SCALE[k] if metric == "E_v" else 1.0) for k in KINDS}
        unit = {k: (f" {E_V_UNIT[k]}" if metric == "E_v" else "") for k in KINDS}
        columns = ["method"] + [f"{mesh} ({kind}){unit[kind]}" for kind, mesh in meshes] + [f"mean {k}{unit[k]}" for k in _kinds(mine)]
        rows = []
        for m in methods:
            rec = _of(mine, method=m.key)
            if not rec:
                continue
            cells = [level_mean(_of(rec, mesh=mesh), metric, scale[kind]) for kind, mesh in meshes]
            rows.append([m.label, *cells, *[level_mean(_of(rec, kind=k), metric, scale[k]) for k in _kinds(mine)]])
        tables.append(Table(f"pairs_{metric}_{testset}", f"{metric} on published pairs: {testset}", columns, rows, _notes(methods)))
    return tables


def scan_table(records: Sequence[Mapping], methods: Sequence[Method]) -> Table:
    """Seconds of every method on every real scan (no ground truth, so no errors)."""
    scans = sorted({(r["mesh"], r["faces"]) for r in records})
    columns = ["method"] + [f"{mesh} ({faces:,} faces) s" for mesh, faces in scans]
    rows = []
    for m in methods:
        rec = {r["mesh"]: r["seconds"] for r in _of(records, method=m.key)}
        if rec:
            rows.append([m.label, *[rec.get(mesh) for mesh, _ in scans]])
    note = "Real scans have no ground truth: oracle-tuned baselines run with their default parameters here."
    return Table("scans", "Real scans: denoising time", columns, rows, [note, *side_by_side(records)])


def side_by_side(records: Sequence[Mapping]) -> list[str]:
    """The note of a time table some of whose results were computed by ``jobs=N`` worker processes at once (none otherwise)."""
    pooled = [r for r in records if (r.get("jobs") or 1) > 1]
    if not pooled:
        return []
    sizes = "/".join(str(n) for n in sorted({r["jobs"] for r in pooled}))
    note = (
        f"{len(pooled)} of these {len(records)} results were computed with jobs={sizes} (that many worker processes side by side, "
        "sharing the cores): their seconds are not those of a run alone."
    )
    return [note]


def grid_edges(record: Mapping) -> list[tuple[str, Any, str]]:
    """``(parameter, chosen value, "lowest"|"highest")`` of every grid axis whose extreme the oracle picked.

    Read from the record's tuning trace: axes with one value, or non-numeric values, are never edges. A steps axis
    (an entry with ``steps``: every count up to its bound scored in one run) spans its bounds: its edges are those.
    """
    trace, chosen = record.get("tuning") or [], record.get("params") or {}
    edges = []
    spans = {t["steps"]["axis"]: t["steps"]["bounds"] for t in trace if t.get("steps")}
    for name in trace[0]["params"] if trace else ():
        values = spans.get(name) or sorted({t["params"][name] for t in trace if isinstance(t["params"][name], (int, float))})
        if len(values) > 1 and chosen.get(name) in (values[0], values[-1]):
            edges.append((name, chosen[name], "lowest" if chosen[name] == values[0] else "highest"))
    return edges


def grid_edge_tables(records: Sequence[Mapping], methods: Sequence[Method]) -> tuple[Table, Table]:
    """Oracle-tuned results whose chosen setting lies at the edge of its grid: a per-method summary and every case."""
    order = {m.key: i for i, m in enumerate(methods)}
    labels = {m.key: m.label for m in methods}
    tuned = sorted((r for r in records if r.get("tuning")), key=lambda r: (order.get(r["method"], len(order)), r["testset"], r["mesh"], r["level"] or 0.0))
    detail: list[list[Any]] = []
    summary: dict[str, dict[str, Any]] = {}
    for r in tuned:
        label = labels.get(r["method"], r["method"])
        edges = grid_edges(r)
        row = summary.setdefault(label, {"cases": 0, "hits": 0, "values": {}})
        row["cases"] += 1
        row["hits"] += bool(edges)
        for name, value, side in edges:
            key = f"{name}={value} ({side})"
            row["values"][key] = row["values"].get(key, 0) + 1
            case = r["mesh"] if r["level"] is None else f"{r['mesh']} {r['level']:g}"
            detail.append([label, r["testset"], case, name, value, side, r["E_a"]])
    rows = [[label, s["cases"], s["hits"], ", ".join(f"{k}: {n}" for k, n in sorted(s["values"].items()))] for label, s in summary.items()]
    note = (
        "A choice at the smallest or largest value of a grid axis may not be the method's best (with three values an axis, two are edges): "
        "`tune=search` carries such an axis on to the baseline's bounds, or widen the grid with `grids={METHOD: {PARAM: [...]}}`. "
        "After a search the values are those it tried: a choice still at an edge sits at the parameter's bound or where the "
        "search stopped. Every case is listed in grid_edges_detail.csv."
    )
    return (
        Table("grid_edges", "Oracle choices at the edge of their grid", ["method", "tuned cases", "at an edge", "chosen edge values (cases)"], rows, [note]),
        Table("grid_edges_detail", "Oracle choices at the edge of their grid, per case", ["method", "test set", "case", "parameter", "chosen", "edge", "E_a"], detail,
              in_markdown=False),
    )


def write_tables(
    folder: Path,
    records: Sequence[Mapping],
    methods: Sequence[Method],
    testsets: Mapping[str, Sequence[float | None]],
    scans: Sequence[Mapping] = (),
) -> dict[str, Path]:
    """Write every table (a CSV each) and one Markdown file per layout; returns the Markdown paths by layout.

    ``testsets`` maps each test set to its levels (``[None]`` for published pairs);
    ``scans`` are the records of real scans (a time table when given). A layout with no table
    here loses its Markdown file, so the folder holds this invocation's layouts only.
    """
    folder.mkdir(parents=True, exist_ok=True)
    synthetic = [t for t, levels in testsets.items() if None not in levels]
    pairs = [t for t, levels in testsets.items() if None in levels]
    layouts: dict[str, list[Table]] = {
        "table2": [table2(records, methods, t, testsets[t]) for t in synthetic],
        "noise_levels": [noise_table(records, methods, {t: testsets[t] for t in synthetic})] if synthetic else [],
        "table3": [table3(records, methods, t, testsets[t]) for t in testsets],
        "table4": [table4(records, methods)],
        "categories": [category_table(records, methods, t) for t in testsets],
        "pairs": [table for t in pairs for table in pair_tables(records, methods, t)],
        "scans": [scan_table(scans, methods)] if scans else [],
        "grid_edges": list(grid_edge_tables(records, methods)) if any(r.get("tuning") for r in records) else [],
    }
    written = {}
    for layout, tables in layouts.items():
        if not tables:
            # a layout this invocation has no table for (e.g. no published pairs among its test sets): an
            # earlier invocation's file would otherwise be shown by the report as if it were this one's
            (folder / f"{layout}.md").unlink(missing_ok=True)
            continue
        for table in tables:
            (folder / f"{table.key}.csv").write_text(table.csv(), encoding="utf-8")
        path = folder / f"{layout}.md"
        path.write_text("\n".join(t.markdown() for t in tables if t.in_markdown), encoding="utf-8")
        written[layout] = path
    return written

