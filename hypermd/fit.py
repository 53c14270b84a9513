"""``python -m hypermd.fit``: train a registered model through its stages (Hydra app, ``conf/fit.yaml``).

(About 350 lines, over the project's 300: it is the one sequence of a run —
preflight, the stage loop with stage-1 reuse, feature caching, interruption
and export — kept whole so that it reads top to bottom; the run folder's
mechanics live in :mod:`hypermd.run_folder`.)

Examples::

    python -m hypermd.fit model=hyper_md                      # stages 1 -> 2 -> 3 on synthetic meshes
    python -m hypermd.fit model=gcn_denoiser data=shared      # stage 1 only, on ../shared/meshes/train
    python -m hypermd.fit model=hyper_md stage=2 init_from=outputs/.../stage1/final.ckpt
    python -m hypermd.fit model=hyper_md 'stage=[2,3]' init_from=outputs/.../stage1/final.ckpt   # the head on a given N_D
    python -m hypermd.fit model=hyper_md run_dir=outputs/fit/hyper_md/2026-12-12_08-00-00   # resume
    python -m hypermd.fit experiment=zoo_wide_cpu stage=cascade init_from=hyper_md.wide_cpu_adaptive   # a second network
    python -m hypermd.fit model=gcn_denoiser model.kwargs.preset=large init_from=MID_STAGE1.ckpt init_widen=true   # grow N_D
    python -m hypermd.fit -m model=hyper_md,hyper_md_no_coarse,hyper_md_no_fine,hyper_md_no_alpha_n,hyper_md_no_alpha_g

Run directory (``run_dir``)::

    stage<k>/final.ckpt, stage<k>/last.ckpt, stage<k>/best-*.ckpt   per stage
    tensorboard/stage<k>/                                           TensorBoard events
    model.pt                                                        exported model (hypermd.export)
    summary.json                                                    stages run, seconds, validation angles

Resuming: a stage with ``final.ckpt`` is done and skipped; a stage with only
``last.ckpt`` continues from it (Lightning restores weights, optimizer and
loop state). A ``last.ckpt`` saved inside an epoch (every 200 steps) also
holds the epoch, how many of its batches were trained and the torch RNG: the
resumed stage draws that epoch's batches again and starts at the first one not
trained on, with the dropout draws the run would have made, so it ends with the
weights of the uninterrupted run (``tests/test_resume.py``: equal tensors, for
stage 1 on the cache and on fresh noise, and for stage 2). Lightning alone would
iterate the epoch from its start, training again on its first batches and never
on as many of its last. Checkpoints from before this record, and runs of several
processes (DDP), resume that way.

Integrity: every checkpoint (``last.ckpt``, ``best-*.ckpt``, ``final.ckpt``)
is written sealed and atomically by :class:`hypermd.atomic.SealedCheckpointIO`
(sha256 of the whole file inside the file, temporary name, verified, renamed),
and so are the stage-1 store entries and ``model.pt``. Before a file is
trusted it is verified (:func:`hypermd.atomic.check_torch_file`: the seal,
then a ``weights_only`` load; a file without a seal, from an older hypermd, is
accepted when it loads): a truncated or corrupted ``final.ckpt`` or store
entry is reported (a warning naming the file and the problem), moved aside as
``<name>.corrupt`` and the stage is trained again (the store entry is rebuilt
from it); a ``last.ckpt`` that fails the same check (also one refused by
``weights_only``) is moved aside the same way and that stage **restarts from
its beginning** rather than resuming, since nothing in it can be trusted.

The cascade (``stage=cascade``, optional; :mod:`hypermd.cascade`): a second
network of the first one's architecture, fine-tuned on patches of the first
network's output (``init_from``: a zoo name or model file; default the run's
``model.pt``), in ``stage4/``; ``model.pt`` is exported again with both.

Sharing stage 1: every registered model trains the same N_D in stage 1 (the
ablations differ only in the head), so a finished stage 1 is stored under
``stage1_store`` keyed by a hash of everything that determines it (model
kwargs, data config, stage-1 settings, trainer settings, seed). A later run —
another ablation of a multirun — with the same key copies it instead of
training again (``reuse_stage1=false`` turns this off).
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import hydra
import lightning as L
from omegaconf import DictConfig, OmegaConf

from ._resources import conf_dir
from .atomic import SealedCheckpointIO, atomic_write, check_torch_file, load_torch, sha256_of
from .cascade import is_cascade, train_cascade
from .data.fresh import FreshNoise, FreshNoiseData
from .export import load_net_weights, save_model
from .inference import default_batch_size
from .lit import STAGES, FeatureDataModule, StageModule, extract_features, patch_batches
from .lit.base import check_loss, checkpoint_loss, stage_loss
from .models import create_model
from .run_folder import EXIT_INTERRUPTED, SigtermWatch, copy_verified, describe_tags, fit_stage, read_torch_stage, remove_if_empty, resume_hint, usable
from .zoo import entries as zoo_entries

log = logging.getLogger("hypermd.fit")
# Stages 2 and 3 keep the frozen parts of the net in eval mode on purpose.
warnings.filterwarnings("ignore", message=r"Found \d+ module\(s\) in eval mode", category=UserWarning)
# Lightning's own pytree code trips torch's LeafSpec deprecation on every fit; nothing a user can act on.
warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated", category=FutureWarning)

class _NoLitLoggerTip(logging.Filter):
    """Drops Lightning's advertisement for its cloud logger, printed by every Trainer."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "litlogger" not in record.getMessage()


