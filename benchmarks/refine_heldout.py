"""The guided refinement's settings on a zoo model's held-out *training* cases, from one cached network output.

Run: ``python benchmarks/refine_heldout.py [--model hyper_md.wide_cpu] [--iterations 2] [--cache /tmp/refine_cache]
[--flat-angles 0 5] [--sigmas 0.05 0.1 0.15 0.2 0.3] [--meshes NAME ...]``.

The cases are :func:`hypermd.tune.schedule_search`'s (the model's held-out
training meshes x :data:`hypermd.tune.TUNING_NOISE`, the one seed rule); the
test set is never read. The network runs once per case (``--iterations``
iterations) and its vertices and predicted normals are cached as npz, so every
refinement setting starts from the same output. Prints, per setting (flat
angle x sigma_r x steps 1-16), the mean E_a per mesh, over the CAD-like and
the organic meshes and over all, then leave-one-mesh-out: the best setting of
the other meshes measured on each mesh. Single-threaded; about 15 minutes for
the default model and the defaults on 2 cores.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from hypermd import zoo
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.inference import Schedule, refine
from hypermd.metrics import angular_error
from hypermd.publish import validation_meshes
from hypermd.tune import TUNING_NOISE, noisy_cases

#: Held-out meshes counted as CAD-like (the others of the default model's split are organic).
CAD_LIKE = {"cad", "mechanical2", "cad_flange_000012_s0"}


def is_cad(name: str) -> bool:
    """A CAD-like mesh: one of :data:`CAD_LIKE` or a procedural CAD shape (``cad_<family>_<index>_s<seed>``)."""
    return name in CAD_LIKE or name.startswith("cad_")


STEPS = (1, 2, 4, 8, 12, 16)


def network_outputs(
    model: str,
    iterations: int,
    cache: Path,
    only: list[str] | None,
    noise: tuple[tuple[str, float], ...] = TUNING_NOISE,
    extra: Sequence[tuple[str, np.ndarray, np.ndarray]] = (),
) -> list[dict]:
    """Every held-out case (``noise`` levels) with the network's vertices and predicted normals, cached as npz.

    ``only``: the held-out meshes to keep (None: all of them; an empty list: none, ``extra`` alone).
    ``extra``: more clean meshes ``(name, vertices, faces)`` the model never trained on, after the held-out ones.
    """
    runner = zoo.resolve(model)
    schedule = Schedule.from_mapping(runner.defaults, iterations=iterations, network_light_ratio=0.0)  # every iteration runs
    meshes = [m for m in validation_meshes(zoo.entries()[model].config) if only is None or m[0] in only] + list(extra)
    cache.mkdir(parents=True, exist_ok=True)
    out = []
    for case in noisy_cases(meshes, noise):
        path = cache / f"{model}.{iterations}.{case['mesh']}.{case['kind']}{case['level']:g}.npz"
        saved = None
        if path.exists():
            with np.load(path) as stored:  # read once (an NpzFile reads at every access) and closed
                saved = dict(stored)
        # A name is not a mesh (a procedural shape's name omits its face range): a cached output must fit its case.
        if saved is None or saved["vertices"].shape != case["noisy"].shape or len(saved["guidance"]) != len(case["faces"]):
            for vertices, guidance, _ in runner.network_steps(case["noisy"], case["faces"], schedule):
                pass
            np.savez(path, vertices=vertices, guidance=guidance)
            saved = {"vertices": vertices, "guidance": guidance}
        out.append({**case, "vertices": saved["vertices"], "guidance": saved["guidance"]})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="hyper_md.wide_cpu")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--cache", type=Path, default=Path("/tmp/refine_cache"))
    parser.add_argument("--flat-angles", type=float, nargs="+", default=[0.0, 5.0])
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.05, 0.1, 0.15, 0.2, 0.3])
    parser.add_argument("--meshes", nargs="+", help="only these held-out meshes")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cases = network_outputs(args.model, args.iterations, args.cache, args.meshes)
    errors: dict[str, list[float]] = {"none": [angular_error(c["vertices"], c["faces"], c["clean"]) for c in cases]}
    for case in cases:
        refiner = GuidedFiltering(case["faces"], len(case["vertices"]), radius=Schedule().refine_radius)
        for angle in args.flat_angles:
            for sigma in args.sigmas:
                schedule = Schedule(refine_iterations=STEPS[-1], refine_sigma_r=sigma, refine_flat_angle=angle)

                def record(k: int, work: np.ndarray, angle: float = angle, sigma: float = sigma) -> None:
                    if k in STEPS:
                        errors.setdefault(f"flat {angle:g} sigma {sigma:g} x{k}", []).append(angular_error(work, case["faces"], case["clean"]))

                refine(case["vertices"], case["faces"], case["guidance"], schedule, refiner, record)
        print(f"{case['mesh']} {case['kind']} {case['level']:g} done", flush=True)
    names = list(dict.fromkeys(c["mesh"] for c in cases))
    of_mesh = np.array([names.index(c["mesh"]) for c in cases])

    def per_mesh(values: list[float]) -> np.ndarray:
        return np.array([np.mean(np.asarray(values)[of_mesh == i]) for i in range(len(names))])

    def row(label: str, means: np.ndarray) -> str:
        cad = [m for i, m in enumerate(means) if is_cad(names[i])]
        organic = [m for i, m in enumerate(means) if not is_cad(names[i])]
        groups = " ".join(f"{np.mean(g):7.3f}" if g else "      -" for g in (cad, organic))
        return f"{label:28s}" + " ".join(f"{m:8.3f}" for m in means) + f" | {groups} {np.mean(means):7.3f}"

    print(f"{'E_a (degrees)':28s}" + " ".join(f"{n[:8]:>8s}" for n in names) + " |     CAD organic     all")
    table = {label: per_mesh(values) for label, values in errors.items()}
    for label in sorted(table, key=lambda k: table[k].mean()):
        print(row(label, table[label]))
    held = np.array([table[min(table, key=lambda k: np.delete(table[k], i).mean())][i] for i in range(len(names))])
    print(row("leave one mesh out", held))


if __name__ == "__main__":
    main()
