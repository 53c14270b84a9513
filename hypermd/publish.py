"""``python -m hypermd.publish``: add a finished ``fit`` run to the zoo, with its measured quality.

Usage::

    python -m hypermd.publish RUN_DIR --tag shared_cpu [--default] [--test ../shared/meshes/test] [--iterations N | --no-tune]
    python -m hypermd.publish --remeasure NAME [NAME ...] --test ../shared/meshes/test

Copies ``RUN_DIR/model.pt`` to ``zoo/<model>.<tag>.pt``, records its sha256,
the exact ``fit`` command and resolved config (from Hydra's ``.hydra/``
folder of the run), the training data and noise protocol, the denoising
defaults, and E_a / E_v per mesh and on average over the published noisy/clean
pairs of the test folder (``test/noisy/NAME`` against ``test/clean/NAME``).

A cascade run (``python -m hypermd.fit stage=cascade init_from=ZOO_NAME|MODEL.pt``,
whose ``model.pt`` holds both networks) is published the same way. Its entry
shares the first network's file with the zoo entry of that network (found by
its weights; publish it first) and adds ``zoo/<model>.<tag>.second.pt``, the
second network alone; the recorded command is the first entry's followed by
the cascade run's, and the training record adds the cascade stage to the
first entry's. Its schedule starts as the first entry's with ``cascade`` on:
choose it with ``--retune``.

``--remeasure`` measures zoo models again (after a change to ``denoise``,
e.g. of its batch size, which moves the seconds, and the errors only by
float32 rounding) and
replaces only their test metrics; file, sha256, command and training record
stay as they were.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import re
import shutil
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch
import yaml

from . import zoo
from ._cli import Parser, fail
from .atomic import atomic_write
from .data.datamodule import held_out_meshes
from .data.facets import PatchSettings
from .evaluation.testsets import load_cases, testset_entries
from .export import read_model_file, write_model_file
from .geometry.noise import SPREADS
from .inference import Schedule, default_batch_size, pick_device
from .metrics import mesh_errors
from .tune import SEARCHED_FIELDS, choose_iterations, choose_schedule, iteration_curve, measure_schedule, schedule_search, search_of_meshes


def measure(net: Any, test_dir: Path) -> dict[str, Any]:
    """E_a / E_v (and seconds) of ``net`` on every published test pair, and their means.

    The pairs are found and checked by the evaluation's loader
    (:func:`hypermd.evaluation.testsets.testset_entries`), so the zoo's numbers
    and ``python -m hypermd.evaluate``'s pairs table score the same inputs.
    """
    device = pick_device()  # recorded as used: zoo.load gives a CPU net that denoise would move to CUDA when present
    runner = zoo.resolve(net)
    per_mesh: dict[str, dict[str, float]] = {}
    for entry in testset_entries("published", {"clean": test_dir / "clean", "noisy": test_dir / "noisy"}, levels=()):
        (case,) = load_cases(entry)
        start = time.perf_counter()
        out, _ = runner.run(case.vertices, case.faces, device=device)
        errors = mesh_errors(out, case.faces, case.clean, surface=False)
        per_mesh[case.mesh] = {"E_a": round(errors.E_a, 4), "E_v": float(f"{errors.E_v:.4e}"), "seconds": round(time.perf_counter() - start, 2)}
    n = max(len(per_mesh), 1)
    return {
        "test_set": str(test_dir),
        "measured": {
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "device": str(device),
            "torch_threads": torch.get_num_threads(),
            "batch_size": default_batch_size(device),
        },
        "mean_E_a": round(sum(m["E_a"] for m in per_mesh.values()) / n, 4),
        "mean_E_v": float(f"{sum(m['E_v'] for m in per_mesh.values()) / n:.4e}"),
        "per_mesh": per_mesh,
    }


def fit_command(run_dir: Path) -> tuple[str, dict[str, Any]]:
    """The command line and resolved config of a run, from Hydra's record of it."""
    hydra_dir = run_dir / ".hydra"
    overrides = yaml.safe_load((hydra_dir / "overrides.yaml").read_text()) if (hydra_dir / "overrides.yaml").exists() else []
    config = yaml.safe_load((hydra_dir / "config.yaml").read_text()) if (hydra_dir / "config.yaml").exists() else {}
    return " ".join(["python -m hypermd.fit", *overrides]), config


def validation_meshes(config: Any) -> list[tuple[str, Any, Any]]:
    """The clean meshes a run's data split held out for validation: (name, vertices, faces).

    ``config`` is the run's resolved config (``.hydra/config.yaml``, or the
    ``config`` a zoo entry records); no patch cache is built.
    """
    import hydra
    from omegaconf import OmegaConf

    data = OmegaConf.create(config)["data"]
    source = hydra.utils.instantiate(data.source)
    return held_out_meshes(source, float(data.val_fraction), int(data.seed))


def procedural_shapes(seed: int, count: int, max_faces: int = 15000) -> list[tuple[str, Any, Any]]:
    """Clean procedural shapes ``0 .. count - 1`` of the synthetic generator ``seed``: (name, vertices, faces), of at
    most ``max_faces`` (>= 2500) faces each; at least 5000 where ``max_faces`` allows (the generator's default)."""
    from hypermd.data.sources import SyntheticSource

    source = SyntheticSource(count, seed, min_faces=min(5000, int(max_faces / 1.25)), max_faces=max_faces)
    return [(shape.name, shape.vertices, shape.faces) for shape in map(source.load, range(len(source)))]


#: The face range of :func:`creased_shapes`: most of a ball's facets bend 5-20 degrees within their 1-ring there (at
#: 5000-15000 the same balls are mostly flat by that measure; benchmarks/error_classes.py's classes).
CREASED_FACES = (2500, 7500)