for _name in ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero", "lightning_utilities.core.rank_zero"):
    logging.getLogger(_name).addFilter(_NoLitLoggerTip())

def _container(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) or OmegaConf.is_list(node) else node


def stage1_key(cfg: DictConfig) -> str:
    """Hash of everything that determines a stage-1 result.

    A stage 1 that starts from ``init_from`` (a continued training, e.g. more epochs of a
    finished N_D at a lower learning rate) also hashes that file's content, so it is never
    confused with a stage 1 trained from scratch with the same settings; without
    ``init_from`` the key is what it always was (existing store entries stay valid).
    """
    trainer = {k: v for k, v in _container(cfg.trainer).items() if k not in ("enable_progress_bar",)}
    data = {k: v for k, v in _container(cfg.data).items() if k not in ("progress", "num_workers", "build_workers", "cache_dir")}
    fresh = data.pop("fresh", None) or {}
    if fresh.get("patches_per_mesh") is not None:  # off, it leaves the key of every earlier store entry as it was
        data["fresh"] = {k: v for k, v in fresh.items() if k != "workers"}
    stage1 = dict(_container(cfg.stages.stage1))
    if stage1.get("loss", "mse") == "mse":  # the paper's loss leaves the key of every earlier store entry as it was
        stage1.pop("loss", None)
        stage1.pop("loss_power", None)
    elif float(stage1.get("loss_power", 1.0)) == 1.0:  # and the plain distance that of the runs before the power
        stage1.pop("loss_power", None)
    what = {"kwargs": _container(cfg.model.kwargs), "data": data, "stage1": stage1, "trainer": trainer, "seed": cfg.seed}
    if cfg.get("init_from") is not None:
        what["init_from"] = sha256_of(Path(cfg.init_from))
    if cfg.get("init_widen"):  # only when set: the keys of earlier entries stay as they were
        what["init_widen"] = True
    blob = json.dumps(what, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _trainer(
    cfg: DictConfig, run_dir: Path, stage: int, epochs: int, plan: dict[str, Any] | None = None, reload_every_epoch: bool = False
) -> L.Trainer:
    """The stage's Trainer; ``plan`` (``stages``, ``later_forward_patches``, ``later_epochs_ratio``) feeds the run progress bar;
    ``reload_every_epoch`` asks the data module for a new training loader every epoch (fresh noise)."""
    from .lit.progress import RunProgressBar

    stage_dir = run_dir / f"stage{stage}"
    callbacks = []
    for name, node in cfg.callbacks.items():
        if name == "progress" and not cfg.trainer.get("enable_progress_bar", True):
            continue
        is_checkpoint = str(node.get("_target_", "")).endswith("ModelCheckpoint")
        callbacks.append(hydra.utils.instantiate(node, dirpath=str(stage_dir)) if is_checkpoint else hydra.utils.instantiate(node))
    logger = hydra.utils.instantiate(cfg.logger, save_dir=str(run_dir), version=f"stage{stage}")
    if cfg.trainer.get("max_epochs") is not None:
        epochs = min(epochs, int(cfg.trainer.max_epochs))
    plan = plan or {"stages": [stage]}
    for callback in callbacks:
        if isinstance(callback, RunProgressBar):
            callback.set_run(
                stage, plan["stages"].index(stage) + 1, len(plan["stages"]),
                plan.get("later_forward_patches", 0), plan.get("later_epochs_ratio", 0.0),
            )
    return hydra.utils.instantiate(
        cfg.trainer,
        max_epochs=epochs,
        callbacks=callbacks,
        logger=logger,
        default_root_dir=str(run_dir),
        plugins=[SealedCheckpointIO()],  # every checkpoint sealed, atomic, verified on resume
        **({"reload_dataloaders_every_n_epochs": 1} if reload_every_epoch else {}),
    )


def asked_stages(stage: Any, needs: tuple[int, ...] | list[int], model: str) -> list[int]:
    """The stages a ``stage=`` value runs: ``null`` every stage the model needs, ``2`` that one, ``[2,3]`` those.

    A list must name consecutive stages of the model in order (``stage=[2,3] init_from=STAGE1.ckpt`` trains the
    head on one feature extraction, e.g. on other data than the stage 1 it starts from was trained on).
    """
    if stage is None:
        return list(needs)
    values = list(stage) if OmegaConf.is_list(stage) or isinstance(stage, (list, tuple)) else [stage]
    try:
        stages = [int(v) for v in values]
    except (TypeError, ValueError):
        raise ValueError(f"stage={stage}: expected null, a stage number or a list of them (e.g. stage=[2,3])") from None
    wrong = [s for s in stages if s not in needs]
    if not stages or wrong:
        raise ValueError(f"model {model!r} has stages {list(needs)}; cannot run {wrong or stages}")
    first = list(needs).index(stages[0])
    if stages != list(needs)[first : first + len(stages)]:
        raise ValueError(f"stage={stages}: a list of stages must be consecutive stages of {model!r} in order, one of {list(needs)}")
    return stages


def _stage1_from(init_from: Path) -> dict[str, Any] | None:
    """The stage-1 record of a run whose first stage is later (``stage=[2,3] init_from=STAGE1.ckpt``); None when
    ``init_from`` is not a stage-1 checkpoint.

    ``cpu_minutes`` is the checkpoint's own training time and ``start_cpu_minutes`` that of the start it continued
    (both saved with it), so the zoo's training total counts the stage 1 the head was trained on; ``start_runs``
    itemises that start (:func:`_runs_behind`), and ``fresh`` is its fresh-noise chunk record when it trained on
    ``data.fresh`` (so the entry's noise field says so, :func:`hypermd.publish.stage1_fresh`).
    """
    checkpoint = load_torch(init_from, allow_unsealed=True)
    if int(checkpoint.get("hypermd_stage", 3)) != 1:
        return None
    own, start = _checkpoint_cpu(checkpoint)
    record: dict[str, Any] = {"from": str(init_from), "cpu_minutes": None if own is None else own / 60.0, "loss": checkpoint_loss(checkpoint)}
    if start:  # 0.0 in a stage 1 trained from scratch
        record.update(start="(recorded in the checkpoint)", start_cpu_minutes=start / 60.0, start_runs=_runs_behind(checkpoint))
    fresh = (checkpoint.get("FreshNoiseData") or {}).get("record")  # Lightning saves the data module's state by its name
    if fresh:  # that stage 1 trained on new noise every epoch (data.fresh): its chunk record, as a trained one keeps it
        record["fresh"] = fresh
    return record


def _checkpoint_cpu(checkpoint: dict[str, Any]) -> tuple[float | None, float]:
    """A checkpoint's own training CPU seconds (None if older than the CPU record) and those of the start it continued."""
    own = checkpoint.get("hypermd_cpu_seconds")
    return (None if own is None else float(own)), float(checkpoint.get("hypermd_start_cpu_seconds", 0.0) or 0.0)


#: ``start_runs``' stand-in for the runs behind a checkpoint older than that record (it carries only their sum).
UNITEMISED = "(earlier runs, not itemised: the checkpoint predates the record of them)"


def _runs_behind(checkpoint: dict[str, Any]) -> list[dict[str, Any]]:
    """The runs a stage-1 checkpoint continued, oldest first (``{"run", "cpu_minutes"}``), as saved with it.

    A checkpoint older than that record but with a start of known cost gets one :data:`UNITEMISED` item of that
    cost, so the items always sum to its ``hypermd_start_cpu_seconds``.
    """
    runs = checkpoint.get("hypermd_start_runs")
    if runs is not None:
        return [dict(run) for run in runs]
    _, start = _checkpoint_cpu(checkpoint)
    return [{"run": UNITEMISED, "cpu_minutes": start / 60.0}] if start else []


def _start_cpu(init_from: Path) -> dict[str, Any]:
    """A continued stage 1's record of the CPU time that trained its start (``init_from``), where that file has one.

    The start's own seconds plus those of the start it continued (saved with its checkpoints), so a chain of
    continuations counts whole; ``cpu_minutes`` stays this run's own and the zoo's training total adds
    ``start_cpu_minutes``. ``start_runs`` itemises it: the runs behind the start, then the start itself.
    (Checkpoints older than the start record carry only their own seconds:
    ``runs/zoo_wide_mid_long2/backfill_start_chain.py`` mended the zoo entries that met one.)
    """
    checkpoint = load_torch(init_from, allow_unsealed=True)
    own, start = _checkpoint_cpu(checkpoint)
    if own is None:  # older than the CPU record
        return {"start": str(init_from)}
    runs = [*_runs_behind(checkpoint), {"run": str(init_from), "cpu_minutes": own / 60.0}]
    return {"start": str(init_from), "start_cpu_minutes": (own + start) / 60.0, "start_runs": runs}


def _module(cfg: DictConfig, stage: int) -> StageModule:
    settings = cfg.stages[f"stage{stage}"]
    loss, loss_power = stage_loss(settings)
    return STAGES[stage](
        model=cfg.model.name,
        model_kwargs=_container(cfg.model.kwargs),
        lr=float(settings.lr),
        weight_decay=float(settings.get("weight_decay", 0.0)),
        patch={"nodes": int(cfg.data.nodes), "ring": int(cfg.data.ring)},
        denoise=_container(cfg.model.denoise),
        compiled=bool(cfg.get("compile", False)),
        loss=loss,
        loss_power=loss_power,
    )


def preflight(cfg: DictConfig) -> None:
    """Refuse a configuration that cannot run, before any folder, data or model is built (one-line errors)."""
    from .data.sources import resolve_path

    missing = sorted(k for k in OmegaConf.missing_keys(cfg) if not k.startswith("hydra"))
    if missing:
        hint = " (the folder of your clean meshes)" if missing[0] == "data.source.path" else ""
        raise ValueError(f"{missing[0]}: no value given; add {missing[0]}=...{hint} to the command line")
    sources = [cfg.data.source, *cfg.data.source.get("sources", [])] if cfg.data.get("source") is not None else []
    for index, source in enumerate(sources):
        for key in ("path", "noisy_path"):
            value = source.get(key)
            if value is not None and not resolve_path(str(value)).is_dir():
                where = "data.source" if index == 0 else f"data.source.sources[{index - 1}]"
                raise ValueError(f"{where}.{key}={value}: no such folder")
    for name, settings in (cfg.get("stages") or {}).items():
        if hasattr(settings, "get"):
            try:
                check_loss(*stage_loss(settings))
            except (TypeError, ValueError) as error:
                raise ValueError(f"stages.{name}: {error}") from None
    fresh = FreshNoise.from_mapping(OmegaConf.to_container(cfg.data.get("fresh") or {}, resolve=True))  # refuses bad values
    if fresh.enabled and is_cascade(cfg.stage):
        raise ValueError("data.fresh is for stage 1 (the N_D); the cascade trains on its first network's output: drop data.fresh")
    accelerator = str(cfg.trainer.get("accelerator", "cpu"))
    if accelerator in ("gpu", "cuda"):
        import torch

        if not torch.cuda.is_available():
            raise ValueError(f"trainer.accelerator={accelerator}: CUDA is not available on this machine (use trainer=cpu)")
    if cfg.get("init_widen") and (cfg.init_from is None or is_cascade(cfg.stage)):
        raise ValueError("init_widen=true starts a wider stage 1 from a narrower N_D: give init_from=STAGE1.ckpt and run stage 1")
    if cfg.init_from is not None and not (is_cascade(cfg.stage) and str(cfg.init_from) in zoo_entries()):
        problem = check_torch_file(Path(cfg.init_from), allow_unsealed=True)
        if problem is not None:
            raise ValueError(f"init_from={problem}")


def _export_interrupted(cfg: DictConfig, run_dir: Path, stage: int, previous: Path | None, summary: dict[str, Any]) -> str:
    """Export the best finished checkpoint of an interrupted run as ``model.pt``; returns what was exported."""
    stage_dir = run_dir / f"stage{stage}"
    best = sorted(stage_dir.glob("best-*.ckpt"), key=lambda p: p.stat().st_mtime)
    source = best[-1] if best and check_torch_file(best[-1], allow_unsealed=True) is None else None
    if source is None:
        source = previous  # the finished stage before, or init_from
    if source is None:
        return "nothing to export yet (no validated epoch)"
    payload_stage = int(read_torch_stage(source))
    # a net whose heads are untrained (only stage 1 done) denoises as N_D alone
    arch = "gcn_denoiser" if payload_stage == 1 else cfg.model.name
    net = create_model(arch, **_container(cfg.model.kwargs))
    load_net_weights(net, source, widen=_widens(cfg, source))
    schedule = _schedule(cfg)
    meta = {"data": _container(cfg.data), "stages": summary["stages"], "seed": cfg.seed, "interrupted": {"stage": stage, "from": str(source)}}
    save_model(run_dir / "model.pt", net, arch, _container(cfg.model.kwargs), schedule, meta=meta)
    return f"{run_dir / 'model.pt'} ({arch}, from {source.relative_to(run_dir) if source.is_relative_to(run_dir) else source})"


def _widens(cfg: DictConfig, source: Path) -> bool:
    """Whether loading ``source`` widens it: ``init_widen`` and ``source`` is the ``init_from`` file."""
    return bool(cfg.get("init_widen")) and cfg.init_from is not None and Path(source) == Path(cfg.init_from)


def _schedule(cfg: DictConfig) -> dict[str, Any]:
    # denoising must cut the same patches the net was trained on
    return {**_container(cfg.model.denoise), "nodes": int(cfg.data.nodes), "ring": int(cfg.data.ring)}


def _checkpoint_record(path: Path, how: str = "skipped") -> dict[str, Any]:
    """A stage's summary record from its checkpoint alone (``{how: path, "cpu_minutes", "loss"}``): a stage-1 store
    entry reused (``how="reused"``), or a finished stage's ``final.ckpt`` in a resumed run without the summary of the
    run that trained it (``"skipped"``: that run was killed after the stage finished). The CPU time is every session
    of the stage; absent in checkpoints older than the CPU record."""
    checkpoint = load_torch(path, allow_unsealed=True)
    cpu = checkpoint.get("hypermd_cpu_seconds")
    return {how: str(path), **({} if cpu is None else {"cpu_minutes": cpu / 60.0}), "loss": checkpoint_loss(checkpoint)}


def _interrupted(cfg: DictConfig, run_dir: Path, stage: int, stages: list[int], previous: Path | None, summary: dict[str, Any]) -> None:
    """Export what is usable, say how to resume, exit with :data:`EXIT_INTERRUPTED`."""
    exported = _export_interrupted(cfg, run_dir, stage, previous, summary)
    position = stages.index(stage) + 1
    print(
        f"error: fit stopped by SIGTERM in stage {stage} ({position} of {len(stages)}); exported {exported}\n"
        f"resume with: {resume_hint(run_dir)}",
        file=sys.stderr,
    )
    raise SystemExit(EXIT_INTERRUPTED)


def train(cfg: DictConfig) -> dict[str, Any]:
    """Run the configured stages; returns the run summary (also written to ``run_dir/summary.json``).

    A SIGTERM (a scheduler's stop, ``kill``) ends the run with :data:`EXIT_INTERRUPTED`: the best
    validated checkpoint so far is exported as ``model.pt`` and the command that resumes the run is printed.
    """
    from .inference.network import torch_threads

    with SigtermWatch() as watch, torch_threads(cfg.get("threads")) as threads:
        log.info("training with %d torch thread(s) (threads=%s)", threads, cfg.get("threads"))
        return _train(cfg, watch)


def _train(cfg: DictConfig, watch: SigtermWatch) -> dict[str, Any]:
    from lightning.pytorch.utilities.exceptions import SIGTERMException

    preflight(cfg)  # before the run folder exists
    if is_cascade(cfg.stage):
        return train_cascade(cfg, watch, _trainer)
    run_dir = Path(cfg.run_dir)
    needs = create_model(cfg.model.name, **_container(cfg.model.kwargs)).needs_stages
    stages = asked_stages(cfg.stage, needs, cfg.model.name)
    start_from: Path | None = Path(cfg.init_from) if cfg.init_from else None
    if stages[0] != 1 and start_from is None:
        # a single later stage in a run folder continues from the stage before it there
        before = needs[needs.index(stages[0]) - 1]
        start_from = run_dir / f"stage{before}" / "final.ckpt"
        if not start_from.exists():
            raise ValueError(f"stage {stages[0]} starts from stage {before}: give init_from=PATH of its checkpoint")
    if cfg.get("init_widen") and stages[0] != 1:
        raise ValueError(f"init_widen=true widens the N_D that stage 1 trains on; stage={cfg.stage} starts at stage {stages[0]}")
    run_dir.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True)

    datamodule = hydra.utils.instantiate(cfg.data)
    try:
        datamodule.setup("fit")
    except Exception:
        if not watch.received:
            raise
        # A stop sent to the whole process group (a scheduler, Ctrl-C) ends the cache's builder processes too, and the
        # build fails of it: that is the interruption, not an error of the data.
        print(
            "error: fit stopped by SIGTERM while the patch cache was being built (nothing trained yet; the meshes the "
            f"cache has finished are kept, and the build goes on from them)\nresume with: {resume_hint(run_dir)}",
            file=sys.stderr,
        )
        raise SystemExit(EXIT_INTERRUPTED) from None
    summary: dict[str, Any] = {"model": cfg.model.name, "kwargs": _container(cfg.model.kwargs), "stages": {}}
    earlier = json.loads((run_dir / "summary.json").read_text())["stages"] if (run_dir / "summary.json").exists() else {}
    previous = start_from
    # a later stage keeps the records of the stages before it: this folder's own (stage=2, then stage=3), or the
    # stage-1 checkpoint it starts from (stage=[2,3] init_from=...), so the run's training total stays whole
    for before in (s for s in needs if s < stages[0] and f"stage{s}" in earlier):
        summary["stages"][f"stage{before}"] = earlier[f"stage{before}"]
    if stages[0] != 1 and "stage1" not in summary["stages"] and cfg.init_from is not None:
        record = _stage1_from(Path(cfg.init_from))  # one read of the file: its stage and its CPU record
        if record is not None:
            summary["stages"]["stage1"] = record
    features: tuple | None = None
    key = stage1_key(cfg)
    cap = cfg.features.max_patches
    n_train, n_val = len(datamodule.train_dataset), len(datamodule.val_dataset)
    forward_patches = min(n_train, cap or n_train) + min(n_val, (cap and cap // 4) or n_val)
    for stage in stages:
        if watch.received:  # between stages, or while the data or the features were built
            _interrupted(cfg, run_dir, stage, stages, previous, summary)
        stage_dir = run_dir / f"stage{stage}"
        final = stage_dir / "final.ckpt"
        settings = cfg.stages[f"stage{stage}"]
        stored = Path(cfg.stage1_store) / f"{key}.ckpt"
        done = usable(final, f"stage {stage} final checkpoint {final}")
        if stage == 1 and not done and cfg.reuse_stage1 and usable(stored, f"stage-1 store entry {stored}"):
            copy_verified(stored, final)
            log.info("stage 1: reusing %s (same N_D, data and settings)", stored)
            summary["stages"]["stage1"] = _checkpoint_record(stored, "reused")
            done = True
        if stage == 1 and cfg.init_from is not None and f"stage{stage}" in summary["stages"]:
            summary["stages"]["stage1"].update(_start_cpu(Path(cfg.init_from)))
        if done:
            log.info("stage %d: done (%s), skipping", stage, final)
            # a resumed run keeps what the run that trained the stage recorded
            summary["stages"].setdefault(f"stage{stage}", earlier.get(f"stage{stage}") or _checkpoint_record(final))
            previous = final
            continue
        module = _module(cfg, stage)
        if previous is not None:
            load_net_weights(module.net, previous, widen=_widens(cfg, previous))
        start_record = _start_cpu(Path(cfg.init_from)) if stage == 1 and cfg.init_from is not None else None
        if start_record:  # saved with the stage's checkpoints: a continuation of it counts this too
            module.start_cpu_seconds = 60.0 * start_record.get("start_cpu_minutes", 0.0)
            module.start_runs = list(start_record.get("start_runs", []))
        if stage == 2 or (stage == 3 and 2 not in needs):
            module.net.init_candidates_from_base()
        start = time.perf_counter()
        if stage == 1:
            data: L.LightningDataModule = FreshNoiseData(datamodule) if datamodule.fresh.enabled else datamodule
        else:
            if features is None:
                batch = default_batch_size(next(module.net.parameters()).device)
                features = (
                    extract_features(module.net, patch_batches(datamodule.train_dataset, batch, cap, cfg.seed), "M_FE features (train)"),
                    extract_features(module.net, patch_batches(datamodule.val_dataset, batch, cap and cap // 4, cfg.seed), "M_FE features (val)"),
                )
            data = FeatureDataModule(*features, batch_size=int(settings.batch_size), seed=cfg.seed)
        later = [s for s in stages if s > stage]
        plan = {
            "stages": stages,
            "later_forward_patches": forward_patches if stage == 1 and later else 0,
            "later_epochs_ratio": sum(int(cfg.stages[f"stage{s}"].epochs) for s in later) / max(int(settings.epochs), 1) if stage > 1 else 0.0,
        }
        trainer = _trainer(cfg, run_dir, stage, int(settings.epochs), plan, reload_every_epoch=isinstance(data, FreshNoiseData))
        describe_tags(trainer)
        last = stage_dir / "last.ckpt"
        resume = usable(last, f"stage {stage} last checkpoint {last}", "restarting that stage from its beginning")
        if watch.received:  # during the feature extraction
            _interrupted(cfg, run_dir, stage, stages, previous, summary)
        try:
            fit_stage(trainer, module, data, last, resume)
        except BaseException as exc:
            if isinstance(data, FreshNoiseData):
                data.stop()  # its builders of the next epoch stop now, not at the interpreter's exit
            if isinstance(exc, SIGTERMException):
                _interrupted(cfg, run_dir, stage, stages, previous, summary)
            raise
        trainer.save_checkpoint(final, weights_only=False)
        seconds = time.perf_counter() - start
        val = trainer.callback_metrics.get("val/angle")
        summary["stages"][f"stage{stage}"] = {
            "seconds": seconds,
            "val_angle": None if val is None else float(val),
            "train_patches": len(data.train_set) if stage > 1 else len(datamodule.train_dataset),
            "cpu_minutes": module.cpu_seconds() / 60.0,  # every session of a resumed stage, feature extraction included
            "loss": module.loss_name,
        }
        if isinstance(data, FreshNoiseData):  # every chunk of the stage: a resumed one restores the earlier from its checkpoint
            summary["stages"]["stage1"]["fresh"] = data.record
            summary["stages"]["stage1"]["train_patches"] = sum(e["patches"] for e in data.record["epochs"].values())
        if start_record:
            summary["stages"]["stage1"].update(start_record)
        log.info("stage %d: %.1f s, val angle %s", stage, seconds, summary["stages"][f"stage{stage}"]["val_angle"])
        if stage == 1 and cfg.reuse_stage1:
            copy_verified(final, stored)
        previous = final

    if watch.received:  # after the last stage's fit returned: it is complete, export it as usual
        log.warning("SIGTERM received at the end of the run; exporting the finished run")
    net = create_model(cfg.model.name, **_container(cfg.model.kwargs))
    load_net_weights(net, previous)
    schedule = _schedule(cfg)
    exported = save_model(
        run_dir / "model.pt",
        net,
        cfg.model.name,
        _container(cfg.model.kwargs),
        schedule,
        meta={"data": _container(cfg.data), "stages": summary["stages"], "seed": cfg.seed},
    )
    summary["model_file"] = str(exported)
    summary["denoise"] = {
        **schedule,
        "source": "model.denoise of the config (the zoo's validated value for this architecture), not validated on this run",
    }
    atomic_write(run_dir / "summary.json", json.dumps(summary, indent=2, default=str))
    return summary


@hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name="fit")
def main(cfg: DictConfig) -> None:
    from ._cli import guard

    try:
        summary = guard(lambda: train(cfg))
    except SystemExit:
        remove_if_empty(Path(cfg.run_dir))
        raise
    print(json.dumps(summary["stages"], indent=2, default=str))
    d = summary["denoise"]
    if is_cascade(cfg.stage):
        print(
            f"exported model: {summary['model_file']} (both networks)\n"
            f"denoise schedule stored with it: {d['source']}; python -m hypermd.denoise --cascade / --no-cascade chooses per call"
        )
        return
    print(
        f"exported model: {summary['model_file']}\n"
        f"denoise schedule stored with it: {d['iterations']} network iterations x {d['vertex_iterations']} vertex updates, "
        f"then {d.get('refine_iterations', 0)} guided refinement steps (sigma_r {d.get('refine_sigma_r', '-')}) "
        f"(model.denoise of the config, conf/model/{cfg.model.name}.yaml says which zoo entry chose it; not validated on this run: "
        f"override with python -m hypermd.denoise --iterations N --refine-iterations K, or fit with model.denoise.iterations=N)"
    )


if __name__ == "__main__":
    from ._cli import hydra_entry

    hydra_entry(main)
