"""Do patch views pay? A zoo model's own schedule with ``views=K`` against its saved search's one-view row, held out.

Run: ``python benchmarks/views_heldout.py MODEL [--views 2] [--skip MESH ...] [--out runs/views/MODEL.json]``.

The cases are the ones of the model's last ``publish --retune`` (its held-out
*training* meshes, :func:`hypermd.publish.validation_meshes`, x the search's
noise, the one seed rule of :func:`hypermd.tune.noisy_cases`); the test set is
never read. The one-view E_a of each case is read from the saved search
(``zoo/searches/MODEL.json``, the chosen schedule's row), so only the K-view
runs are computed: ``denoise`` with the model's stored schedule and ``views=K``,
nothing else changed. ``--skip`` leaves meshes out for time (the mean is then
over the cases run, on both sides). Prints every case and the means; results
are kept in ``--out`` per case, so an interrupted run continues where it
stopped. Single-threaded.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402

from hypermd import zoo  # noqa: E402
from hypermd._cli import fail  # noqa: E402
from hypermd.metrics import angular_error  # noqa: E402
from hypermd.publish import validation_meshes  # noqa: E402
from hypermd.tune import noisy_cases  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("model", help="zoo name with a saved schedule search (publish --retune)")
    parser.add_argument("--views", type=int, default=2, help="patch views to measure (default 2)")
    parser.add_argument("--skip", nargs="*", default=[], metavar="MESH", help="held-out meshes to leave out")
    parser.add_argument("--out", type=Path, help="per-case results (JSON; read back to continue)")
    args = parser.parse_args(argv)
    entry = zoo.entries().get(args.model)
    if entry is None:
        fail(f"{args.model!r} is not a zoo model (python -m hypermd.denoise --list)")
    record = entry.metrics.get("schedule_validation", {})
    if "search_file" not in record:
        fail(f"{args.model}: no saved schedule search; run python -m hypermd.publish --retune {args.model} first")
    search = json.loads((zoo.ZOO_DIR / record["search_file"]).read_text())
    chosen = record["chosen"]
    row = next((r for r in search["settings"] if r["schedule"] == chosen), None)
    if row is None:
        fail(f"{record['search_file']}: the chosen schedule {chosen} is not one of its rows")
    torch.set_num_threads(1)
    runner = zoo.resolve(args.model)
    cases = noisy_cases(validation_meshes(entry.config), [tuple(x) for x in search["noise"]])
    done = json.loads(args.out.read_text()) if args.out and args.out.exists() else {}
    one, many = [], []
    for i, case in enumerate(cases):
        if case["mesh"] in args.skip:
            continue
        key = f"{case['mesh']}/{case['kind']}/{case['level']:g}"
        if key not in done:
            t0 = time.perf_counter()
            out, _ = runner.run(case["noisy"], case["faces"], views=args.views, threads=1)
            done[key] = {"one_view": row["per_case"][i], "views": angular_error(out, case["faces"], case["clean"]),
                         "seconds": round(time.perf_counter() - t0, 1)}
            if args.out:
                args.out.parent.mkdir(parents=True, exist_ok=True)
                args.out.write_text(json.dumps({"model": args.model, "views": args.views, "cases": done}, indent=1) + "\n")
        r = done[key]
        one.append(r["one_view"])
        many.append(r["views"])
        print(f"{key:36s} 1 view {r['one_view']:7.3f}  {args.views} views {r['views']:7.3f}  {r['views'] - r['one_view']:+.3f}", flush=True)
    print(f"mean over {len(one)} cases: 1 view {statistics.fmean(one):.4f}, {args.views} views {statistics.fmean(many):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
