"""The :class:`Denoiser` protocol and its two kinds: learned models and classical baselines."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp
import torch

from ..baselines import Baseline
from ..baselines.guided_normal import GuidedFiltering
from ..baselines.neighbourhood import rows_of
from ..data.facets import FacetContext, PatchSettings
from ..geometry import normalize_scale
from ..models import HyperMD
from .network import NetworkSteps, noise_ratio, torch_threads  # noise_ratio: also importable from here, as before
from .schedule import REFINE_SHARP_ANGLE, DenoiseReport, Schedule, pick_device

Callback = Callable[[int, np.ndarray], None]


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
    cascade
        The cascade's second network (same architecture, trained on ``net``'s
        output; :mod:`hypermd.cascade`), run when the schedule's ``cascade``
        is on; None when the model has none.
    """

    kind = "model"

    def __init__(
        self, net: HyperMD, defaults: Mapping[str, Any] | None = None, label: str = "model", cascade: HyperMD | None = None
    ) -> None:
        self.net = net
        self.cascade = cascade
        self.defaults = dict(defaults or {})
        self.patch = PatchSettings.from_mapping(self.defaults)
        self.schedule = Schedule.from_mapping(self.defaults)
        self.label = label

    def __repr__(self) -> str:
        return f"LearnedDenoiser({self.label!r}, {self.schedule}, {self.patch})"

    def schedule_of(self, **overrides: Any) -> Schedule:
        """The stored schedule with ``overrides`` (None keeps a stored value).

        Raises
        ------
        ValueError
            A value out of range, or ``cascade`` on for a model without a second network.
        """
        schedule = Schedule.from_mapping(self.defaults, **overrides)
        self._check_cascade(schedule)
        return schedule

    def _check_cascade(self, schedule: Schedule) -> None:
        if schedule.cascade and self.cascade is None:
            raise ValueError(
                f"cascade: model {self.label!r} has no second network (train one with python -m hypermd.fit stage=cascade "
                f"init_from=MODEL, or denoise with --no-cascade / cascade=False)"
            )

    def planned_steps(self, **overrides: Any) -> int:
        return self.schedule_of(**overrides).steps

    def run(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        device: str | torch.device | None = None,
        batch_size: int | None = None,
        callback: Callback | None = None,
        threads: int | None = None,
        **overrides: Any,
    ) -> tuple[np.ndarray, DenoiseReport]:
        """Denoised vertices (V, 3) float64 in the input's frame, and the report.

        ``overrides`` are :class:`Schedule` fields (None keeps the stored value).
        ``callback(i, vertices)`` follows every network iteration and every
        refinement step (1-based, in the input's frame). ``threads``: torch
        threads for the run (default: :func:`~hypermd.inference.network.choose_threads`,
        the cores other processes leave free).
        """
        with torch_threads(threads):
            return self._run(vertices, faces, device, batch_size, callback, overrides)

    def _run(self, vertices, faces, device, batch_size, callback, overrides) -> tuple[np.ndarray, DenoiseReport]:
        schedule = self.schedule_of(**overrides)
        faces = np.asarray(faces, dtype=np.int64)
        start = time.perf_counter()
        work, normalization = normalize_scale(vertices)
        steps = self.network_steps(work, faces, schedule, device, batch_size)  # the early stop is the iteration's own
        report, guidance, ran = steps.report, None, 0
        for ran, (work, guidance, _) in enumerate(steps, start=1):
            if callback is not None:
                callback(ran, normalization.invert(work))
        report.iterations = report.schedule["iterations"] = ran  # what ran (the light count below network_light_ratio)
        if schedule.refine_iterations:
            t0 = time.perf_counter()
            if guidance is None:  # refinement alone still needs the network's guidance
                guidance = steps.network(work, report)
                t0 = time.perf_counter()
            # the facet pipeline's rings and eq. 5 updater; its neighbourhood is built at its first step, on this mesh
            refiner = GuidedFiltering(
                faces, len(work), radius=schedule.refine_radius, patches=steps.context.vertex_rings, updater=steps.context.updater
            )
            after = None if callback is None else (lambda j, v: callback(ran + j, normalization.invert(v)))
            # The ratio of the guidance the refinement follows: measured by the network's early stop when it stopped (the
            # same guidance), else measured here when the refinement gates on it (without that gate, kept as reported).
            known = None if schedule.refine_light_ratio and not steps.stopped else report.noise_ratio
            inputs = steps.input_normals if schedule.refine_light_ratio else None
            work, taken, report.noise_ratio = guided_refinement(work, faces, guidance, schedule, refiner, inputs, known, after)
            report.schedule["refine_iterations"] = taken  # what ran (the light count below refine_light_ratio)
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
        context: FacetContext | None = None,
        first: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> NetworkSteps:
        """The network iterations of ``schedule`` on a (normalized) mesh, one at a time.

        Iterating the result yields ``(vertices, predicted normals, report)``
        after each iteration that denoise runs: the schedule's early stop
        (``network_light_ratio``) ends the iteration itself
        (:class:`~hypermd.inference.network.NetworkSteps`); schedule tuning
        (:mod:`hypermd.tune`) turns it off to try every refinement setting on
        the output of every iteration count.
        ``schedule.cascade`` runs the second network from iteration 2 on.
        ``context``: the facet pipeline of an earlier call on the same faces
        (connectivity only), reused instead of built again. ``first``: the
        ``(vertices, predicted normals)`` an earlier run of the same mesh and
        net yielded after iteration 1, taken instead of running it again (the
        first iteration depends on neither ``network_facet_angle`` nor the
        later iterations: tuning runs it once for every gate angle).
        """
        self._check_cascade(schedule)
        return NetworkSteps(
            self.net, vertices, faces, schedule, self.patch, pick_device(device), batch_size, self.cascade, context, first
        )


