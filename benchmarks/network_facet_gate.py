"""Can the second network pass skip the facets the first one already settled? A probe on held-out *training* cases.

Run: ``python benchmarks/network_facet_gate.py MODEL [--angles 2 4 6 8 12 16] [--meshes NAME ...] [--out FILE.json]``
(a zoo name whose schedule runs two network iterations; the test set is never read).

The default's two network passes cost most of its denoise time, and a stronger N_D (64-node patches, the ``large``
preset) costs 2-2.5x more per pass. After the first pass most facets of a CAD part lie inside flat regions, where the
second pass can only move the normal by the little residual noise that the guided refinement removes next anyway.
The gate: a facet goes through the second pass only if its first-pass normal is more than ``angle`` degrees from the
first-pass normal of some facet sharing a vertex with it (:func:`hypermd.inference.network.ring_spread` over
:attr:`FacetContext.vertex_rings`, the refinement's own 1-ring); every other facet keeps a normal without a network
call, either its first-pass prediction (``previous``) or its facet normal on the mesh the first pass's vertex update
left (``current``). Then the vertex update and the model's own refinement (steps, sigma_r, flat angle, light
ratio) run as :meth:`LearnedDenoiser.run` does.

A facet's patch depends on the mesh only, not on the other facets' predictions, so one full second pass per case
gives every gated variant exactly: its normals where the gate lets a facet through, the fallback elsewhere. Angle 0
runs every facet and must reproduce ``LearnedDenoiser.run`` without its gate, and the model's stored angle (if
searched) its run with it (both checked on every case). Prints, per angle and fallback,
the mean E_a over the cases (all, CAD-like, organic), the share of facets the second pass ran on, and per mesh; the
second pass's cost scales with that share (its patches and its network phase both).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from refine_heldout import is_cad  # noqa: E402

from hypermd import zoo  # noqa: E402
from hypermd.baselines.guided_normal import GuidedFiltering  # noqa: E402
from hypermd.geometry import face_normals, normalize_scale  # noqa: E402
from hypermd.inference import guided_refinement  # noqa: E402
from hypermd.inference.network import ring_spread  # noqa: E402
from hypermd.metrics import angular_error  # noqa: E402
from hypermd.publish import validation_meshes  # noqa: E402
from hypermd.tune import TUNING_NOISE, noisy_cases  # noqa: E402

FALLBACKS = ("previous", "current")


def run_case(runner, case: dict, angles: list[float]) -> dict:
    schedule = runner.schedule_of()
    if schedule.iterations != 2:
        raise SystemExit(f"{runner.label}: the probe gates the second of two network iterations; its schedule runs {schedule.iterations}")
    faces, clean = case["faces"], case["clean"]
    noisy, normalization = normalize_scale(case["noisy"])  # as LearnedDenoiser.run works on it
    steps = runner.network_steps(noisy, faces, schedule)
    context = steps.context
    first = steps.network(noisy)
    moved = context.updater(noisy, first, schedule.vertex_iterations)
    second_net = steps.second if steps.second is not None else steps.network
    second = second_net(moved)
    refiner = GuidedFiltering(faces, len(noisy), radius=schedule.refine_radius, patches=context.vertex_rings, updater=context.updater)
    spread = ring_spread(first, context.vertex_rings)
    inputs = face_normals(noisy, faces)
    fallback = {"previous": first, "current": face_normals(moved, faces)}
    out: dict = {"mesh": case["mesh"], "kind": case["kind"], "level": case["level"], "faces": len(faces), "angles": {}}
    # The library's own runs to reproduce: the ungated schedule, and the model's stored gate angle if it has one.
    stored = runner.schedule.network_facet_angle
    references = {0.0: runner.run(case["noisy"], faces, network_facet_angle=0.0)[0]}
    if stored > 0 and stored in angles:
        references[stored] = runner.run(case["noisy"], faces)[0]
    for angle in angles:
        through = spread > angle
        for name in FALLBACKS if angle > 0 else FALLBACKS[:1]:
            guidance = np.where(through[:, None], second, fallback[name])
            work = context.updater(moved, guidance, schedule.vertex_iterations)
            work = guided_refinement(work, faces, guidance, schedule, refiner, inputs)[0]  # as LearnedDenoiser.run
            work = normalization.invert(work)
            e_a = angular_error(work, faces, clean)
            if angle in references and name == "previous":
                # The gated run batches a subset of the facets, and float32 forwards of other batch shapes differ by
                # ~1e-6, which 16 refinement steps grow to ~1e-4 in a vertex: that run is checked on its E_a.
                gap = float(np.abs(work - references[angle]).max())
                e_gap = abs(e_a - angular_error(references[angle], faces, clean))
                if gap > 1e-9 if angle == 0 else (gap > 1e-3 or e_gap > 1e-3):
                    raise SystemExit(
                        f"{case['mesh']}: angle {angle:g} is not LearnedDenoiser.run (max vertex gap {gap:.3g}, E_a gap {e_gap:.3g})"
                    )
            out["angles"][f"{angle:g} {name}"] = {"E_a": e_a, "share": float(through.mean())}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--angles", type=float, nargs="+", default=[2.0, 4.0, 6.0, 8.0, 12.0, 16.0])
    parser.add_argument("--meshes", nargs="+", help="only these held-out meshes")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    runner = zoo.resolve(args.model)
    meshes = [m for m in validation_meshes(zoo.entries()[args.model].config) if args.meshes is None or m[0] in args.meshes]
    angles = [0.0] + sorted(a for a in args.angles if a > 0)
    results = []
    for case in noisy_cases(meshes, TUNING_NOISE):
        results.append(run_case(runner, case, angles))
        best = results[-1]["angles"]
        print(f"{case['mesh']} {case['kind']} {case['level']:g}: " + ", ".join(f"{k} {v['E_a']:.3f} ({v['share']:.2f})" for k, v in best.items()), flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"model": args.model, "cases": results}, indent=1))
    keys = list(results[0]["angles"])
    groups = {"all": results, "CAD-like": [r for r in results if is_cad(r["mesh"])], "organic": [r for r in results if not is_cad(r["mesh"])]}
    groups = {name: rows for name, rows in groups.items() if rows}
    print(f"\n{args.model}: mean E_a over the held-out cases (share of facets through the second pass, face-weighted)")
    print(f"{'gate':<16}" + "".join(f"{g:>22}" for g in groups))
    for key in keys:
        cells = []
        for rows in groups.values():
            e = np.mean([r["angles"][key]["E_a"] for r in rows])
            share = sum(r["angles"][key]["share"] * r["faces"] for r in rows) / sum(r["faces"] for r in rows)
            cells.append(f"{e:>14.4f} ({share:.2f})")
        print(f"{key:<16}" + "".join(cells))
    names = list(dict.fromkeys(r["mesh"] for r in results))
    print(f"\nper mesh, mean E_a\n{'gate':<16}" + "".join(f"{n[:14]:>16}" for n in names))
    for key in keys:
        print(f"{key:<16}" + "".join(f"{np.mean([r['angles'][key]['E_a'] for r in results if r['mesh'] == n]):>16.4f}" for n in names))


if __name__ == "__main__":
    main()
