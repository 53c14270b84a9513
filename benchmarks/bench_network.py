"""Where the network's time goes: patches/s, counted FLOP, GFLOP/s against this machine's matmul, a profile.

Run ``python benchmarks/bench_network.py`` (``--help`` for options). One run prints:

* the machine's fp32 matmul GFLOP/s (a 2048 x 2048 product), measured in the
  same process and thread count as everything else;
* per model (default ``hyper_md`` and ``gcn_denoiser``, ``cpu`` preset, N = 32
  nodes of the 2-ring: the zoo's settings): inference patches/s of the network
  phase (``extract`` + ``head_forward`` in eval mode under ``inference_mode``,
  as :class:`hypermd.denoise.MeshDenoiser` calls them), the FLOP per patch
  counted by ``torch.utils.flop_counter.FlopCounterMode`` (matmuls only),
  achieved GFLOP/s and its ratio to the matmul figure;
* stage-1 training patches/s (N_D forward, MSE backward, Adam step, batch 256)
  with its counted FLOP;
* the top operators of a ``torch.profiler`` table of each phase.

Patches are real: the contract patches of a mesh (``--mesh``, default the
first of ``$HYPERMD_MESHES/test/noisy/*.obj``, else a synthetic CAD shape with
Gaussian noise) with their alpha angles and categories.

``--baseline REV`` also builds the same models from the ``hypermd`` package at
git revision ``REV`` (imported under another name, weights copied from the
current models) and times both implementations interleaved in this process,
repeat by repeat, so a busy machine slows both alike; the ratio is the figure.
``--compile`` adds a third training row, the current model with its EdgeConv
training path compiled (:func:`hypermd.models.compile.compile_training`),
timed in the same interleaving, and prints its compile time (the first pass).
Times are medians of ``--repeats``; ``--threads`` defaults to 1 because on a
shared machine a second thread mostly waits.

``--device cuda`` runs the same steps on a GPU: the patches and models move
there, every timed step ends in ``torch.cuda.synchronize()``, the matmul
reference is an 8192 x 8192 product (fp32 with TF32 off, as the models run),
and the profile adds the CUDA kernels. ``--infer-batch`` and ``--train-batch``
take several sizes, one row each, so a GPU's batch size is chosen from the
printed patches/s (``benchmarks/device_check.sh`` runs it so).
"""

from __future__ import annotations

import argparse
import copy
import importlib
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

from hypermd.data.patches import PatchTopology, iter_patches
from hypermd.geometry import add_gaussian_noise, facet_angles, load_mesh, normalize_scale
from hypermd.models import create_model
from hypermd.models.compile import compile_training

REPO = Path(__file__).resolve().parents[1]


def mesh_patches(path: str | None, nodes: int, ring: int, count: int, seed: int) -> tuple[str, dict[str, torch.Tensor]]:
    """``count`` random contract patches of one mesh (features, neighbors, mask, alpha, category, target)."""
    if path is None:
        root = Path(os.environ.get("HYPERMD_MESHES", REPO / ".." / "shared" / "meshes"))
        found = sorted((root / "test" / "noisy").glob("*.obj"))
        path = str(found[0]) if found else None
    if path is not None:
        vertices, faces = load_mesh(path)
        label = Path(path).name
    else:
        from hypermd.data.synthetic import generate_shape

        _, clean, faces = generate_shape(4, seed=0, min_faces=20000, max_faces=26000)
        clean, _ = normalize_scale(clean)
        vertices = add_gaussian_noise(clean, faces, 0.3, seed=1)
        label = "synthetic CAD shape, Gaussian 0.3"
    topology = PatchTopology(faces, len(vertices), nodes=nodes, ring=ring)
    rng = np.random.default_rng(seed)
    chosen = np.sort(rng.choice(len(faces), size=min(count, len(faces)), replace=False))
    angles = facet_angles(vertices, faces)
    parts = list(iter_patches(topology, vertices, chosen))
    facets = torch.cat([p.facets for p in parts])
    order = torch.from_numpy(rng.permutation(len(facets)))  # mix ring lengths as a random batch would
    facets = facets[order]
    batch = {
        "features": torch.cat([p.features for p in parts])[order].contiguous(),
        "neighbors": torch.cat([p.neighbors for p in parts])[order].contiguous(),
        "mask": torch.cat([p.mask for p in parts])[order].contiguous(),
        "alpha": torch.from_numpy(np.stack([angles.alpha_n, angles.alpha_g], 1).astype(np.float32))[facets],
        "category": torch.from_numpy(angles.category)[facets].long(),
    }
    g = torch.Generator().manual_seed(seed)
    batch["target"] = F.normalize(torch.randn(len(facets), 3, generator=g), dim=-1)
    return f"{label}: {len(faces)} faces", batch


def rows(batch: dict[str, torch.Tensor], lo: int, hi: int) -> dict[str, torch.Tensor]:
    return {k: v[lo:hi] for k, v in batch.items()}


