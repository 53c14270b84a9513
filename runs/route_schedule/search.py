"""Route-aware schedules: each side of the default route searched on the noise the route sends it.

The default route (`hyper_md.route_rms_mid_cascade`) runs each side at a schedule chosen (or copied) on the held-out
training cases of the whole range, Gaussian 0.1 / 0.3 / 0.5 and impulsive 0.3 (hypermd.tune.TUNING_NOISE), while
a side only ever sees one part of it: the low side the inputs whose rms noise estimate is below 0.26 (on the 42
held-out cases of runs/noise_route/impulsive.py: Gaussian 0.1 and 0.2, impulsive 0.3, two of impulsive 0.4), the
high side the rest. Here each side's schedule is searched (hypermd.tune.schedule_search, one thread) on the six
held-out training meshes of data=mixed at the levels of its own part of the range; the test sets are not read.

    python runs/route_schedule/search.py low     (runs/route_schedule/low.json)
    python runs/route_schedule/search.py high    (runs/route_schedule/high.json)
    python runs/route_schedule/search.py table   (runs/route_schedule/table.txt; the rule in RULE.md)
    python runs/route_schedule/search.py confirm        (the second rule of RULE.md: runs/route_schedule/confirm.json)
    python runs/route_schedule/search.py confirm-table  (runs/route_schedule/confirm_table.txt)
    python runs/route_schedule/search.py extend-low | extend-high | extend-table   (the third rule: extend_*.json,
                                                                                    extend_table.txt)
    python runs/route_schedule/search.py extend-confirm SIDE '{"FIELD": VALUE}'; extend-confirm-table SIDE
                                          (its confirmation on seed 13: extend_confirm_SIDE.json / .txt)
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from hypermd import zoo
from hypermd.geometry import noise_levels
from hypermd.inference import Schedule
from hypermd.inference.route import check_below
from hypermd.publish import validation_meshes
from hypermd.tune import choose_schedule, noisy_cases, schedule_search, search_of_meshes

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from heldout_filters import row_cases, schedule_row  # noqa: E402

OUT = Path("runs/route_schedule")
ROUTE = "hyper_md.route_rms_mid_cascade"
SIDES = {
    "low": {
        "model": "hyper_md.paper_mid_cascade",
        "noise": (("gaussian", 0.1), ("gaussian", 0.2), ("impulsive", 0.3), ("impulsive", 0.4)),
        "iterations": (1, 2, 3),
        "grid": {
            "refine_iterations": (0, 4, 8, 16),
            "refine_sigma_r": (0.05, 0.1, 0.15),
            "refine_flat_angle": (5.0,),
            "refine_light_ratio": (0.0, 2.75),
            "network_light_ratio": (0.0, 2.0, 4.0),
        },
    },
    "high": {
        "model": "hyper_md.wide_mid_p125_cascade",
        "noise": (("gaussian", 0.3), ("gaussian", 0.5), ("gaussian", 0.7), ("impulsive", 0.4), ("impulsive", 0.5)),
        "iterations": (2, 3, 4),
        "grid": {
            "refine_iterations": (0, 8, 16, 24),
            "refine_sigma_r": (0.1, 0.15, 0.2),
            "refine_flat_angle": (5.0,),
            "refine_light_ratio": (0.0, 2.75),
            "network_light_ratio": (0.0, 4.0),
        },
    },
}


#: The third rule (RULE.md): one step past each grid end rule 1's searches chose, the other fields at the route's current
#: side schedule (the high side runs 4 iterations in hyper_md.route_rms_high4_cascade).
EXTEND_ROUTE = "hyper_md.route_rms_high4_cascade"
EXTENDED = {
    "low": {
        **SIDES["low"],
        "iterations": (3, 4),
        "grid": {"refine_iterations": (8, 16, 32), "refine_sigma_r": (0.1,), "refine_flat_angle": (5.0,),
                 "refine_light_ratio": (2.75,), "network_light_ratio": (4.0,)},
    },
    "high": {
        **SIDES["high"],
        "iterations": (4, 5),
        "grid": {"refine_iterations": (16,), "refine_sigma_r": (0.07, 0.1), "refine_flat_angle": (5.0,),
                 "refine_light_ratio": (2.75,), "network_light_ratio": (4.0,)},
    },
}


def search(side: str, sides: dict = SIDES, name: str = "{side}.json") -> None:
    torch.set_num_threads(1)
    spec = sides[side]
    entry = zoo.entries()[spec["model"]]
    meshes = validation_meshes(entry.config)
    start = time.process_time()
    result = schedule_search(spec["model"], meshes, iterations=spec["iterations"], grid=spec["grid"], noise=spec["noise"], progress=True)
    result["cpu_seconds"] = round(time.process_time() - start, 1)
    result["model"], result["sha256"], result["stored"] = spec["model"], entry.sha256, entry.denoise
    (OUT / name.format(side=side)).write_text(json.dumps(result, indent=1) + "\n")


#: The scored cases: the 42 of runs/noise_route/impulsive.py (route.py's 30 and impulsive 0.4 / 0.5) and Gaussian 0.7.
SCORED = (
    ("gaussian", 0.1), ("gaussian", 0.2), ("gaussian", 0.3), ("gaussian", 0.5), ("gaussian", 0.7),
    ("impulsive", 0.3), ("impulsive", 0.4), ("impulsive", 0.5),
)


def row_of(search: dict, schedule: dict) -> dict:
    row = schedule_row(search, schedule)
    if row is None:
        raise SystemExit(f"{search['model']}: schedule {schedule} is not in its search")
    return row


def short(schedule: dict, stored: dict) -> str:
    changed = {k: v for k, v in schedule.items() if stored.get(k) != v}
    return ", ".join(f"{k} {v}" for k, v in sorted(changed.items())) or "the stored schedule"


def table(route_name: str = ROUTE, name: str = "{side}.json", out: str = "table.txt") -> None:
    """Rule 1 (or, with ``extend-table``, rule 3): each side's leave-one-mesh-out choice against the route's current side
    schedule (a side's stored schedule with the route's own schedule for that side on top)."""
    entries = zoo.entries()
    route = zoo.check_route(entries[route_name].route, entries, route_name)
    below, spread = route.below, route.spread
    assert (route.low, route.high) == (SIDES["low"]["model"], SIDES["high"]["model"]), route
    searches = {side: json.loads((OUT / name.format(side=side)).read_text()) for side in SIDES}
    current = route.schedules
    meshes = validation_meshes(entries[route.high].config)
    names = [m[0] for m in meshes]
    lines = [f"Route-aware side schedules of {route_name} (runs/route_schedule/RULE.md); E_a in degrees, held-out training meshes", ""]
    # every scored case, its estimate by the route's spread and the side it goes to
    cases = []
    for case in noisy_cases(meshes, SCORED):
        estimate = noise_levels(case["noisy"], case["faces"])[spread]
        side = "low" if estimate < below else "high"
        key = (case["kind"], case["level"])
        if [key[0], key[1]] not in searches[side]["noise"]:
            raise SystemExit(f"{case['mesh']} {key}: routed {side} (estimate {estimate:.3f}) but not in that side's search")
        cases.append({"mesh": case["mesh"], "kind": key[0], "level": key[1], "estimate": estimate, "side": side})
    def score(side: str, schedule: dict, case: dict) -> float:
        search = searches[side]
        return row_cases(search, row_of(search, schedule), side)[(case["mesh"], case["kind"], round(case["level"], 6))]

    result = {}
    for side, search in searches.items():
        at = Schedule.from_mapping({**search["stored"], **current.get(side, {})}).asdict()
        stored = {k: v for k, v in at.items() if k in search["settings"][0]["schedule"]}
        mine = [c for c in cases if c["side"] == side]
        base = [score(side, stored, c) for c in mine]
        folds, left_out = {}, []
        for held in names:
            chosen = choose_schedule(search_of_meshes(search, [m for m in names if m != held]))
            folds[held] = chosen
            left_out += [score(side, chosen, c) for c in mine if c["mesh"] == held]
        base_by_mesh = [score(side, stored, c) for held in names for c in mine if c["mesh"] == held]
        full = choose_schedule(search)
        in_sample = [score(side, full, c) for c in mine]
        replace = float(np.mean(left_out)) < float(np.mean(base_by_mesh))
        result[side] = {"stored": stored, "full": full, "folds": folds, "replace": replace, "left_out": left_out, "base": base_by_mesh}
        geo = float(np.exp(np.mean(np.log(np.array(left_out) / np.array(base_by_mesh)))))
        lines += [
            f"{side} side ({search['model']}, {len(mine)} routed cases; searched on {', '.join(f'{k} {l:g}' for k, l in search['noise'])},"
            f" {len(search['settings'])} settings, {search['cpu_seconds'] / 60:.1f} CPU-minutes):",
            f"  stored schedule            {np.mean(base):.4f}",
            f"  left one mesh out          {np.mean(left_out):.4f}  (geometric mean of left-out / stored {geo:.4f})",
            f"  chosen on all six          {np.mean(in_sample):.4f}  in-sample: {short(full, stored)}",
        ]
        for held, chosen in folds.items():
            lines.append(f"    without {held:24s} {short(chosen, stored)}")
        lines += [f"  rule: replaced {'YES' if replace else 'no'}", ""]
    order = [(side, c) for held in names for side in SIDES for c in cases if c["side"] == side and c["mesh"] == held]
    now = np.mean([score(side, result[side]["stored"], c) for side, c in order])
    after = np.mean([score(side, result[side]["folds"][c["mesh"]] if result[side]["replace"] else result[side]["stored"], c) for side, c in order])
    lines += [
        f"route, all {len(cases)} cases: now {now:.4f}; with the replaced sides (left-out scores) {after:.4f}"
        f" -> {'the new route becomes the default' if after < now and any(r['replace'] for r in result.values()) else 'no new default'}",
        "",
        "case                                      estimate  side   stored   chosen(all six)",
    ]
    for c in cases:
        r = result[c["side"]]
        lines.append(f"{c['mesh'] + ' ' + c['kind'] + ' ' + format(c['level'], 'g'):40s}  {c['estimate']:7.3f}  {c['side']:5s}"
                     f"  {score(c['side'], r['stored'], c):7.3f}  {score(c['side'], r['full'], c):7.3f}")
    text = "\n".join(lines) + "\n"
    (OUT / out).write_text(text)
    print(text)


#: The second rule's confirmation set (RULE.md): shapes of a generator seed no run, search or benchmark uses.
CONFIRM_SEED = 11
CONFIRM_NOISE = SIDES["high"]["noise"]


def confirm() -> None:
    """The high side at its stored schedule and at 4 iterations on the confirmation shapes (the second rule)."""
    from hypermd.publish import creased_shapes, procedural_shapes

    torch.set_num_threads(2)
    spec = SIDES["high"]
    entry = zoo.entries()[spec["model"]]
    stored = Schedule.from_mapping(entry.denoise)
    grid = {k: (getattr(stored, k),) for k in spec["grid"]}  # the stored values alone: rows at 3 and 4 iterations
    meshes = [*procedural_shapes(CONFIRM_SEED, 8, 15000), *creased_shapes(CONFIRM_SEED, 6)]
    start = time.process_time()
    result = schedule_search(spec["model"], meshes, iterations=(stored.iterations, 4), grid=grid, noise=CONFIRM_NOISE, progress=True)
    result["cpu_seconds"] = round(time.process_time() - start, 1)
    result["model"], result["sha256"], result["stored"] = spec["model"], entry.sha256, entry.denoise
    cases = noisy_cases(meshes, CONFIRM_NOISE)
    result["estimates"] = [noise_levels(c["noisy"], c["faces"])["rms"] for c in cases]
    (OUT / "confirm.json").write_text(json.dumps(result, indent=1) + "\n")


def _paired(a: np.ndarray, b: np.ndarray) -> tuple[bool, str]:
    """Whether ``b`` is lower than ``a`` by both the mean and the geometric mean of the per-case ratios, and the line saying so."""
    geo = float(np.exp(np.mean(np.log(b / a))))
    return bool(b.mean() < a.mean() and geo < 1.0), (
        f"geometric mean of ratios {geo:.4f}; lower on {int((b < a).sum())}, higher on {int((b > a).sum())}")


def confirm_table() -> None:
    result = json.loads((OUT / "confirm.json").read_text())
    below = check_below(zoo.entries()[ROUTE].route["below"])
    stored = Schedule.from_mapping(result["stored"])
    rows = {r["schedule"]["iterations"]: r for r in result["settings"]}
    names = [(m, k, l) for m in result["meshes"] for k, l in result["noise"]]
    high = [i for i, e in enumerate(result["estimates"]) if e >= below]
    a = np.array([rows[stored.iterations]["per_case"][i] for i in high])
    b = np.array([rows[4]["per_case"][i] for i in high])
    holds, summary = _paired(a, b)
    lines = [
        f"Second rule (RULE.md): {result['model']} at {stored.iterations} (stored) and 4 iterations on procedural shapes 0-7"
        f" and creased shapes 0-5 of seed {CONFIRM_SEED}; {len(high)} of {len(names)} cases routed high (rms estimate >= {below:g});"
        f" {result['cpu_seconds'] / 60:.1f} CPU-minutes",
        f"  mean E_a: stored {a.mean():.4f}, 4 iterations {b.mean():.4f}; {summary}",
        f"  conditions (1) and (2): {'hold' if holds else 'do not hold'} (condition (3), speed, by bench_denoise)",
        "",
        "case                                         rms   stored  4 iterations",
    ]
    for i, (m, k, l) in enumerate(names):
        mark = "" if i in high else "  (low side)"
        lines.append(f"{m + ' ' + k + ' ' + format(l, 'g'):42s} {result['estimates'][i]:6.3f}  "
                     f"{rows[stored.iterations]['per_case'][i]:7.3f}  {rows[4]['per_case'][i]:7.3f}{mark}")
    text = "\n".join(lines) + "\n"
    (OUT / "confirm_table.txt").write_text(text)
    print(text)


#: The third rule's confirmation set: shapes of a generator seed no run of the project uses.
EXTEND_CONFIRM_SEED = 13


def _current(side: str) -> dict:
    """The route's current schedule of a side: its stored schedule with the route's own for that side on top."""
    entries = zoo.entries()
    return Schedule.from_mapping(zoo.check_route(entries[EXTEND_ROUTE].route, entries, EXTEND_ROUTE).side_defaults(side, entries)).asdict()


def extend_confirm(side: str, change: dict) -> None:
    """A side at its current schedule and with ``change`` on top, on the seed-13 shapes at its own noise (rule 3)."""
    from hypermd.publish import creased_shapes, procedural_shapes

    torch.set_num_threads(2)
    spec, now = EXTENDED[side], _current(side)
    entry = zoo.entries()[spec["model"]]
    grid = {k: tuple(sorted({now[k], change.get(k, now[k])})) for k in spec["grid"]}
    iterations = tuple(sorted({now["iterations"], change.get("iterations", now["iterations"])}))
    meshes = [*procedural_shapes(EXTEND_CONFIRM_SEED, 8, 15000), *creased_shapes(EXTEND_CONFIRM_SEED, 6)]
    start = time.process_time()
    result = schedule_search(spec["model"], meshes, iterations=iterations, grid=grid, noise=spec["noise"], progress=True)
    result["cpu_seconds"] = round(time.process_time() - start, 1)
    result.update(model=spec["model"], sha256=entry.sha256, current=now, change=change)
    result["estimates"] = [noise_levels(c["noisy"], c["faces"])["rms"] for c in noisy_cases(meshes, spec["noise"])]
    (OUT / f"extend_confirm_{side}.json").write_text(json.dumps(result, indent=1) + "\n")


def extend_confirm_table(side: str) -> None:
    result = json.loads((OUT / f"extend_confirm_{side}.json").read_text())
    below = check_below(zoo.entries()[EXTEND_ROUTE].route["below"])
    now, change = result["current"], result["change"]
    def row(schedule: dict) -> list:
        fields = result["settings"][0]["schedule"]
        want = {k: schedule[k] for k in fields}
        (hit,) = [r for r in result["settings"] if r["schedule"] == want]
        return hit["per_case"]
    names = [(m, k, l) for m in result["meshes"] for k, l in result["noise"]]
    routed = [i for i, e in enumerate(result["estimates"]) if (e < below) == (side == "low")]
    a, b = np.array(row(now))[routed], np.array(row({**now, **change}))[routed]
    holds, summary = _paired(a, b)
    lines = [
        f"Third rule (RULE.md), {side} side {result['model']}: current schedule against {change} on procedural shapes 0-7 and"
        f" creased shapes 0-5 of seed {EXTEND_CONFIRM_SEED}; {len(routed)} of {len(names)} cases routed {side}; "
        f"{result['cpu_seconds'] / 60:.1f} CPU-minutes",
        f"  mean E_a: current {a.mean():.4f}, changed {b.mean():.4f}; {summary}",
        f"  mean and geometric mean both lower: {'yes' if holds else 'no'} (speed by bench_denoise)",
        "",
        "case                                         rms   current  changed",
    ]
    full_a, full_b = row(now), row({**now, **change})
    for i, (m, k, l) in enumerate(names):
        mark = "" if i in routed else "  (other side)"
        lines.append(f"{m + ' ' + k + ' ' + format(l, 'g'):42s} {result['estimates'][i]:6.3f}  {full_a[i]:7.3f}  {full_b[i]:7.3f}{mark}")
    text = "\n".join(lines) + "\n"
    (OUT / f"extend_confirm_{side}.txt").write_text(text)
    print(text)


if __name__ == "__main__":
    if sys.argv[1:] and sys.argv[1] in SIDES:
        search(sys.argv[1])
    elif sys.argv[1:] and sys.argv[1].startswith("extend-") and sys.argv[1][7:] in EXTENDED:
        search(sys.argv[1][7:], EXTENDED, "extend_{side}.json")
    elif sys.argv[1:] == ["table"]:
        table()
    elif sys.argv[1:] == ["extend-table"]:
        table(EXTEND_ROUTE, "extend_{side}.json", "extend_table.txt")
    elif len(sys.argv) == 4 and sys.argv[1] == "extend-confirm":
        extend_confirm(sys.argv[2], json.loads(sys.argv[3]))
    elif len(sys.argv) == 3 and sys.argv[1] == "extend-confirm-table":
        extend_confirm_table(sys.argv[2])
    elif sys.argv[1:] == ["confirm"]:
        confirm()
    elif sys.argv[1:] == ["confirm-table"]:
        confirm_table()
    else:
        raise SystemExit(__doc__)
