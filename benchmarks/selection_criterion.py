"""Which aggregate should choose a schedule on the held-out cases: the mean E_a, or a scale-free one?

Run: ``python benchmarks/selection_criterion.py MODEL [--iterations 2 [3 ...]] [--out runs/selection/MODEL.json]``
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

Other grids and meshes: ``--grid FIELD=V1,V2 ...`` searches that grid instead (as ``publish --retune --grid``; e.g.
``network_light_ratio=0,1,1.5,2`` for the network's early stop), ``--meshes`` keeps some held-out meshes (e.g.
nefertiti alone in a second process), ``--fresh N`` adds N procedural shapes of a generator seed no zoo run trained
on, ``--creased N`` N curved-and-creased shapes of that seed (``benchmarks/creased_heldout.py``'s: no training run
draws them at all), ``--merge A B ...`` analyses searches of the same grid over different meshes together, and ``--where
FIELD=VALUE`` analyses only the settings with that value (``network_light_ratio=0``: the same search without the
early stop, for the comparison).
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
sys.path.insert(0, str(Path(__file__).resolve().parent))

from hypermd import zoo  # noqa: E402
from hypermd.publish import creased_shapes, parse_grid, procedural_shapes, validation_meshes  # noqa: E402
from hypermd.inference import Schedule  # noqa: E402
from hypermd.tune import choose_schedule, schedule_search, search_of_meshes  # noqa: E402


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
    meshes = search["meshes"]
    out: dict[str, dict[str, Any]] = {}
    for name, aggregate in CRITERIA.items():
        picks, left_out = {}, []
        for mesh in meshes:
            others = search_of_meshes(search, [m for m in meshes if m != mesh])
            row = choose(others["settings"], lambda r: aggregate(r["per_case"]))
            own = next(r for r in search_of_meshes(search, [mesh])["settings"] if r["schedule"] == row["schedule"])["per_case"]
            picks[mesh] = {"schedule": row["schedule"], "E_a": own}
            left_out += own
        out[name] = {"per_mesh": picks, "mean": statistics.fmean(left_out), "geomean": geometric(left_out)}
    return out


def short_name(schedule: dict[str, Any]) -> str:
    """One line naming a searched setting: network passes, refinement steps and its settings, the light gate (and its
    step count where it is on), the network's early stop and the facet gate where they are on."""
    text = (
        f"{schedule['iterations']} it, {schedule['refine_iterations']} steps, sigma_r {schedule['refine_sigma_r']:g}, "
        f"flat {schedule['refine_flat_angle']:g}, light {schedule['refine_light_ratio']:g}"
    )
    if schedule.get("refine_light_ratio"):
        text += f" ({schedule.get('refine_light_iterations', Schedule().refine_light_iterations)} steps)"
    if schedule.get("network_light_ratio"):
        text += f", network light {schedule['network_light_ratio']:g} after {schedule.get('network_light_iterations', 1)}"
    if schedule.get("network_facet_angle"):
        text += f", facet gate {schedule['network_facet_angle']:g}"
    return text


def where(search: dict[str, Any], items: Sequence[str]) -> dict[str, Any]:
    """The search's settings whose schedule has every ``FIELD=VALUE`` of ``items`` (numbers compared as numbers;
    a field a row's schedule lacks reads as the schedule default)."""
    wanted = {}
    for item in items:
        field, _, value = item.partition("=")
        if field not in Schedule.fields():
            raise SystemExit(f"--where: {field!r} is not a schedule setting")
        wanted[field] = float(value)
    default = Schedule().asdict()
    rows = [r for r in search["settings"] if all(float(r["schedule"].get(k, default[k])) == v for k, v in wanted.items())]
    return {**search, "settings": rows}


