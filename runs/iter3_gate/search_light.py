"""Held-out search of the default at 2 and 3 network iterations with the facet gate and the network's early stop
measured after the second pass (network_light_iterations=2): the third pass only where the input's noise ratio
(hypermd.inference.noise_ratio of the second pass's prediction) reaches network_light_ratio. Training meshes only.

Why: runs/iter3_gate/search.json (search.py) found the third pass better on the three CAD-like meshes (cad 1.52 ->
1.45, mechanical2 4.32 -> 4.12, cad_flange 1.72 -> 1.53 at 6 degrees) and 0.6 degrees worse on the detailed dragon.

Run (two processes, one thread each, from the repository root):
  OMP_NUM_THREADS=1 python runs/iter3_gate/search_light.py OUT.json MESH [MESH ...]
  OMP_NUM_THREADS=1 python runs/iter3_gate/search_light.py OUT.json fresh FIRST LAST   (the check on unseen shapes)
  python runs/iter3_gate/search.py --merge OUT.json PART.json [PART.json ...]
MODEL=NAME in the environment searches another zoo model (default: hyper_md.wide_mid_fresh7_cascade, the first
search's; 2026-12-24: MODEL=hyper_md.wide_mid_p125_cascade into runs/iter3_gate/p125_*.json).
"""
import json
import os
import sys

from hypermd import zoo
from hypermd.inference import LearnedDenoiser
from hypermd.publish import procedural_shapes, validation_meshes
from hypermd.tune import GATE_GRID, schedule_search

MODEL = os.environ.get("MODEL", "hyper_md.wide_mid_fresh7_cascade")
GRID = GATE_GRID  # (0, 8, 16) steps x light 0 / 2.75 x facet gate 6 / 8 / 12 x third pass from ratio 0-6

entry = zoo.entries()[MODEL]
stored = zoo.resolve(MODEL)
runner = LearnedDenoiser(stored.net, {**stored.defaults, "network_light_iterations": 2}, stored.label, stored.cascade)
if sys.argv[2] == "fresh":  # procedural shapes FIRST..LAST-1 of generator seed 1 (no zoo run trained on it)
    meshes = procedural_shapes(1, 8, 15000)[int(sys.argv[3]) : int(sys.argv[4])]
else:
    meshes = [m for m in validation_meshes(entry.config) if m[0] in sys.argv[2:]]
search = schedule_search(runner, meshes, iterations=(2, 3), grid=GRID, progress=True)
search.update(
    model=MODEL, sha256=entry.sha256,
    how=f"hypermd.tune.schedule_search on the held-out training meshes, network_light_iterations 2, grid {GRID}, iterations (2, 3)",
)
open(sys.argv[1], "w").write(json.dumps(search, indent=1))
