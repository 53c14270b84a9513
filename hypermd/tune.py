"""Choose a model's denoising schedule on held-out *training* meshes (never the test set).

A zoo model stores the :class:`~hypermd.inference.Schedule` it was validated
with. The validation meshes are the training source's meshes held out by the
data split (``PatchDataModule.val_dataset.meshes``); each gets seeded noise
(on the scale-normalized mesh, as in training) and is scored against its clean
version.

* :func:`iteration_curve` / :func:`choose_iterations`: the network iteration
  count alone: one run of ``max_iterations`` gives the whole curve, and the
  choice is the smallest count whose mean E_a is within ``tolerance``
  (relative) of the best: later iterations cost time and buy nothing.
* :func:`schedule_search` / :func:`choose_schedule`: network iterations and
  the guided refinement together. The network runs once per noisy case up to
  the largest iteration count of the grid; every refinement setting is then
  tried on the output of every iteration count, so the grid costs one network
  run per case plus cheap filtering. The choice minimizes the mean E_a, and
  among the settings within ``tolerance`` of the best takes the cheapest
  (fewest network iterations, then fewest refinement steps).

Noisy copies follow the one seed rule of training and evaluation
(:func:`hypermd.data.sources.noise_seed`: seed, mesh name, kind and level), so
a case is the same whatever other meshes or levels are tuned on.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from . import zoo
from .baselines.guided_normal import GuidedFiltering
from .data.sources import noise_seed, noisy_copy
from .geometry import face_normals, normalize_scale
from .inference import LearnedDenoiser, Schedule, noise_ratio, refine
from .metrics import angular_error

#: The noise cases of schedule tuning: the field's range (Gaussian sigma in mean edge lengths, impulsive share).
TUNING_NOISE = (("gaussian", 0.1), ("gaussian", 0.3), ("gaussian", 0.5), ("impulsive", 0.3))
#: Refinement settings tried by :func:`schedule_search` (product of the value lists).
#: (A first grid of steps 0/3/6/12 x sigma 0.2/0.3/0.45 chose 3 steps at sigma 0.2 for hyper_md.shared_cpu, both at
#: the grid's edge, so the grid reaches below them. The next, steps up to 8 x sigma 0.1-0.3, chose 8 steps at 0.1 for
#: hyper_md.wide_cpu, again at the edge: on its held-out cases (2 network iterations) 16 steps and sigma 0.05 reach
#: 6.478 mean E_a against 6.520, and the surface-adaptive refinement, ``refine_flat_angle`` 5
#: (:func:`hypermd.inference.flat_share`), 6.372 at 16 steps, sigma 0.1. This grid costs about 5x the filtering of
#: the previous one: 160 refinement steps per case and network iteration count, against 32.)
#: ``refine_light_ratio`` 2.75 (with its default 2 light steps) is the gate ``benchmarks/refine_adaptive.py`` fitted on
#: the held-out meshes of hyper_md.wide_mid_long_cascade (:func:`hypermd.inference.noise_ratio`); trying it on and
#: off doubles the settings, but a gated case filters only its light steps.
REFINE_GRID = {
    "refine_iterations": (0, 1, 2, 4, 8, 16),
    "refine_sigma_r": (0.05, 0.1, 0.15, 0.2, 0.3),
    "refine_flat_angle": (0.0, 5.0),
    "refine_light_ratio": (0.0, 2.75),
}

#: The grid of the default's third-pass gate search (at iterations 2 and 3 with ``network_light_iterations`` 2:
#: refinement steps x light gate x the facet gate of the later passes x the noise ratio from which the third pass runs;
#: ``runs/iter3_gate/search_light.py``, ``benchmarks/creased_heldout.py``, docs/speed.md). Searches of it on different
#: meshes merge (``benchmarks/selection_criterion.py --merge``).
GATE_GRID = {
    "refine_iterations": (0, 8, 16),
    "refine_sigma_r": (0.1,),
    "refine_flat_angle": (5.0,),
    "refine_light_ratio": (0.0, 2.75),
    "network_facet_angle": (6.0, 8.0, 12.0),
    "network_light_ratio": (0.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0),
}

#: The schedule fields :func:`schedule_search` varies: the refinement settings and the network's early stop
#: (``network_light_ratio``: a gated case takes the result at ``network_light_iterations``, the model's or the grid's),
#: on one network run per case, and the patch views and the facet gate (``network_facet_angle``), on one network run per case,
#: views count and gate angle. Every other field is the model's own.
SEARCHED_FIELDS = tuple(f for f in Schedule.fields() if f.startswith("refine_")) + (
    "views",
    "network_light_ratio",
    "network_light_iterations",
    "network_facet_angle",
)


def noisy_cases(
    meshes: Sequence[tuple[str, np.ndarray, np.ndarray]], noise: Sequence[tuple[str, float]], seed: int = 1234
) -> list[dict[str, Any]]:
    """Scale-normalized clean meshes with seeded noise: ``{"mesh", "kind", "level", "clean", "noisy", "faces"}``."""
    cases = []
    for name, vertices, faces in meshes:
        clean, _ = normalize_scale(vertices)
        faces = np.asarray(faces, dtype=np.int64)
        for kind, level in noise:
            noisy = noisy_copy(clean, faces, kind, level, noise_seed(seed, name, kind, level))
            cases.append({"mesh": name, "kind": kind, "level": float(level), "clean": clean, "noisy": noisy, "faces": faces})
    return cases


def iteration_curve(
    net: Any,
    meshes: list[tuple[str, np.ndarray, np.ndarray]],
    levels: tuple[float, ...] = (0.2, 0.3),
    max_iterations: int = 12,
    seed: int = 1234,
) -> dict[str, Any]:
    """Mean E_a after each network iteration 0..max_iterations over ``meshes`` x Gaussian ``levels`` (no refinement)."""
    runner = zoo.resolve(net)
    curves = []
    for case in noisy_cases(meshes, [("gaussian", x) for x in levels], seed):
        faces, clean = case["faces"], case["clean"]
        curve = [angular_error(case["noisy"], faces, clean)]
        runner.run(
            case["noisy"], faces, iterations=max_iterations, refine_iterations=0,
            callback=lambda i, v: curve.append(angular_error(v, faces, clean)),
        )
        curves.append(curve)
    mean = np.mean(np.asarray(curves), axis=0)
    return {"levels": list(levels), "meshes": [m[0] for m in meshes], "mean_E_a": [round(float(x), 4) for x in mean]}


def choose_iterations(mean_e_a: list[float], tolerance: float = 0.01) -> int:
    """Smallest iteration count (>= 1) whose E_a is within ``tolerance`` of the curve's best."""
    curve = np.asarray(mean_e_a[1:], dtype=float)
    best = curve.min()
    return int(np.flatnonzero(curve <= best * (1.0 + tolerance))[0]) + 1


