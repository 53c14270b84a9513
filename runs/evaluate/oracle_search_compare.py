"""The oracle-tuned baselines on their fixed grid (tune=grid) against the search past it (tune=search), per test set.

Reads both records of every case from runs/evaluate/wide (bash runs/evaluate/oracle_search.sh made the searched
ones) and prints, per baseline and set, the mean E_a of each (every case weighs the same here; docs/results.md weighs
meshes within a level, which for these sets is the same), the largest drop and the filter runs of the search's
trace (since commit 63f467e one run of an iteration-counting baseline scores every count, so the trace is a run per
setting of the other parameters, shorter than the grid's, which has one per count).

    python runs/evaluate/oracle_search_compare.py
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

RUN = Path(__file__).resolve().parent / "wide" / "results"
SETS = {"synthetic simple": ("synthetic", "simple"), "synthetic complex": ("synthetic", "complex"),
        "published pairs": ("published", None), "high noise": (("high_gaussian", "high_impulsive"), None)}


def sets_of(record: dict) -> list[str]:
    """The names of SETS a result record belongs to."""
    names = []
    for name, (testsets, kind) in SETS.items():
        testsets = (testsets,) if isinstance(testsets, str) else testsets
        if record["testset"] in testsets and kind in (None, record["kind"]):
            names.append(name)
    return names


def summary(cases: list[tuple]) -> tuple[float, float, float, str]:
    """Mean E_a before and after, the largest drop and its case, from ``(before, after, mesh, level, ...)`` tuples."""
    before = sum(c[0] for c in cases) / len(cases)
    after = sum(c[1] for c in cases) / len(cases)
    top = max(cases, key=lambda c: c[0] - c[1])
    return before, after, top[0] - top[1], f"{top[2]}" + ("" if top[3] is None else f" {top[3]:g}")


def main() -> None:
    rows = defaultdict(list)
    for path in sorted(RUN.glob("*/*/*+search.json")):
        search = json.loads(path.read_text())
        grid = json.loads(path.with_name(path.name.replace("+search", "+grid")).read_text())
        for name in sets_of(search):
            rows[(search["method"].split("+")[0], name)].append((grid["E_a"], search["E_a"], search["mesh"], search["level"], len(search["tuning"])))
    print(f"{'baseline':10} {'set':18} {'cases':>5} {'grid':>6} {'search':>6} {'drop':>5}  largest drop (case)           search runs")
    for (baseline, name), cases in sorted(rows.items()):
        g, s, drop, where = summary(cases)
        print(f"{baseline:10} {name:18} {len(cases):5d} {g:6.2f} {s:6.2f} {g - s:5.2f}  {drop:4.2f} ({where:22}) {sum(c[4] for c in cases):5d}")


if __name__ == "__main__":
    main()
