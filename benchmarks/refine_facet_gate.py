"""A learned per-facet refinement gate, against the shipped per-mesh noise-ratio gate: measured, not shipped.

Run: ``python benchmarks/refine_facet_gate.py [--model hyper_md.wide_mid_long2_cascade] [--cache /tmp/refine_cache]
[--train-shapes 8] [--out runs/refine_adaptive/facet_gate_NAME.json]``.

The guided refinement helps CAD parts and hurts smooth, detailed surfaces at
low noise (``refine_adaptive.py``). The shipped gate decides per mesh, from
the noise ratio (:func:`hypermd.inference.noise_ratio`). This asks whether a
decision per *facet* does better when it is learned: a small MLP (16 tanh
units) maps measures of each facet that need no ground truth (the 1-ring bend
of the network's prediction, its maximum and ring mean, the angle the network
turned the input normal and its ring mean, the angle the network's own vertex
update left, the piecewise-flat share and its ring mean; and the mesh's noise
ratio, crease ratio, median bend and median turn) to a strength ``p`` in
[0, 1] that multiplies the refinement's flat share. It is trained to minimise
the mean over facets of ``p e16 + (1 - p) e0`` (e0 / e16: the facet's error
after the network / after 16 refinement steps), every case weighing the same,
on procedural shapes of a generator seed no zoo run trained on
(:func:`hypermd.publish.procedural_shapes`, seed 1), and measured on the
model's held-out *training* meshes (never the test set), both by that proxy
(each facet keeps e0 or e16: optimistic, it ignores that the vertices couple
facets) and by running the refinement with the learned strength.

Result (``--model hyper_md.wide_mid_long2_cascade --cache /work/refine_cache``, 8 fresh shapes x 8 noise
levels for training, the 6 held-out meshes x the same 8 levels measured, about 10 minutes on one thread with
the network outputs cached; record
``runs/refine_adaptive/facet_gate_hyper_md.wide_mid_long2_cascade.json``), mean E_a over the meshes:

==========================  =======  ========  ============  =============  ===========
mesh                        network  16 steps  shipped gate  learned proxy  learned run
==========================  =======  ========  ============  =============  ===========
cad                           2.590     1.759         1.762          1.762        1.758
cad_flange_000012_s0          2.674     2.123         2.161          2.130        2.123
dragon                       17.506    17.758        17.441         17.517       17.526
mechanical2                   6.031     4.735         4.735          4.886        4.812
nefertiti                     7.898     7.389         7.339          7.531        7.465
organic_blob_000007_s0        1.614     1.774         1.620          1.512        1.474
mean over meshes              6.385     5.923     **5.843**          5.890        5.860
==========================  =======  ========  ============  =============  ===========

The learned gate wins on the procedural blob (it resembles its training
shapes) and loses on the real scans (nefertiti 7.47 against 7.34, dragon
17.53 against 17.44) and on mechanical2: procedural shapes do not teach it
where real detail lies, so it is not shipped.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from refine_adaptive import NOISE  # noqa: E402
from refine_heldout import network_outputs  # noqa: E402

from hypermd import zoo  # noqa: E402
from hypermd.baselines.guided_normal import GuidedFiltering  # noqa: E402
from hypermd.baselines.neighbourhood import rows_of  # noqa: E402
from hypermd.geometry import face_normals, normal_angles  # noqa: E402
from hypermd.inference import Schedule  # noqa: E402
from hypermd.inference.denoisers import flat_share, noise_ratio  # noqa: E402
from hypermd.publish import procedural_shapes  # noqa: E402

STEPS = 16
#: Facets per training case (a random subset; every case weighs the same in the loss anyway).
TRAIN_FACETS = 4000


def facet_measures(
    case: dict, network_normals: np.ndarray, schedule: Schedule, refiner: GuidedFiltering
) -> tuple[np.ndarray, np.ndarray, float]:
    """(F, 12) measures of every facet without ground truth (angles as log1p of degrees), the flat share (F,) and the
    mesh's noise ratio (the shipped gate's measure); ``network_normals``: the facet normals of the network's mesh."""
    guidance, faces = case["guidance"], case["faces"]
    patches = refiner.patches
    rows, cols = rows_of(patches), patches.indices
    other = rows != cols
    n = len(faces)
    count = np.bincount(rows, minlength=n)

    def ring_mean(x: np.ndarray) -> np.ndarray:
        return np.bincount(rows, weights=x[cols], minlength=n) / count

    share = flat_share(guidance, patches, schedule.refine_flat_angle)
    bends = normal_angles(guidance[rows[other]], guidance[cols[other]])
    bend = np.bincount(rows[other], weights=bends, minlength=n) / np.maximum(np.bincount(rows[other], minlength=n), 1)
    bend_max = np.zeros(n)
    np.maximum.at(bend_max, rows[other], bends)
    inputs = face_normals(case["noisy"], faces)
    moved = normal_angles(inputs, guidance)
    left = normal_angles(network_normals, guidance)
    local = [np.log1p(x) for x in (bend, bend_max, ring_mean(bend), moved, ring_mean(moved), left)] + [share, ring_mean(share)]
    median_bend = float(np.median(bends))
    whole = (noise_ratio(inputs, guidance, patches), bends.mean() / max(median_bend, 1e-12), median_bend, float(np.median(moved)))
    return np.stack(local + [np.full(n, np.log(w + 1e-3)) for w in whole], axis=1), share, whole[0]


