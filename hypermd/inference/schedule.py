"""What a denoising run is told and what it reports: the schedule, the report, device and batch defaults."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

#: Patches per forward pass by device type (:func:`default_batch_size`).
BATCH_SIZES = {"cpu": 256, "cuda": 8192}
#: Angle (degrees) beyond which two guidance normals of a 1-ring lie across a sharp edge (``refine_flat_angle``).
REFINE_SHARP_ANGLE = 40.0
#: Most patch views a schedule may ask for (:attr:`Schedule.views`).
MAX_VIEWS = 8


@dataclass
class DenoiseReport:
    """What a denoiser did: sizes, iterations and seconds (total and per phase).

    ``schedule`` is the schedule that ran (its ``refine_iterations`` the steps
    taken, its ``iterations`` the network iterations that ran); ``noise_ratio``
    the input's :func:`~hypermd.inference.denoisers.noise_ratio` when
    ``refine_light_ratio`` or ``network_light_ratio`` asked for it (the
    refinement's when both did and the network did not stop), else None;
    ``network_facets`` the facets each network iteration ran on (all of
    them unless ``network_facet_angle`` gated later iterations).
    """

    faces: int
    iterations: int
    vertex_iterations: int
    device: str
    seconds: float = 0.0
    phases: dict[str, float] = field(default_factory=dict)
    schedule: dict[str, Any] = field(default_factory=dict)
    noise_ratio: float | None = None
    network_facets: list[int] = field(default_factory=list)
    #: set by a :class:`~hypermd.inference.route.NoiseRoute`: the input's estimated noise and the denoiser that ran
    noise_estimate: float | None = None
    routed_to: str | None = None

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
    views
        Patch views per facet and network iteration, 1..:data:`MAX_VIEWS`
        (1, the default, is the paper's single pass). With ``k`` views the
        net also sees each patch in its frame turned by ``2 pi j / k`` about
        the frame's normal axis, and each facet gets the normalized mean of
        the ``k`` predictions turned back (test-time averaging over the one
        direction the patch frame leaves least determined; see
        :func:`hypermd.data.patches.spin_features`). It costs ``k`` times the
        network's share of the run and no extra patch extraction.
    refine_iterations
        Guided refinement steps after the network (>= 0; 0 turns it off).
    refine_sigma_r
        Range sigma of the refinement on guidance differences, in (0, 2]
        (GCN-Denoiser: about 0.3).
    refine_radius
        Neighbourhood radius in mean adjacent-centroid distances, > 0 (GCN-Denoiser: 2).
    refine_vertex_iterations
        Eq. 5 steps after each refinement step (>= 0; GCN-Denoiser: 16).
    refine_flat_angle
        Degrees, in [0, :data:`REFINE_SHARP_ANGLE`); 0 (the default) filters
        every facet fully, as GCN-Denoiser does. Above 0 each facet's filtered
        normal is blended with its current one by the facet's piecewise-flat
        share (:func:`~hypermd.inference.denoisers.flat_share`): flat facets and
        sharp edges get the full filter, smoothly curved facets less (5 was
        chosen on the held-out training meshes; see that function).
    refine_light_ratio
        0 (the default) turns it off. Above 0, the refinement runs only
        ``refine_light_iterations`` steps on an input whose noise ratio
        (:func:`~hypermd.inference.denoisers.noise_ratio`: how far the network
        turned the input's facet normals, over how much its predicted normals
        bend between neighbouring facets) lies below this value: the noise the
        network removed is small against the surface's own detail, and a long
        feature-preserving filter would flatten that detail. On the held-out
        training meshes 2.75 with 2 light steps was chosen by
        ``benchmarks/refine_adaptive.py`` (see that function).
    refine_light_iterations
        Refinement steps below ``refine_light_ratio`` (>= 0; at most
        ``refine_iterations`` are run).
    refine_trend_sigma
        In [0, 2]; 0 (the default) is the plain range kernel on
        ``|g_i - g_j|``. Above 0 the range weight compares each neighbour's
        guidance normal with the guidance's local linear trend about the facet,
        fitted with a range width of this value
        (:func:`~hypermd.baselines.bilateral_normal.first_order_joint_bilateral_normals`):
        smoothly curved regions are filtered as flat ones are, creases and
        fine detail still stand apart. Off in every zoo entry: on the
        default's held-out training cases it helps the filleted CAD part
        (1.62 -> 1.28 degrees at 0.5 with ``refine_sigma_r`` 0.2) and hurts
        every organic mesh (dragon +0.4 to +2.9 degrees; mean 5.46-6.07
        against 5.39 over the settings tried, ``benchmarks/refine_trend.py``).
    network_light_ratio
        0 (the default) turns it off. Above 0, the network stops after
        ``network_light_iterations`` iterations (when ``iterations`` asks for
        more) on an input whose noise ratio, measured on that iteration's
        prediction, lies below this value; the refinement (and its own
        ``refine_light_ratio`` gate) then starts from there. The same measure
        as the refinement's gate, one level up: on a detailed surface with
        little noise each further network pass smooths detail away (held-out
        dragon, Gaussian 0.1: 12.67 degrees after the first pass against
        13.77 after the second, the noisy input 13.09).

        As a stop *before the last pass of three* it pays, and the default
        uses it (``iterations=3``, ``network_light_iterations=2``,
        ``network_light_ratio=4``, with the facet gate at 12 degrees): the
        third pass runs only on inputs whose ratio after the second reaches 4,
        CAD parts and strong noise, where it lowers the held-out E_a (cad
        1.52 -> 1.46, mechanical2 4.45 -> 4.26, cad_flange 1.76 -> 1.62 degrees),
        and not on detailed scans such as dragon, which a third pass makes 0.6
        degrees worse. Held out 5.391 against 5.464 for two passes, on 8
        procedural shapes of an unseen generator seed 1.510 against 1.557, for
        1.63 network passes against 1.48 (``runs/iter3_gate/``; searched with
        ``python -m hypermd.publish --retune NAME --iterations 2 3 --grid ...
        network_light_ratio=0,1.5,2,2.5,3,4,6 network_light_iterations=2``).

        As a stop after the first of two passes it does not: ``runs/network_gate/`` (run
        ``run_2026-12-22.sh``) searched it with the refinement for
        ``hyper_md.wide_mid_fresh_cascade`` on its six held-out training
        meshes and 8 procedural shapes of a generator seed no zoo run trained
        on (14 meshes x 4 noise settings). On the six alone a ratio of 1-1.5
        lowers the mean from 5.488 to 5.400, all of it two dragon cases
        (Gaussian 0.1 13.77 -> 12.67, impulsive 0.3 14.48 -> 13.46). But the
        ratio does not tell dragon's cases from a procedural knot's, whose
        ratio is lower still (below 0.5) and which the second pass helps
        (Gaussian 0.1 2.36 -> 3.26 when stopped): leave one mesh out over the
        14 meshes, the search with the early stop scores 3.332 against 3.305
        without it, and dragon's own fold never picks it. A stop rule needs a
        measure that separates fine detail from smooth high curvature; the
        noise ratio does not.
    network_light_iterations
        Network iterations below ``network_light_ratio`` (>= 1).
    network_facet_angle
        Degrees, in [0, 180); 0 (the default) runs every facet through every
        network iteration. Above 0, from the second iteration on only the
        facets whose previous predicted normal lies more than this angle from
        the previous prediction of some facet sharing a vertex with it go
        through the network (their patches and their forward passes); every
        other facet keeps its previous prediction
        (:func:`~hypermd.inference.network.ring_spread`). Inside a flat region
        the first pass has already found the normal, and another pass there
        costs time and adds mottle the refinement must remove; along edges,
        corners and curved or detailed surfaces the 1-ring spreads and the
        network runs again. The facets that ran are in
        :attr:`DenoiseReport.network_facets`. On the default's 24 held-out
        training cases (``benchmarks/network_facet_gate.py``, then its
        retune; ``docs/speed.md``) 6 degrees scored 5.443 against 5.450
        ungated with 0.76 of the facets in the second pass, 12 degrees 5.464
        with 0.48; the retune's rule (the cheapest within 0.5 % of the best)
        chose 12, 0.65-0.67x the ungated time per face.
    cascade
        Run the model's second network (GCN-Denoiser's cascade, trained on
        the first network's output by ``fit stage=cascade``) from the second
        network iteration on: iteration 1 runs the first network, every later
        one the second, and the refinement is guided by the second's
        prediction. Needs a model that has a second network; off by default.
        With fewer than 2 iterations the second network does not run (so
        ``iterations=1`` on a cascade model is its first network alone; the
        CLI refuses an explicit ``--cascade`` with ``--iterations`` below 2).
    """

    iterations: int = 10
    vertex_iterations: int = 10
    views: int = 1
    refine_iterations: int = 0
    refine_sigma_r: float = 0.3
    refine_radius: float = 2.0
    refine_vertex_iterations: int = 16
    refine_flat_angle: float = 0.0
    refine_light_ratio: float = 0.0
    refine_light_iterations: int = 2
    refine_trend_sigma: float = 0.0
    network_light_ratio: float = 0.0
    network_light_iterations: int = 1
    network_facet_angle: float = 0.0
    cascade: bool = False

    def __post_init__(self) -> None:
        for name in ("iterations", "vertex_iterations", "refine_iterations", "refine_vertex_iterations", "refine_light_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        views = self.views
        if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or not 1 <= views <= MAX_VIEWS:
            raise ValueError(f"views must be an integer in 1..{MAX_VIEWS}, got {views!r}")
        if not 0.0 < float(self.refine_sigma_r) <= 2.0:
            raise ValueError(f"refine_sigma_r must lie in (0, 2], got {self.refine_sigma_r!r}")
        if not 0.0 < float(self.refine_radius) <= 100.0:
            raise ValueError(f"refine_radius must lie in (0, 100] mean adjacent-centroid distances, got {self.refine_radius!r}")
        if not 0.0 <= float(self.refine_flat_angle) < REFINE_SHARP_ANGLE:
            raise ValueError(f"refine_flat_angle must lie in [0, {REFINE_SHARP_ANGLE:g}) degrees, got {self.refine_flat_angle!r}")
        if not 0.0 <= float(self.refine_trend_sigma) <= 2.0:
            raise ValueError(f"refine_trend_sigma must lie in [0, 2] (0: the plain range kernel), got {self.refine_trend_sigma!r}")
        if not 0.0 <= float(self.refine_light_ratio) <= 100.0:
            raise ValueError(f"refine_light_ratio must lie in [0, 100] (0: off), got {self.refine_light_ratio!r}")
        if not 0.0 <= float(self.network_light_ratio) <= 100.0:
            raise ValueError(f"network_light_ratio must lie in [0, 100] (0: off), got {self.network_light_ratio!r}")
        if not 0.0 <= float(self.network_facet_angle) < 180.0:
            raise ValueError(f"network_facet_angle must lie in [0, 180) degrees (0: off), got {self.network_facet_angle!r}")
        light = self.network_light_iterations
        if isinstance(light, bool) or not isinstance(light, (int, np.integer)) or light < 1:
            raise ValueError(f"network_light_iterations must be an integer >= 1, got {light!r}")
        if not isinstance(self.cascade, (bool, np.bool_)):
            raise ValueError(f"cascade must be True or False, got {self.cascade!r}")
        object.__setattr__(self, "cascade", bool(self.cascade))  # a numpy bool stored as a plain one

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def stored(cls, mapping: Mapping[str, Any] | None) -> dict[str, Any]:
        """The schedule fields of a stored defaults mapping (a model file's or zoo entry's ``denoise``), in name order.

        Other keys (the patch settings) are left out, and so are fields the mapping does not set.
        """
        return {k: v for k, v in sorted((mapping or {}).items()) if k in cls.fields()}

    def store_into(self, mapping: Mapping[str, Any] | None) -> dict[str, Any]:
        """``mapping`` (stored defaults, patch settings kept) updated to run this schedule.

        A field is written where the mapping already sets it or where this
        schedule differs from the default; a field at its default is not
        added, since a missing field reads as its default. So storing an
        unchanged schedule leaves the mapping as it was, and with it the
        identity of the evaluate results made from it (:meth:`stored`).
        """
        mapping, default = dict(mapping or {}), Schedule()
        return {**mapping, **{k: v for k, v in self.asdict().items() if k in mapping or v != getattr(default, k)}}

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
        values = cls.stored(defaults)
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    def asdict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def steps(self) -> int:
        """Outer steps a progress bar counts: network iterations plus refinement steps (at most; see :meth:`refine_steps`)."""
        return self.iterations + self.refine_iterations

    @property
    def network_gated(self) -> bool:
        """Whether the network may stop early (``network_light_ratio`` on, with fewer light iterations than ``iterations``)."""
        return self.network_light_ratio > 0.0 and self.network_light_iterations < self.iterations

    def network_stops(self, ratio: float) -> bool:
        """Whether the network stops after ``network_light_iterations`` on an input of noise ratio ``ratio``."""
        return self.network_gated and ratio < self.network_light_ratio

    def refine_steps(self, ratio: float | None) -> int:
        """Refinement steps to run on an input of noise ratio ``ratio`` (None: not measured, the full count)."""
        if self.refine_light_ratio > 0.0 and ratio is not None and ratio < self.refine_light_ratio:
            return min(self.refine_light_iterations, self.refine_iterations)
        return self.refine_iterations
