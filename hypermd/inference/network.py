"""The network phase of a learned model: predicted normals of every facet, iteration by iteration."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from typing import Any
from contextlib import contextmanager

import numpy as np
import scipy.sparse as sp
import torch

from ..baselines.neighbourhood import rows_of
from ..data.facets import FacetContext, PatchSettings, alpha_tensor
from ..data.patches import spin_about_normal, spin_features
from ..geometry import face_normals, normal_angles
from ..models import HyperMD, decode_normal
from .schedule import DenoiseReport, Schedule, default_batch_size

#: A patch with fewer real facets than this keeps the facet's current normal.
MIN_PATCH_NODES = 3


#: Most torch threads :func:`choose_threads` picks (torch's own setting bounds it too).
MAX_THREADS = 64


def choose_threads(threads: int | None = None) -> int:
    """Torch threads for a denoise: ``threads`` if given, else the cores nobody else is using.

    The network's kernels are short and synchronize after every operator, so a
    thread that shares its core with another busy process makes every operator
    wait for it: on this project's 2-core machine one other CPU job made the
    2-thread denoise about 3x slower while single-threaded GNF lost 15 %
    (issue #13). Without ``threads`` the choice is the cores available to this
    process minus the 1-minute load average (rounded, at least 1), and never
    more than ``torch.get_num_threads()`` (so ``OMP_NUM_THREADS`` still caps it).
    """
    if threads is not None:
        if isinstance(threads, bool) or int(threads) != threads or not 1 <= threads <= MAX_THREADS:
            raise ValueError(f"threads must be an integer in [1, {MAX_THREADS}], got {threads!r}")
        return int(threads)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:  # not available on this platform
        load = 0.0
    return max(1, min(torch.get_num_threads(), cores, int(cores - load + 0.5)))


@contextmanager
def torch_threads(threads: int | None = None) -> Iterator[int]:
    """Run the block with :func:`choose_threads` torch threads, then restore the previous count."""
    previous = torch.get_num_threads()
    chosen = choose_threads(threads)
    if chosen != previous:
        torch.set_num_threads(chosen)
    try:
        yield chosen
    finally:
        if chosen != previous:
            torch.set_num_threads(previous)


def ring_spread(normals: np.ndarray, rings: sp.csr_matrix) -> np.ndarray:
    """(F,) degrees: the largest angle between each facet's unit normal and that of a facet in its row of ``rings``.

    ``rings``: (F, F) CSR whose every row holds the facet itself (:attr:`FacetContext.vertex_rings`), so a
    facet without other neighbours scores 0. The gate of :attr:`Schedule.network_facet_angle`.
    """
    dots = np.einsum("ij,ij->i", normals[rows_of(rings)], normals[rings.indices])
    lowest = np.minimum.reduceat(dots, rings.indptr[:-1]) if len(dots) else np.zeros(0)
    return np.degrees(np.arccos(np.clip(lowest, -1.0, 1.0)))


def noise_ratio(input_normals: np.ndarray, guidance: np.ndarray, patches: sp.csr_matrix) -> float:
    """How much noise the network removed, against how much the surface bends: the gate of ``refine_light_ratio``.

    The median angle between the input's facet normals and the network's
    predicted ones (``guidance``), over the median angle between the
    predicted normals of two facets sharing a vertex (``patches``, the
    refinement's :attr:`GuidedFiltering.patches`; a facet with itself not
    counted). Both are in degrees and need no ground truth. A perfectly flat
    prediction (median bend 0, e.g. a cube) gives ``inf``: refine fully.

    Why (``benchmarks/refine_adaptive.py`` on the held-out *training* meshes
    of ``hyper_md.wide_mid_long_cascade``, never the test set: cad, dragon,
    mechanical2, organic_blob_000007_s0, cad_flange_000012_s0 x Gaussian
    0.1/0.2/0.3/0.5/0.7 and impulsive 0.1/0.3/0.5 of the mean edge length,
    40 cases from the network's 2-iteration output; nefertiti, 100k faces,
    left out for time; run record
    ``runs/refine_adaptive/hyper_md.wide_mid_long_cascade.json``): the
    model's refinement (16 steps, sigma_r 0.1, flat 5) helps every CAD-like
    case and hurts the organic ones at low noise (dragon Gaussian 0.1: 14.73
    -> 15.34; organic_blob impulsive 0.1: 0.48 -> 1.31). Where the network
    turned the normals by little more than its prediction bends between
    neighbouring facets (dragon up to Gaussian 0.3, organic_blob impulsive
    0.1-0.3, the impulsive 0.1 cases of the CAD parts), a short refinement
    keeps the detail and loses little on CAD. Rules "below a threshold of one
    measure run A steps, else B", chosen on 4 meshes and measured on the 5th
    (mean over meshes of each mesh's mean E_a): one fixed setting 5.731, this
    ratio 5.642 (thresholds 2.7-3.5 in the five folds, 16 steps above and 2
    below, 4 in one fold; better on 4 of the 5 meshes, cad_flange 2.207 vs
    2.194); the median normal change alone 5.693, the piecewise-flat share or
    the median bend alone 5.767. Fitted on all 5 meshes: threshold 2.75 with
    2 light steps, 5.597 against 5.685 for 16 steps everywhere (every threshold
    in 2.75-3.45 within 0.015 of it). Per-facet gates tried and dropped: a
    stricter flat angle (1.5 or 2.5 degrees: 5.59 / 5.54 against 5.52 for 5
    on the 4 tuning levels), blending towards a smoothed normal instead of
    the current one (dragon Gaussian 0.1: 14.73 -> 18.0-22.2), and a strength
    from each facet's guidance Laplacian over its bend (organic_blob Gaussian
    0.1 still 0.98 -> 1.22-1.38, the CAD parts slightly worse).

    Checked again on ``hyper_md.wide_mid_long2_cascade`` with 14 held-out
    meshes (the five above, nefertiti, and 8 procedural shapes of generator
    seed 1, which no zoo run trained on; 112 cases, records
    ``runs/refine_adaptive/hyper_md.wide_mid_long2_cascade*.json``): leave one
    mesh out, one fixed setting (12 steps) 3.689, this ratio 3.573 (fitted on all:
    threshold 2.78, 1 light step; the per-case oracle 3.493). A second,
    surface-type threshold (the ratio gated higher where the prediction's
    mean over median 1-ring bend is low, i.e. on smooth surfaces) fits better
    but holds out no better (3.590): the smooth meshes disagree (a procedural
    knot wants no steps at any noise, nefertiti 16 from Gaussian 0.2 on).
    A learned per-facet strength (``benchmarks/refine_facet_gate.py``: an
    MLP on facet measures, trained on fresh procedural shapes) holds out no
    better either: 5.860 against this gate's 5.843 on the 6 held-out meshes.
    """
    rows = rows_of(patches)
    other = rows != patches.indices
    if not other.any():
        return float("inf")
    bend = np.median(normal_angles(guidance[rows[other]], guidance[patches.indices[other]]))
    moved = np.median(normal_angles(input_normals, guidance))
    return float(moved / bend) if bend > 0 else float("inf")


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
    views
        Patch views the net sees per facet (:attr:`Schedule.views`): 1 (the
        default) is one pass in the canonical frame; ``k > 1`` also runs the
        frame turned by ``2 pi j / k`` about its normal (:func:`spin_features`)
        and takes the normalized mean of the ``k`` predictions, each turned
        back. The net's cost grows ``k`` times; patch extraction does not.
    """

    def __init__(
        self, net: HyperMD, context: FacetContext, device: torch.device, batch_size: int | None = None, views: int = 1
    ) -> None:
        self.net = net.to(device).eval()
        self.context = context
        self.device = device
        self.batch_size = int(batch_size) if batch_size is not None else default_batch_size(device)
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or views < 1:
            raise ValueError(f"views must be an integer >= 1, got {views!r}")
        self.views = int(views)
        # View j's frame is Rz(theta_j) R; its prediction p_j goes back to the canonical frame as Rz(theta_j)^T p_j,
        # which for the row vectors the net returns is p_j @ Rz(theta_j).
        self._spins = [2.0 * np.pi * j / self.views for j in range(1, self.views)]
        self._turns = [spin_about_normal(t).float().to(device) for t in self._spins]
        self.needs_angles = net.uses_candidates or net.uses_offsets

    @torch.inference_mode()
    def __call__(
        self,
        vertices: np.ndarray,
        report: DenoiseReport | None = None,
        facets: np.ndarray | None = None,
        previous: np.ndarray | None = None,
    ) -> np.ndarray:
        """Predicted unit normals of every facet of the mesh ``vertices``: (F, 3) float64.

        With ``facets`` (indices) only those facets' patches are built and
        predicted; every other facet keeps its row of ``previous`` (F, 3),
        which must then be given. A facet's prediction depends on the mesh
        alone, so a predicted facet gets the normal of a full call (up to the
        float32 rounding of batches composed of other patches).

        The net runs ``batch_size`` patches per pass, exactly as the plain loop
        (one pass per batch, the same batches: the results are bit-identical;
        a larger head pass or another offset product would change the float32
        rounding, and rounding moves kNN choices at near-ties in later
        iterations); the per-batch work around it is done once per chunk of
        patches: angles moved to the device once per call, one decode, one
        float64 rotation back and one scatter per chunk.
        """
        if facets is not None and (previous is None or len(previous) != len(self.context.faces)):
            raise ValueError(f"predicting a subset of the facets needs previous normals of all {len(self.context.faces)} facets")
        start = time.perf_counter()
        current = face_normals(vertices, self.context.faces)
        alpha = category = None
        if self.needs_angles:
            angles = self.context.angles(vertices)
            alpha = alpha_tensor(angles).to(self.device)
            category = torch.from_numpy(angles.category).to(self.device)
        if report is not None:
            report.add("angles", time.perf_counter() - start)
        out = current.copy() if facets is None else np.array(previous, dtype=np.float64)
        ran = len(out) if facets is None else len(facets)
        extract = infer = 0.0
        t0 = time.perf_counter()
        for chunk in self.context.patches(vertices, facets):
            t1 = time.perf_counter()
            extract += t1 - t0
            held = chunk.facets.to(self.device)
            if self.views == 1:
                parts = self._parts(held)
                raw = torch.cat([self._forward(chunk.features[part], chunk, held, part, alpha, category) for part in parts])
                local = decode_normal(raw.float()).cpu().double()
            else:
                local = torch.cat([self._mean_of_views(chunk, held, part, alpha, category) for part in self._parts(held)])
            world = chunk.to_world(local).numpy()
            valid = (chunk.mask.sum(dim=1) >= MIN_PATCH_NODES).numpy()
            out[chunk.facets.numpy()[valid]] = world[valid]
            t0 = time.perf_counter()
            infer += t0 - t1
        if report is not None:
            report.add("patches", extract)
            report.add("network", infer)
            report.network_facets.append(ran)
        norm = np.linalg.norm(out, axis=1, keepdims=True)
        return np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), current)

    def _parts(self, facets: torch.Tensor) -> list[slice]:
        return [slice(lo, lo + self.batch_size) for lo in range(0, len(facets), self.batch_size)]

    def _forward(self, features: torch.Tensor, chunk: Any, facets: torch.Tensor, part: slice, alpha, category) -> torch.Tensor:
        """The net's raw output on the patches ``part`` of ``chunk``, with node ``features`` (those patches' own)."""
        h = self.net.extract(features.to(self.device), chunk.neighbors[part].to(self.device), chunk.mask[part].to(self.device))
        return self.net.head_forward(
            h, None if alpha is None else alpha[facets[part]], None if category is None else category[facets[part]]
        )

    def _mean_of_views(self, chunk: Any, facets: torch.Tensor, part: slice, alpha, category) -> torch.Tensor:
        """Canonical-frame unit normals (b, 3) float64 of the patches ``part``: the normalized mean of every view."""
        features = chunk.features[part]
        canonical = decode_normal(self._forward(features, chunk, facets, part, alpha, category).float())
        total = canonical.clone()
        for spin, turn in zip(self._spins, self._turns):
            local = decode_normal(self._forward(spin_features(features, spin), chunk, facets, part, alpha, category).float())
            total += local @ turn  # the view's prediction in the canonical frame
        length = total.norm(dim=-1, keepdim=True)
        # Views that cancel (opposite predictions, never seen in practice) keep the canonical view's prediction.
        mean = torch.where(length > 1e-6, total / length.clamp_min(1e-6), canonical)
        return mean.cpu().double()


