"""Which aggregate should choose a schedule on the held-out cases: the mean E_a, or a scale-free one?

Run: ``python benchmarks/selection_criterion.py MODEL [--iterations 2] [--out runs/selection/MODEL.json]``
(a zoo name; about 10-15 minutes for a ``mid`` model on one thread), or
``python benchmarks/selection_criterion.py --search zoo/searches/MODEL.json`` to analyse a saved search instead
(``publish --retune`` writes its whole search there; seconds).

``publish --retune`` chooses the cheapest schedule within 0.5 % of the best *mean* E_a over the model's held-out
training cases (:func:`hypermd.tune.choose_schedule`). The cases differ in scale by an order of magnitude: dragon
(a 25k-face Stanford dragon) sits at 15-21 degrees where the other held-out meshes sit at 1-8, so about half of the
mean is one mesh, and a setting that suits dragon can win the mean while losing on most cases. A geometric mean
over the cases (the mean of log E_a) weighs every case alike: a 10 % change counts the same on any mesh.

This runs :func:`hypermd.tune.schedule_search` once (the default refinement grid at one network iteration count;
the test set is never read) and reports, for both criteria:

* the chosen setting (the same cheapest-within-0.5 % rule) and the other criterion's value of it;
* leave one held-out mesh out: each mesh's E_a under the setting each criterion picks on the other five meshes,
  which is the transfer to an unseen mesh that a selection rule is for, scored both as a mean and as a geometric
  mean over the left-out meshes' cases.

The full search (every setting's per-case E_a) goes to ``--out``, so other rules can be tried without rerunning it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hypermd import zoo  # noqa: E402
from hypermd.publish import validation_meshes  # noqa: E402
from hypermd.tune import choose_schedule, schedule_search  # noqa: E402


def geometric(values: Sequence[float]) -> float:
    """Geometric mean; an exact 0 (a case denoised perfectly) counts as 1e-9 instead of raising."""
    return statistics.geometric_mean([max(v, 1e-9) for v in values])


CRITERIA: dict[str, Callable[[Sequence[float]], float]] = {"mean": statistics.fmean, "geomean": geometric}


def choose(rows: Sequence[dict[str, Any]], score: Callable[[dict[str, Any]], float]) -> dict[str, Any]:
    """The row :func:`hypermd.tune.choose_schedule` (its cheapest-within-0.5 % rule) picks under ``score``."""
    chosen = choose_schedule({"settings": rows}, score=score)
    return next(r for r in rows if r["schedule"] == chosen)


def leave_one_mesh_out(search: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """For each criterion: per held-out mesh, the setting chosen on the other meshes and the left-out mesh's E_a."""
    meshes, noise = search["meshes"], search["noise"]
    per = len(noise)
    out: dict[str, dict[str, Any]] = {}
    for name, aggregate in CRITERIA.items():
        picks, left_out = {}, []
        for m, mesh in enumerate(meshes):
            keep = [i for i in range(len(meshes) * per) if i // per != m]
            row = choose(search["settings"], lambda r, keep=keep: aggregate([r["per_case"][i] for i in keep]))
            own = row["per_case"][m * per : (m + 1) * per]
            picks[mesh] = {"schedule": row["schedule"], "E_a": own}
            left_out += own
        out[name] = {"per_mesh": picks, "mean": statistics.fmean(left_out), "geomean": geometric(left_out)}
    return out


def _short(schedule: dict[str, Any]) -> str:
    return (
        f"{schedule['iterations']} it, {schedule['refine_iterations']} steps, sigma_r {schedule['refine_sigma_r']:g}, "
        f"flat {schedule['refine_flat_angle']:g}, light {schedule['refine_light_ratio']:g}"
    )


def report(search: dict[str, Any]) -> str:
    rows = search["settings"]
    lines = []
    for name, aggregate in CRITERIA.items():
        row = choose(rows, lambda r, f=aggregate: f(r["per_case"]))
        others = ", ".join(f"{o} {f(row['per_case']):.4f}" for o, f in CRITERIA.items())
        lines.append(f"chosen by {name:8s}: {_short(row['schedule'])}  ({others})")
    lines.append("")
    lines.append("leave one held-out mesh out (setting chosen on the other meshes, E_a on the left-out one):")
    lomo = leave_one_mesh_out(search)
    header = "mesh".ljust(26) + "".join(f"{name:>12s}" for name in CRITERIA)
    lines.append(header)
    for mesh in search["meshes"]:
        cells = "".join(f"{statistics.fmean(lomo[name]['per_mesh'][mesh]['E_a']):12.4f}" for name in CRITERIA)
        lines.append(mesh.ljust(26) + cells)
    for agg in CRITERIA:
        lines.append(f"{'all, ' + agg:26s}" + "".join(f"{lomo[name][agg]:12.4f}" for name in CRITERIA))
    lines.append("")
    for name in CRITERIA:
        for mesh in search["meshes"]:
            lines.append(f"{name} without {mesh}: {_short(lomo[name]['per_mesh'][mesh]['schedule'])}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", help="zoo name of a learned model (its refinement grid is searched)")
    parser.add_argument("--search", type=Path, help="analyse this saved search (zoo/searches/NAME.json, or an --out file) instead")
    parser.add_argument("--iterations", type=int, default=2, help="network iterations (the refinement grid is searched at this count)")
    parser.add_argument("--out", type=Path, help="write the whole search (every setting's per-case E_a) as JSON")
    args = parser.parse_args(argv)
    if (args.model is None) == (args.search is None):
        parser.error("give a zoo MODEL to search, or --search FILE to analyse")
    if args.search is not None and args.iterations != parser.get_default("iterations"):
        parser.error("--iterations sets the count searched; a saved --search has its own")
    if args.search is not None:
        search = json.loads(args.search.read_text())
        if len(search["meshes"]) < 2:
            parser.error(f"--search {args.search}: leaving one mesh out needs at least 2 held-out meshes, it has {search['meshes']}")
    else:
        entry = zoo.entries()[args.model]
        start = time.perf_counter()
        search = schedule_search(zoo.load(args.model), validation_meshes(entry.config), iterations=[args.iterations], progress=True)
        search["seconds"] = round(time.perf_counter() - start, 1)
        search["model"] = args.model
    text = report(search)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(search, indent=1))
        args.out.with_suffix(".txt").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