def creased_shapes(seed: int, count: int, first: int = 0) -> list[tuple[str, Any, Any]]:
    """Curved-and-creased held-out shapes ``first .. first + count - 1`` of generator ``seed``
    (:func:`hypermd.data.synthetic.generate_creased_shape`, :data:`CREASED_FACES` faces): (name, vertices, faces).
    No training run draws these families at all."""
    from hypermd.data.synthetic import generate_creased_shape

    return [generate_creased_shape(i, seed, *CREASED_FACES) for i in range(first, first + count)]


def _synthetic_seeds(node: Any) -> set[int]:
    """The generator seeds of every ``SyntheticSource`` in a plain data-source config."""
    seeds: set[int] = set()
    if isinstance(node, dict):
        if str(node.get("_target_", "")).endswith("SyntheticSource"):
            seeds.add(int(node.get("seed", 0)))
        for value in node.values():
            seeds |= _synthetic_seeds(value)
    elif isinstance(node, list):
        for value in node:
            seeds |= _synthetic_seeds(value)
    return seeds


#: The synthetic generator seed of ``publish --retune --unseen`` (the zoo's runs draw their shapes from seed 0).
UNSEEN_SEED = 1


def unseen_shapes(config: Any, count: int, seed: int = UNSEEN_SEED, max_faces: int = 15000) -> list[tuple[str, Any, Any]]:
    """``count`` procedural shapes the run described by ``config`` never trained on: generator ``seed``'s.

    The held-out training meshes of :func:`validation_meshes` are the run's own
    data split, so a schedule chosen on them alone follows whatever dominates
    them (the zoo's: a 25k-face dragon holds half of the mean E_a); shapes of
    a generator seed the run did not use widen that set without touching the
    test set (``publish --retune NAME --unseen N``).

    Raises
    ------
    ValueError
        The run's data drew its synthetic shapes from ``seed`` (they would not be unseen), or ``count`` < 1.
    """
    check_unseen(config, count, seed)
    return procedural_shapes(seed, count, max_faces)


def check_unseen(config: Any, count: int, seed: int = UNSEEN_SEED) -> None:
    """Raise ValueError where :func:`unseen_shapes` would (before any shape is built)."""
    from omegaconf import OmegaConf

    if count < 1:
        raise ValueError(f"unseen shapes: the count must be >= 1, got {count}")
    source = OmegaConf.select(OmegaConf.create(config or {}), "data.source")
    if source is None:
        raise ValueError("unseen shapes: the entry records no data source (config data.source), so the generator seeds its training used are unknown")
    used = _synthetic_seeds(OmegaConf.to_container(source, resolve=False))
    if seed in used:
        raise ValueError(f"unseen shapes: generator seed {seed} is one the model's training data used ({sorted(used)}); pick another")


#: Folder of the zoo directory that holds each retuned entry's whole schedule search (``searches/NAME.json``).
SEARCHES = "searches"


