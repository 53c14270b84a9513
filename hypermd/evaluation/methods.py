"""The methods ``evaluate`` compares: the noisy input itself, classical baselines, learned models.

A method is named in the config as ``noisy``, a baseline (``bnf``, ``gnf``,
...), a zoo name (``hyper_md.shared_cpu``), or a model file / stage
checkpoint path (``.pt`` / ``.ckpt``), optionally labelled ``LABEL:PATH``.

Oracle tuning (``tune=grid``): the paper ran its baselines "with fine-tuned
parameters on each mesh". A tuned baseline runs every setting of its grid
(:meth:`hypermd.baselines.Baseline.grid`, or the config's ``grids`` override)
on each case and keeps the one with the lowest E_a against the ground truth.
Its label carries :data:`ORACLE_MARK`, since no user without the clean mesh
can do this. ``tune=search`` starts from the same grid and carries each axis
past its end while the best setting sits there, within the baseline's
registered bounds (:mod:`hypermd.evaluation.oracle`); its results are stored
under ``NAME+search`` and reuse the scores of the settings the case's stored
``NAME+grid`` result and an earlier search of the same grid already ran
(:func:`hypermd.evaluation.runner.grid_prior`), except along a steps axis
(BNF, GNF, BMF iterations), whose every count one run per setting scores.
"""

from __future__ import annotations

import itertools
import logging
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import zoo
from ..baselines import core_baselines, create_baseline, list_baselines
from ..data.sources import resolve_path
from ..export import read_model_file
from ..inference import NoiseRoute, Schedule
from ..metrics import angular_error_to
from .oracle import MAX_EXTRA, REFINE, STEP_PATIENCE, STEP_SHARE, STEP_TOLERANCE, StepWatch, coordinate_search, profiles, setting_key

log = logging.getLogger(__name__)

ORACLE_MARK = "\u2020"
ORACLE_NOTE = (
    f"{ORACLE_MARK} oracle-tuned: parameters picked per mesh and noise level from the method's grid by the lowest E_a "
    "against the ground truth (the paper's 'fine-tuned parameters on each mesh'); not possible without the clean mesh."
)
SEARCH_NOTE = (
    "Searched (tune=search): each baseline's grid, then each parameter whose grid end was chosen carried on past it "
    "while E_a fell, within the baseline's bounds, and midpoints tried between the best value and its neighbours; "
    "BNF, GNF and BMF iteration counts scored at every count up to their bound (hypermd/evaluation/oracle.py)."
)
#: Stems of ``fit``'s output files, too generic to label a row.
_GENERIC_STEMS = ("model", "final", "last")


@dataclass
class Method:
    """One row of the tables.

    Attributes
    ----------
    spec
        As written in the config.
    label
        Row name in tables and pictures (with :data:`ORACLE_MARK` when oracle-tuned).
    key
        File-name-safe id (result and mesh files).
    kind
        ``noisy``, ``baseline`` or ``model``.
    arch
        Registered architecture of a model (None when unknown or not a model).
    identity
        What determines its output (name, parameters or grid, file sha256, iterations).
    runner
        The :class:`~hypermd.baselines.Baseline` or net; None for ``noisy``.
    grid
        Parameter settings tried by oracle tuning; None when not tuned.
    bounds
        With ``tune=search``: the range each grid axis may be extended to
        (:meth:`hypermd.baselines.Baseline.bounds`); None for a plain grid.
    """

    spec: str
    label: str
    key: str
    kind: str
    arch: str | None
    identity: dict[str, Any]
    runner: Any = None
    grid: list[dict[str, Any]] | None = None
    bounds: dict[str, tuple[float, float]] | None = None

    @property
    def oracle(self) -> bool:
        return self.grid is not None

    def grid_identity(self) -> dict[str, Any] | None:
        """A searched baseline's identity as a plain grid (``tune=grid``), whose stored result holds its grid part."""
        if self.bounds is None:
            return None
        return {k: v for k, v in self.identity.items() if k != "search"}


@dataclass
class Outcome:
    """What one method did to one input: vertices (V, 3), seconds, iterations, parameters used and the tuning trace."""

    vertices: np.ndarray
    seconds: float
    iterations: int
    device: str
    params: dict[str, Any] = field(default_factory=dict)
    tuning: list[dict[str, Any]] = field(default_factory=list)


