"""Does the default route misroute strong impulsive noise on the held-out *training* meshes too? (docs/noise_range.md)

The route's threshold was chosen on held-out cases whose impulsive noise is 30 % of the vertices, where the
estimate reads 0.08-0.17 and the low side is better. Here the same six held-out meshes at impulsive 40 % and 50 %,
each side of `hyper_md.route_mid_cascade` at its stored schedule, and every input's estimate (the test set is not
read). About 10 minutes on two threads:
    python runs/noise_route/impulsive.py          (runs/noise_route/impulsive.json, then the table)
Then, with the 30 cases of `route.py` (runs/noise_route/g02.json and the sides' searches), the 42 cases routed by
the robust estimate and by its root-mean-square twin (`impulsive_stats.stats`), each threshold chosen on five
meshes and scored on the sixth (no model runs; seconds):
    python runs/noise_route/impulsive.py table    (runs/noise_route/impulsive_table.txt)
"""
import json
import sys
from pathlib import Path

import numpy as np

from hypermd import zoo
from hypermd.geometry import estimate_noise
from hypermd.publish import validation_meshes
from hypermd.tune import TUNING_NOISE, measure_schedule, noisy_cases

sys.path.insert(0, str(Path(__file__).parent))
from impulsive_stats import stats  # noqa: E402  (the probe's statistics, one definition)

ROUTE = "hyper_md.route_mid_cascade"
NOISE = (("impulsive", 0.4), ("impulsive", 0.5))
OUT = Path("runs/noise_route/impulsive.json")


def main():
    entries = zoo.entries()
    route = entries[ROUTE].route
    sides = {"low": route["low"], "high": route["high"]}
    meshes = validation_meshes(entries[sides["high"]].config)
    record = json.loads(OUT.read_text()) if OUT.exists() else {"meshes": [m[0] for m in meshes], "noise": [list(n) for n in NOISE], "models": {}}
    for name in sides.values():
        if name not in record["models"]:
            chosen = entries[name].metrics["schedule_validation"]["chosen"]
            search = measure_schedule(zoo.load(name), meshes, chosen, noise=NOISE, progress=True)
            row = next(r for r in search["settings"] if r["schedule"]["refine_iterations"] == chosen["refine_iterations"])
            record["models"][name] = row["per_case"]
            OUT.write_text(json.dumps(record, indent=1))
    cases = list(noisy_cases(meshes, list(NOISE)))
    record["estimates"] = [estimate_noise(c["noisy"], c["faces"]) for c in cases]
    OUT.write_text(json.dumps(record, indent=1))
    low, high = (np.array(record["models"][sides[s]]) for s in ("low", "high"))
    est = np.array(record["estimates"])
    print(f"{len(cases)} held-out cases; E_a in degrees; routed: the side the route's {route['below']:g} picks\n")
    print(f"{'case':40s} {'estimate':>8s} {'low':>7s} {'high':>7s} {'routed':>7s}")
    for c, e, a, b in zip(cases, est, low, high):
        print(f"{c['mesh'] + ' ' + c['kind'] + ' ' + format(c['level'], 'g'):40s} {e:8.3f} {a:7.3f} {b:7.3f} {a if e < route['below'] else b:7.3f}")
    routed = np.where(est < route["below"], low, high)
    print(f"\nmean: low {low.mean():.3f}, high {high.mean():.3f}, routed {routed.mean():.3f}; "
          f"routed low {int((est < route['below']).sum())} of {len(cases)}, low side better on {int((low < high).sum())}")


def per_case(name, entries, g02):
    """A side's E_a on the 30 cases of route.py, in its order: its search's cases mesh by mesh, then Gaussian 0.2."""
    search = json.loads((Path("zoo/searches") / f"{name}.json").read_text())
    want = entries[name].metrics["schedule_validation"]["chosen"]
    row = next(r for r in search["settings"] if all(r["schedule"].get(k) == v for k, v in want.items() if k in r["schedule"]))
    return list(row["per_case"]) + list(g02["models"][name])


def table():
    entries = zoo.entries()
    route = entries[ROUTE].route
    g02, extra = json.loads(Path("runs/noise_route/g02.json").read_text()), json.loads(OUT.read_text())
    meshes = validation_meshes(entries[route["high"]].config)
    order = list(noisy_cases(meshes, list(TUNING_NOISE))) + list(noisy_cases(meshes, [("gaussian", 0.2)])) + list(noisy_cases(meshes, list(NOISE)))
    low = np.array(per_case(route["low"], entries, g02) + extra["models"][route["low"]])
    high = np.array(per_case(route["high"], entries, g02) + extra["models"][route["high"]])
    robust, rms = np.array([stats(c["noisy"], c["faces"])[:2] for c in order]).T
    mesh_of = np.array([c["mesh"] for c in order])
    print(f"{len(order)} held-out cases: route.py's 30 and impulsive 0.4 / 0.5; E_a in degrees\n")
    print(f"{'case':40s} {'robust':>7s} {'rms':>7s} {'low':>7s} {'high':>7s}")
    for c, e, r, a, b in zip(order, robust, rms, low, high):
        print(f"{c['mesh'] + ' ' + c['kind'] + ' ' + format(c['level'], 'g'):40s} {e:7.3f} {r:7.3f} {a:7.3f} {b:7.3f}")
    grid = np.round(np.arange(0.0, 0.61, 0.02), 2)
    print(f"\nhigh alone {high.mean():.3f}, low alone {low.mean():.3f}, per-case oracle {np.minimum(low, high).mean():.3f}")
    for label, est in (("robust (estimate_noise)", robust), ("rms", rms)):
        def mean(t, keep):
            return np.where(est[keep] < t, low[keep], high[keep]).mean()

        def ratio(t, keep):
            return float(np.exp(np.log(np.where(est[keep] < t, low[keep], high[keep]) / high[keep]).mean()))

        every = np.ones(len(order), bool)
        for rule, score in (("mean", mean), ("geometric mean", ratio)):
            t = grid[np.argmin([score(x, every) for x in grid])]
            folds = []
            for mesh in dict.fromkeys(mesh_of):
                train, test = mesh_of != mesh, mesh_of == mesh
                folds.append(mean(grid[np.argmin([score(x, train) for x in grid])], test))
            print(f"{label:24s} T by the {rule:14s}: all six T {t:.2f} -> {mean(t, every):.3f}; left one mesh out {np.mean(folds):.3f} "
                  f"(high alone {high.mean():.3f}); at 0.26 {mean(0.26, every):.3f}")


if __name__ == "__main__":
    table() if sys.argv[1:] == ["table"] else main()