def schedule_search(
    model: Any,
    meshes: Sequence[tuple[str, np.ndarray, np.ndarray]],
    iterations: Sequence[int] = (2, 3, 4),
    grid: Mapping[str, Sequence[Any]] | None = None,
    noise: Sequence[tuple[str, float]] = TUNING_NOISE,
    seed: int = 1234,
    progress: bool = False,
) -> dict[str, Any]:
    """E_a of every (network iterations x refinement setting) on every noisy case.

    Parameters
    ----------
    model
        Anything :func:`hypermd.zoo.resolve` takes that is a learned model.
    meshes
        Held-out training meshes ``(name, vertices, faces)``.
    iterations
        Network iteration counts to try (>= 1).
    grid
        Refinement settings, :class:`~hypermd.inference.Schedule` field -> values
        (default :data:`REFINE_GRID`); fields not named keep the model's values.
        It may also name ``views`` (patch views per facet) and
        ``network_facet_angle`` (the facet gate of later network iterations):
        the network then runs once per case, views count and gate angle, the
        refinement settings on each. ``network_light_ratio`` and
        ``network_light_iterations`` (the network's early stop and the count
        it stops after) cost no run of their own: the ratio is measured on the
        way at each light count, and a stopped case takes that count's result.
    noise
        ``(kind, level)`` cases per mesh.

    Returns
    -------
    ``{"meshes", "noise", "settings": [{"schedule": {...}, "mean_E_a", "per_case": [...]}, ...]}``
    """
    runner = zoo.resolve(model)
    if not isinstance(runner, LearnedDenoiser):
        raise ValueError(f"schedule tuning needs a learned model, got {runner.label!r}")
    grid = dict(REFINE_GRID if grid is None else grid)
    # Patch views and the facet gate change the network's output: the network runs once per case, views count and
    # gate angle.
    views_wanted = sorted({int(v) for v in grid.pop("views", (runner.schedule.views,))})
    angles_wanted = sorted({float(a) for a in grid.pop("network_facet_angle", (runner.schedule.network_facet_angle,))})
    network_runs = list(itertools.product(views_wanted, angles_wanted))
    network_fields = sorted(set(grid) - set(SEARCHED_FIELDS))
    if network_fields:  # the network runs once per case (and views count) with the model's schedule; the refinement varies
        raise ValueError(
            f"schedule_search varies refinement settings, views, network_light_ratio, network_light_iterations and network_facet_angle only; "
            f"{network_fields} are the model's "
            "(set its denoise defaults)"
        )
    counts = sorted({int(i) for i in iterations})
    if not counts or counts[0] < 1:
        raise ValueError(f"iterations must be counts >= 1, got {list(iterations)}")
    # Refinement step counts are nested: one run of the largest gives every smaller one on the way.
    steps_wanted = sorted({int(k) for k in grid.pop("refine_iterations", (runner.schedule.refine_iterations,))})
    # The network's early stop picks, per case, the light count's result or the full count's: no run of its own,
    # for every light count (the ratio is measured on the way, at each light count below the largest count).
    gates = sorted({float(g) for g in grid.pop("network_light_ratio", (runner.schedule.network_light_ratio,))})
    lights = sorted({int(k) for k in grid.pop("network_light_iterations", (runner.schedule.network_light_iterations,))})
    if lights[0] < 1:
        raise ValueError(f"network_light_iterations must be counts >= 1, got {lights}")
    keys = list(grid)
    settings = [dict(zip(keys, values)) for values in itertools.product(*(grid[k] for k in keys))]
    base = dataclasses.replace(runner.schedule, iterations=counts[-1])
    light_counts = {k for k in lights if k < counts[-1]} if any(g > 0 for g in gates) else set()
    own_light = runner.schedule.network_light_iterations if runner.schedule.network_light_iterations in lights else lights[0]
    scores: dict[tuple, list[float]] = {}
    passes: dict[tuple, list[float]] = {}  # per setting and case: network passes over the whole mesh (facets run / F)

    def record(schedule: Schedule, error: float, network_passes: float) -> None:
        key = tuple(sorted(schedule.asdict().items()))
        scores.setdefault(key, []).append(error)
        passes.setdefault(key, []).append(network_passes)

    cases = noisy_cases(meshes, noise, seed)
    for n_case, case in enumerate(cases):
        faces, clean = case["faces"], case["clean"]
        input_normals = face_normals(case["noisy"], faces)
        context = None  # the case's facet pipeline (connectivity only), built once for every network run
        firsts: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # per views count: iteration 1, the same for every gate angle
        for views, angle in network_runs:
            network = {"views": views, "network_facet_angle": angle}
            # every count runs: the early stop is measured on the way (below) rather than applied by the iteration
            steps = runner.network_steps(
                case["noisy"], faces, dataclasses.replace(base, **network, network_light_ratio=0.0), context=context,
                first=firsts.get(views),
            )
            context = steps.context
            # per light count and setting: E_a per refinement target at that count; per light count: the noise ratio
            # there (the early stop's gate)
            at_light: dict[int, dict[int, dict[int, float]]] = {k: {} for k in light_counts}
            light_ratio: dict[int, float] = {}
            for count, (vertices, guidance, _) in enumerate(steps, start=1):
                if count == 1:
                    firsts.setdefault(views, (vertices, guidance))
                is_light = count in light_counts
                if count not in counts and not is_light:
                    continue
                refiners: dict[float, GuidedFiltering] = {}  # one neighbourhood per radius, on the mesh the refinement starts from

                def refiner_of(radius: float) -> GuidedFiltering:
                    if radius not in refiners:  # (not setdefault: it would build one every time)
                        refiners[radius] = GuidedFiltering(
                            faces, len(vertices), radius=radius, patches=steps.context.vertex_rings, updater=steps.context.updater
                        )
                    return refiners[radius]

                # The case's noise ratio at this count, measured once when a setting gates on it (over the facets sharing
                # a vertex: the same for every refine_radius).
                ratio = None
                for n_setting, setting in enumerate(settings):
                    schedule = Schedule.from_mapping(
                        base.asdict(), **{**setting, "iterations": count, **network, "refine_iterations": 0}
                    )
                    if (schedule.refine_light_ratio or is_light) and ratio is None:
                        ratio = noise_ratio(input_normals, guidance, steps.context.vertex_rings)
                    if is_light:
                        light_ratio[count] = ratio
                    # The steps each wanted count runs on this case (fewer below a light ratio), each run once, nested.
                    taken = {t: dataclasses.replace(schedule, refine_iterations=t).refine_steps(ratio) for t in steps_wanted}
                    results = {0: vertices}  # the mesh after every step, from one run of the longest count
                    longest = max(taken.values())
                    if longest:
                        run = dataclasses.replace(schedule, refine_iterations=longest)
                        refine(vertices, faces, guidance, run, refiner_of(schedule.refine_radius), results.__setitem__)
                    errors = {t: angular_error(results[taken[t]], faces, clean) for t in steps_wanted}
                    if is_light:
                        at_light[count][n_setting] = errors
                    if count not in counts:
                        continue
                    for gate, light in itertools.product(gates, lights):
                        if not gate and light != own_light:
                            continue  # without the early stop the light count changes nothing: one row
                        gated = dataclasses.replace(schedule, network_light_ratio=gate, network_light_iterations=light)
                        stops = gated.network_gated and gated.network_stops(light_ratio[light])
                        ran = steps.report.network_facets[: light if stops else count]
                        for target in steps_wanted:
                            record(
                                dataclasses.replace(gated, refine_iterations=target),
                                at_light[light][n_setting][target] if stops else errors[target],
                                views * sum(ran) / len(faces),
                            )
        if progress:
            print(f"tuning case {n_case + 1}/{len(cases)}: {case['mesh']} {case['kind']} {case['level']:g}", flush=True)
    rows = [
        {
            "schedule": dict(key),
            "mean_E_a": round(float(np.mean(errors)), 4),
            "per_case": [round(float(e), 4) for e in errors],
            "network_passes": round(float(np.mean(passes[key])), 4),
        }
        for key, errors in scores.items()
    ]
    return {
        "meshes": [m[0] for m in meshes],
        "noise": [list(x) for x in noise],
        "settings": sorted(rows, key=lambda r: r["mean_E_a"]),
    }