def default_methods() -> list[str]:
    """``noisy``, every core baseline, every zoo model present now."""
    return ["noisy", *core_baselines(), *zoo.list()]


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._+-]", "_", text)


def _grid(name: str, override: Mapping[str, Sequence[Any]] | None) -> list[dict[str, Any]]:
    """The tuning settings of a baseline: its registered grid, or the product of ``override``'s value lists."""
    if override is None:
        return create_baseline(name).grid()
    keys = list(override)
    settings = [dict(zip(keys, values)) for values in itertools.product(*(list(override[k]) for k in keys))]
    if not settings:
        raise ValueError(f"grids.{name}: every parameter needs at least one value, got {dict(override)}")
    return [create_baseline(name, **s).params for s in settings]  # validates the parameter names


def _stored_schedule(net: Any) -> dict[str, Any]:
    # Part of a model's identity: a zoo entry retuned after its results were stored (same file, new schedule)
    # must not reuse them. Only the stored fields count, so a new Schedule field with its default changes nothing.
    return Schedule.stored(getattr(net, "denoise_defaults", {}))


def _model_method(spec: str, iterations: int | None) -> Method:
    label, _, target = spec.rpartition(":")
    known = zoo.entries()
    if target in known and known[target].route:  # a route: both sides' identities and the threshold are its own
        route_spec = zoo.check_route(known[target].route, known, f"zoo model {target!r}")
        sides = {side: _model_method(getattr(route_spec, side), iterations) for side in ("low", "high")}  # each side loaded once
        runners = {s: zoo.learned(m.runner, route_spec.schedules.get(s)) for s, m in sides.items()}
        route: dict[str, Any] = {s: m.identity for s, m in sides.items()}
        for side in route_spec.schedules:  # a side at the route's own schedule: that schedule is its identity's
            route[side] = {**route[side], "schedule": Schedule.stored(runners[side].defaults)}
        route["below"] = route_spec.below
        if route_spec.spread != "robust":  # part of the identity only when set: the results of earlier routes stay theirs
            route["spread"] = route_spec.spread
        identity = {"model": target, "route": route, "iterations": iterations}
        runner = NoiseRoute(runners["low"], runners["high"], route_spec.below, label=target, spread=route_spec.spread)
        return Method(spec, label or target, _safe(label or target), "model", known[target].arch, identity, runner)
    if target in known:
        entry, net = known[target], zoo.load(target)
        identity = {"model": target, "sha256": entry.sha256, "iterations": iterations, "schedule": _stored_schedule(net)}
        if entry.second_file:  # a cascade entry: its second network is part of what computed the result
            identity["second_sha256"] = entry.second_sha256
        return Method(spec, label or target, _safe(label or target), "model", entry.arch, identity, net)
    path = resolve_path(target)
    net = zoo.load(path)
    arch = read_model_file(path)["model"] if path.suffix == ".pt" else None
    if not label:
        label = f"{path.parent.name}-{path.stem}" if path.stem in _GENERIC_STEMS else path.stem
    identity = {"model": str(path), "sha256": zoo.sha256_of(path), "iterations": iterations, "schedule": _stored_schedule(net)}
    return Method(spec, label, _safe(label), "model", arch, identity, net)


