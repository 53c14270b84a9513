"""Denoising time at about 10k, 30k and 100k faces: a zoo model next to the classical BNF and GNF in the same run.

Run: ``python benchmarks/bench_denoise.py [--model NAME] [--repeats N] [--device D] [--batch-sizes B ...]``.
Meshes: ``test/noisy/twelve.obj`` (9k faces), a procedurally generated CAD
part of about 30k faces with Gaussian noise 0.3, and ``test/clean/lucy.obj``
(100k faces) with Gaussian noise 0.3, from ``$HYPERMD_MESHES`` (default
``../shared/meshes``); a synthetic shape replaces any that is missing.
Prints the median seconds, seconds per iteration, the time split by phase
(angles, patch extraction, network, vertex update) and E_a where a ground
truth exists. ``--batch-sizes`` runs the model once per batch size (patches
per forward pass; default: the device's :func:`hypermd.denoise.default_batch_size`).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from hypermd import zoo
from hypermd.baselines import create_baseline
from hypermd.data.synthetic import generate_shape
from hypermd.denoise import denoise
from hypermd.geometry import add_gaussian_noise, load_mesh, normalize_scale
from hypermd.metrics import angular_error


def meshes(root: Path):
    twelve = root / "test" / "noisy" / "twelve.obj"
    if twelve.exists():
        v, f = load_mesh(twelve)
        yield "twelve (published impulsive)", v, f, load_mesh(root / "test" / "clean" / "twelve.obj")[0]
    _, clean, f = generate_shape(4, seed=0, min_faces=26000, max_faces=34000)
    clean, _ = normalize_scale(clean)
    yield "synthetic CAD star, Gaussian 0.3", add_gaussian_noise(clean, f, 0.3, seed=1), f, clean
    lucy = root / "test" / "clean" / "lucy.obj"
    if lucy.exists():
        clean, f = load_mesh(lucy)
        clean, _ = normalize_scale(clean)
        yield "lucy, Gaussian 0.3", add_gaussian_noise(clean, f, 0.3, seed=1), f, clean


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default=None, help="zoo name or model file (default: the zoo's default)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default=None)
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[None], help="patches per forward pass of the model")
    args = parser.parse_args()
    root = Path(os.environ.get("HYPERMD_MESHES", Path(__file__).resolve().parents[1] / ".." / "shared" / "meshes"))
    name = args.model or zoo.default_name()
    net = zoo.load(name)
    methods = [(name if b is None else f"{name} batch {b}", net, b) for b in args.batch_sizes]
    methods += [("bnf (reference)", create_baseline("bnf"), None), ("gnf (reference)", create_baseline("gnf"), None)]
    print(f"model {name}: {net.denoise_defaults}; medians of {args.repeats} runs")
    print(f"{'mesh':36s} {'faces':>7s} {'method':26s} {'s':>7s} {'s/it':>6s} {'E_a':>6s}  phases (s)")
    for label, v, f, gt in meshes(root):
        print(f"{label:36s} {len(f):7d} {'noisy input':26s} {'':>7s} {'':>6s} {angular_error(v, f, gt):6.2f}")
        for method_name, model, batch in methods:
            times, report, out = [], None, None
            for _ in range(args.repeats):
                start = time.perf_counter()
                (out, _), report = denoise((v, f), model, device=args.device, batch_size=batch, return_report=True)
                times.append(time.perf_counter() - start)
            median = statistics.median(times)
            phases = ", ".join(f"{k} {x:.1f}" for k, x in report.phases.items())
            print(
                f"{'':36s} {'':7s} {method_name:26s} {median:7.2f} {median / max(report.iterations, 1):6.2f} "
                f"{angular_error(out, f, gt):6.2f}  {phases}"
            )


if __name__ == "__main__":
    main()