def measure_schedule(
    net: Any,
    meshes: Sequence[tuple[str, np.ndarray, np.ndarray]],
    schedule: Mapping[str, Any],
    noise: Sequence[tuple[str, float]] = TUNING_NOISE,
    seed: int = 1234,
    progress: bool = False,
) -> dict[str, Any]:
    """E_a of one full ``schedule`` (every :class:`~hypermd.inference.Schedule` field) on every noisy case, and of its
    network alone (the row with ``refine_iterations`` 0): a :func:`schedule_search` record of those two rows.

    ``net`` (a loaded zoo model, :func:`hypermd.zoo.load`) takes ``schedule`` as its denoise defaults, so the
    search runs exactly it; one network run per case gives both rows.
    """
    net.denoise_defaults = {**net.denoise_defaults, **schedule}
    steps = tuple(sorted({0, int(schedule["refine_iterations"])}))
    return schedule_search(net, meshes, iterations=[int(schedule["iterations"])], grid={"refine_iterations": steps},
                           noise=noise, seed=seed, progress=progress)


def search_of_meshes(search: Mapping[str, Any], meshes: Sequence[str]) -> dict[str, Any]:
    """A :func:`schedule_search` result narrowed to ``meshes`` (in that order): every row's per-case E_a of those
    meshes' cases alone, its mean over them, the rows sorted again.

    Raises
    ------
    ValueError
        A mesh the search has no cases of.
    """
    missing = [m for m in meshes if m not in search["meshes"]]
    if missing:
        raise ValueError(f"no cases of the meshes {missing} (the search has {search['meshes']})")
    per = len(search["noise"])
    keep = [search["meshes"].index(m) * per + k for m in meshes for k in range(per)]
    rows = []
    for row in search["settings"]:
        cases = [row["per_case"][i] for i in keep]
        rows.append({**row, "mean_E_a": round(float(np.mean(cases)), 4), "per_case": cases})
    return {**search, "meshes": list(meshes), "settings": sorted(rows, key=lambda r: r["mean_E_a"])}