class NetworkSteps:
    """Iterator over the network iterations of one mesh (see :meth:`LearnedDenoiser.network_steps`).

    With ``schedule.cascade`` the first iteration runs ``net`` and every
    later one ``second`` (the cascade's second network), on the same facet
    pipeline. With the schedule's early stop (:attr:`Schedule.network_gated`)
    the iteration ends after ``network_light_iterations`` on an input whose
    :func:`noise_ratio` there lies below ``network_light_ratio``: the
    iterations yielded are the ones denoise runs (``report.noise_ratio``
    holds the measured ratio, :attr:`stopped` says whether it stopped). A
    caller that wants every iteration whatever the ratio gives a schedule
    without the stop (``network_light_ratio=0``).

    Attributes
    ----------
    network : NetworkNormals
        The (first) net bound to this mesh (its predictions of any geometry).
    second : NetworkNormals or None
        The second net bound to this mesh, when the schedule runs the cascade.
    report : DenoiseReport
        Filled in as the iterations run.
    stopped : bool
        Whether the early stop ended the iterations (after they ran).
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
        second: HyperMD | None = None,
        context: FacetContext | None = None,
        first: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        if schedule.cascade and second is None:
            raise ValueError("schedule.cascade needs the second network")
        if first is not None and (np.shape(first[0]) != np.shape(vertices) or np.shape(first[1]) != (len(faces), 3)):
            raise ValueError(
                f"first: an earlier iteration 1 of this mesh ((V, 3) vertices and (F, 3) normals), got shapes "
                f"{np.shape(first[0])} and {np.shape(first[1])} for V = {len(vertices)}, F = {len(faces)}"
            )
        self.schedule = schedule
        self.first = first
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.report = DenoiseReport(len(faces), schedule.iterations, schedule.vertex_iterations, str(device), schedule=schedule.asdict())
        t0 = time.perf_counter()
        self.context = context if context is not None else FacetContext(faces, len(self.vertices), patch)
        self.network = NetworkNormals(net, self.context, device, batch_size, schedule.views)
        self.second = NetworkNormals(second, self.context, device, batch_size, schedule.views) if schedule.cascade else None
        self.report.add("setup", time.perf_counter() - t0)
        self.stopped = False
        self._input_normals: np.ndarray | None = None

    @property
    def input_normals(self) -> np.ndarray:
        """(F, 3) facet normals of the input geometry: the early stop's and the refinement gate's reference (computed once)."""
        if self._input_normals is None:
            self._input_normals = face_normals(self.vertices, self.context.faces)
        return self._input_normals

    def __iter__(self) -> Iterator[tuple[np.ndarray, np.ndarray, DenoiseReport]]:
        work, predicted, angle = self.vertices, None, float(self.schedule.network_facet_angle)
        for i in range(self.schedule.iterations):
            network = self.second if self.second is not None and i > 0 else self.network
            if i == 0 and self.first is not None:  # an earlier run's iteration 1 (see LearnedDenoiser.network_steps)
                work, predicted = self.first
                self.report.network_facets.append(len(predicted))
            elif predicted is not None and angle > 0.0:  # Schedule.network_facet_angle: the settled facets keep theirs
                t0 = time.perf_counter()
                through = np.flatnonzero(ring_spread(predicted, self.context.vertex_rings) > angle)
                self.report.add("gate", time.perf_counter() - t0)
                predicted = network(work, self.report, through, predicted)
            else:
                predicted = network(work, self.report)
            if not (i == 0 and self.first is not None):
                t0 = time.perf_counter()
                work = self.context.updater(work, predicted, self.schedule.vertex_iterations)
                self.report.add("vertex update", time.perf_counter() - t0)
            yield work, predicted, self.report
            if self.schedule.network_gated and i + 1 == self.schedule.network_light_iterations:
                t0 = time.perf_counter()
                self.report.noise_ratio = noise_ratio(self.input_normals, predicted, self.context.vertex_rings)
                self.report.add("gate", time.perf_counter() - t0)
                if self.schedule.network_stops(self.report.noise_ratio):
                    self.stopped = True
                    return
