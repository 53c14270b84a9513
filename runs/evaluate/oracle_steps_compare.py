"""The ladder search (tune=search before commit 63f467e) against the exact one (iteration counts scored at every
count, midpoint rounds), per baseline and test set, on the cases the rerun has done so far.

The ladder's records are read from git (commit LADDER, the last with them in runs/evaluate/wide), the exact ones
from runs/evaluate/wide on disk (bash runs/evaluate/oracle_search.sh jobs=2 rewrites them case by case; a record
whose method identity has no ``refine`` is still the ladder's and is left out). Prints the mean E_a of each (every
case weighs the same), the largest drop, and each one's tuning seconds summed (the filter time of every setting
tried, a reused setting at its recorded time; the two runs were measured at different loads of the machine, so
the seconds are a guide, not a benchmark).

    python runs/evaluate/oracle_steps_compare.py [--ladder COMMIT]
"""

from __future__ import annotations

import argparse
import json
import subprocess
from collections import defaultdict
from pathlib import Path

from oracle_search_compare import sets_of, summary  # the same sets and summary as the grid-against-search table

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
RUN = HERE / "wide" / "results"
LADDER = "6fec2b0"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ladder", default=LADDER, help="commit holding the ladder search's records")
    args = parser.parse_args()
    rows, pending = defaultdict(list), 0
    for path in sorted(RUN.glob("*/*/*+search.json")):
        exact = json.loads(path.read_text())
        if "refine" not in exact["identity"]["method"].get("search", {}):
            pending += 1
            continue
        shown = subprocess.run(["git", "show", f"{args.ladder}:{path.relative_to(ROOT)}"], cwd=ROOT, capture_output=True, text=True)
        if shown.returncode:
            continue  # a case the ladder never ran
        ladder = json.loads(shown.stdout)
        for name in sets_of(exact):
            rows[(exact["method"].split("+")[0], name)].append(
                (ladder["E_a"], exact["E_a"], exact["mesh"], exact["level"], ladder["tuning_seconds"], exact["tuning_seconds"])
            )
    print(f"{'baseline':10} {'set':18} {'cases':>5} {'ladder':>6} {'exact':>6} {'drop':>5}  largest drop (case)          ladder s  exact s")
    for (baseline, name), cases in sorted(rows.items()):
        lad, ex, drop, where = summary(cases)
        print(f"{baseline:10} {name:18} {len(cases):5d} {lad:6.2f} {ex:6.2f} {lad - ex:5.2f}  {drop:5.2f} ({where:20}) "
              f"{sum(c[4] for c in cases):8.0f} {sum(c[5] for c in cases):8.0f}")
    print(f"searched records not yet rerun: {pending}")


if __name__ == "__main__":
    main()
