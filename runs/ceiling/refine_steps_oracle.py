"""How much a better per-input choice of refinement steps could gain at best, on cached held-out training cases of
the default (benchmarks/refine_trend.py cache DIR ...): per case the E_a after 0, 1, 2, 4, 8 and 16 steps of the
default's refinement (its sigma_r, flat blend, radius), the steps its light-ratio gate takes, and the mean over the
cases of the gate's choice against the best count per case (an oracle) and against each fixed count.

Run: OMP_NUM_THREADS=1 python runs/ceiling/refine_steps_oracle.py DIR [CASE_PREFIX ...] > runs/ceiling/refine_steps_oracle.log
"""
import dataclasses
import sys
from pathlib import Path

import numpy as np

from hypermd import zoo
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.inference import noise_ratio, refine
from hypermd.metrics import angular_error

COUNTS = (0, 1, 2, 4, 8, 16)
schedule = zoo.resolve("hyper_md.wide_mid_fresh7_cascade").schedule_of()
files = sorted(p for p in Path(sys.argv[1]).glob("*.npz") if not sys.argv[2:] or p.stem.startswith(tuple(sys.argv[2:])))
table = []
for path in files:
    z = np.load(path)
    faces, clean, vertices, guidance = z["faces"], z["clean"], z["vertices"], z["guidance"]
    refiner = GuidedFiltering(faces, len(vertices), radius=schedule.refine_radius)
    after = {0: vertices}
    refine(vertices, faces, guidance, dataclasses.replace(schedule, refine_iterations=max(COUNTS)), refiner, after.__setitem__)
    errors = {k: angular_error(after[k], faces, clean) for k in COUNTS}
    gate = schedule.refine_steps(noise_ratio(z["input_normals"], guidance, refiner.patches))
    table.append((path.stem, gate, errors))
    print(path.stem.ljust(42), "gate", str(gate).rjust(2), " ".join(f"{k}:{e:.3f}" for k, e in errors.items()), flush=True)
gated = np.mean([e[g] for _, g, e in table])
oracle = np.mean([min(e.values()) for _, _, e in table])
fixed = {k: np.mean([e[k] for _, _, e in table]) for k in COUNTS}
print(f"{len(table)} cases: the gate's steps {gated:.4f}, the best count per case {oracle:.4f}; fixed counts "
      + ", ".join(f"{k}: {v:.4f}" for k, v in fixed.items()))
