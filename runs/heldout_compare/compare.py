"""Zoo models against a reference on the held-out training meshes, case by case, from their saved schedule records
(zoo/searches/NAME.json, written by `publish --retune`: every model at its chosen schedule, the same 24 cases).
    python runs/heldout_compare/compare.py REFERENCE NAME [NAME ...]
Prints per model the mean E_a, its difference to the reference (mean ± standard error over cases, cases lower) and
the mean per noise setting.
"""
import json
import sys
from pathlib import Path

import numpy as np


def chosen(name):
    s = json.loads((Path("zoo/searches") / f"{name}.json").read_text())
    entry = {e["name"]: e for e in json.loads(Path("zoo/index.json").read_text())}[name]
    want = entry["metrics"]["schedule_validation"]["chosen"]
    for row in s["settings"]:
        if all(row["schedule"].get(k) == v for k, v in want.items() if k in row["schedule"]):
            return s["meshes"], [tuple(n) for n in s["noise"]], np.array(row["per_case"])
    raise SystemExit(f"{name}: no row of its search is its chosen schedule")


ref_name, *names = sys.argv[1:]
meshes, noise, ref = chosen(ref_name)
noise_names = [f"{k} {v:g}" for k, v in noise]
print(f"{'model':40s} {'mean':>6s} {'diff':>16s} {'lower':>6s} " + " ".join(f"{n:>13s}" for n in noise_names))
for name in [ref_name, *names]:
    m, nz, x = chosen(name)
    assert m == meshes and nz == noise, f"{name}: other cases than {ref_name}"
    d = x - ref
    per = x.reshape(len(meshes), len(noise)).mean(0)
    diff = f"{d.mean():+.3f} ± {d.std(ddof=1) / np.sqrt(len(d)):.3f}" if name != ref_name else ""
    print(f"{name:40s} {x.mean():6.3f} {diff:>16s} {int((d < 0).sum()):6d} " + " ".join(f"{p:13.3f}" for p in per))