def restrict_search(search: dict[str, Any], meshes: Sequence[str], sha256: str, source: Any = "search") -> dict[str, Any]:
    """A saved search of the model file ``sha256``, narrowed to ``meshes`` (:func:`~hypermd.tune.search_of_meshes`).

    Raises
    ------
    ValueError
        The search does not name its model file, names another one, or lacks one of ``meshes``.
    """
    if "sha256" not in search:
        raise ValueError(f"{source}: the search does not say which model file it measured (no sha256)")
    if search["sha256"] != sha256:
        raise ValueError(f"{source}: a search of another model file (sha256 {search['sha256'][:12]}..., the entry's {sha256[:12]}...)")
    try:
        return search_of_meshes(search, meshes)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def retune(
    name: str,
    zoo_dir: Path | None = None,
    schedule_from: str | None = None,
    progress: bool = True,
    iterations: Sequence[int] | None = None,
    grid: dict[str, Sequence[Any]] | None = None,
    saved: Path | None = None,
    unseen: int = 0,
) -> zoo.ZooEntry:
    """Choose the zoo model ``name``'s schedule (network iterations + guided refinement) on its held-out training meshes.

    With ``schedule_from``, take that zoo model's schedule instead (the
    ablations take their full model's, so that Table 3 compares networks, not
    schedules), and measure it on this model's held-out cases (the same cases
    as a search, that one schedule and its network alone: a few minutes), so an
    ablation's held-out E_a stands next to its full model's. Only the entry's
    ``denoise`` defaults and its ``schedule_validation`` record change; the
    model file is untouched. ``iterations``: the network iteration counts
    searched (default :func:`~hypermd.tune.schedule_search`'s 2, 3, 4); one
    count searches the refinement alone, a third of the cost of the default search.
    ``grid``: the refinement settings searched (default
    :data:`~hypermd.tune.REFINE_GRID`; e.g. one new field tried at an earlier
    search's choice), recorded with the result. The whole search, every
    setting's E_a per case, is written to ``zoo/searches/NAME.json`` (the
    record's ``search_file``, relative to the zoo directory; replaced by the
    next retune, as the record is).

    ``saved``: choose from this saved search of the model instead of running
    one (``benchmarks/selection_criterion.py --out``, or several merged; a
    search costs a network run per held-out case): it must be of this model
    file (its ``sha256``) and hold every held-out mesh of the entry, and the
    choice reads those meshes' cases alone (:func:`restrict_search`), as a
    search run here would.

    ``unseen``: also that many procedural shapes of a generator seed the
    model's data did not use (:func:`unseen_shapes`: :data:`UNSEEN_SEED`, up to 15k faces),
    searched and chosen on together with the held-out meshes (a saved search
    must hold them too); the record's ``meshes`` and ``how`` say so.
    """
    root = zoo_dir or zoo.ZOO_DIR
    net = zoo.load(name, root)
    entry = zoo.entries(root)[name]
    meshes = validation_meshes(entry.config)
    if unseen:
        meshes = [*meshes, *unseen_shapes(entry.config, unseen)]
    start = time.perf_counter()
    if schedule_from is not None:
        # The source's schedule (this model's own value where the source's record lacks a field, as
        # denoise runs it after the update) becomes the net's defaults, so the search runs exactly it;
        # its network alone comes with it at no extra network cost.
        chosen = Schedule.from_mapping(entry.denoise, **Schedule.stored(zoo.entries(root)[schedule_from].denoise)).asdict()
        search = measure_schedule(net, meshes, chosen, progress=progress)
        how = f"taken from {schedule_from}; measured on this model's held-out training meshes"
    elif saved is not None:
        search = restrict_search(json.loads(Path(saved).read_text()), [m[0] for m in meshes], entry.sha256, saved)
        chosen = choose_schedule(search)
        how = f"hypermd.tune.schedule_search on the held-out training meshes, read from {Path(saved).as_posix()}"
        if search.get("grid"):
            how += f", grid {search['grid']}"
    else:
        search = schedule_search(net, meshes, progress=progress, **({"grid": grid} if grid else {}), **({"iterations": iterations} if iterations else {}))
        chosen = choose_schedule(search)
        how = "hypermd.tune.schedule_search on the held-out training meshes"
        if grid is not None:
            how += f", grid {dict(grid)}"
    if unseen:
        how += f", with {unseen} procedural shapes of generator seed {UNSEEN_SEED} the model's data did not use"
    cases = [{"mesh": m, "kind": k, "level": level} for m in search["meshes"] for k, level in search["noise"]]

    def row_of(schedule: dict[str, Any]) -> dict[str, Any] | None:
        return next((r for r in search["settings"] if r["schedule"] == schedule), None)  # None: a grid without it

    def per_case(schedule: dict[str, Any]) -> list[dict[str, Any]]:
        row = row_of(schedule)
        return [{**case, "E_a": e} for case, e in zip(cases, row["per_case"], strict=True)] if row else []

    # The whole search (every setting's per-case E_a) beside the index, for other selection rules
    # (benchmarks/selection_criterion.py --search) without running it again; the entry keeps its best 8 rows.
    search_file = Path(SEARCHES) / f"{name}.json"
    (root / SEARCHES).mkdir(parents=True, exist_ok=True)
    atomic_write(root / search_file, json.dumps({"model": name, "sha256": entry.sha256, "how": how, **search}, indent=1) + "\n")
    validation: dict[str, Any] = {
        "how": how,
        "search_file": search_file.as_posix(),
        "meshes": search["meshes"],
        "noise": search["noise"],
        "chosen": chosen,
        "chosen_mean_E_a": row_of(chosen)["mean_E_a"],  # the chosen schedule is always one of the rows
        "best": [{k: v for k, v in row.items() if k != "per_case"} for row in search["settings"][:8]],
        # the network alone, per iteration count: what the refinement adds, and how models compare before it
        # (at the chosen early stop of the network: a row with another network_light_ratio ran other iterations)
        "without_refinement": {
            str(row["schedule"]["iterations"]): row["mean_E_a"]
            for row in search["settings"]
            if row["schedule"]["refine_iterations"] == 0
            and row["schedule"].get("network_light_ratio", 0.0) == chosen.get("network_light_ratio", 0.0)
        },
        # per case (mesh x noise), for studies by mesh type: the chosen schedule, and its network alone
        "chosen_per_case": per_case(chosen),
        "without_refinement_per_case": per_case({**chosen, "refine_iterations": 0}),
        "seconds": round(time.perf_counter() - start, 1),
    }
    return zoo.update_entry(
        name,
        lambda now: replace(now, denoise=Schedule(**chosen).store_into(now.denoise), metrics={**now.metrics, "schedule_validation": validation}),
        root,
    )


def _cpu_total(stages: dict[str, Any]) -> float | None:
    """Training CPU minutes over the stages (a reused stage 1 counts with the run that trained it, a continued one
    with the run that trained its start: ``start_cpu_minutes``); None if any is unknown."""
    minutes = [record.get("cpu_minutes") for record in stages.values()]
    if any(m is None for m in minutes) or any("start" in r and "start_cpu_minutes" not in r for r in stages.values()):
        return None
    return float(sum(minutes) + sum(r.get("start_cpu_minutes", 0.0) for r in stages.values()))


def _stage1_runs(training: dict[str, Any]) -> dict[str, float]:
    """The stage-1 runs of a zoo record's N_D, each with its own CPU minutes: the runs its start went through
    (``start_runs``) and the run that trained it (``from``, or ``reused`` for a stage-1 store hit)."""
    stage1 = training.get("stage1") or {}
    runs = {r["run"]: float(r["cpu_minutes"]) for r in stage1.get("start_runs", []) if r.get("cpu_minutes") is not None}
    own = stage1.get("from") or stage1.get("reused")
    if own is not None and stage1.get("cpu_minutes") is not None:
        runs[own] = float(stage1["cpu_minutes"])
    return runs


def shared_stage1_minutes(a: dict[str, Any], b: dict[str, Any]) -> float:
    """CPU minutes two zoo records' training both count: the stage-1 runs in both chains (the same run with the
    same minutes). Two models continued from one N_D share its whole history; a route counts it once."""
    first, second = _stage1_runs(a), _stage1_runs(b)
    return float(sum(m for run, m in first.items() if run in second and abs(second[run] - m) < 1e-6))


