"""The learned model against the oracle-tuned classical filters on the held-out *training* cases.

Run: ``python benchmarks/heldout_filters.py [--model hyper_md.wide_mid_copies3_cascade] [--filters bnf gnf taubin
laplacian] [--meshes NAME ...] [--tune grid|search] [--out runs/heldout_filters/NAME.json]``; ``--analyse FILE [--model NAME]`` prints
the table of a saved run again (for another model of the same split: the cases are the same).

Issue #12 asks the default model to beat the best oracle-tuned filter on each published test pair. The test set only
measures, so nothing may be chosen by it; this benchmark asks the same question where choices *are* made: on the 24
held-out cases of the model's schedule search (its data split's held-out training meshes x
:data:`hypermd.tune.TUNING_NOISE`, the same seeded noisy copies). The model's E_a of each case is read from its
search record (``zoo/searches/NAME.json``, the chosen schedule's row): the model is not run again. Every filter runs
its whole evaluation grid on every case and keeps its best setting by the E_a against the clean mesh (``tune=grid``,
:func:`hypermd.evaluation.methods.run_method`): an oracle no user has, as the test tables mark with a dagger.
``--tune search`` carries each grid axis past the end its best sat at (``evaluate tune=search``,
``docs/oracle_search.md``), into ``NAME_search.json``.

The record is written after every filter of every case and a run resumes it (what it holds is skipped), so a long run may
be stopped and started again. Meshes are called simple (CAD-like, crisp creases) or complex by
:func:`hypermd.evaluation.testsets.sharp_crease_kind` on the clean mesh, the rule the test tables fall back on.

Output, per case: the noisy input's E_a, the model's, the best filter's (name and E_a) and the margin (best filter
minus model: positive when the model is ahead); then per mesh, per kind and overall the means, and on how many
cases the model is ahead.

The committed record, ``runs/heldout_filters/hyper_md.wide_mid_copies3_cascade.json`` (all 24 cases, run in parts:
``run_2026-12-21.sh``, then ``--meshes nefertiti``), serves every model of that split. For the default
``hyper_md.wide_mid_fresh_cascade`` (``--analyse FILE --model hyper_md.wide_mid_fresh_cascade``): ahead on 16 of 24
cases, mean 5.488 against the best filter's 6.029; simple meshes 2.560 against 3.818 (9 of 12), complex 8.416
against 8.239 (7 of 12: every nefertiti and 3 organic_blob cases, no dragon case: 16.48 against Taubin†'s 15.19);
at Gaussian 0.1 behind (4.405 against 3.838, 2 of 6), at 0.3 and 0.5 ahead on 5 of 6.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hypermd import zoo  # noqa: E402
from hypermd.atomic import atomic_write  # noqa: E402
from hypermd.evaluation.methods import resolve_methods, run_method  # noqa: E402
from hypermd.evaluation.results import canonical  # noqa: E402
from hypermd.evaluation.testsets import sharp_crease_kind  # noqa: E402
from hypermd.inference import Schedule  # noqa: E402
from hypermd.metrics import angular_error  # noqa: E402
from hypermd.tune import noisy_cases  # noqa: E402

FILTERS = ("bnf", "gnf", "taubin", "laplacian")
Case = tuple[str, str, float]


def _key(mesh: str, kind: str, level: float) -> Case:
    return (str(mesh), str(kind), round(float(level), 6))


def search_record(entry: zoo.ZooEntry, zoo_dir: Path | None = None) -> tuple[Path, dict[str, Any]]:
    """The entry's schedule-search record (``zoo/searches/NAME.json``) and its path, read once."""
    validation = entry.metrics.get("schedule_validation") or {}
    if "search_file" not in validation or "chosen" not in validation:
        raise SystemExit(f"{entry.name}: no schedule search recorded (python -m hypermd.publish --retune {entry.name})")
    path = (zoo_dir or zoo.ZOO_DIR) / validation["search_file"]
    return path, json.loads(path.read_text())


def schedule_row(record: Mapping[str, Any], schedule: Mapping[str, Any]) -> dict[str, Any] | None:
    """The row of a schedule-search record with ``schedule`` (compared as :class:`Schedule`s: a field a row lacks
    reads as the default), or None."""
    wanted = Schedule.from_mapping(schedule)
    return next((row for row in record["settings"] if Schedule.from_mapping(row["schedule"]) == wanted), None)


