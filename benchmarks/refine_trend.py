"""The refinement's first-order range kernel (``refine_trend_sigma``) on a zoo model's held-out *training* cases.

Run (two lanes, one thread each, then the table; the test set is never read):

    OMP_NUM_THREADS=1 python benchmarks/refine_trend.py cache DIR cad dragon mechanical2
    OMP_NUM_THREADS=1 python benchmarks/refine_trend.py cache DIR cad_flange_000012_s0 organic_blob_000007_s0 nefertiti
    OMP_NUM_THREADS=1 python benchmarks/refine_trend.py measure DIR OUT.tsv [NAME ...]   (two lanes: split the names)
    python benchmarks/refine_trend.py table OUT.tsv [OUT.tsv ...]

``cache`` runs the model's network phase as denoise runs it (its early stop included) on every held-out case
(:func:`hypermd.tune.noisy_cases` of :data:`hypermd.tune.TUNING_NOISE`) and keeps the vertices, the last
prediction and the input's facet normals (npz per case). ``measure`` runs the model's own refinement
(:func:`hypermd.inference.guided_refinement`, its light-ratio gate included) and each variant of :data:`VARIANTS` on
every cached case and writes one row per case and variant (a row already in OUT is not measured again). ``table`` prints each variant's mean E_a, per mesh and
overall, against the model's own refinement.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from hypermd import zoo
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.inference import guided_refinement
from hypermd.metrics import angular_error
from hypermd.publish import validation_meshes
from hypermd.tune import TUNING_NOISE, noisy_cases

MODEL = "hyper_md.wide_mid_fresh7_cascade"
#: Refinement variants: the model's schedule with these fields replaced (``own`` is the model's refinement).
VARIANTS = {
    "own": {},
    **{
        f"trend {t:g}, sigma_r {r:g}, flat {a:g}": {"refine_trend_sigma": t, "refine_sigma_r": r, "refine_flat_angle": a}
        for t in (0.3, 0.5)
        for r in (0.1, 0.2)
        for a in (0.0, 5.0)
    },
}


def cache(directory: Path, meshes: list[str], model: str = MODEL) -> None:
    runner = zoo.resolve(model)
    schedule = runner.schedule_of()
    directory.mkdir(parents=True, exist_ok=True)
    held_out = [m for m in validation_meshes(zoo.entries()[model].config) if m[0] in meshes]
    for case in noisy_cases(held_out, TUNING_NOISE):
        faces, noisy = case["faces"], case["noisy"]
        steps = runner.network_steps(noisy, faces, schedule)  # as denoise runs it, its early stop included
        for ran, (vertices, guidance, _) in enumerate(steps, start=1):
            pass
        name = f"{case['mesh']}__{case['kind']}_{case['level']:g}"
        np.savez(directory / f"{name}.npz", vertices=vertices, guidance=guidance, input_normals=steps.input_normals,
                 clean=case["clean"], faces=faces, passes=ran)
        print(name, "network passes", ran, flush=True)


def measure(directory: Path, out: Path, names: list[str], model: str = MODEL) -> None:
    schedule = zoo.resolve(model).schedule_of()
    files = sorted(p for p in directory.glob("*.npz") if not names or p.stem.split("__")[0] in names)
    done = {tuple(line.split("\t")[:2]) for line in out.read_text().splitlines()} if out.exists() else set()
    with out.open("a") as log:
        for path in files:
            z = np.load(path)
            faces, clean = z["faces"], z["clean"]
            refiner = GuidedFiltering(faces, len(z["vertices"]), radius=schedule.refine_radius)
            for label, fields in VARIANTS.items():
                if (path.stem, label) in done:  # measured by an earlier run of the same OUT: resumed
                    continue
                variant = dataclasses.replace(schedule, **fields)
                vertices, taken, _ = guided_refinement(z["vertices"], faces, z["guidance"], variant, refiner, z["input_normals"])
                error = angular_error(vertices, faces, clean)
                log.write(f"{path.stem}\t{label}\t{taken}\t{error:.4f}\n")
                log.flush()
                print(path.stem, label, taken, f"{error:.4f}", flush=True)


def table(files: list[Path]) -> None:
    rows: dict[str, dict[str, float]] = {}
    for path in files:
        for line in path.read_text().splitlines():
            case, label, _, error = line.split("\t")
            rows.setdefault(label, {})[case] = float(error)
    cases = sorted(rows["own"])
    meshes = sorted({c.split("__")[0] for c in cases})
    print(f"{len(cases)} cases; mean E_a per mesh (degrees) and over all; won: cases below the model's own refinement")
    print("variant".ljust(34) + "".join(m[:12].rjust(13) for m in meshes) + "     all   won")
    for label, errors in rows.items():
        if sorted(errors) != cases:
            continue  # a variant not measured on every case
        per_mesh = [np.mean([errors[c] for c in cases if c.startswith(m + "__")]) for m in meshes]
        won = sum(errors[c] < rows["own"][c] for c in cases)
        print(label.ljust(34) + "".join(f"{x:13.3f}" for x in per_mesh) + f"{np.mean(list(errors.values())):8.3f}{won:6d}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=("cache", "measure", "table"))
    parser.add_argument("paths", nargs="+")
    args = parser.parse_args(argv)
    if args.action == "cache":
        cache(Path(args.paths[0]), args.paths[1:])
    elif args.action == "measure":
        measure(Path(args.paths[0]), Path(args.paths[1]), args.paths[2:])
    else:
        table([Path(p) for p in args.paths])
    return 0


if __name__ == "__main__":
    sys.exit(main())