def resolve_methods(
    specs: Sequence[str] | None,
    tune: str = "none",
    tuned: Sequence[str] | None = None,
    grids: Mapping[str, Mapping[str, Sequence[Any]]] | None = None,
    iterations: int | None = None,
) -> list[Method]:
    """Build every method up front, so a typo fails before any work.

    Parameters
    ----------
    specs
        Method names (module docstring); None: :func:`default_methods`.
    tune
        ``none``, ``grid`` (oracle tuning of baselines on their grid) or
        ``search`` (the grid, then a coordinate search within the bounds).
    tuned
        Baselines to tune when ``tune=grid``; None: all of them.
    grids
        Per-baseline grid overrides ``{name: {param: [values]}}``.
    iterations
        Outer iterations of every model (None: each model's own default).

    Raises
    ------
    ValueError
        Unknown ``tune`` value, unknown or duplicate method, or a model that cannot be loaded.
    """
    if tune not in ("none", "grid", "search"):
        raise ValueError(f"tune must be 'none', 'grid' or 'search', got {tune!r}")
    baselines = set(list_baselines())
    specs = default_methods() if specs is None else [str(s) for s in specs]
    stray = sorted((set(tuned or ()) | set(grids or {})) - (baselines & set(specs)))
    if tune != "none" and stray:
        raise ValueError(f"tuned_methods / grids name {stray}, which are not baselines among the methods {specs}")
    methods = []
    for spec in specs:
        if spec == "noisy":
            methods.append(Method(spec, "noisy", "noisy", "noisy", None, {"method": "noisy"}))
        elif spec in baselines:
            runner = create_baseline(spec)
            oracle = tune != "none" and (tuned is None or spec in tuned)
            grid = _grid(spec, (grids or {}).get(spec)) if oracle else None
            label = spec + (ORACLE_MARK if oracle else "")
            identity = {"baseline": spec, "params": runner.params, "grid": grid}
            bounds = None
            if oracle and tune == "search":
                bounds = runner.bounds()
                identity["search"] = {"bounds": {k: list(v) for k, v in bounds.items()}, "max_extra": MAX_EXTRA, "refine": REFINE}  # as JSON stores it
                if runner.steps() is not None:  # registered steps axes are bounded (register_baseline checks)
                    identity["search"]["steps"] = {
                        "axis": runner.steps(), "tolerance": STEP_TOLERANCE, "patience": STEP_PATIENCE, "share": STEP_SHARE
                    }
            key = spec + (f"+{tune}" if oracle else "")
            methods.append(Method(spec, label, key, "baseline", None, identity, runner, grid, bounds))
        else:
            try:
                methods.append(_model_method(spec, iterations))
            except zoo.ZooError as exc:
                known = ", ".join(sorted(baselines))
                raise ValueError(f"method {spec!r}: not 'noisy', a baseline ({known}), a zoo model or a model file: {exc}") from None
    keys = [m.key for m in methods]
    duplicate = sorted({k for k in keys if keys.count(k) > 1})
    if duplicate:
        raise ValueError(f"methods {duplicate} appear twice (label model files as LABEL:PATH to tell them apart)")
    return methods


def run_method(
    method: Method,
    vertices: np.ndarray,
    faces: np.ndarray,
    clean: np.ndarray | None,
    device: str | None = None,
    prior: Sequence[Mapping[str, Any]] | None = None,
) -> Outcome:
    """Denoise one input; an oracle-tuned baseline runs its whole grid and keeps the best (needs ``clean``).

    A searched baseline (``tune=search``) goes on from its grid by
    :func:`~hypermd.evaluation.oracle.coordinate_search`; ``prior``, tuning
    trace entries of the same baseline on the same input (a stored ``tune=grid``
    result, an earlier search), gives the scores of the settings it holds
    without running them (they are in the returned trace marked ``reused``);
    the chosen setting is run again when its mesh came from there.
    """
    if method.kind == "noisy":
        return Outcome(np.asarray(vertices, dtype=np.float64), 0.0, 0, "none")
    if method.kind == "model":
        out, report = zoo.resolve(method.runner).run(vertices, faces, iterations=method.identity["iterations"], device=device)
        return Outcome(out, report.seconds, report.iterations, report.device)
    if method.grid is None or clean is None:
        out, report = zoo.resolve(method.runner).run(vertices, faces)
        return Outcome(out, report.seconds, report.iterations, report.device, params=dict(method.runner.params))
    return _tune(method, vertices, faces, clean, prior or ())


