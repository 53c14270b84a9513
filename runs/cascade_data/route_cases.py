"""The default route's held-out view of a new low side: each of the 24 held-out training cases goes where the route
sends it (``NoiseRoute.pick``: rms noise estimate below 0.26 to the low side, else the high side at 4 passes), and the route's mean E_a is
taken with the old and with the new low side (per-case E_a from the measure.py records; nothing is denoised here).

Run: python runs/cascade_data/route_cases.py OLD_LOW.json NEW_LOW.json HIGH.json
"""
import json
import sys

import numpy as np

from hypermd import zoo
from hypermd.publish import validation_meshes
from hypermd.tune import TUNING_NOISE, noisy_cases

ROUTE = zoo.resolve("hyper_md.route_rms_high4_cascade")  # its NoiseRoute: the route's own pick decides each case
rows = []
for path in sys.argv[1:4]:
    rec = json.load(open(path))
    rows.append(np.array(next(r for r in rec["settings"] if r["schedule"]["refine_iterations"] > 0)["per_case"]))
old_low, new_low, high = rows
entry = zoo.entries()["hyper_md.paper_mid_cascade"]
low_cases = []
for i, case in enumerate(noisy_cases(validation_meshes(entry.config), TUNING_NOISE)):
    side, noise = ROUTE.pick(case["noisy"], case["faces"])
    low = side is ROUTE.low
    low_cases.append(low)
    print(f"{case['mesh']:24s} {case['kind']:9s} {case['level']:.1f} estimate {noise:.3f} -> {'low ' if low else 'high'}"
          f" old low {old_low[i]:.3f} new low {new_low[i]:.3f} high {high[i]:.3f}")
low_cases = np.array(low_cases)
old_route = np.where(low_cases, old_low, high)
new_route = np.where(low_cases, new_low, high)
print(f"{low_cases.sum()} of {len(low_cases)} cases routed low")
print(f"route mean E_a: old low side {old_route.mean():.4f}, new low side {new_route.mean():.4f}")
print(f"on the low-routed cases: old {old_low[low_cases].mean():.4f}, new {new_low[low_cases].mean():.4f}")
