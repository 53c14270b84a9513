"""Would a route by the input's estimated noise level pay? (docs/noise_range.md)

Two 300k heads on the same N_D lineage: `hyper_md.wide_mid_p125_300k` (wide noise range) and
`hyper_md.paper_mid_300k` (the paper's 0.1-0.3), each at its stored schedule, on the held-out *training* meshes of
data=mixed at TUNING_NOISE (their publish records, zoo/searches/) plus Gaussian 0.2 (measured here: TUNING_NOISE
has nothing between 0.1 and 0.3). Every case's input gets `hypermd.geometry.estimate_noise`; a route sends inputs
estimated below T to the paper-range model. T is chosen on the held-out meshes, and leaving one mesh out, chosen
on the other five and scored on it. The test pairs are not read.
    python runs/noise_route/route.py measure      (about 6 minutes on one thread; runs/noise_route/g02.json)
    python runs/noise_route/route.py table        (runs/noise_route/table_2026-12-24.txt)
Any other pair: `measure HIGH LOW` / `table HIGH LOW` (zoo names; each model's Gaussian 0.2 cases are measured
once and kept in g02.json beside the others'), e.g. the default's cascade as HIGH:
    python runs/noise_route/route.py measure hyper_md.wide_mid_p125_cascade hyper_md.paper_mid_300k
"""
import json
import sys
from pathlib import Path

import numpy as np

from hypermd import zoo
from hypermd.geometry import estimate_noise
from hypermd.publish import validation_meshes
from hypermd.tune import TUNING_NOISE, measure_schedule, noisy_cases

WIDE, PAPER = "hyper_md.wide_mid_p125_300k", "hyper_md.paper_mid_300k"
OUT = Path("runs/noise_route")
EXTRA = (("gaussian", 0.2),)


def chosen_row(search, entry):
    want = entry.metrics["schedule_validation"]["chosen"]
    for row in search["settings"]:
        if all(row["schedule"].get(k) == v for k, v in want.items() if k in row["schedule"]):
            return row
    raise SystemExit(f"{entry.name}: its chosen schedule is not in its search")


def measure():
    entries = zoo.entries()
    meshes = validation_meshes(entries[WIDE].config)
    path = OUT / "g02.json"
    record = json.loads(path.read_text()) if path.exists() else {"meshes": [m[0] for m in meshes], "noise": [list(n) for n in EXTRA], "models": {}}
    assert record["meshes"] == [m[0] for m in meshes]
    for name in (WIDE, PAPER):
        if name in record["models"]:
            continue
        net = zoo.load(name)
        search = measure_schedule(net, meshes, entries[name].metrics["schedule_validation"]["chosen"], noise=EXTRA, progress=True)
        record["models"][name] = chosen_row(search, entries[name])["per_case"]
    estimates = {}
    for case in noisy_cases(meshes, list(TUNING_NOISE) + list(EXTRA)):
        estimates[f"{case['mesh']} {case['kind']} {case['level']:g}"] = estimate_noise(case["noisy"], case["faces"])
    record["estimates"] = estimates
    path.write_text(json.dumps(record, indent=1))


def table():
    entries = zoo.entries()
    record = json.loads((OUT / "g02.json").read_text())
    meshes = record["meshes"]
    cases, err = [], {WIDE: [], PAPER: []}
    for name in (WIDE, PAPER):
        search = json.loads((Path("zoo/searches") / f"{name}.json").read_text())
        assert search["meshes"] == meshes
        row = chosen_row(search, entries[name])["per_case"]
        k = 0
        for mesh in meshes:
            for kind, level in search["noise"]:
                if name == WIDE:
                    cases.append((mesh, kind, level))
                err[name].append(row[k])
                k += 1
        for i, mesh in enumerate(meshes):
            if name == WIDE:
                cases.append((mesh, "gaussian", 0.2))
            err[name].append(record["models"][name][i])
    w, p = np.array(err[WIDE]), np.array(err[PAPER])
    est = np.array([record["estimates"][f"{m} {k} {x:g}"] for m, k, x in cases])
    mesh_of = np.array([c[0] for c in cases])
    print(f"{len(cases)} held-out cases (6 meshes x Gaussian 0.1 / 0.2 / 0.3 / 0.5, impulsive 0.3); E_a in degrees\n")
    print(f"{'case':44s} {'estimate':>8s} {'wide':>7s} {'paper':>7s}")
    for c, e, a, b in zip(cases, est, w, p):
        print(f"{c[0] + ' ' + c[1] + ' ' + format(c[2], 'g'):44s} {e:8.3f} {a:7.3f} {b:7.3f}")
    grid = np.round(np.arange(0.0, 0.61, 0.02), 2)

    def routed(t, keep):
        return np.where(est[keep] < t, p[keep], w[keep]).mean()

    def ratio(t, keep):  # geometric mean of routed / wide per case: every case alike, not dragon's 15-20 degrees first
        return float(np.exp(np.log(np.where(est[keep] < t, p[keep], w[keep]) / w[keep]).mean()))

    allc = np.ones(len(cases), bool)
    print("\nthreshold T (paper-range model below it): mean over all cases, geometric mean of routed / wide, cases lower")
    for t in grid:
        r = np.where(est < t, p, w)
        print(f"  T {t:4.2f}: {routed(t, allc):.3f}  {ratio(t, allc):.4f}  {int((r < w).sum())} lower, {int((r > w).sum())} higher")
    best = grid[np.argmin([routed(t, allc) for t in grid])]
    print(f"\nwide alone {w.mean():.3f}, paper alone {p.mean():.3f}, route at the best T {best:.2f}: {routed(best, allc):.3f}, "
          f"per-case oracle {np.minimum(w, p).mean():.3f}")
    print("\nleave one mesh out (T chosen on the other five, scored on the one left out):")
    scored_w, scored_r = [], []
    for mesh in meshes:
        train, test = mesh_of != mesh, mesh_of == mesh
        t = grid[np.argmin([routed(x, train) for x in grid])]
        scored_w.append(w[test].mean())
        scored_r.append(routed(t, test))
        print(f"  {mesh:24s} T {t:4.2f}: wide {w[test].mean():.3f}, routed {routed(t, test):.3f}")
    print(f"  mean over meshes: wide {np.mean(scored_w):.3f}, routed {np.mean(scored_r):.3f}")
    print("\nthe same, T chosen by the geometric mean:")
    scored_r = []
    for mesh in meshes:
        train, test = mesh_of != mesh, mesh_of == mesh
        t = grid[np.argmin([ratio(x, train) for x in grid])]
        scored_r.append(routed(t, test))
        print(f"  {mesh:24s} T {t:4.2f}: wide {w[test].mean():.3f}, routed {routed(t, test):.3f}")
    print(f"  mean over meshes: wide {np.mean(scored_w):.3f}, routed {np.mean(scored_r):.3f}")
    t = grid[np.argmin([ratio(x, allc) for x in grid])]
    print(f"  on all six: T {t:.2f}, mean {routed(t, allc):.3f}, geometric mean of routed / wide {ratio(t, allc):.4f}")


if __name__ == "__main__":
    if len(sys.argv) == 4:
        WIDE, PAPER = sys.argv[2], sys.argv[3]
    {"measure": measure, "table": table}[sys.argv[1]]()