def _tune(method: Method, vertices: np.ndarray, faces: np.ndarray, clean: np.ndarray, prior: Sequence[Mapping[str, Any]]) -> Outcome:
    """The oracle: the grid (``tune=grid``: a search with no bounds, which scores the grid alone and keeps its first
    best), or the grid and the search past it (``tune=search``); the chosen setting's outcome with the whole trace.

    A searched baseline with a steps axis scores the settings of its other parameters, each by one run to the axis's
    bound that keeps its best count (:class:`~hypermd.evaluation.oracle.StepWatch`; its trace entry holds the count
    chosen, the run's length, why it stopped and E_a after every iteration); ``prior`` scores are not reused there
    (a stored setting scored one count, not the run).
    """
    known = {setting_key(t["params"]): t for t in prior}
    trace: list[dict[str, Any]] = []
    kept: dict[str, Any] = {"e_a": np.inf, "outcome": None, "key": None}
    search = method.identity.get("search") if method.bounds is not None else None
    steps = (search or {}).get("steps")
    axis = steps["axis"] if steps else None
    counts: dict[tuple, int] = {}  # a steps axis: the best count of each setting of the other parameters
    e_a_of = angular_error_to(faces, clean)  # every setting, and every count of a steps run, against one clean mesh

    def run(setting: dict[str, Any]) -> tuple[Outcome, float]:
        out, report = zoo.resolve(create_baseline(method.spec, **setting)).run(vertices, faces)
        return Outcome(out, report.seconds, report.iterations, report.device, params=dict(setting)), e_a_of(out)

    def keep(e_a: float, outcome: Outcome) -> None:
        if e_a < kept["e_a"]:  # only the best mesh run so far is kept
            kept.update(e_a=e_a, outcome=outcome, key=setting_key(outcome.params))

    def score(setting: dict[str, Any]) -> float:
        key = setting_key(setting)
        if key in known:
            trace.append({**known[key], "params": setting, "reused": True})
            return float(known[key]["E_a"])
        start = time.perf_counter()
        try:
            outcome, e_a = run(setting)
        except FloatingPointError as exc:  # a setting that breaks the filter (past the grid, say): a bug to report, not a stop
            log.warning("oracle tuning of %s: %s; the setting is skipped", method.spec, exc)
            trace.append({"params": setting, "E_a": None, "seconds": time.perf_counter() - start, "error": str(exc)})
            return float("inf")
        trace.append({"params": setting, "E_a": e_a, "seconds": outcome.seconds})
        keep(e_a, outcome)
        return e_a

    if axis is not None:  # what every run along the steps axis shares
        low, high = (int(b) for b in method.bounds[axis])
        least = max(s[axis] for s in method.grid)

    def score_run(setting: dict[str, Any]) -> float:
        baseline = create_baseline(method.spec, **setting, **{axis: high})
        clock = {"filter": 0.0, "since": time.perf_counter()}
        best: dict[str, Any] = {}

        def copy(step: int, v: np.ndarray) -> None:
            best.update(vertices=np.array(v, dtype=np.float64), seconds=clock["filter"])

        watch = StepWatch(lambda v: e_a_of(v) if np.isfinite(v).all() else np.inf, low, least, copy)

        def observe(step: int, v: np.ndarray) -> bool:
            clock["filter"] += time.perf_counter() - clock["since"]  # the filter's time, not the scoring's
            stop = watch(step, v)
            clock["since"] = time.perf_counter()
            return stop

        try:
            baseline(vertices, faces, observe=observe)
        except FloatingPointError:  # its last iteration broke it; the watch saw that and stopped, the counts before stand
            pass
        run_length = len(watch.trajectory)
        stopped = "broken" if watch.broken else ("bound" if run_length >= high else "patience")
        entry = {
            "params": {**setting, axis: watch.step or None},
            "E_a": watch.best if watch.step else None,
            "seconds": clock["filter"],
            "steps": {"axis": axis, "bounds": [low, high], "run": run_length, "stopped": stopped,
                      "trajectory": [round(e, 4) if np.isfinite(e) else None for e in watch.trajectory]},
        }
        trace.append(entry)
        if not watch.step:
            log.warning("oracle tuning of %s: %s broke at its first iteration; the setting is skipped", method.spec, setting)
            return float("inf")
        counts[setting_key(setting)] = watch.step
        keep(watch.best, Outcome(best["vertices"], best["seconds"], 1, "cpu", params=dict(entry["params"])))
        return watch.best

    grid = method.grid if axis is None else profiles(method.grid, axis)
    bounds = {k: v for k, v in (method.bounds or {}).items() if k != axis}
    extra = search["max_extra"] if search else 0
    best, _, _ = coordinate_search(grid, bounds, score if axis is None else score_run, max_extra=extra, refine=(search or {}).get("refine", 0))
    if axis is not None:
        if setting_key(best) not in counts:
            raise FloatingPointError(f"oracle tuning of {method.spec}: every setting broke the filter at its first iteration")
        best = {**best, axis: counts[setting_key(best)]}
    outcome = kept["outcome"] if kept["key"] == setting_key(best) else run(best)[0]
    outcome.tuning = trace
    return outcome