def publish(
    run_dir: Path,
    tag: str,
    test_dir: Path | None,
    default: bool,
    notes: str = "",
    zoo_dir: Path | None = None,
    tune_on: list[tuple[str, Any, Any]] | None = None,
    iterations: int | None = None,
) -> zoo.ZooEntry:
    """Copy a run's model into the zoo, tune its iteration count on ``tune_on`` meshes, measure it on ``test_dir``.

    A cascade run goes to :func:`publish_cascade` (``tune_on`` and ``iterations`` do not apply to it).
    """
    root = zoo_dir or zoo.ZOO_DIR
    summary = json.loads((run_dir / "summary.json").read_text())
    if _is_cascade_run(summary):
        return publish_cascade(run_dir, tag, test_dir, default, notes, zoo_dir)
    arch = summary["model"]
    name = f"{arch}.{tag}"
    target = root / f"{name}.pt"
    _refuse_shared_file(target.name, name, root)
    shutil.copyfile(run_dir / "model.pt", target)
    command, config = fit_command(run_dir)
    data = config.get("data", {})
    source = data.get("source", {})
    noise = data.get("noise", {})
    net = zoo.load(target)
    validation: dict[str, Any] = {}
    if tune_on is not None:
        curve = iteration_curve(net, tune_on)
        validation = {**curve, "chosen_iterations": choose_iterations(curve["mean_E_a"])}
    elif iterations is not None:
        validation = {"chosen_iterations": iterations, "how": "given on the command line"}
    if validation:
        payload = read_model_file(target)
        payload["denoise"]["iterations"] = validation["chosen_iterations"]
        write_model_file(target, payload)
        net = zoo.load(target)
    metrics = measure(net, test_dir) if test_dir is not None else {}
    entry = zoo.ZooEntry(
        name=name,
        arch=arch,
        kwargs=summary["kwargs"],
        file=target.name,
        sha256=zoo.sha256_of(target),
        data=f"{source.get('_target_', '?').rsplit('.', 1)[-1]} {source.get('path', '')}".strip(),
        noise=_noise_description(noise, stage1_fresh(data.get("fresh"), summary["stages"])),
        command=command,
        config=config,
        denoise=dict(net.denoise_defaults),
        metrics={**metrics, "training": {**summary["stages"], "cpu_minutes_total": _cpu_total(summary["stages"])}, "iteration_validation": validation},
        default=default,
        notes=notes,
    )
    zoo.add_entry(entry, root, only_default=default)
    return entry


def publish_route(
    low: str, high: str, tag: str, below: float, test_dir: Path | None, default: bool = False, notes: str = "",
    zoo_dir: Path | None = None, chosen: dict[str, Any] | None = None, spread: str = "robust",
    schedules: dict[str, dict[str, Any]] | None = None,
) -> zoo.ZooEntry:
    """Add ``<high's arch>.<tag>``: a route by noise level to ``low`` below ``below``, else ``high``, measured on ``test_dir``.

    The entry shares ``high``'s files and records (its data, command, and schedule with the route's for the high
    side on top), so loading it as a network gives the high side as the route runs it; :func:`hypermd.zoo.resolve` gives the route. ``chosen`` records how the threshold was chosen
    (e.g. the command of the held-out measurement); ``default`` makes the route the zoo's default; ``spread``
    is how the estimate measures the noise (:func:`hypermd.geometry.estimate_noise`; stored only when not the
    robust default). ``schedules``: ``{"low": {FIELD: VALUE}, "high": {...}}``, the schedule fields a side runs at
    in this route over its stored ones (the schedule chosen on the noise the route sends it; either side may be
    left out; stored only when given).

    Raises
    ------
    ValueError
        A side not in the zoo or itself a route, the same model twice, a threshold outside (0, 5), or a name
        already taken by an entry that is not a route.
    """
    root = zoo_dir or zoo.ZOO_DIR
    known = zoo.entries(root)
    route = {"low": low, "high": high, "below": float(below)}
    if spread != "robust":
        route["spread"] = spread
    try:
        spec = zoo.check_route({**route, "schedules": schedules or {}}, known, "--route")
    except zoo.ZooError as exc:
        raise ValueError(str(exc)) from None
    if spec.schedules:
        route["schedules"] = spec.schedules  # the fields, checked, in name order
    # loaded as a network, the route is its high side: at the schedule the route runs it at
    base = replace(known[high], denoise=spec.side_defaults("high", known))
    name = f"{base.arch}.{tag}"
    if name in known and not known[name].route:
        raise ValueError(f"{name} is already a zoo model (not a route); choose another --tag")
    if name in (low, high):
        raise ValueError(f"--tag {tag}: the route would replace its own {('low', 'high')[name == high]} side {name}")
    if chosen:
        route["chosen"] = dict(chosen)
    records = {side: known[other].metrics.get("training", {}) for side, other in (("low", low), ("high", high))}
    training = {side: record.get("cpu_minutes_total") for side, record in records.items()}
    # the N_D history both sides continued from is one run of the machine's time, counted once
    shared = round(shared_stage1_minutes(records["low"], records["high"]), 2)
    cpu = None if None in training.values() else round(sum(training.values()) - shared, 2)
    entry = replace(
        base, name=name, route=route, default=default, notes=notes,
        metrics={"training": {"cpu_minutes_total": cpu, "sides": training, "shared_stage1": shared}},
    )
    zoo.add_entry(entry, root, only_default=default)
    return remeasure(name, test_dir, root) if test_dir is not None else entry


def _is_cascade_run(summary: dict[str, Any]) -> bool:
    """Whether a fit run's ``summary.json`` (parsed) is that of a cascade run (``stage=cascade``)."""
    return "cascade" in summary.get("stages", {})