def merge(searches: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Searches of one grid and noise list over different meshes, as one search (per-case lists joined in order;
    a setting's network passes, where every search has them, their mean over all cases).

    Raises
    ------
    ValueError
        Different noise lists, a mesh in two searches, or a setting missing from one of them.
    """
    first = searches[0]
    meshes: list[str] = []
    for search in searches:
        if search["noise"] != first["noise"]:
            raise ValueError(f"cannot merge searches of different noise cases: {first['noise']} and {search['noise']}")
        twice = sorted(set(meshes) & set(search["meshes"]))
        if twice:
            raise ValueError(f"cannot merge: {twice} in more than one search")
        meshes += search["meshes"]
    keyed = [{json.dumps(r["schedule"], sort_keys=True): r for r in s["settings"]} for s in searches]
    common = set(keyed[0]).intersection(*keyed[1:])
    if any(len(k) != len(common) for k in keyed):
        raise ValueError("cannot merge searches of different grids: some settings are missing from one of them")
    rows = []
    for key in common:
        per_case = [e for k in keyed for e in k[key]["per_case"]]
        row = {"schedule": keyed[0][key]["schedule"], "mean_E_a": round(statistics.fmean(per_case), 4), "per_case": per_case}
        # the rule's cost: a row without its network passes would count iterations x views, and so choose among the
        # facet-gated and early-stopped settings by refinement steps alone
        if all("network_passes" in k[key] for k in keyed):
            cases = [len(k[key]["per_case"]) for k in keyed]
            passes = sum(k[key]["network_passes"] * n for k, n in zip(keyed, cases)) / sum(cases)
            row["network_passes"] = round(passes, 4)
        rows.append(row)
    return {**{k: v for k, v in first.items() if k != "seconds"}, "meshes": meshes, "settings": sorted(rows, key=lambda r: r["mean_E_a"])}


def report(search: dict[str, Any]) -> str:
    rows = search["settings"]
    lines = []
    for name, aggregate in CRITERIA.items():
        row = choose(rows, lambda r, f=aggregate: f(r["per_case"]))
        others = ", ".join(f"{o} {f(row['per_case']):.4f}" for o, f in CRITERIA.items())
        lines.append(f"chosen by {name:8s}: {short_name(row['schedule'])}  ({others})")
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
            lines.append(f"{name} without {mesh}: {short_name(lomo[name]['per_mesh'][mesh]['schedule'])}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", help="zoo name of a learned model (its refinement grid is searched)")
    parser.add_argument("--search", type=Path, help="analyse this saved search (zoo/searches/NAME.json, or an --out file) instead")
    parser.add_argument("--merge", type=Path, nargs="+", metavar="FILE", help="analyse these saved searches (one grid, other meshes) together")
    parser.add_argument(
        "--iterations", type=int, nargs="+", default=[2], metavar="N", help="network iterations (the refinement grid is searched at these counts)"
    )
    parser.add_argument("--grid", nargs="+", metavar="FIELD=V1,V2", help="search this grid instead of the default one")
    parser.add_argument("--meshes", nargs="+", help="only these held-out meshes")
    parser.add_argument("--fresh", type=int, default=0, metavar="N", help="also N procedural shapes of generator seed --fresh-seed")
    parser.add_argument("--fresh-seed", type=int, default=1, help="a generator seed the model's data did not use")
    parser.add_argument("--fresh-max-faces", type=int, default=15000)
    parser.add_argument("--creased", type=int, default=0, metavar="N",
                        help="also N curved-and-creased shapes of generator seed --fresh-seed (2500-7500 faces)")
    parser.add_argument(
        "--where", nargs="+", metavar="FIELD=VALUE", default=[],
        help="analyse only the settings with these values (e.g. network_light_ratio=0: the search without the early stop)",
    )
    parser.add_argument("--out", type=Path, help="write the whole search (every setting's per-case E_a) as JSON")
    args = parser.parse_args(argv)
    if sum(x is not None for x in (args.model, args.search, args.merge)) != 1:
        parser.error("give a zoo MODEL to search, or --search FILE or --merge FILES to analyse")
    searching = {"--iterations": args.iterations != parser.get_default("iterations"), "--grid": args.grid, "--meshes": args.meshes, "--fresh": args.fresh,
                 "--creased": args.creased}
    given = [k for k, v in searching.items() if v]
    if args.model is None and given:
        parser.error(f"{', '.join(given)} set what is searched; a saved search has its own")
    if args.search is not None or args.merge is not None:
        try:
            search = merge([json.loads(p.read_text()) for p in args.merge]) if args.merge else json.loads(args.search.read_text())
        except ValueError as exc:
            parser.error(str(exc))
        if len(search["meshes"]) < 2:
            parser.error(f"leaving one mesh out needs at least 2 held-out meshes, the search has {search['meshes']}")
    else:
        entry = zoo.entries()[args.model]
        meshes = [m for m in validation_meshes(entry.config) if args.meshes is None or m[0] in args.meshes]
        if args.fresh:
            meshes += procedural_shapes(args.fresh_seed, args.fresh, args.fresh_max_faces)
        if args.creased:
            meshes += creased_shapes(args.fresh_seed, args.creased)
        if not meshes:
            parser.error(f"--meshes {args.meshes}: none of them is held out for {args.model}")
        grid = {"grid": parse_grid(args.grid)} if args.grid else {}
        start = time.perf_counter()
        search = schedule_search(zoo.load(args.model), meshes, iterations=args.iterations, progress=True, **grid)
        search["seconds"] = round(time.perf_counter() - start, 1)
        search["model"], search["sha256"] = args.model, entry.sha256  # publish --retune --from-search checks the file
        if args.grid:
            search["grid"] = {k: list(v) for k, v in grid["grid"].items()}
    text = None
    if len(search["meshes"]) < 2:  # a part of a search, merged later (--merge): nothing to leave out
        best = search["settings"][0]
        print(f"{search['meshes'][0]}: mean E_a of the best setting {best['mean_E_a']:.4f} ({short_name(best['schedule'])})")
    else:
        if args.where:
            search = where(search, args.where)
            if not search["settings"]:
                parser.error(f"--where {' '.join(args.where)}: no setting of the search has these values")
        text = report(search)
        print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(search, indent=1))
        if text is not None:
            args.out.with_suffix(".txt").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
