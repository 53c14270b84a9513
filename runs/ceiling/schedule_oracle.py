"""How much a per-input schedule rule could gain at best: from the committed schedule searches of the default, the
mean E_a of the chosen schedule, of the best schedule of the grid per case (an oracle), and of the better of two or
three network passes per case (the early stop's best possible rule), at the default's gate and refinement.

Run: python runs/ceiling/schedule_oracle.py
"""
import json

import numpy as np

CHOSEN = {"iterations": 3, "network_facet_angle": 12.0, "network_light_ratio": 4.0, "refine_iterations": 16, "refine_light_ratio": 2.75}


def rows(path):
    return {tuple(sorted((k, r["schedule"][k]) for k in CHOSEN)): np.array(r["per_case"]) for r in json.load(open(path))["settings"]}


for label, path in (("six held-out meshes", "runs/iter3_gate/search_light.json"), ("8 unseen shapes", "runs/iter3_gate/search_fresh8.json")):
    table = rows(path)
    key = lambda **changes: tuple(sorted({**CHOSEN, **changes}.items()))  # noqa: E731
    chosen, two, three = table[key()], table[key(iterations=2, network_light_ratio=0.0)], table[key(network_light_ratio=0.0)]
    oracle = np.min(np.array(list(table.values())), axis=0)
    print(f"{label} ({len(chosen)} cases): chosen {chosen.mean():.4f}, per-case best of the grid {oracle.mean():.4f}, "
          f"two passes {two.mean():.4f}, three {three.mean():.4f}, the better of the two per case {np.minimum(two, three).mean():.4f}")