def baseline_package(rev: str, submodules: tuple[str, ...] = ()) -> object:
    """``hypermd`` as it was at git revision ``rev``, imported as ``hypermd_base_<rev>`` (with ``submodules`` loaded)."""
    name = "hypermd_base_" + "".join(c if c.isalnum() else "_" for c in rev)
    root = Path(tempfile.mkdtemp(prefix="hypermd_baseline_"))
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "hypermd"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(root)], input=archive, check=True)
    (root / "hypermd").rename(root / name)
    sys.path.insert(0, str(root))
    package = importlib.import_module(name)
    for sub in submodules:
        importlib.import_module(f"{name}.{sub}")
    return package


def baseline_models(rev: str) -> object:
    """``hypermd.models`` as it was at git revision ``rev``."""
    return importlib.import_module(f"{baseline_package(rev).__name__}.models")


def synchronize(device: torch.device) -> None:
    """Wait for ``device``'s queued kernels (a no-op on a CPU), so that a wall-clock time covers the work."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def matmul_gflops(repeats: int, device: torch.device = torch.device("cpu"), size: int | None = None) -> float:
    """fp32 GFLOP/s of a ``size`` x ``size`` product on ``device`` (2048 on a CPU, 8192 on a GPU), median of ``repeats``."""
    size = size or (2048 if device.type == "cpu" else 8192)
    a, b = torch.randn(size, size, device=device), torch.randn(size, size, device=device)
    times = []
    for _ in range(repeats + 1):
        synchronize(device)
        start = time.perf_counter()
        a @ b
        synchronize(device)
        times.append(time.perf_counter() - start)
    return 2.0 * size**3 / statistics.median(times[1:]) / 1e9


def inference_step(model: torch.nn.Module, batch: dict[str, torch.Tensor], size: int) -> Callable[[], None]:
    """The network phase of ``MeshDenoiser.predict_normals`` over the whole batch, ``size`` patches per pass."""
    model.eval()
    alpha = batch["alpha"] if model.uses_offsets else None
    category = batch["category"] if model.uses_candidates else None
    total = len(batch["mask"])

    def step() -> None:
        with torch.inference_mode():
            for lo in range(0, total, size):
                h = model.extract(batch["features"][lo : lo + size], batch["neighbors"][lo : lo + size], batch["mask"][lo : lo + size])
                model.head_forward(
                    h,
                    None if alpha is None else alpha[lo : lo + size],
                    None if category is None else category[lo : lo + size],
                )

    return step


def training_step(model: torch.nn.Module, batch: dict[str, torch.Tensor], size: int) -> Callable[[], None]:
    """Stage 1 over the batch: N_D forward, MSE backward, Adam step, ``size`` patches per step."""
    model.set_stage(1)
    model.train()
    optimizer = torch.optim.Adam(model.stage_parameters(1), lr=1e-6)
    target = (batch["target"] + 1.0) / 2.0
    total = len(target) - len(target) % size

    def step() -> None:
        for lo in range(0, total, size):
            optimizer.zero_grad(set_to_none=True)
            out = model.denoiser(rows(batch, lo, lo + size))
            F.mse_loss(out, target[lo : lo + size]).backward()
            optimizer.step()

    return step


def interleaved(
    steps: dict[str, Callable[[], None]], repeats: int, device: torch.device = torch.device("cpu")
) -> dict[str, float]:
    """Median seconds of every step, timed in turn repeat by repeat after one warm-up each (synchronized on a GPU)."""
    for step in steps.values():
        step()
    times: dict[str, list[float]] = {k: [] for k in steps}
    for _ in range(repeats):
        for name, step in steps.items():
            synchronize(device)
            start = time.perf_counter()
            step()
            synchronize(device)
            times[name].append(time.perf_counter() - start)
    return {k: statistics.median(v) for k, v in times.items()}


def counted_flop(step: Callable[[], None]) -> int:
    with FlopCounterMode(display=False) as counter:
        step()
    return counter.get_total_flops()


def profile_table(step: Callable[[], None], rows_: int, device: torch.device = torch.device("cpu")) -> str:
    step()
    activities = [torch.profiler.ProfilerActivity.CPU]
    if device.type == "cuda":
        activities.append(torch.profiler.ProfilerActivity.CUDA)
    with torch.profiler.profile(activities=activities) as prof:
        step()
        synchronize(device)
    sort = "self_cuda_time_total" if device.type == "cuda" else "self_cpu_time_total"
    return prof.key_averages().table(sort_by=sort, row_limit=rows_, max_name_column_width=40)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", nargs="+", default=["hyper_md", "gcn_denoiser"])
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--nodes", type=int, default=32, help="N (the zoo's: 32)")
    parser.add_argument("--ring", type=int, default=2, help="patch ring (the zoo's: 2)")
    parser.add_argument("--mesh", default=None, help="an .obj (default: the first test/noisy mesh, else synthetic)")
    parser.add_argument("--patches", type=int, default=2048, help="patches per timed inference pass")
    parser.add_argument("--infer-batch", type=int, nargs="+", default=[256], help="patches per forward pass (denoise's CPU default); several: one row each")
    parser.add_argument("--train-batch", type=int, nargs="+", default=[256], help="patches per training step; several: one row each")
    parser.add_argument("--train-patches", type=int, default=1024, help="patches per timed training pass")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--baseline", default=None, help="git revision to time side by side with the working tree")
    parser.add_argument("--compile", action="store_true", help="also time stage-1 training with the compiled EdgeConv path")
    parser.add_argument("--profile-rows", type=int, default=12)
    parser.add_argument("--no-profile", action="store_true")
    parser.add_argument("--device", default="cpu", help="cpu (default) or cuda[:i]")
    args = parser.parse_args()
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        parser.error(f"--device {args.device}: torch {torch.__version__} sees no CUDA device")
    for flag, sizes in (("--infer-batch", args.infer_batch), ("--train-batch", args.train_batch)):
        if min(sizes) < 1:
            parser.error(f"{flag} sizes must be positive, got {sizes}")
    if max(args.train_batch) > args.train_patches:
        parser.error(f"--train-batch {max(args.train_batch)} is larger than --train-patches {args.train_patches}: no full step to time")
    torch.set_num_threads(args.threads)
    torch.backends.cuda.matmul.allow_tf32 = False  # the models' own fp32 (the trainer's precision decides otherwise)
    torch.manual_seed(0)

    label, batch = mesh_patches(args.mesh, args.nodes, args.ring, max(args.patches, args.train_patches), seed=0)
    batch = {k: v.to(device) for k, v in batch.items()}
    infer = rows(batch, 0, args.patches)
    train = rows(batch, 0, args.train_patches)
    real = batch["mask"].sum(1).float()
    base = baseline_models(args.baseline) if args.baseline else None
    peak = matmul_gflops(args.repeats, device)
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else f"{args.threads} thread(s)"
    print(f"torch {torch.__version__}, {where}, median of {args.repeats} repeats")
    print(f"patches: {label}; N = {args.nodes}, ring {args.ring}, mean real nodes {real.mean():.1f}")
    print(f"fp32 matmul {2048 if device.type == 'cpu' else 8192}^2: {peak:.1f} GFLOP/s")
    impls = ["current"] + ([f"baseline {args.baseline}"] if base else [])
    tables = []
    print(f"\n{'model':<14} {'phase':<22} {'impl':<20} {'patches/s':>10} {'MFLOP/patch':>11} {'GFLOP/s':>8} {'of matmul':>9}")
    for name in args.models:
        models = {"current": create_model(name, preset=args.preset).to(device)}
        if base is not None:
            other = base.create_model(name, preset=args.preset)
            other.load_state_dict(models["current"].state_dict())
            models[impls[1]] = other.to(device)
        phases: dict[str, tuple[Callable[[torch.nn.Module], Callable[[], None]], int]] = {}
        for size in args.infer_batch:
            phases[f"inference b{size}"] = (lambda m, size=size: inference_step(m, infer, size), args.patches)
        for size in args.train_batch:
            phases[f"train stage 1 b{size}"] = (lambda m, size=size: training_step(m, train, size), args.train_patches - args.train_patches % size)
        for phase, (make, count) in phases.items():
            steps = {impl: make(model) for impl, model in models.items()}
            shown = list(impls)
            if args.compile and phase.startswith("train"):
                compiled = copy.deepcopy(models["current"])
                compile_training(compiled)
                steps["compiled"] = make(compiled)
                start = time.perf_counter()
                steps["compiled"]()  # compiles every layer shape (forward and backward)
                print(f"{'':<14} {'':<22} {'compile + first pass':<20} {time.perf_counter() - start:>9.1f}s", flush=True)
                shown.insert(1, "compiled")
            seconds = interleaved(steps, args.repeats, device)
            # FLOP of the work itself: counted on the baseline when there is one (a faster path may
            # add small products, e.g. the statistics' weighted sums, that are not the network's work).
            flop = counted_flop(steps[impls[-1]]) / count
            for impl in shown:
                rate = count / seconds[impl]
                gflops = rate * flop / 1e9
                print(
                    f"{name:<14} {phase:<22} {impl:<20} {rate:>10,.0f} {flop / 1e6:>11.3f} {gflops:>8.2f} {gflops / peak:>8.1%}",
                    flush=True,
                )
            if base is not None:
                print(f"{'':<14} {'':<22} {'speed-up':<20} {seconds[impls[1]] / seconds['current']:>9.2f}x")
            if "compiled" in seconds:
                reference = impls[-1]  # the baseline when there is one
                print(f"{'':<14} {'':<22} {'compiled speed-up':<20} {seconds[reference] / seconds['compiled']:>9.2f}x (vs {reference})")
                if base is not None:
                    print(f"{'':<14} {'':<22} {'compiled / current':<20} {seconds['current'] / seconds['compiled']:>9.2f}x")
            if not args.no_profile:
                for impl in [i for i in ("current", "compiled") if i in steps]:
                    tables.append((f"{name} {phase} ({impl})", profile_table(steps[impl], args.profile_rows, device)))
        models["current"].set_stage(None)
    for title, table in tables:
        print(f"\n== top operators: {title}\n{table}")


if __name__ == "__main__":
    main()
