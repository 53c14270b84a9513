"""How far GNF / BNF go on the published twelve past the oracle search's bound of 2000 iterations.

The searched oracle (runs/evaluate/oracle_steps.sh) chose GNF sigma_r 0.07705 at 1999 iterations (E_a 1.261) and
BNF sigma_r 0.2719 at 1945 (2.183), both at the bound and still falling; the default model has 1.039. This runs
each chosen sigma_r on to --steps iterations, printing E_a and the largest vertex move of an iteration (in mean edge
lengths) every --every. A measurement of the test pair's filters, not a choice: nothing is tuned on it.

    python runs/evaluate/twelve_convergence.py > runs/evaluate/twelve_convergence.txt
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hypermd.baselines import create_baseline
from hypermd.geometry import load_mesh, mean_edge_length
from hypermd.metrics import angular_error

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--meshes", default="../shared/meshes")
parser.add_argument("--steps", type=int, default=8000)
parser.add_argument("--every", type=int, default=500)
args = parser.parse_args()
noisy, faces = load_mesh(f"{args.meshes}/test/noisy/twelve.obj")[:2]
clean = load_mesh(f"{args.meshes}/test/clean/twelve.obj")[0]
scale = mean_edge_length(noisy, faces)
for name, params in (("gnf", {"sigma_r": 0.07705, "iterations": args.steps}), ("bnf", {"sigma_r": 0.2719, "outer_iterations": args.steps})):
    state = {"last": np.array(noisy, dtype=np.float64), "best": (np.inf, 0), "start": time.perf_counter()}

    def observe(step: int, v: np.ndarray) -> bool:
        move = float(np.linalg.norm(v - state["last"], axis=1).max()) / scale
        state["last"] = np.array(v)
        if step % args.every == 0 or step == 1:
            e_a = angular_error(v, faces, clean)
            state["best"] = min(state["best"], (e_a, step))
            print(f"{name} {params['sigma_r']} step {step:5d}  E_a {e_a:.4f}  largest move {move:.2e}  {time.perf_counter() - state['start']:.0f} s", flush=True)
        return False

    create_baseline(name, **params)(noisy, faces, observe=observe)
    print(f"{name}: lowest E_a at the printed steps {state['best'][0]:.4f} (step {state['best'][1]})", flush=True)
