"""Where a full learned denoise spends its time, phase by phase, next to GNF in the same process.

Run: ``python benchmarks/bench_phases.py [--mesh PATH] [--noise 0.3] [--repeats 3] [--threads 1]
[--baseline REV] [--busy] [--big N]``.

Default mesh: ``test/clean/lucy.obj`` (100k faces) of ``$HYPERMD_MESHES``
(default ``../shared/meshes``) with Gaussian noise 0.3 (seed 1). The zoo's
default model denoises it with its stored schedule and the refinement stage
off (``refine_iterations=0``); the project's GNF (``create_baseline("gnf")``)
runs on the same noisy mesh. The rows are interleaved repeat by repeat
(current code, the baseline revision when given, GNF), so a busy machine
slows all of them alike; medians of ``--repeats``, and the ratio to GNF of the
same run is the figure to track.

``--baseline REV`` imports the ``hypermd`` package at git revision ``REV``
under another name (``git archive``), builds the same model there, copies the
weights and runs its ``LearnedDenoiser`` too; the maximum normal difference
between the two outputs is printed (the fast path must stay within 1e-5).

``--busy`` starts a second process that spins on one core for the whole run
(the "another CPU job" case of issue #13). ``--threads`` sets torch's threads
for the learned rows (default: what :func:`hypermd.inference.choose_threads`
picks); GNF is NumPy/SciPy and single-threaded here.

``--big F`` instead denoises lucy subdivided to about F faces
(``trimesh.remesh.subdivide``: whole passes, then part of the faces), once, current code only, and prints the
phases and this process's peak RSS (``resource.getrusage``); run it under
``/usr/bin/time -v`` for the figure the issue asks for.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from hypermd import zoo
from hypermd.baselines import create_baseline
from hypermd.geometry import add_gaussian_noise, face_normals, load_mesh, normalize_scale
from hypermd.inference import NoiseRoute

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_network  # noqa: E402  (the baseline importer, beside this file)

REPO = Path(__file__).resolve().parents[1]
PHASES = ("setup", "angles", "patches", "network", "vertex update")


def baseline_package(rev: str):
    """``hypermd`` as it was at git revision ``rev`` with the modules the phase table times (see bench_network)."""
    return bench_network.baseline_package(rev, ("models", "data.facets", "inference", "inference.network", "inference.schedule"))


def _spin() -> None:
    while True:
        pass


def load_noisy(path: Path, noise: float, min_faces: int = 0) -> tuple[np.ndarray, np.ndarray]:
    clean, faces = load_mesh(path)
    if min_faces:
        import trimesh

        # Whole subdivisions (4x faces each) while they fit, then subdivide just enough faces
        # (each adds 3) to reach about min_faces.
        while 4 * len(faces) <= min_faces:
            clean, faces = trimesh.remesh.subdivide(clean, faces)
        extra = -(-(min_faces - len(faces)) // 3)
        if extra > 0:
            clean, faces = trimesh.remesh.subdivide(clean, faces, face_index=np.arange(min(extra, len(faces))))
    clean, _ = normalize_scale(clean)
    return add_gaussian_noise(clean, faces, noise, seed=1), np.asarray(faces, dtype=np.int64)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mesh", default=None, help="clean mesh (default lucy); noise is added")
    parser.add_argument("--noise", type=float, default=0.3)
    parser.add_argument("--model", default=None, help="zoo name (default: the zoo's default)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None, help="torch threads of the learned rows (default: automatic)")
    parser.add_argument("--batch-size", type=int, default=None)
    parser.add_argument("--baseline", default=None, help="git revision timed interleaved with the working tree")
    parser.add_argument("--busy", action="store_true", help="a second process spins on one core during the run")
    parser.add_argument("--big", type=int, default=0, help="subdivide lucy to at least this many faces; one current run")
    parser.add_argument("--iterations", type=int, default=None, help="network iterations (default: the model's)")
    parser.add_argument("--no-gnf", action="store_true")
    args = parser.parse_args()

    root = Path(os.environ.get("HYPERMD_MESHES", REPO / ".." / "shared" / "meshes"))
    path = Path(args.mesh) if args.mesh else root / "test" / "clean" / "lucy.obj"
    v, f = load_noisy(path, args.noise, args.big)
    name = args.model or zoo.default_name()
    runner = zoo.resolve(name)
    if isinstance(runner, NoiseRoute):  # e.g. the default: the phases are one network's, the high side's (where lucy at 0.3 goes)
        print(f"{name} routes by noise level; these are the phases of its high side, {runner.high.label}, at its schedule in the route")
        runner, name = runner.high, runner.high.label
    net, defaults = runner.net, dict(runner.defaults)
    spinner = None
    if args.busy:
        spinner = mp.get_context("spawn").Process(target=_spin, daemon=True)
        spinner.start()
    try:
        print(f"torch {torch.__version__}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}, busy={args.busy}")
        print(
            f"mesh {path.name}: {len(f)} faces, Gaussian {args.noise}; model {name} {defaults}, refine_iterations=0"
            + (f", iterations={args.iterations}" if args.iterations is not None else "")
        )
        current = runner  # as denoise runs it: a cascade's second network with it
        rows: dict[str, tuple] = {}

        def learned(denoiser):
            return lambda: denoiser.run(
                v, f, batch_size=args.batch_size, refine_iterations=0, iterations=args.iterations, threads=args.threads
            )

        rows["current"] = learned(current)
        if args.big:
            start = time.perf_counter()
            out, report = rows["current"]()
            seconds = time.perf_counter() - start
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            print(f"current: {seconds:.1f} s; " + ", ".join(f"{k} {x:.1f}" for k, x in report.phases.items()))
            print(f"peak RSS of this process: {rss:.0f} MiB")
            return
        if args.baseline:
            base = baseline_package(args.baseline)
            def rebuilt(source):  # the same architecture and weights in the revision's code
                copy = base.models.create_model(net.arch, **net.model_kwargs)
                copy.load_state_dict(source.state_dict())
                return copy.eval()

            # a cascade's second network goes along (a revision from before the cascade takes single networks only)
            second = {"cascade": rebuilt(runner.cascade)} if runner.cascade is not None else {}
            old = base.inference.LearnedDenoiser(rebuilt(net), defaults, label=name, **second)
            threads = args.threads

            def run_old():
                previous = torch.get_num_threads()
                if threads:
                    torch.set_num_threads(threads)
                try:
                    return old.run(v, f, batch_size=args.batch_size, refine_iterations=0, iterations=args.iterations)
                finally:
                    torch.set_num_threads(previous)

            rows[f"baseline {args.baseline}"] = run_old
        if not args.no_gnf:
            gnf = create_baseline("gnf")
            rows["gnf"] = lambda: (gnf(v, f), None)
        times: dict[str, list[float]] = {k: [] for k in rows}
        phases: dict[str, dict[str, list[float]]] = {k: {} for k in rows}
        outputs = {}
        for _ in range(args.repeats):
            for key, call in rows.items():
                start = time.perf_counter()
                out, report = call()
                times[key].append(time.perf_counter() - start)
                outputs[key] = out
                if report is not None:
                    for phase, s in report.phases.items():
                        phases[key].setdefault(phase, []).append(s)
        gnf_s = statistics.median(times["gnf"]) if "gnf" in times else float("nan")
        print(f"medians of {args.repeats}; threads {args.threads or 'auto'}")
        header = f"{'row':22s} {'total s':>8s} {'x GNF':>6s}  " + " ".join(f"{p:>13s}" for p in PHASES)
        print(header)
        for key in rows:
            med = statistics.median(times[key])
            cells = " ".join(
                f"{statistics.median(phases[key][p]):13.2f}" if p in phases[key] else f"{'':13s}" for p in PHASES
            )
            print(f"{key:22s} {med:8.2f} {med / gnf_s:6.2f}  {cells}")
        if args.baseline:
            a = face_normals(outputs["current"], f)
            b = face_normals(outputs[f"baseline {args.baseline}"], f)
            print(f"max |normal difference| current vs baseline: {np.abs(a - b).max():.3g}")
    finally:
        if spinner is not None:
            spinner.terminate()


if __name__ == "__main__":
    main()