def row_cases(record: Mapping[str, Any], row: Mapping[str, Any], where: object = "the search") -> dict[Case, float]:
    """A row's E_a per case (mesh-major, as :func:`hypermd.tune.noisy_cases` builds them); ``where`` names the
    record in the error of a row that does not fit it."""
    cases = [_key(mesh, kind, level) for mesh in record["meshes"] for kind, level in record["noise"]]
    per_case = row["per_case"]
    if len(per_case) != len(cases):
        raise SystemExit(f"{where}: {len(per_case)} per-case results for {len(cases)} cases")
    return dict(zip(cases, (float(e) for e in per_case)))


def model_cases(entry: zoo.ZooEntry, zoo_dir: Path | None = None, search: tuple[Path, dict[str, Any]] | None = None) -> dict[Case, float]:
    """The model's E_a per held-out case under its chosen schedule, from its schedule-search record (``search``:
    :func:`search_record`'s answer, when the caller has read it already)."""
    path, record = search or search_record(entry, zoo_dir)
    chosen = entry.metrics["schedule_validation"]["chosen"]
    row = schedule_row(record, chosen)
    if row is None:
        raise SystemExit(f"{path}: no row has {entry.name}'s chosen schedule {chosen}")
    return row_cases(record, row, path)


def run_filters(
    meshes: Sequence[tuple[str, np.ndarray, np.ndarray]],
    noise: Sequence[tuple[str, float]],
    filters: Sequence[str],
    out: Path,
    seed: int = 1234,
    tune: str = "grid",
) -> dict[str, Any]:
    """Every filter's oracle-tuned E_a on every case (resuming ``out`` if it exists), written after every case.

    ``tune``: ``grid`` (each filter's grid) or ``search`` (the grid, then the coordinate search past its ends of
    ``evaluate tune=search``, :mod:`hypermd.evaluation.oracle`). A record holds one of them (its ``tune``; a record
    without one is a grid's) and, from 2026-12-25 on, each filter's tuning trace and its method identity (grid,
    bounds, search rules): a run resumes a record only where a filter's identity is the recorded one, so results of
    two versions of the search never mix (a record of the ladder search, before exact iteration counts, has none; a
    grid record without one is taken as it is, the grid oracle being the one it has always been).
    """
    record: dict[str, Any] = json.loads(out.read_text()) if out.exists() else {"seed": seed, "tune": tune, "cases": []}
    if record["seed"] != seed:
        raise SystemExit(f"{out}: recorded with noise seed {record['seed']}, not {seed}")
    if record.get("tune", "grid") != tune:
        raise SystemExit(f"{out}: recorded with tune={record.get('tune', 'grid')}, not {tune}")
    methods = resolve_methods(list(filters), tune, None, None, None)
    identities = record.setdefault("identities", {})
    recorded = {f for c in record["cases"] for f in c["filters"]}
    for method in methods:
        stored = identities.get(method.spec)
        if method.spec in recorded and canonical(stored) != canonical(method.identity) and (stored is not None or tune != "grid"):
            what = "no method identity (an earlier version of the oracle)" if stored is None else "another method identity"
            raise SystemExit(f"{out}: {method.spec} was recorded with {what}; write this run to a new --out")
        identities[method.spec] = canonical(method.identity)
    done = {(_key(c["mesh"], c["kind"], c["level"]), f) for c in record["cases"] for f in c["filters"]}
    for name, vertices, faces in meshes:
        kind = None
        for case in noisy_cases([(name, vertices, faces)], noise, seed):
            key = _key(case["mesh"], case["kind"], case["level"])
            todo = [m for m in methods if (key, m.spec) not in done]
            if not todo:
                continue
            kind = kind or sharp_crease_kind(case["clean"], case["faces"])
            row = next((c for c in record["cases"] if _key(c["mesh"], c["kind"], c["level"]) == key), None)
            if row is None:
                row = {"mesh": name, "kind": case["kind"], "level": case["level"], "shape": kind, "faces": len(case["faces"]),
                       "noisy": round(angular_error(case["noisy"], case["faces"], case["clean"]), 4), "filters": {}}
                record["cases"].append(row)
            for method in todo:
                start = time.perf_counter()
                outcome = run_method(method, case["noisy"], case["faces"], case["clean"])
                e_a = angular_error(outcome.vertices, case["faces"], case["clean"])
                row["filters"][method.spec] = {"E_a": round(e_a, 4), "params": outcome.params,
                                               "seconds": round(time.perf_counter() - start, 1), "tuning": outcome.tuning}
                print(f"{name} {case['kind']} {case['level']}: {method.key} {e_a:.3f}", flush=True)
                out.parent.mkdir(parents=True, exist_ok=True)
                atomic_write(out, json.dumps(record, indent=1) + "\n")
    return record