def _refuse_shared_file(file: str, name: str, root: Path) -> None:
    """Refuse to overwrite a zoo file that another entry (a cascade sharing its first network) reads."""
    readers = sorted(e.name for e in zoo.entries(root).values() if e.name != name and file in zoo.files_of(e))
    if readers:
        raise ValueError(f"{root / file} is also read by the zoo entries {readers}; publish under another tag, or remove those entries first")


def publish_cascade(
    run_dir: Path, tag: str, test_dir: Path | None, default: bool, notes: str = "", zoo_dir: Path | None = None
) -> zoo.ZooEntry:
    """Add a cascade run to the zoo as ``<arch>.<tag>``: its first network's zoo file plus a second-network file."""
    from .cascade import weights_digest
    from .export import ModelFileError, load_model, save_second

    root = zoo_dir or zoo.ZOO_DIR
    record = json.loads((run_dir / "summary.json").read_text())["stages"]["cascade"]
    try:
        net, payload = load_model(run_dir / "model.pt")
    except ModelFileError as exc:
        raise ValueError(str(exc)) from None
    if net.cascade is None:
        raise ValueError(f"{run_dir / 'model.pt'}: no second network (did the cascade stage finish?)")
    if not (run_dir / ".hydra" / "overrides.yaml").is_file():
        raise ValueError(f"{run_dir}: no .hydra/overrides.yaml, so the cascade's fit command is unknown (not a fit run folder)")
    digest, known = weights_digest(net), zoo.entries(root)
    # the entry the run names first (a zoo name), then any other entry of the architecture with the same weights
    candidates = sorted(known.values(), key=lambda e: e.name != record.get("first"))
    first = next(
        (e for e in candidates if e.arch == payload["model"] and not e.second_file and weights_digest(zoo.load(e.name, root)) == digest), None
    )
    if first is None:
        raise ValueError(
            f"{run_dir}: the cascade's first network ({record.get('first')}) is not in the zoo; publish its run first "
            f"(python -m hypermd.publish FIRST_RUN_DIR --tag TAG), so that the cascade entry can share its file"
        )
    name = f"{first.arch}.{tag}"
    if name == first.name:
        raise ValueError(f"--tag {tag}: {name} is the first network's own entry; give the cascade its own tag (e.g. {first.tag}_cascade)")
    second_file = f"{name}.second.pt"
    _refuse_shared_file(second_file, name, root)
    save_second(root / second_file, net.cascade, first.arch, first.kwargs, first.sha256, meta={"first": first.name, "cascade": payload["meta"].get("cascade", {})})
    command, config = fit_command(run_dir)
    training = {**first.metrics.get("training", {}), "cascade": record}
    before = training.get("cpu_minutes_total")
    extra = [record.get("cpu_minutes"), record.get("first_pass_cpu_minutes")]
    training["cpu_minutes_total"] = None if before is None or None in extra else round(before + sum(extra), 2)
    entry = zoo.ZooEntry(
        name=name,
        arch=first.arch,
        kwargs=first.kwargs,
        file=first.file,
        sha256=first.sha256,
        second_file=second_file,
        second_sha256=zoo.sha256_of(root / second_file),
        data=first.data,
        noise=first.noise,
        command=f"{first.command} && {command}",
        config=config,
        denoise={**first.denoise, "cascade": True},
        metrics={"training": training},
        default=default,
        notes=notes or f"{first.name} with GCN-Denoiser's cascaded second network (its schedule: the first's until --retune)",
    )
    zoo.add_entry(entry, root, only_default=default)
    if test_dir is not None:
        entry = remeasure(name, test_dir, zoo_dir)
    return entry


def remeasure(name: str, test_dir: Path, zoo_dir: Path | None = None) -> zoo.ZooEntry:
    """Measure the zoo model ``name`` again on ``test_dir``; only its test metrics change in the index."""
    root = zoo_dir or zoo.ZOO_DIR
    runner = zoo.resolve(name, root)  # unknown name, bad file or sha256 mismatch: a clear error here; a route routes
    metrics = measure(runner, test_dir)
    return zoo.update_entry(name, lambda now: replace(now, metrics={**now.metrics, **metrics}), root)


TABLE_BEGIN, TABLE_END = "<!-- zoo table: python -m hypermd.publish --table README.md -->", "<!-- end of zoo table -->"


def _schedule_text(d: dict[str, Any]) -> str:
    """``network iterations + refinement steps (σ_r, flat angle)``, the network's early stop (``network n below noise
    ratio r``), its facet gate (``later passes on facets past a°``), ``cascade`` when the second network runs, ``k views``,
    and the patch size when it is not the default's (``64-facet patches of the 3-ring``)."""
    schedule = Schedule.from_mapping(d)
    refine = schedule.refine_iterations
    details = [f"σ_r {d.get('refine_sigma_r')}"] if refine else []
    if refine and float(d.get("refine_flat_angle", 0.0)) > 0:
        details.append(f"flat {float(d['refine_flat_angle']):g}°")
    if refine and schedule.refine_trend_sigma > 0:
        details.append(f"trend {schedule.refine_trend_sigma:g}")
    if refine and float(d.get("refine_light_ratio", 0.0)) > 0:
        light = schedule.refine_steps(0.0)  # the steps a gated input runs
        details.append(f"{light} below noise ratio {float(d['refine_light_ratio']):g}")
    text = f"{d['iterations']} + {refine}" + (f" ({', '.join(details)})" if details else "")
    if schedule.network_gated:
        text += f", network {schedule.network_light_iterations} below noise ratio {schedule.network_light_ratio:g}"
    if schedule.network_facet_angle > 0 and schedule.iterations > 1:
        text += f", later passes on facets past {schedule.network_facet_angle:g}°"
    views = int(d.get("views", 1))
    text += (", cascade" if d.get("cascade") else "") + (f", {views} views" if views > 1 else "")
    patch, default = PatchSettings.from_mapping(d), PatchSettings()
    return text + (f", {patch.nodes}-facet patches of the {patch.ring}-ring" if patch != default else "")