def refine(
    vertices: np.ndarray,
    faces: np.ndarray,
    guidance: np.ndarray,
    schedule: Schedule,
    refiner: GuidedFiltering | None = None,
    callback: Callback | None = None,
) -> np.ndarray:
    """The guided refinement of ``schedule`` alone: vertices (V, 3) float64 after its steps.

    ``guidance`` (F, 3) holds the network's predicted normals; ``refiner`` may
    be passed to reuse its neighbourhood across calls on the same mesh (it is
    built on the first call, from that call's vertices). All
    ``schedule.refine_iterations`` steps run (the light ratio is
    :func:`guided_refinement`'s); ``callback(step, vertices)`` follows each
    (1-based; the arrays may be kept). The steps are the same whether run in
    one call or in several calls with one refiner.
    """
    refiner = refiner or GuidedFiltering(faces, len(vertices), radius=schedule.refine_radius)
    strength = flat_share(guidance, refiner.patches, schedule.refine_flat_angle) if schedule.refine_flat_angle else None

    def follow(step: int, v: np.ndarray) -> bool:  # every step runs, whatever the callback returns (a progress bar's True)
        if callback is not None:
            callback(step, v)
        return False

    return refiner(
        vertices,
        lambda n, v: guidance,
        schedule.refine_sigma_r,
        schedule.refine_iterations,
        schedule.refine_vertex_iterations,
        strength,
        follow,
        schedule.refine_trend_sigma,
    )


def guided_refinement(
    vertices: np.ndarray,
    faces: np.ndarray,
    guidance: np.ndarray,
    schedule: Schedule,
    refiner: GuidedFiltering | None = None,
    input_normals: np.ndarray | None = None,
    ratio: float | None = None,
    callback: Callback | None = None,
) -> tuple[np.ndarray, int, float | None]:
    """The refinement stage as :meth:`LearnedDenoiser.run` runs it after the network: ``(vertices, steps, ratio)``.

    ``schedule.refine_light_ratio`` on: the input's noise ratio
    (:func:`noise_ratio` of ``input_normals``, the facet normals of the
    denoiser's input, against ``guidance``) decides between
    ``refine_light_iterations`` and ``refine_iterations`` steps
    (:meth:`Schedule.refine_steps`); ``ratio``, when given, is taken instead
    of measured. Returns the vertices after the steps, the steps run and the
    ratio (None when the schedule does not gate). ``refiner``, ``callback``:
    as :func:`refine`.

    Raises
    ------
    ValueError
        The schedule gates on the ratio and neither ``ratio`` nor ``input_normals`` is given.
    """
    refiner = refiner or GuidedFiltering(faces, len(vertices), radius=schedule.refine_radius)
    if schedule.refine_light_ratio and schedule.refine_iterations and ratio is None:
        if input_normals is None:
            raise ValueError("refine_light_ratio gates on the input's noise ratio: pass input_normals (the input's facet normals) or ratio")
        ratio = noise_ratio(input_normals, guidance, refiner.patches)
    taken = schedule.refine_steps(ratio)
    if taken:
        vertices = refine(vertices, faces, guidance, dataclasses.replace(schedule, refine_iterations=taken), refiner, callback)
    return vertices, taken, ratio