def choose_schedule(
    search: Mapping[str, Any], tolerance: float = 0.005, score: Callable[[Mapping[str, Any]], float] | None = None
) -> dict[str, Any]:
    """The cheapest schedule of a :func:`schedule_search` within ``tolerance`` (relative) of the best score.

    ``score`` maps a setting's row to the number minimized (default its mean E_a over the cases; e.g. a
    geometric mean of ``row["per_case"]``, ``benchmarks/selection_criterion.py``). Cost order: network
    passes (``row["network_passes"]``: iterations times views, less the facets ``network_facet_angle`` let
    skip, as a mean over the cases), then refinement steps (a network pass costs far more than a filtering step).
    A row without ``network_passes`` (a search saved before the gate) counts iterations times views, one view
    without ``views``.
    """
    score = score or (lambda r: r["mean_E_a"])
    rows = search["settings"]
    best = min(score(r) for r in rows)
    near = [r for r in rows if score(r) <= best * (1.0 + tolerance)]

    def cost(r: Mapping[str, Any]) -> tuple[int, int, float]:
        s = r["schedule"]
        network = r.get("network_passes", int(s["iterations"]) * int(s.get("views", 1)))
        return (round(float(network), 4), int(s["refine_iterations"]), score(r))

    chosen = min(near, key=cost)
    return dict(chosen["schedule"])