#: What an entry's noise description adds when its stage 1 trained on new noise every epoch (``data.fresh``).
FRESH_TEXT = "stage 1 on a new noisy copy every epoch"


def stage1_fresh(fresh: dict[str, Any] | None, stages: dict[str, Any]) -> dict[str, Any] | None:
    """The fresh-noise settings stage 1 trained with: the run's own ``data.fresh`` when enabled, else those its
    stage-1 record took from the checkpoint it started from (a head trained by ``stage=[2,3] init_from=STAGE1``)."""
    if fresh and fresh.get("patches_per_mesh") is not None:
        return fresh
    return (stages.get("stage1") or {}).get("fresh") or fresh


def _noise_description(noise: dict[str, Any], fresh: dict[str, Any] | None) -> str:
    """An entry's ``noise`` field from its run's ``data.noise`` and ``data.fresh``."""
    text = (
        f"Gaussian {noise.get('gaussian_levels')} x mean edge length, impulsive on {noise.get('impulsive_fractions')} of vertices, "
        f"{noise.get('copies')} cop(y/ies) per level, along {noise.get('direction')}, on scale-normalized meshes"
    )
    if fresh and fresh.get("patches_per_mesh") is not None:
        text += f"; {FRESH_TEXT} ({fresh['patches_per_mesh']} patches per noisy mesh, data.fresh)"
    return text


def _noise_text(noise: str) -> str:
    """``Gaussian 0.1-0.7, impulsive 10-60 %`` from an entry's noise description."""
    levels = [[float(x) for x in group.split(",")] for group in re.findall(r"\[([^\]]*)\]", noise)]
    if len(levels) < 2 or not all(levels[:2]):
        return noise
    (g, i) = levels[:2]
    copies = re.search(r"(\d+) cop\(y/ies\) per level", noise)
    more = f", {copies.group(1)} copies per level" if copies and int(copies.group(1)) > 1 else ""
    if FRESH_TEXT in noise:
        more += ", then new noise every epoch"
    return f"Gaussian {min(g):g}-{max(g):g}, impulsive {min(i) * 100:g}-{max(i) * 100:g} %{more}"


def shared_text(entry: zoo.ZooEntry) -> str:
    """What the zoo table adds to a route's training CPU: that the stage-1 history of its sides is counted once."""
    shared = entry.metrics.get("training", {}).get("shared_stage1") or 0.0
    return f", their shared stage 1 ({shared:.1f}) once" if shared > 0 else ""


def loss_text(training: dict[str, Any]) -> str:
    """What the zoo table says of an entry's training losses: nothing for the paper's MSE everywhere, else e.g.
    ``Loss: distance^1.25 (stage1, stage2, stage3).`` (stage records without a ``loss`` predate the option: MSE)."""
    losses = {stage: record.get("loss", "mse") for stage, record in training.items() if isinstance(record, dict)}
    other = {stage: loss for stage, loss in losses.items() if loss != "mse"}
    if not other:
        return ""
    kinds = sorted(set(other.values()))
    parts = [f"{kind} ({', '.join(s for s, l in other.items() if l == kind)})" for kind in kinds]
    return " Loss: " + "; ".join(parts) + ("; the rest MSE." if len(other) < len(losses) else ".")


def zoo_table(root: Path | None = None) -> str:
    """The Markdown table of the zoo, from ``zoo/index.json`` alone (the README's copy is made by this)."""
    from .models import model_info

    known = zoo.entries(root)
    rows = sorted(known.values(), key=lambda e: (not e.default, e.name.rsplit(".", 1)[-1] != "wide_cpu", e.name))
    lines = [
        "| zoo model | what | data | schedule (network + refinement) | training CPU-min | mean E_a, 5 published pairs |",
        "|---|---|---|---|---|---|",
    ]
    for e in rows:
        cpu = e.metrics.get("training", {}).get("cpu_minutes_total")
        mean = e.metrics.get("mean_E_a")
        if e.route:
            lines.append(
                f"| `{e.name}`{' (default)' if e.default else ''} | a route by estimated noise"
                f"{' (its root mean square)' if e.route.get('spread', 'robust') == 'rms' else ''}: `{e.route['low']}` below "
                f"{float(e.route['below']):g} mean edge lengths, else `{e.route['high']}` | its two models' | "
                f"{_route_schedule_text(e, known)} | "
                f"{'-' if cpu is None else f'{cpu:.1f}'} (both{shared_text(e)}) | {'-' if mean is None else f'{mean:.2f}°'} |"
            )
            continue
        lines.append(
            f"| `{e.name}`{' (default)' if e.default else ''} | {model_info(e.arch).summary.replace('``', '`')}"
            f"{loss_text(e.metrics.get('training', {}))} | "
            f"{e.data.split(' ')[0]}, {_noise_text(e.noise)} | {_schedule_text(e.denoise)} | "
            f"{'-' if cpu is None else f'{cpu:.1f}'} | {'-' if mean is None else f'{mean:.2f}°'} |"
        )
    return "\n".join(lines)


def _route_schedule_text(entry: zoo.ZooEntry, known: dict[str, zoo.ZooEntry]) -> str:
    """A route's schedule column: "theirs", or each side's schedule in the route where the route sets its own."""
    spec = zoo.check_route(entry.route, known, entry.name)
    if not spec.schedules:
        return "theirs"
    return "; ".join(
        f"{side} {_schedule_text(spec.side_defaults(side, known))}" + ("" if side in spec.schedules else " (its own)")
        for side in ("low", "high")
    )


