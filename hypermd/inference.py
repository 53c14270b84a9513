"""The inference engine: learned models and classical baselines behind one denoiser protocol.

A :class:`Denoiser` turns noisy vertices into denoised ones for fixed faces.
:func:`hypermd.zoo.resolve` builds one from anything a user may name (a zoo
name, a model file, a checkpoint, a baseline name, a loaded net), and
:func:`hypermd.denoise.denoise` is the API over it.

A learned model (:class:`LearnedDenoiser`) runs its :class:`Schedule`:

1. ``iterations`` network iterations (paper section 3.4; GCN-Denoiser and
   Hyper-MD alike). Each: for Hyper-MD variants the filtered agent of the
   *current* mesh gives every facet its alpha^n, alpha^g and Table 1 category;
   every facet's patch is extracted by the one pipeline training used
   (:class:`hypermd.data.facets.FacetContext`), in chunks of bounded memory;
   the net predicts every normal in its patch frame, which is rotated back to
   the mesh frame (:meth:`~hypermd.data.patches.PatchBatch.to_world`); the
   vertices follow the predicted normals by ``vertex_iterations`` steps of eq. 5.
2. ``refine_iterations`` steps of guided refinement (GCN-Denoiser's recipe,
   ``shared/REFERENCE.md`` "Denoising"): a joint bilateral filter of the
   current face normals whose range weight compares the *network's last
   predicted normals* (a fixed guidance), over the faces within
   ``refine_radius`` mean adjacent-centroid distances, range sigma
   ``refine_sigma_r``, each step ending in ``refine_vertex_iterations`` eq. 5
   updates. It is the one :class:`~hypermd.baselines.guided_normal.GuidedFiltering`
   loop that GNF runs with its own guidance. The network removes the noise;
   the filter removes the low residual mottle it leaves on flat regions
   without crossing the edges the network has recovered.

Every connectivity-only structure (rings, patch topology, edge adjacency,
vertex updater, refinement neighbourhood) is built once per mesh. The mesh is
normalized (bounding-box diagonal 1, centred) while it is worked on and mapped
back at the end, so the output keeps the input's scale and position; vertex and
face order are untouched. A facet whose patch has fewer than
:data:`MIN_PATCH_NODES` real facets (an isolated triangle, a sliver strip)
keeps its current normal, as GCN-Denoiser does for invalid patches.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch

from .baselines import Baseline
from .baselines.guided_normal import GuidedFiltering
from .data.facets import FacetContext, PatchSettings, alpha_tensor
from .geometry import face_normals, normalize_scale
from .models import HyperMD, decode_normal

#: A patch with fewer real facets than this keeps the facet's current normal.
MIN_PATCH_NODES = 3
#: Patches per forward pass by device type (:func:`default_batch_size`).
BATCH_SIZES = {"cpu": 256, "cuda": 8192}

Callback = Callable[[int, np.ndarray], None]


@dataclass
class DenoiseReport:
    """What a denoiser did: sizes, iterations and seconds (total and per phase)."""

    faces: int
    iterations: int
    vertex_iterations: int
    device: str
    seconds: float = 0.0
    phases: dict[str, float] = field(default_factory=dict)
    schedule: dict[str, Any] = field(default_factory=dict)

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


@dataclass(frozen=True)
class Schedule:
    """How a learned model denoises: network iterations, then guided refinement.

    Stored in every exported model's and zoo entry's ``denoise`` defaults and
    overridable per call. Defaults of a net that stores none: 10 network
    iterations (the paper runs about 20 for Hyper-MD, 15 for GCN), no refinement.

    Attributes
    ----------
    iterations
        Network outer iterations (>= 0).
    vertex_iterations
        Eq. 5 steps after each network prediction (>= 0).
    refine_iterations
        Guided refinement steps after the network (>= 0; 0 turns it off).
    refine_sigma_r
        Range sigma of the refinement on guidance differences, in (0, 2]
        (GCN-Denoiser: about 0.3).
    refine_radius
        Neighbourhood radius in mean adjacent-centroid distances, > 0 (GCN-Denoiser: 2).
    refine_vertex_iterations
        Eq. 5 steps after each refinement step (>= 0; GCN-Denoiser: 16).
    """

    iterations: int = 10
    vertex_iterations: int = 10
    refine_iterations: int = 0
    refine_sigma_r: float = 0.3
    refine_radius: float = 2.0
    refine_vertex_iterations: int = 16

    def __post_init__(self) -> None:
        for name in ("iterations", "vertex_iterations", "refine_iterations", "refine_vertex_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if not 0.0 < float(self.refine_sigma_r) <= 2.0:
            raise ValueError(f"refine_sigma_r must lie in (0, 2], got {self.refine_sigma_r!r}")
        if not 0.0 < float(self.refine_radius) <= 100.0:
            raise ValueError(f"refine_radius must lie in (0, 100] mean adjacent-centroid distances, got {self.refine_radius!r}")

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, defaults: Mapping[str, Any] | None, **overrides: Any) -> Schedule:
        """Stored defaults (other keys such as patch settings ignored), then the non-None ``overrides``.

        Raises
        ------
        ValueError
            An override that is not a schedule field, or a value out of range.
        """
        unknown = sorted(set(overrides) - set(cls.fields()))
        if unknown:
            raise ValueError(f"unknown schedule settings {unknown}; valid: {list(cls.fields())}")
        values = {k: v for k, v in (defaults or {}).items() if k in cls.fields()}
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    def asdict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def steps(self) -> int:
        """Outer steps a progress bar counts: network iterations plus refinement steps."""
        return self.iterations + self.refine_iterations


@runtime_checkable
class Denoiser(Protocol):
    """What :func:`hypermd.denoise.denoise` needs of a model: a label, a planned step count and ``run``."""

    label: str
    kind: str  # "model" or "baseline"

    def planned_steps(self, **overrides: Any) -> int: ...

    def run(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        device: str | torch.device | None = None,
        batch_size: int | None = None,
        callback: Callback | None = None,
        **overrides: Any,
    ) -> tuple[np.ndarray, DenoiseReport]: ...


class NetworkNormals:
    """A net bound to one mesh connectivity: predicted normals of any geometry on it.

    Parameters
    ----------
    net
        A registered model (:class:`hypermd.models.HyperMD`), in eval mode.
    context
        The facet pipeline of the mesh, built with the net's patch settings.
    device
        Where the net runs.
    batch_size
        Patches per forward pass (default: :func:`default_batch_size` of ``device``).
    """

    def __init__(self, net: HyperMD, context: FacetContext, device: torch.device, batch_size: int | None = None) -> None:
        self.net = net.to(device).eval()
        self.context = context
        self.device = device
        self.batch_size = int(batch_size) if batch_size is not None else default_batch_size(device)
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.needs_angles = net.uses_candidates or net.uses_offsets

    @torch.inference_mode()
    def __call__(self, vertices: np.ndarray, report: DenoiseReport | None = None) -> np.ndarray:
        """Predicted unit normals of every facet of the mesh ``vertices``: (F, 3) float64."""
        start = time.perf_counter()
        current = face_normals(vertices, self.context.faces)
        alpha = category = None
        if self.needs_angles:
            angles = self.context.angles(vertices)
            alpha, category = alpha_tensor(angles), torch.from_numpy(angles.category)
        if report is not None:
            report.add("angles", time.perf_counter() - start)
        out = current.copy()
        extract = infer = 0.0
        t0 = time.perf_counter()
        for chunk in self.context.patches(vertices):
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
                world = chunk.to_world(local, part).numpy()
                valid = chunk.mask[part].sum(dim=1).numpy() >= MIN_PATCH_NODES
                out[facets.numpy()[valid]] = world[valid]
            t0 = time.perf_counter()
            infer += t0 - t1
        if report is not None:
            report.add("patches", extract)
            report.add("network", infer)
        norm = np.linalg.norm(out, axis=1, keepdims=True)
        return np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), current)


class LearnedDenoiser:
    """A trained net with its stored schedule and patch settings.

    Parameters
    ----------
    net
        A registered model in eval mode.
    defaults
        Its stored ``denoise`` defaults: :class:`Schedule` fields and the patch
        settings (``nodes``, ``ring``) it was trained with.
    label
        How messages and tables name it (zoo name or file).
    """

    kind = "model"

    def __init__(self, net: HyperMD, defaults: Mapping[str, Any] | None = None, label: str = "model") -> None:
        self.net = net
        self.defaults = dict(defaults or {})
        self.patch = PatchSettings.from_mapping(self.defaults)
        self.schedule = Schedule.from_mapping(self.defaults)
        self.label = label

    def __repr__(self) -> str:
        return f"LearnedDenoiser({self.label!r}, {self.schedule}, {self.patch})"

    def planned_steps(self, **overrides: Any) -> int:
        return Schedule.from_mapping(self.defaults, **overrides).steps

    def run(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        device: str | torch.device | None = None,
        batch_size: int | None = None,
        callback: Callback | None = None,
        **overrides: Any,
    ) -> tuple[np.ndarray, DenoiseReport]:
        """Denoised vertices (V, 3) float64 in the input's frame, and the report.

        ``overrides`` are :class:`Schedule` fields (None keeps the stored value).
        ``callback(i, vertices)`` follows every network iteration and every
        refinement step (1-based, in the input's frame).
        """
        schedule = Schedule.from_mapping(self.defaults, **overrides)
        faces = np.asarray(faces, dtype=np.int64)
        start = time.perf_counter()
        work, normalization = normalize_scale(vertices)
        steps = self.network_steps(work, faces, schedule, device, batch_size)
        report, guidance = steps.report, None
        for i, (work, guidance, _) in enumerate(steps, start=1):
            if callback is not None:
                callback(i, normalization.invert(work))
        if schedule.refine_iterations:
            t0 = time.perf_counter()
            if guidance is None:  # refinement alone still needs the network's guidance
                guidance = steps.network(work, report)
                t0 = time.perf_counter()
            refiner = GuidedFiltering(faces, len(work), radius=schedule.refine_radius)
            one_step = dataclasses.replace(schedule, refine_iterations=1)
            for j in range(schedule.refine_iterations):
                work = refine(work, faces, guidance, one_step, refiner)
                if callback is not None:
                    callback(schedule.iterations + j + 1, normalization.invert(work))
            report.add("refinement", time.perf_counter() - t0)
        report.seconds = time.perf_counter() - start
        return normalization.invert(work), report

    def network_steps(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        schedule: Schedule,
        device: str | torch.device | None = None,
        batch_size: int | None = None,
    ) -> NetworkSteps:
        """The network iterations of ``schedule`` on a (normalized) mesh, one at a time.

        Iterating the result yields ``(vertices, predicted normals, report)``
        after each iteration; schedule tuning (:mod:`hypermd.tune`) uses it to
        try every refinement setting on the output of every iteration count.
        """
        return NetworkSteps(self.net, vertices, faces, schedule, self.patch, pick_device(device), batch_size)


class NetworkSteps:
    """Iterator over the network iterations of one mesh (see :meth:`LearnedDenoiser.network_steps`).

    Attributes
    ----------
    network : NetworkNormals
        The net bound to this mesh (its predictions of any geometry).
    report : DenoiseReport
        Filled in as the iterations run.
    """

    def __init__(
        self,
        net: HyperMD,
        vertices: np.ndarray,
        faces: np.ndarray,
        schedule: Schedule,
        patch: PatchSettings,
        device: torch.device,
        batch_size: int | None,
    ) -> None:
        self.schedule = schedule
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.report = DenoiseReport(len(faces), schedule.iterations, schedule.vertex_iterations, str(device), schedule=schedule.asdict())
        t0 = time.perf_counter()
        self.context = FacetContext(faces, len(self.vertices), patch)
        self.network = NetworkNormals(net, self.context, device, batch_size)
        self.report.add("setup", time.perf_counter() - t0)

    def __iter__(self) -> Iterator[tuple[np.ndarray, np.ndarray, DenoiseReport]]:
        work = self.vertices
        for _ in range(self.schedule.iterations):
            predicted = self.network(work, self.report)
            t0 = time.perf_counter()
            work = self.context.updater(work, predicted, self.schedule.vertex_iterations)
            self.report.add("vertex update", time.perf_counter() - t0)
            yield work, predicted, self.report


def refine(
    vertices: np.ndarray, faces: np.ndarray, guidance: np.ndarray, schedule: Schedule, refiner: GuidedFiltering | None = None
) -> np.ndarray:
    """The guided refinement of ``schedule`` alone: vertices (V, 3) float64 after its steps.

    ``guidance`` (F, 3) holds the network's predicted normals; ``refiner`` may
    be passed to reuse its neighbourhood across calls on the same mesh (it is
    built on the first call, from that call's vertices).
    """
    refiner = refiner or GuidedFiltering(faces, len(vertices), radius=schedule.refine_radius)
    return refiner(vertices, lambda n, v: guidance, schedule.refine_sigma_r, schedule.refine_iterations, schedule.refine_vertex_iterations)


class BaselineDenoiser:
    """A classical filter as a :class:`Denoiser`: one call, one step.

    Parameters
    ----------
    baseline
        A :class:`~hypermd.baselines.Baseline`, or any callable
        ``(vertices (V, 3), faces (F, 3)) -> (V, 3)`` vertices.
    label
        Default: the baseline's registry name (or the callable's name).
    """

    kind = "baseline"

    def __init__(self, baseline: Baseline | Callable[[np.ndarray, np.ndarray], np.ndarray], label: str | None = None) -> None:
        self.baseline = baseline
        self.label = label or getattr(baseline, "name", None) or getattr(baseline, "__name__", type(baseline).__name__)

    def __repr__(self) -> str:
        return f"BaselineDenoiser({self.baseline!r})"

    def planned_steps(self, **overrides: Any) -> int:
        return 1

    def run(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        device: str | torch.device | None = None,
        batch_size: int | None = None,
        callback: Callback | None = None,
        **overrides: Any,
    ) -> tuple[np.ndarray, DenoiseReport]:
        """The filter's output (it runs on the CPU; ``device`` and ``batch_size`` do not apply).

        Raises
        ------
        ValueError
            A schedule override was given (not None): those belong to learned models.
        """
        given = sorted(k for k, v in overrides.items() if v is not None)
        if given:
            raise ValueError(f"{given} apply to learned models only, not to baseline {self.label!r} (set its parameters instead)")
        start = time.perf_counter()
        out = np.asarray(self.baseline(vertices, faces), dtype=np.float64)
        report = DenoiseReport(faces=len(faces), iterations=1, vertex_iterations=0, device="cpu")
        report.seconds = time.perf_counter() - start
        if callback is not None:
            callback(1, out)
        return out, report
