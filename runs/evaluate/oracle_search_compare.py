"""The oracle-tuned baselines on their fixed grid (tune=grid) against the search past it (tune=search), per test set.

Reads both records of every case from runs/evaluate/wide (bash runs/evaluate/oracle_search.sh made the searched
ones) and prints, per baseline and set, the mean E_a of each (every case weighs the same here; docs/results.md weighs
meshes within a level, which for these sets is the same), the largest drop and the settings run beyond the grid
(the search's trace starts with the grid's settings, reused from the grid record).

    python runs/evaluate/oracle_search_compare.py
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

RUN = Path(__file__).resolve().parent / "wide" / "results"
SETS = {"synthetic simple": ("synthetic", "simple"), "synthetic complex": ("synthetic", "complex"),
        "published pairs": ("published", None), "high noise": (("high_gaussian", "high_impulsive"), None)}


def main() -> None:
    rows = defaultdict(list)
    for path in sorted(RUN.glob("*/*/*+search.json")):
        search = json.loads(path.read_text())
        grid = json.loads(path.with_name(path.name.replace("+search", "+grid")).read_text())
        for name, (testsets, kind) in SETS.items():
            testsets = (testsets,) if isinstance(testsets, str) else testsets
            if search["testset"] in testsets and kind in (None, search["kind"]):
                extra = len(search["tuning"]) - len(grid["tuning"])  # the trace starts with the grid's settings
                rows[(search["method"].split("+")[0], name)].append((grid["E_a"], search["E_a"], extra, search["mesh"], search["level"]))
    print(f"{'baseline':10} {'set':18} {'cases':>5} {'grid':>6} {'search':>6} {'drop':>5}  largest drop (case)            extra runs")
    for (baseline, name), cases in sorted(rows.items()):
        g = sum(c[0] for c in cases) / len(cases)
        s = sum(c[1] for c in cases) / len(cases)
        top = max(cases, key=lambda c: c[0] - c[1])
        where = f"{top[3]}" + ("" if top[4] is None else f" {top[4]:g}")
        print(f"{baseline:10} {name:18} {len(cases):5d} {g:6.2f} {s:6.2f} {g - s:5.2f}  {top[0] - top[1]:4.2f} ({where:22}) {sum(c[2] for c in cases):5d}")


if __name__ == "__main__":
    main()
