"""The default on curved-and-creased held-out shapes: its schedule, the alternatives and the oracle filters.

Run (from the repository root; one thread each, the parts may run side by side):

  OMP_NUM_THREADS=1 python benchmarks/creased_heldout.py search OUT.json [--range FIRST LAST]
  OMP_NUM_THREADS=1 python benchmarks/creased_heldout.py filters OUT.json [--range FIRST LAST]
  python benchmarks/creased_heldout.py table SEARCH.json FILTERS.json [--with SEARCH14.json]

Why: the default loses three of the five published pairs, curved inputs with creases or fine detail among them
(docs/error_classes.md); its schedule (three network passes where the noise ratio reaches 4, the cascade, 16
refinement steps) was chosen on held-out training meshes that are either mostly flat between creases (CAD) or
uncreased (organic). :mod:`hypermd.data.synthetic.creased` makes the missing kind, curved everywhere *and* creased
(grooved balls, lenses, dimpled balls), from a generator no zoo run trains on; this benchmark asks, on those shapes
only (the test set is never read):

* ``search``: the default's E_a at every schedule of ``runs/iter3_gate/search_light.py``'s grid (the one its
  third-pass gate was chosen on, so the rows merge with that search: ``--with``), on shapes FIRST..LAST-1 (default
  0..6) of seed :data:`SEED` at :data:`FACES` faces x :data:`hypermd.tune.TUNING_NOISE`;
* ``filters``: every classical filter's oracle E_a on the same cases (``benchmarks/heldout_filters.py``'s
  :func:`run_filters`: each filter's whole grid, best by the clean mesh; an oracle no user has);
* ``table``: per case the default's chosen schedule against the best filter; the chosen schedule against two
  passes (no third pass) and an ungated third pass; and, with ``--with`` (the merged 14-mesh search the gate was
  chosen on), what the zoo's rule (:func:`hypermd.tune.choose_schedule`) picks once these shapes join the held-out
  set.

Face counts: 2500-7500, where most of a ball's facets bend 5-20 degrees within their 1-ring (the "curved" class of
``benchmarks/error_classes.py``); at 5000-15000 the same balls are mostly "flat" by that measure.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from heldout_filters import FILTERS, compare, row_cases, run_filters, schedule_row  # noqa: E402
from heldout_filters import table as filter_table  # noqa: E402
from selection_criterion import geometric, merge, short_name  # noqa: E402

from hypermd import zoo  # noqa: E402
from hypermd.inference import LearnedDenoiser  # noqa: E402
from hypermd.publish import CREASED_FACES, creased_shapes  # noqa: E402
from hypermd.tune import GATE_GRID, TUNING_NOISE, choose_schedule, schedule_search  # noqa: E402

#: The creased shapes' generator seed and face range.
SEED, FACES = 1, CREASED_FACES
MODEL = "hyper_md.wide_mid_p125_cascade"
#: The grid the default's third-pass gate was searched on (network_light_iterations 2, iterations 2 and 3).
GRID = GATE_GRID


def search(model: str, out: Path, first: int, last: int) -> None:
    stored = zoo.resolve(model)
    runner = LearnedDenoiser(stored.net, {**stored.defaults, "network_light_iterations": 2}, stored.label, stored.cascade)
    record = schedule_search(runner, creased_shapes(SEED, last - first, first), iterations=(2, 3), grid=GRID, progress=True)
    record.update(model=model, sha256=zoo.entries()[model].sha256,
                  how=f"benchmarks/creased_heldout.py search: creased shapes {first}..{last - 1} of seed {SEED}, "
                      f"{FACES[0]}-{FACES[1]} faces, network_light_iterations 2, grid {GRID}, iterations (2, 3)")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))


def _row(record: Mapping[str, Any], schedule: Mapping[str, Any]) -> Mapping[str, Any]:
    row = schedule_row(record, schedule)
    if row is None:
        raise SystemExit(f"no row of the search has the schedule {dict(schedule)}")
    return row


def table(model: str, record: Mapping[str, Any], filters: Mapping[str, Any], merged: Mapping[str, Any] | None) -> str:
    chosen = dict(zoo.entries()[model].metrics["schedule_validation"]["chosen"])
    variants = {
        "the stored schedule": chosen,
        "two passes": {**chosen, "iterations": 2},
        "third pass ungated": {**chosen, "network_light_ratio": 0.0},
        "third pass where ratio >= 1.5": {**chosen, "network_light_ratio": 1.5},
        "chosen, no refinement": {**chosen, "refine_iterations": 0},
    }
    result = compare(row_cases(record, _row(record, chosen)), filters)
    lines = [filter_table(result, model, f"curved-and-creased held-out shapes (seed {SEED}, {FACES[0]}-{FACES[1]} faces)")]
    per_filter = {f: [c["filters"][f]["E_a"] for c in filters["cases"] if f in c["filters"]] for f in FILTERS}
    lines += ["", "oracle filters alone: " + ", ".join(f"{f}{chr(0x2020)} {np.mean(v):.3f}" for f, v in per_filter.items() if v)]
    lines += ["", f"the stored schedule: {short_name(chosen)}", "", f"{'schedule':<40} {'mean':>7} {'geomean':>8} {'passes':>7}"]
    for label, schedule in variants.items():
        row = _row(record, schedule)
        lines.append(f"{label:<40} {np.mean(row['per_case']):>7.3f} {geometric(row['per_case']):>8.3f} "
                     f"{row['network_passes']:>7.2f}")
    best = min(record["settings"], key=lambda r: r["mean_E_a"])
    lines.append(f"{'best of the grid here':<40} {best['mean_E_a']:>7.3f} {geometric(best['per_case']):>8.3f} "
                 f"{best['network_passes']:>7.2f}  ({short_name(best['schedule'])})")
    if merged is not None:
        lines += ["", f"the zoo's rule on the {len(merged['meshes'])} meshes of --with and on them plus these "
                      f"{len(record['meshes'])}:"]
        own = merge([dict(merged), dict(record)])
        for label, rec in ((f"{len(merged['meshes'])} meshes", merged), (f"{len(own['meshes'])} meshes", own)):
            pick = _row(rec, choose_schedule(rec))
            lines.append(f"  {label:<12} picks {short_name(pick['schedule'])} (mean {pick['mean_E_a']:.4f}, "
                         f"{pick['network_passes']:.2f} passes)")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=("search", "filters", "table"))
    parser.add_argument("files", nargs="+", type=Path, help="search/filters: OUT.json; table: SEARCH.json FILTERS.json")
    parser.add_argument("--range", nargs=2, type=int, default=(0, 6), metavar=("FIRST", "LAST"))
    parser.add_argument("--model", default=MODEL)
    parser.add_argument("--with", dest="merged", type=Path, default=None, help="table: a merged search to join")
    args = parser.parse_args(argv)
    if args.what == "search":
        search(args.model, args.files[0], *args.range)
    elif args.what == "filters":
        run_filters(creased_shapes(SEED, args.range[1] - args.range[0], args.range[0]), TUNING_NOISE, FILTERS, args.files[0])
    else:
        if len(args.files) != 2:
            raise SystemExit("table needs SEARCH.json FILTERS.json")
        record, filters = (json.loads(p.read_text()) for p in args.files)
        merged = json.loads(args.merged.read_text()) if args.merged else None
        print(table(args.model, record, filters, merged))


if __name__ == "__main__":
    main()
