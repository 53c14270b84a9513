"""Held-out (training meshes only) and test-pair scores of the loss A/B's N_D-alone zoo rows, from zoo/index.json.

    python runs/loss_ab/heldout.py hyper_md_no_hypernet.wide_mid_cont8_mse hyper_md_no_hypernet.wide_mid_cont8_distance ...

Per held-out mesh the mean E_a over its four noise cases with the row's schedule (and without refinement), the mean
and the geometric mean over the 24 cases; then the measured (never tuned-on) test pairs.
"""

import json
import math
import sys
from collections import defaultdict

entries = {e["name"]: e for e in json.load(open("zoo/index.json"))}
names = sys.argv[1:]


def per_mesh(cases):
    by = defaultdict(list)
    for c in cases:
        by[c["mesh"].split("_0")[0]].append(c["E_a"])
    return {m: sum(v) / len(v) for m, v in by.items()}


for key, title in (("chosen_per_case", "with the schedule"), ("without_refinement_per_case", "network passes only")):
    rows = {n: entries[n]["metrics"]["schedule_validation"][key] for n in names}
    meshes = list(per_mesh(next(iter(rows.values()))))
    print(f"\nheld out, {title}:\n| model | " + " | ".join(meshes) + " | mean | geo. mean |")
    print("|---|" + "---:|" * (len(meshes) + 2))
    for n, cases in rows.items():
        pm = per_mesh(cases)
        mean = sum(c["E_a"] for c in cases) / len(cases)
        geo = math.exp(sum(math.log(c["E_a"]) for c in cases) / len(cases))
        print(f"| {n} | " + " | ".join(f"{pm[m]:.3f}" for m in meshes) + f" | {mean:.4f} | {geo:.4f} |")
pairs = ["block", "sharp_sphere", "twelve", "bunny", "julius"]
print("\ntest pairs (measured only):\n| model | " + " | ".join(pairs) + " | mean |\n|---|" + "---:|" * 6)
for n in names:
    m = entries[n]["metrics"]
    print(f"| {n} | " + " | ".join(f"{m['per_mesh'][p]['E_a']:.3f}" for p in pairs) + f" | {m['mean_E_a']:.4f} |")