def compare(model: Mapping[Case, float], record: Mapping[str, Any]) -> dict[str, Any]:
    """Per case the model against the best filter; means and counts per mesh, per shape kind and overall.

    Only cases the record has and the model has are compared (a run restricted by ``--meshes`` compares those).
    """
    rows = []
    for c in record["cases"]:
        key = _key(c["mesh"], c["kind"], c["level"])
        if key not in model or not c["filters"]:
            continue
        best = min(c["filters"], key=lambda f: c["filters"][f]["E_a"])
        rows.append({"mesh": c["mesh"], "shape": c["shape"], "noise": f"{c['kind']} {c['level']:g}", "noisy": c["noisy"],
                     "model": model[key], "best": best, "best_E_a": c["filters"][best]["E_a"],
                     "margin": round(c["filters"][best]["E_a"] - model[key], 4),
                     "filters": {f: v["E_a"] for f, v in c["filters"].items()}})

    def group(selected: list[dict[str, Any]]) -> dict[str, Any]:
        return {"cases": len(selected), "model": float(np.mean([r["model"] for r in selected])),
                "best_filter": float(np.mean([r["best_E_a"] for r in selected])),
                "ahead": sum(r["margin"] > 0 for r in selected)}

    groups: dict[str, dict[str, Any]] = {}
    for label, field in (("mesh", "mesh"), ("shape", "shape"), ("noise", "noise")):
        for value in dict.fromkeys(r[field] for r in rows):
            groups[f"{label} {value}"] = group([r for r in rows if r[field] == value])
    if rows:
        groups["all"] = group(rows)
    return {"rows": rows, "groups": groups}


def table(result: Mapping[str, Any], model: str, where: str = "the held-out training cases") -> str:
    """Per case the model against the best filter, then the groups; the mesh column fits the longest name."""
    wide = max([24, *(len(r["mesh"]) for r in result["rows"])])
    lines = [f"{model} against the oracle-tuned filters (dagger) on {where}, E_a in degrees",
             "", f"{'mesh':<{wide}} {'shape':<8} {'noise':<15} {'noisy':>6} {'model':>6} {'best filter':>14} {'margin':>7}"]
    for r in result["rows"]:
        lines.append(f"{r['mesh']:<{wide}} {r['shape']:<8} {r['noise']:<15} {r['noisy']:>6.2f} {r['model']:>6.2f} "
                     f"{r['best'] + chr(0x2020):>8} {r['best_E_a']:>5.2f} {r['margin']:>+7.2f}")
    lines += ["", f"{'group':<{wide + 10}} {'cases':>5} {'model':>6} {'best filter':>11} {'model ahead':>11}"]
    for name, g in result["groups"].items():
        lines.append(f"{name:<{wide + 10}} {g['cases']:>5} {g['model']:>6.3f} {g['best_filter']:>11.3f} "
                     f"{g['ahead']:>6} of {g['cases']}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=None, help="zoo entry (default: the zoo's default model)")
    parser.add_argument("--filters", nargs="+", default=list(FILTERS))
    parser.add_argument("--meshes", nargs="+", default=None, help="only these held-out meshes")
    parser.add_argument("--out", type=Path, default=None, help="record (default runs/heldout_filters/MODEL.json)")
    parser.add_argument("--analyse", type=Path, default=None, help="print the table of a saved record; runs nothing")
    parser.add_argument("--tune", choices=("grid", "search"), default="grid",
                        help="the filters' grids, or the search past their ends (record MODEL_search.json)")
    args = parser.parse_args(argv)
    name = args.model or zoo.default_name()
    entry = zoo.entries()[name]
    if entry.route:  # e.g. the default: a route's sides have the search records, the route has none
        raise SystemExit(f"{name} routes by noise level to {entry.route['low']} and {entry.route['high']}; pass --model with one of them")
    found = search_record(entry)
    model = model_cases(entry, search=found)
    if args.analyse is None:
        from hypermd.publish import validation_meshes

        search = found[1]
        held_out = validation_meshes(entry.config)  # reads every held-out mesh: once
        if [m[0] for m in held_out] != list(search["meshes"]):
            raise SystemExit(f"{name}: its split's held-out meshes differ from its search record's {search['meshes']}")
        meshes = [m for m in held_out if args.meshes is None or m[0] in args.meshes]
        out = args.out or Path("runs/heldout_filters") / f"{name}{'_search' if args.tune == 'search' else ''}.json"
        record = run_filters(meshes, [tuple(n) for n in search["noise"]], args.filters, out, tune=args.tune)
    else:
        record = json.loads(args.analyse.read_text())
    print(table(compare(model, record), name))


if __name__ == "__main__":
    main()
