"""Denoise a mesh with a learned model (or a classical baseline): ``denoise(mesh, model)``.

Command line::

    python -m hypermd.denoise INPUT -o OUTPUT [--model NAME|FILE] [--iterations N] [--device D]

``--model`` takes a zoo name (``python -m hypermd.denoise --list``), an exported
model file (``model.pt`` of a ``fit`` run), a stage checkpoint (``.ckpt``) or a
classical baseline (``bnf``, ``gnf``, ``bmf``, ``l0``, ``laplacian``,
``taubin``); the default is the zoo's best model.

Each outer iteration (paper section 3.4; GCN-Denoiser and Hyper-MD alike):

1. for Hyper-MD variants, the filtered agent of the *current* mesh gives every
   facet its alpha^n, alpha^g and Table 1 category (:func:`hypermd.geometry.facet_angles`);
2. the patch of every facet is extracted by the one extractor training used
   (:func:`hypermd.data.patches.iter_patches`), in chunks of bounded memory;
3. the net predicts every facet's normal in its patch frame, batch by batch,
   which is decoded and rotated back to the mesh frame;
4. the vertices follow the predicted normals by ``vertex_iterations`` steps of eq. 5.

Everything that depends only on the connectivity — rings, patch topology, edge
adjacency, the vertex updater — is built once and reused by every iteration.
The mesh is normalized (bounding-box diagonal 1, centred) while it is worked
on and mapped back at the end, so the output keeps the input's scale and
position; vertex and face order are untouched. Open boundaries, several
components and non-manifold edges need nothing special: a facet whose patch
has fewer than :data:`MIN_PATCH_NODES` real facets (an isolated triangle, a
sliver strip) keeps its current normal, as GCN-Denoiser does for invalid
patches.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import trimesh

from .data.patches import PATCH_NODES, PATCH_RING, PatchTopology, iter_patches
from .geometry import (
    VertexUpdater,
    check_mesh,
    face_edge_adjacency,
    face_normals,
    facet_angles,
    facet_rings,
    normalize_scale,
)
from .models import HyperMD, decode_normal

#: A patch with fewer real facets than this keeps the facet's current normal.
MIN_PATCH_NODES = 3
#: Patches per forward pass by device type (:func:`default_batch_size`).
BATCH_SIZES = {"cpu": 256, "cuda": 8192}
#: Iteration defaults of a net that carries none (the paper: about 20 for Hyper-MD, 15 for GCN).
DEFAULT_ITERATIONS = 10
DEFAULT_VERTEX_ITERATIONS = 10


@dataclass
class DenoiseReport:
    """What :func:`denoise` did: sizes, iterations and seconds (total and per phase)."""

    faces: int
    iterations: int
    vertex_iterations: int
    device: str
    seconds: float = 0.0
    phases: dict[str, float] = field(default_factory=dict)

    def add(self, phase: str, seconds: float) -> None:
        self.phases[phase] = self.phases.get(phase, 0.0) + seconds


def default_batch_size(device: torch.device | str) -> int:
    """Patches per forward pass on ``device``: small on a CPU, large on a GPU.

    On a CPU the inference of a 32-node patch is bound by the neighbour gathers
    and maxima of the EdgeConv layers, whose (batch * N, O) operands must stay
    in cache: ``benchmarks/bench_denoise.py --batch-sizes 256 8192`` measured
    the network phase of the default model on lucy (100k faces, 4 iterations,
    2 threads) at 24.6 s with 256 patches per pass against 49.5 s with 8192
    (512: 27.6 s). A GPU needs large batches to fill it.
    """
    return BATCH_SIZES.get(torch.device(device).type, BATCH_SIZES["cuda"])


def pick_device(device: str | torch.device | None = None) -> torch.device:
    """``device`` if given, else CUDA when available, else CPU."""
    if device is not None:
        return torch.device(device)
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


class MeshDenoiser:
    """A net bound to one mesh connectivity: build once, :meth:`step` per outer iteration.

    Parameters
    ----------
    net
        A registered model (:class:`hypermd.models.HyperMD`), in eval mode.
    faces : (F, 3) int
    n_vertices
        V.
    device
        Where the net runs.
    batch_size
        Patches per forward pass (default: :func:`default_batch_size` of ``device``).
    nodes, ring
        Patch size and ring radius; must be those the net was trained with
        (exported models store them in ``denoise_defaults``).
    """

    def __init__(
        self,
        net: HyperMD,
        faces: np.ndarray,
        n_vertices: int,
        device: torch.device,
        batch_size: int | None = None,
        nodes: int = PATCH_NODES,
        ring: int = PATCH_RING,
    ) -> None:
        self.net = net.to(device).eval()
        self.faces = np.asarray(faces, dtype=np.int64)
        self.device = device
        self.batch_size = int(batch_size) if batch_size is not None else default_batch_size(device)
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.topology = PatchTopology(self.faces, n_vertices, nodes=nodes, ring=ring)
        self.updater = VertexUpdater(self.faces, n_vertices)
        self.needs_angles = net.uses_candidates or net.uses_offsets
        if self.needs_angles:
            self.rings2 = facet_rings(self.faces, n_vertices, 2)
            self.adjacency = face_edge_adjacency(self.faces)

    @torch.inference_mode()
    def predict_normals(self, vertices: np.ndarray, report: DenoiseReport | None = None) -> np.ndarray:
        """Predicted unit normals of every facet of the mesh ``vertices``: (F, 3) float64."""
        start = time.perf_counter()
        current = face_normals(vertices, self.faces)
        alpha = category = None
        if self.needs_angles:
            angles = facet_angles(vertices, self.faces, rings2=self.rings2, adjacency=self.adjacency, updater=self.updater)
            alpha = torch.from_numpy(np.stack([angles.alpha_n, angles.alpha_g], axis=1).astype(np.float32))
            category = torch.from_numpy(angles.category)
        if report is not None:
            report.add("angles", time.perf_counter() - start)
        out = current.copy()
        extract = infer = 0.0
        t0 = time.perf_counter()
        for chunk in iter_patches(self.topology, vertices):
            t1 = time.perf_counter()
            extract += t1 - t0
            for lo in range(0, len(chunk.facets), self.batch_size):
                part = slice(lo, lo + self.batch_size)
                facets = chunk.facets[part]
                h = self.net.extract(
                    chunk.features[part].to(self.device), chunk.neighbors[part].to(self.device), chunk.mask[part].to(self.device)
                )
                raw = self.net.head_forward(
                    h,
                    None if alpha is None else alpha[facets].to(self.device),
                    None if category is None else category[facets].to(self.device),
                )
                local = decode_normal(raw.float()).cpu().double()
                world = torch.einsum("bji,bj->bi", chunk.rotation[part], local).numpy()
                valid = chunk.mask[part].sum(dim=1).numpy() >= MIN_PATCH_NODES
                out[facets.numpy()[valid]] = world[valid]
            t0 = time.perf_counter()
            infer += t0 - t1
        if report is not None:
            report.add("patches", extract)
            report.add("network", infer)
        norm = np.linalg.norm(out, axis=1, keepdims=True)
        return np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), current)

    def step(self, vertices: np.ndarray, vertex_iterations: int, report: DenoiseReport | None = None) -> np.ndarray:
        """One outer iteration: predict normals, then update the vertices."""
        normals = self.predict_normals(vertices, report)
        start = time.perf_counter()
        moved = self.updater(vertices, normals, vertex_iterations)
        if report is not None:
            report.add("vertex update", time.perf_counter() - start)
        return moved


def _split_mesh(mesh: Any) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(mesh, trimesh.Trimesh):
        return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        return np.asarray(mesh[0], dtype=np.float64), np.asarray(mesh[1], dtype=np.int64)
    raise TypeError(f"mesh must be a trimesh.Trimesh or a (vertices, faces) pair, got {type(mesh).__name__}")


def _resolve_model(model: Any) -> Any:
    """A net or baseline from a net, a baseline, a zoo name, a baseline name or a model file path."""
    if isinstance(model, HyperMD) or callable(model) and not isinstance(model, (str, os.PathLike)):
        return model
    from . import zoo
    from .baselines import create_baseline, list_baselines

    if isinstance(model, str) and model in list_baselines():
        return create_baseline(model)
    return zoo.load(model)


def denoise(
    mesh: Any,
    model: Any = None,
    iterations: int | None = None,
    vertex_iterations: int | None = None,
    device: str | torch.device | None = None,
    batch_size: int | None = None,
    callback: Callable[[int, np.ndarray], None] | None = None,
    return_report: bool = False,
) -> Any:
    """Denoise a triangle mesh.

    Parameters
    ----------
    mesh
        ``trimesh.Trimesh`` or ``(vertices (V, 3) float, faces (F, 3) int)``.
    model
        A net from :func:`hypermd.zoo.load`, a zoo name, a model file, a
        baseline name (``"bnf"``, ``"gnf"``, ...) or a baseline object;
        default: the zoo's default model.
    iterations, vertex_iterations
        Outer iterations and eq. 5 steps per iteration; default: the values the
        model was validated with (stored with it).
    device
        ``"cpu"``, ``"cuda"``, ...; default CUDA when available.
    batch_size
        Patches per forward pass; default 256 on a CPU, 8192 on a GPU (:func:`default_batch_size`).
    callback
        Called as ``callback(i, vertices)`` after outer iteration i (1-based), e.g. for a progress bar.
    return_report
        Also return a :class:`DenoiseReport`.

    Returns
    -------
    The denoised mesh, of the input's kind (a new ``Trimesh`` or a ``(vertices, faces)`` pair),
    plus the report when ``return_report``.
    """
    vertices, faces = _split_mesh(mesh)
    check_mesh(vertices, faces)
    start = time.perf_counter()
    resolved = _resolve_model(model if model is not None else _default_model())
    if not isinstance(resolved, HyperMD):  # a classical baseline: one call does it all
        report = DenoiseReport(faces=len(faces), iterations=1, vertex_iterations=0, device="cpu")
        out = np.asarray(resolved(vertices, faces), dtype=np.float64)
        if callback is not None:
            callback(1, out)
    else:
        defaults = getattr(resolved, "denoise_defaults", {})
        iterations = planned_iterations(resolved, iterations)
        vertex_iterations = int(
            vertex_iterations if vertex_iterations is not None else defaults.get("vertex_iterations", DEFAULT_VERTEX_ITERATIONS)
        )
        dev = pick_device(device)
        report = DenoiseReport(faces=len(faces), iterations=iterations, vertex_iterations=vertex_iterations, device=str(dev))
        work, normalization = normalize_scale(vertices)
        t0 = time.perf_counter()
        runner = MeshDenoiser(
            resolved,
            faces,
            len(vertices),
            dev,
            batch_size,
            nodes=int(defaults.get("nodes", PATCH_NODES)),
            ring=int(defaults.get("ring", PATCH_RING)),
        )
        report.add("setup", time.perf_counter() - t0)
        for i in range(iterations):
            work = runner.step(work, vertex_iterations, report)
            if callback is not None:
                callback(i + 1, normalization.invert(work))
        out = normalization.invert(work)
    report.seconds = time.perf_counter() - start
    result = trimesh.Trimesh(out, faces, process=False) if isinstance(mesh, trimesh.Trimesh) else (out, faces)
    return (result, report) if return_report else result


def planned_iterations(model: Any, iterations: int | None = None) -> int:
    """The outer iterations ``denoise`` will run with ``model`` (a resolved net or baseline): 1 for a baseline."""
    if not isinstance(model, HyperMD):
        return 1
    return int(iterations if iterations is not None else getattr(model, "denoise_defaults", {}).get("iterations", DEFAULT_ITERATIONS))


def _default_model() -> Any:
    from . import zoo

    return zoo.load(zoo.default_name())


def main(argv: list[str] | None = None) -> int:
    from ._cli import guarded

    return guarded(_main)(argv)


def _main(argv: list[str]) -> int:
    from tqdm.auto import tqdm

    from . import zoo
    from ._cli import Parser, check_device, check_output, fail, number_in_range, read_mesh
    from .baselines import list_baselines
    from .geometry import MeshError, fit_normalization, save_mesh

    parser = Parser(prog="python -m hypermd.denoise", description="Denoise a triangle mesh (vertex and face order kept).")
    parser.add_argument("input", nargs="?", help="noisy mesh (obj, off, ply, stl)")
    parser.add_argument("-o", "--output", help="denoised mesh; never the input")
    parser.add_argument("--model", help="zoo name, model file (.pt), checkpoint (.ckpt) or baseline name (default: the zoo's best)")
    parser.add_argument("--iterations", type=int, help="outer iterations, 0..1000 (default: the model's validated value)")
    parser.add_argument("--vertex-iterations", type=int, help="vertex updates per iteration, 0..1000 (default: the model's)")
    parser.add_argument("--device", help="cpu, cuda, cuda:1, ... (default: cuda when available)")
    parser.add_argument("--list", action="store_true", help="list zoo models and baselines, then exit")
    args = parser.parse_args(argv)
    if args.list:
        for name in zoo.list():
            print(name + ("  (default)" if zoo.entries()[name].default else ""))
        for name in list_baselines():
            print(f"{name}  (baseline)")
        return 0
    if args.input is None or args.output is None:
        fail("give INPUT and -o OUTPUT (or --list)")
    number_in_range("--iterations", args.iterations, 0, MAX_CLI_ITERATIONS)
    number_in_range("--vertex-iterations", args.vertex_iterations, 0, MAX_CLI_ITERATIONS)
    check_device(args.device)
    check_output(args.input, args.output)
    vertices, faces = read_mesh(args.input)
    fit_normalization(vertices, source=args.input)  # all vertices coincide: nothing to denoise, for a net or a baseline
    model = _resolve_model(args.model if args.model is not None else zoo.default_name())
    label = args.model or getattr(model, "zoo_name", "default")
    bar = tqdm(total=planned_iterations(model, args.iterations), desc=f"denoising with {label}", unit="it")

    def advance(i: int, _: np.ndarray) -> None:
        bar.update(1)

    try:
        (out, _), report = denoise(
            (vertices, faces), model, args.iterations, args.vertex_iterations, args.device, callback=advance, return_report=True
        )
    except MeshError as exc:  # the arrays have no file name; the input has
        raise MeshError(args.input, exc.problem) from None
    finally:
        bar.close()
    save_mesh(args.output, out, faces)
    per_iteration = report.seconds / max(report.iterations, 1)
    print(
        f"{args.output}: {report.faces} faces, model {label}, {report.iterations} iterations x "
        f"{report.vertex_iterations} vertex updates, {report.seconds:.2f} s ({per_iteration:.2f} s per iteration) on {report.device}"
    )
    return 0


#: Largest ``--iterations`` / ``--vertex-iterations`` the CLI takes (the paper uses about 20 and 10).
MAX_CLI_ITERATIONS = 1000


if __name__ == "__main__":
    raise SystemExit(main())