class Gate(torch.nn.Module):
    """Facet measures -> refinement strength in [0, 1] (standardised inputs, one hidden tanh layer)."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, hidden: int = 16) -> None:
        super().__init__()
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.tensor(std, dtype=torch.float32))
        self.net = torch.nn.Sequential(torch.nn.Linear(len(mean), hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.net((x - self.mean) / self.std)[:, 0])

    def strength(self, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self(torch.tensor(x, dtype=torch.float32)).numpy().astype(np.float64)


def train_gate(cases: list[dict], steps: int = 1500, seed: int = 0) -> Gate:
    torch.manual_seed(seed)
    x = np.concatenate([c["x"] for c in cases])
    gate = Gate(x.mean(0), x.std(0) + 1e-6)
    x = torch.tensor(x, dtype=torch.float32)
    e0, e16 = (torch.tensor(np.concatenate([c[k] for c in cases]), dtype=torch.float32) for k in ("e0", "e16"))
    weight = torch.tensor(np.concatenate([np.full(len(c["e0"]), 1.0 / (len(c["e0"]) * len(cases))) for c in cases]), dtype=torch.float32)
    optimizer = torch.optim.Adam(gate.parameters(), lr=1e-2, weight_decay=1e-4)
    for _ in range(steps):
        p = gate(x)
        loss = (weight * (p * e16 + (1 - p) * e0)).sum()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return gate


def collect(schedule: Schedule, cases: list[dict], facets: int | None, rng: np.random.Generator) -> list[dict]:
    """Each case's facet measures and facet errors after the network (e0), the shipped gate's steps and 16 steps."""
    out = []
    for case in cases:
        refiner = GuidedFiltering(case["faces"], len(case["vertices"]), radius=schedule.refine_radius)
        network_normals, clean = face_normals(case["vertices"], case["faces"]), face_normals(case["clean"], case["faces"])
        x, share, ratio = facet_measures(case, network_normals, schedule, refiner)
        taken = schedule.refine_steps(ratio)  # what the shipped gate runs
        work, errors = case["vertices"], {0: normal_angles(network_normals, clean)}
        for step in range(1, STEPS + 1):
            work = refiner(work, lambda n, v: case["guidance"], schedule.refine_sigma_r, 1, schedule.refine_vertex_iterations, share)
            if step in (taken, STEPS):
                errors[step] = normal_angles(face_normals(work, case["faces"]), clean)
        keep = rng.choice(len(x), min(facets, len(x)), replace=False) if facets else slice(None)
        out.append({"mesh": case["mesh"], "kind": case["kind"], "level": case["level"], "x": x[keep], "share": share,
                    "ratio": ratio, "e0": errors[0][keep], "shipped": errors[taken][keep], "e16": errors[STEPS][keep],
                    "case": case, "refiner": refiner, "clean_normals": clean})
        print(f"{case['mesh']} {case['kind']} {case['level']:g}: network {errors[0].mean():.3f} 16 steps {errors[STEPS].mean():.3f}", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="hyper_md.wide_mid_long2_cascade")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--cache", type=Path, default=Path("/tmp/refine_cache"))
    parser.add_argument("--train-seed", type=int, default=1)
    parser.add_argument("--train-shapes", type=int, default=8)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    schedule = Schedule.from_mapping(zoo.resolve(args.model).defaults, iterations=args.iterations)
    rng = np.random.default_rng(0)
    fresh = procedural_shapes(args.train_seed, args.train_shapes, 15000)
    train = collect(schedule, network_outputs(args.model, args.iterations, args.cache, [], NOISE, fresh), TRAIN_FACETS, rng)
    held = collect(schedule, network_outputs(args.model, args.iterations, args.cache, None, NOISE), None, rng)
    gate = train_gate(train)
    rows = []
    for c in held:
        p = gate.strength(c["x"])
        case = c["case"]
        work = c["refiner"](case["vertices"], lambda n, v: case["guidance"], schedule.refine_sigma_r, STEPS,
                            schedule.refine_vertex_iterations, c["share"] * p)
        run = normal_angles(face_normals(work, case["faces"]), c["clean_normals"]).mean()
        rows.append({"mesh": c["mesh"], "kind": c["kind"], "level": c["level"], "network": float(c["e0"].mean()),
                     "steps16": float(c["e16"].mean()), "shipped_gate": float(c["shipped"].mean()), "mean_strength": float(p.mean()),
                     "learned_proxy": float((p * c["e16"] + (1 - p) * c["e0"]).mean()), "learned_run": float(run)})
    columns = ("network", "steps16", "shipped_gate", "learned_proxy", "learned_run")
    meshes = sorted({r["mesh"] for r in rows})
    print(f"\nheld-out mean E_a per mesh ({len(train)} training cases on {args.train_shapes} fresh shapes of seed {args.train_seed})")
    print(f"{'mesh':26s} " + " ".join(f"{c:>13s}" for c in columns) + "  strength")
    means = []
    for m in meshes:
        mine = [r for r in rows if r["mesh"] == m]
        means.append([np.mean([r[c] for r in mine]) for c in columns])
        print(f"{m:26s} " + " ".join(f"{v:13.3f}" for v in means[-1]) + f"  {np.mean([r['mean_strength'] for r in mine]):8.2f}")
    print(f"{'mean over meshes':26s} " + " ".join(f"{v:13.3f}" for v in np.mean(means, axis=0)))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"model": args.model, "schedule": schedule.asdict(), "train_seed": args.train_seed,
                                        "train_shapes": args.train_shapes, "rows": rows}, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
