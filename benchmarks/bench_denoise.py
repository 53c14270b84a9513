"""Denoising time at about 10k, 30k and 100k faces: a zoo model next to the classical BNF and GNF in the same run.

Run: ``python benchmarks/bench_denoise.py [--model NAME] [--compare SPEC ...] [--repeats N] [--device D] [--batch-sizes B ...] [--meshes small cad large]``.
Meshes: ``test/noisy/twelve.obj`` (9k faces), a procedurally generated CAD
part of about 30k faces with Gaussian noise 0.3, and ``test/clean/lucy.obj``
(100k faces) with Gaussian noise 0.3, from ``$HYPERMD_MESHES`` (default
``../shared/meshes``); a synthetic shape replaces any that is missing.
Prints the median seconds, seconds per iteration, the time split by phase
(angles, patch extraction, network, vertex update) and E_a where a ground
truth exists. ``--batch-sizes`` runs the model once per batch size (patches
per forward pass; default: the device's :func:`hypermd.denoise.default_batch_size`).
``--compare SPEC`` adds a model (``NAME`` or ``NAME:key=value,...`` with schedule
overrides, e.g. ``hyper_md.shared_cpu:iterations=4,refine_iterations=0``, the
default of 2026-12-15) run side by side, interleaved repeat by repeat, and the
table gives each model's milliseconds per 1000 faces and its ratio to the
first model's on the same mesh.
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


def synthetic(index: int, min_faces: int, max_faces: int):
    """A generated shape of ``min_faces``..``max_faces`` faces (scaled as the test meshes) and its Gaussian 0.3 copy."""
    _, clean, f = generate_shape(index, seed=0, min_faces=min_faces, max_faces=max_faces)
    clean, _ = normalize_scale(clean)
    return add_gaussian_noise(clean, f, 0.3, seed=1), f, clean


SIZES = ("small", "cad", "large")


def meshes(root: Path, sizes: tuple[str, ...] = SIZES):
    """The three sizes (``sizes`` picks some); where ``root`` lacks twelve or lucy (a GPU machine has no
    ``../shared``), a generated shape of the same size class takes its place, and its label says so."""
    twelve = root / "test" / "noisy" / "twelve.obj"
    lucy = root / "test" / "clean" / "lucy.obj"
    if "small" in sizes:
        if twelve.exists():
            v, f = load_mesh(twelve)
            yield "twelve (published impulsive)", v, f, load_mesh(root / "test" / "clean" / "twelve.obj")[0]
        else:
            yield "synthetic CAD (for twelve), Gaussian 0.3", *synthetic(2, 8000, 11000)
    if "cad" in sizes:
        yield "synthetic CAD star, Gaussian 0.3", *synthetic(4, 26000, 34000)
    if "large" in sizes:
        if lucy.exists():
            clean, f = load_mesh(lucy)
            clean, _ = normalize_scale(clean)
            yield "lucy, Gaussian 0.3", add_gaussian_noise(clean, f, 0.3, seed=1), f, clean
        else:
            yield "synthetic organic (for lucy), Gaussian 0.3", *synthetic(5, 90000, 115000)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default=None, help="zoo name or model file (default: the zoo's default)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default=None)
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[None], help="patches per forward pass of the model")
    parser.add_argument("--compare", action="append", default=[], metavar="SPEC", help="another model, NAME[:key=value,...] (schedule overrides)")
    parser.add_argument("--no-baselines", action="store_true", help="leave out the BNF and GNF references")
    parser.add_argument("--meshes", nargs="+", choices=SIZES, default=list(SIZES), help="which of the three sizes (default: all)")
    args = parser.parse_args()
    root = Path(os.environ.get("HYPERMD_MESHES", Path(__file__).resolve().parents[1] / ".." / "shared" / "meshes"))
    name = args.model or zoo.default_name()
    runner = zoo.resolve(name)  # as denoise runs it: a routed name is its route, estimate included
    methods = [(name if b is None else f"{name} batch {b}", runner, b, {}) for b in args.batch_sizes]
    for spec in args.compare:
        other, _, overrides = spec.partition(":")
        schedule = {k: float(x) if "." in x else int(x) for k, x in (item.split("=", 1) for item in overrides.split(",") if item)}
        methods.append((spec, zoo.resolve(other), None, schedule))
    if not args.no_baselines:
        methods += [("bnf (reference)", create_baseline("bnf"), None, {}), ("gnf (reference)", create_baseline("gnf"), None, {})]
    print(f"model {name}: {runner!r}; medians of {args.repeats} runs, methods interleaved in every repeat")
    print(f"{'mesh':44s} {'faces':>7s} {'method':52s} {'s':>7s} {'s/it':>6s} {'ms/kf':>7s} {'x first':>7s} {'E_a':>6s}  phases (s)")
    for label, v, f, gt in meshes(root, tuple(args.meshes)):
        print(f"{label:44s} {len(f):7d} {'noisy input':52s} {'':>7s} {'':>6s} {'':>7s} {'':>7s} {angular_error(v, f, gt):6.2f}")
        times = {m[0]: [] for m in methods}
        last = {}
        for _ in range(args.repeats):
            for method_name, model, batch, schedule in methods:
                start = time.perf_counter()
                (out, _), report = denoise((v, f), model, device=args.device, batch_size=batch, return_report=True, **schedule)
                times[method_name].append(time.perf_counter() - start)
                last[method_name] = (out, report)
        first = statistics.median(times[methods[0][0]])
        for method_name, *_ in methods:
            median = statistics.median(times[method_name])
            out, report = last[method_name]
            phases = ", ".join(f"{k} {x:.1f}" for k, x in report.phases.items())
            if report.routed_to is not None:  # a route: the side its estimate picked
                estimate = "none" if report.noise_estimate is None else f"{report.noise_estimate:.3f}"
                phases += f"; routed to {report.routed_to} (estimate {estimate})"
            print(
                f"{'':44s} {'':7s} {method_name:52s} {median:7.2f} {median / max(report.iterations, 1):6.2f} "
                f"{1e6 * median / len(f):7.2f} {median / first:7.2f} {angular_error(out, f, gt):6.2f}  {phases}"
            )


if __name__ == "__main__":
    main()