def flat_share(guidance: np.ndarray, patches: sp.csr_matrix, flat_angle: float, sharp_angle: float = REFINE_SHARP_ANGLE) -> np.ndarray:
    """Piecewise-flat share of every facet, (F,) in [0, 1]: the refinement strength of ``refine_flat_angle``.

    The share of a facet's vertex-sharing 1-ring (``patches``, the refinement's
    own :attr:`GuidedFiltering.patches`; the facet itself not counted) whose
    guidance normal lies within ``flat_angle`` degrees of the facet's, or more
    than ``sharp_angle`` away: 1 on a flat region and along a sharp edge
    between flat ones, lower where the guidance bends smoothly (a facet
    without neighbours: 1).

    :class:`GuidedFiltering` blends each filtered normal with the facet's
    current one by this share (``strength``): flat regions and sharp edges get
    the full filter, smoothly curved regions less. The measure is angular per
    1-ring, so it depends on the tessellation: an icosphere of 1280 faces
    scores 0.09 on average, one of 5120 faces (neighbours under 5 degrees
    apart) 0.91.

    Chosen on the held-out *training* meshes of ``hyper_md.wide_cpu`` only
    (cad, dragon, mechanical2, nefertiti, organic_blob_000007_s0,
    cad_flange_000012_s0 x Gaussian 0.1/0.3/0.5 and impulsive 0.3, the 24
    cases of :func:`hypermd.tune.schedule_search`; refinement from the
    network's 2-iteration output; mean E_a in degrees, CAD-like / organic /
    all): no refinement 4.364 / 9.648 / 7.006; the plain filter the zoo chose
    (8 steps, sigma_r 0.1) 3.280 / 9.759 / 6.520 (it hurts the organic meshes:
    dragon 19.07 -> 20.03); the best plain one of steps up to 16 and sigma_r
    down to 0.05 (16 steps, 0.05) 3.291 / 9.665 / 6.478; this blend with
    ``flat_angle`` 5 (16 steps, 0.1) 3.230 / 9.513 / 6.372, better at every
    noise level. The optimum is flat: the best setting of every flat angle
    3-8 and sharp angle 15-60 tried lies within 6.37-6.42 (at sigma_r
    0.075-0.1, 16 steps; sharp 25: 6.388, 40: 6.372, 60: 6.403, hence
    :data:`REFINE_SHARP_ANGLE` 40; flat 8: 6.371, 3: 6.416). Leave
    one mesh out (the best setting of 5 meshes measured on the 6th): 6.501
    with the blend against 6.739 for the plain filter on the same grid and
    6.829 on the zoo's earlier grid. Blending towards the network's normal
    instead of the current one did worse (6.65), the share squared too (6.42).
    """
    n = len(guidance)
    rows = rows_of(patches)
    other = rows != patches.indices
    cos = np.einsum("ij,ij->i", guidance[rows], guidance[patches.indices])
    clear = other & ((cos > np.cos(np.radians(flat_angle))) | (cos < np.cos(np.radians(sharp_angle))))
    count = np.bincount(rows, weights=other, minlength=n)
    return np.divide(np.bincount(rows, weights=clear, minlength=n), count, out=np.ones(n), where=count > 0)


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
        threads: int | None = None,
        **overrides: Any,
    ) -> tuple[np.ndarray, DenoiseReport]:
        """The filter's output (it runs on the CPU; ``device``, ``batch_size`` and ``threads`` do not apply).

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
