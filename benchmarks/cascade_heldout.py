"""Does the cascade pay? Mean E_a of a zoo model's schedule with and without its second network, on held-out *training* cases.

Run: ``python benchmarks/cascade_heldout.py --cascade runs/cascade/hyper_md.wide_cpu/model.pt
[--model hyper_md.wide_cpu_adaptive] [--meshes NAME ...] [--noise gaussian:0.1 ...] [--out /tmp/cascade_heldout.json]``.

The cases are :func:`hypermd.tune.schedule_search`'s (the zoo model's
held-out training meshes, :func:`hypermd.publish.validation_meshes`, x
:data:`hypermd.tune.TUNING_NOISE`, the one seed rule); the test set is never
read. For each case it runs (a) ``--model``'s stored schedule as ``denoise``
does (its network iterations, then its refinement) and (b) the same schedule
with ``cascade`` on, from the ``--cascade`` model file (iteration 1 its first
network, which must be ``--model``'s, later iterations its second, the same
refinement guided by the second's normals). E_a is taken after the network
iterations ("net") and at the end ("refined"). Prints every case, then per
mesh (mean over the noise cases) and overall. Results are kept in ``--out``
per case, so an interrupted run continues where it stopped. Single-threaded.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hypermd import zoo
from hypermd.cascade import weights_digest
from hypermd.metrics import angular_error
from hypermd.publish import validation_meshes
from hypermd.tune import TUNING_NOISE, noisy_cases

VARIANTS = ("plain", "cascade")


def measure(runner, case: dict, cascade: bool, overrides: dict) -> dict[str, float]:
    """E_a after the network iterations and after the refinement of one run of ``runner`` on ``case``."""
    faces, clean = case["faces"], case["clean"]
    iterations = runner.schedule_of(**overrides, cascade=cascade).iterations
    after_net: dict[str, float] = {}

    def note(i: int, vertices: np.ndarray) -> None:
        if i == iterations:
            after_net["net"] = angular_error(vertices, faces, clean)

    out, report = runner.run(case["noisy"], faces, callback=note, threads=1, cascade=cascade, **overrides)
    return {**after_net, "refined": angular_error(out, faces, clean), "seconds": report.seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="hyper_md.wide_cpu_adaptive", help="zoo entry whose schedule and held-out meshes are used")
    parser.add_argument("--cascade", required=True, help="model file with the second network (fit stage=cascade)")
    parser.add_argument("--meshes", nargs="+", help="only these held-out meshes")
    parser.add_argument("--noise", nargs="+", help="only these cases, as kind:level (default: TUNING_NOISE)")
    parser.add_argument("--out", type=Path, default=Path("/tmp/cascade_heldout.json"))
    args = parser.parse_args()
    plain, paired = zoo.resolve(args.model), zoo.resolve(args.cascade)
    if weights_digest(plain.net) != weights_digest(paired.net):
        raise SystemExit(f"{args.cascade}: its first network is not {args.model}'s")
    # (b) runs exactly (a)'s schedule, the cascade aside
    overrides = {k: v for k, v in plain.schedule.asdict().items() if k != "cascade"}
    noise = [(k, float(x)) for k, x in (n.split(":") for n in args.noise)] if args.noise else TUNING_NOISE
    meshes = [m for m in validation_meshes(zoo.entries()[args.model].config) if not args.meshes or m[0] in args.meshes]
    done = json.loads(args.out.read_text()) if args.out.exists() else {}
    print(f"schedule: {overrides}", flush=True)
    for case in noisy_cases(meshes, noise):
        key = f"{case['mesh']} {case['kind']}{case['level']:g}"
        if key not in done:
            done[key] = {"plain": measure(plain, case, False, overrides), "cascade": measure(paired, case, True, overrides)}
            args.out.write_text(json.dumps(done, indent=1))
        row = done[key]
        print(f"{key:36s} " + "  ".join(f"{v} net {row[v]['net']:7.3f} refined {row[v]['refined']:7.3f}" for v in VARIANTS), flush=True)
    keys = [f"{c['mesh']} {c['kind']}{c['level']:g}" for c in noisy_cases(meshes, noise)]
    names = list(dict.fromkeys(k.split(" ")[0] for k in keys))
    print(f"\n{'mean E_a (degrees)':24s} {'plain net':>10s} {'cascade net':>12s} {'plain refined':>14s} {'cascade refined':>16s}")

    def line(label: str, chosen: list[str]) -> None:
        values = [np.mean([done[k][v][stage] for k in chosen]) for stage in ("net", "refined") for v in VARIANTS]
        print(f"{label:24s} {values[0]:10.3f} {values[1]:12.3f} {values[2]:14.3f} {values[3]:16.3f}")

    for name in names:
        line(name, [k for k in keys if k.split(" ")[0] == name])
    for kind, level in noise:
        line(f"  {kind} {level:g}", [k for k in keys if k.endswith(f"{kind}{level:g}")])
    line("all", keys)


if __name__ == "__main__":
    main()
