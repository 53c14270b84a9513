"""Held-out search of the default at 2 and 3 network iterations with the facet gate (training meshes only).

Run (two processes, one thread each, from the repository root):
  OMP_NUM_THREADS=1 python runs/iter3_gate/search.py OUT.json MESH [MESH ...]
  python runs/iter3_gate/search.py --merge OUT.json PART.json [PART.json ...]
The merged file is a saved search of the model for ``publish --retune NAME --from-search OUT.json``.
"""
import json
import sys

import numpy as np

from hypermd import zoo
from hypermd.publish import validation_meshes
from hypermd.tune import schedule_search

MODEL = "hyper_md.wide_mid_fresh7_cascade"
GRID = {
    "refine_iterations": (0, 4, 8, 16),
    "refine_sigma_r": (0.1,),
    "refine_flat_angle": (5.0,),
    "refine_light_ratio": (0.0, 2.75),
    "network_facet_angle": (0.0, 6.0, 8.0, 12.0, 16.0),
}

if sys.argv[1] == "--merge":
    parts = [json.loads(open(p).read()) for p in sys.argv[3:]]
    rows: dict[str, dict] = {}
    meshes: list[str] = []
    for part in parts:
        meshes += part["meshes"]
        for row in part["settings"]:
            key = json.dumps(row["schedule"], sort_keys=True)
            acc = rows.setdefault(key, {"schedule": row["schedule"], "per_case": [], "passes": []})
            acc["per_case"] += row["per_case"]
            acc["passes"] += [row["network_passes"]] * len(row["per_case"])
    n = sum(len(p["meshes"]) for p in parts) * len(parts[0]["noise"])
    settings = [
        {
            "schedule": r["schedule"],
            "mean_E_a": round(float(np.mean(r["per_case"])), 4),
            "per_case": r["per_case"],
            "network_passes": round(float(np.mean(r["passes"])), 4),
        }
        for r in rows.values()
        if len(r["per_case"]) == n
    ]
    out = {**parts[0], "meshes": meshes, "settings": sorted(settings, key=lambda r: r["mean_E_a"])}
    open(sys.argv[2], "w").write(json.dumps(out, indent=1))
    sys.exit(0)

entry = zoo.entries()[MODEL]
meshes = [m for m in validation_meshes(entry.config) if m[0] in sys.argv[2:]]
search = schedule_search(MODEL, meshes, iterations=(2, 3), grid=GRID, progress=True)
search.update(model=MODEL, sha256=entry.sha256, how=f"hypermd.tune.schedule_search on the held-out training meshes, grid {GRID}, iterations (2, 3)")
open(sys.argv[1], "w").write(json.dumps(search, indent=1))