def write_table(readme: Path, root: Path | None = None) -> None:
    """Replace the zoo table between :data:`TABLE_BEGIN` and :data:`TABLE_END` in ``readme``."""
    text = readme.read_text()
    if TABLE_BEGIN not in text or TABLE_END not in text:
        fail(f"{readme}: no zoo table markers ({TABLE_BEGIN} ... {TABLE_END})")
    head, rest = text.split(TABLE_BEGIN, 1)
    atomic_write(readme, head + TABLE_BEGIN + "\n" + zoo_table(root) + "\n" + TABLE_END + rest.split(TABLE_END, 1)[1])


def parse_grid(items: Sequence[str]) -> dict[str, tuple[Any, ...]]:
    """``FIELD=V1,V2`` items as a :func:`~hypermd.tune.schedule_search` grid (integers where the field is a count).

    Raises
    ------
    SystemExit
        Via :func:`~hypermd._cli.fail`: an item without ``=``, an unknown field, a value that is not a number.
    """
    counts = {f.name for f in dataclasses.fields(Schedule) if f.type in ("int", int)}
    grid: dict[str, tuple[Any, ...]] = {}
    for item in items:
        field, sep, values = item.partition("=")
        if not sep or not values:
            fail(f"--grid: {item!r} is not FIELD=V1,V2")
        if field not in Schedule.fields():
            fail(f"--grid: {field!r} is not a schedule setting (the search varies: {list(SEARCHED_FIELDS)})")
        try:
            grid[field] = tuple((int if field in counts else float)(v) for v in values.split(","))
        except ValueError:
            fail(f"--grid: {item!r}: values must be {'integers' if field in counts else 'numbers'}")
    return grid


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m hypermd.publish", description="Add a finished fit run to the zoo, measured on the test pairs.")
    parser.add_argument("run_dir", nargs="?", help="run directory of `python -m hypermd.fit` (holds model.pt and .hydra/)")
    parser.add_argument("--tag", help="zoo tag: the model is named ARCH.TAG (required with RUN_DIR)")
    parser.add_argument("--remeasure", nargs="+", metavar="NAME", help="measure these zoo models again on --test instead of adding a run")
    parser.add_argument("--retune", nargs="+", metavar="NAME", help="choose these zoo models' schedules (network iterations + refinement) on their held-out training meshes")
    parser.add_argument("--schedule-from", metavar="NAME", help="with --retune: take this zoo model's schedule instead of searching (ablations), measured on the held-out meshes")
    parser.add_argument(
        "--grid", nargs="+", metavar="FIELD=V1,V2",
        help="with --retune: search these refinement settings (and views) instead of the default grid (e.g. refine_iterations=0,16 refine_sigma_r=0.1 views=1,2)",
    )
    parser.add_argument(
        "--from-search", metavar="FILE",
        help="with --retune NAME: choose from this saved search of the model (benchmarks/selection_criterion.py --out) instead of running one",
    )
    parser.add_argument(
        "--unseen", type=int, metavar="N",
        help="with --retune: also N procedural shapes of a generator seed the model's data did not use (seed 1), chosen on with the held-out meshes",
    )
    parser.add_argument(
        "--route", nargs=2, metavar=("LOW", "HIGH"),
        help="add a route by noise level (with --tag): inputs whose estimated noise is below --below go to zoo model LOW, the others to HIGH",
    )
    parser.add_argument(
        "--below", type=float, default=None,
        help="with --route: the threshold in mean edge lengths, in (0, 5) (default 0.26, hypermd.inference.route.DEFAULT_BELOW)",
    )
    parser.add_argument("--chosen-by", metavar="TEXT", help="with --route: how the threshold was chosen (a command), stored with the route")
    parser.add_argument(
        "--route-spread", choices=SPREADS, default=None,
        help="with --route: how the noise estimate measures the input (hypermd.geometry.estimate_noise's spread; default robust)",
    )
    parser.add_argument(
        "--route-schedules", metavar="FILE",
        help="with --route: a JSON file {\"low\": {FIELD: VALUE}, \"high\": {...}}, the schedule each side runs at in the route "
        "over its stored one (e.g. runs/route_schedule/schedules.json)",
    )
    parser.add_argument("--test", help="test folder with noisy/ and clean/ (e.g. ../shared/meshes/test); omitted: no metrics")
    parser.add_argument("--default", action="store_true", help="make it the zoo's default model")
    parser.add_argument("--notes", default="", help="free text stored with the entry")
    parser.add_argument("--no-tune", action="store_true", help="keep the iteration count of the run instead of validating it")
    parser.add_argument(
        "--iterations", type=int, nargs="+", metavar="N",
        help="set the iteration count instead of validating it (e.g. an ablation takes its full model's); with --retune: search only these counts",
    )
    parser.add_argument("--set-default", metavar="NAME", help="make this zoo model the default (the one denoise uses without --model)")
    parser.add_argument("--table", nargs="?", const="-", metavar="README", help="print the zoo's Markdown table, or rewrite it in README between its markers")
    args = parser.parse_args(argv)
    if args.table is not None:
        if args.table == "-":
            print(zoo_table())
        else:
            write_table(Path(args.table))
        return 0
    if args.set_default is not None:
        if args.set_default not in zoo.entries():
            fail(f"{args.set_default}: not in the zoo (known: {', '.join(zoo.list())})")
        zoo.add_entry(replace(zoo.entries()[args.set_default], default=True), only_default=True)
        print(f"{args.set_default}: now the zoo's default")
        return 0
    test_dir = Path(args.test) if args.test else None
    if test_dir is not None and not (test_dir / "noisy").is_dir():
        fail(f"{test_dir}: no noisy/ folder")
    if (args.below is not None or args.chosen_by or args.route_spread or args.route_schedules) and not args.route:
        fail("--below, --chosen-by, --route-spread and --route-schedules go with --route LOW HIGH")
    if args.route:
        if args.tag is None or args.run_dir is not None or args.retune or args.remeasure:
            fail("--route LOW HIGH takes --tag (the route's name is HIGH's architecture.TAG), not a run directory, --retune or --remeasure")
        from .inference.route import DEFAULT_BELOW

        below = DEFAULT_BELOW if args.below is None else args.below
        schedules = None
        if args.route_schedules is not None:
            try:
                schedules = json.loads(Path(args.route_schedules).read_text())
            except OSError as exc:
                fail(f"--route-schedules {args.route_schedules}: cannot read it ({exc.strerror or exc})")
            except json.JSONDecodeError as exc:
                fail(f"--route-schedules {args.route_schedules}: not JSON ({exc.msg}, line {exc.lineno})")
        try:
            entry = publish_route(
                *args.route, args.tag, below, test_dir, args.default, args.notes,
                chosen={"by": args.chosen_by} if args.chosen_by else None, spread=args.route_spread or "robust",
                schedules=schedules,
            )
        except ValueError as exc:
            fail(str(exc))
        print(f"{entry.name}: {entry.route['low']} below {below:g}, else {entry.route['high']}; mean E_a {entry.metrics.get('mean_E_a')}")
        return 0
    if args.unseen is not None and not args.retune:
        fail("--unseen adds shapes to a schedule search: it goes with --retune")
    if args.retune:
        if args.run_dir is not None:
            fail("--retune takes zoo names, not a run directory")
        known = zoo.entries()
        for name in [*args.retune, *([args.schedule_from] if args.schedule_from else [])]:
            if name not in known:
                fail(f"{name}: not in the zoo (known: {', '.join(sorted(known))})")
            if known[name].route:
                fail(f"{name} is a route: retune its two models ({known[name].route['low']}, {known[name].route['high']}), or give it side schedules of its own (publish the route again with --route-schedules)")
        if args.iterations is not None and min(args.iterations) < 1:
            fail(f"--iterations must be >= 1, got {' '.join(map(str, args.iterations))}")
        if args.grid and args.schedule_from:
            fail("--grid searches settings; --schedule-from takes another model's: give one of them")
        if args.from_search and (args.grid or args.schedule_from or args.iterations or len(args.retune) > 1):
            fail("--from-search reads one model's saved search: give one --retune NAME, without --grid, --iterations or --schedule-from")
        grid = parse_grid(args.grid) if args.grid else None
        if args.unseen is not None:
            for name in args.retune:
                try:
                    check_unseen(zoo.entries()[name].config, args.unseen)
                except ValueError as exc:
                    fail(f"--unseen {args.unseen} for {name}: {exc}")
        if args.from_search and not Path(args.from_search).is_file():
            fail(f"--from-search {args.from_search}: no such file")
        for name in args.retune:
            try:
                entry = retune(
                    name, schedule_from=args.schedule_from, iterations=args.iterations, grid=grid,
                    saved=Path(args.from_search) if args.from_search else None, unseen=args.unseen or 0,
                )
            except ValueError as exc:  # a grid field that is not a refinement setting, or a value out of range
                fail(str(exc) if args.from_search else f"--grid: {exc}")
            print(f"{entry.name}: schedule {entry.metrics['schedule_validation']['chosen']}")
            if test_dir is not None:
                entry = remeasure(name, test_dir)
                print(f"{entry.name}: mean E_a {entry.metrics['mean_E_a']}")
        return 0
    if args.remeasure:
        if args.run_dir is not None or test_dir is None:
            fail("--remeasure takes zoo names and --test, not a run directory")
        for name in args.remeasure:
            if name not in zoo.entries():
                fail(f"{name}: not in the zoo (known: {', '.join(zoo.list())})")
        for name in args.remeasure:
            entry = remeasure(name, test_dir)
            seconds = {mesh: m["seconds"] for mesh, m in entry.metrics["per_mesh"].items()}
            print(f"{entry.name}: mean E_a {entry.metrics['mean_E_a']}, seconds {seconds}")
        return 0
    if args.run_dir is None or args.tag is None:
        fail("give RUN_DIR and --tag (or --remeasure NAME ... --test DIR)")
    run_dir = Path(args.run_dir)
    if not (run_dir / "model.pt").exists():
        fail(f"{run_dir}: no model.pt (is it a finished fit run?)")
    if args.iterations is not None and (len(args.iterations) != 1 or args.iterations[0] < 1):
        fail(f"--iterations: adding a run takes one count >= 1 (several only with --retune), got {' '.join(map(str, args.iterations))}")
    iterations = None if args.iterations is None else args.iterations[0]
    cascade = (run_dir / "summary.json").is_file() and _is_cascade_run(json.loads((run_dir / "summary.json").read_text()))
    tune_on = None if cascade or args.no_tune or iterations is not None else validation_meshes(fit_command(run_dir)[1])
    try:
        entry = publish(run_dir, args.tag, test_dir, args.default, args.notes, tune_on=tune_on, iterations=None if cascade else iterations)
    except ValueError as exc:
        fail(str(exc))
    files = " + ".join(zoo.files_of(entry))
    print(f"{entry.name}: {files} sha256 {entry.sha256[:16]}... mean E_a {entry.metrics.get('mean_E_a')}")
    if cascade:
        print(f"choose its schedule with: python -m hypermd.publish --retune {entry.name} --test TEST_DIR")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
