"""``python -m hypermd.fit``: train a registered model through its stages (Hydra app, ``conf/fit.yaml``).

Examples::

    python -m hypermd.fit model=hyper_md                      # stages 1 -> 2 -> 3 on synthetic meshes
    python -m hypermd.fit model=gcn_denoiser data=shared      # stage 1 only, on ../shared/meshes/train
    python -m hypermd.fit model=hyper_md stage=2 init_from=outputs/.../stage1/final.ckpt
    python -m hypermd.fit model=hyper_md run_dir=outputs/fit/hyper_md/2026-12-12_08-00-00   # resume
    python -m hypermd.fit -m model=hyper_md,hyper_md_no_coarse,hyper_md_no_fine,hyper_md_no_alpha_n,hyper_md_no_alpha_g

Run directory (``run_dir``)::

    stage<k>/final.ckpt, stage<k>/last.ckpt, stage<k>/best-*.ckpt   per stage
    tensorboard/stage<k>/                                           TensorBoard events
    model.pt                                                        exported model (hypermd.export)
    summary.json                                                    stages run, seconds, validation angles

Resuming: a stage with ``final.ckpt`` is done and skipped; a stage with only
``last.ckpt`` continues from it (Lightning restores weights, optimizer and
loop state).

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
import os
import time
import warnings
from pathlib import Path
from typing import Any

import hydra
import lightning as L
from omegaconf import DictConfig, OmegaConf

from ._resources import conf_dir
from .atomic import SealedCheckpointIO, atomic_write, check_torch_file, read_sealed, seal, seal_state
from .export import load_net_weights, save_model
from .inference import default_batch_size
from .lit import STAGES, FeatureDataModule, StageModule, extract_features, patch_batches
from .models import create_model

log = logging.getLogger("hypermd.fit")
# Stages 2 and 3 keep the frozen parts of the net in eval mode on purpose.
warnings.filterwarnings("ignore", message=r"Found \d+ module\(s\) in eval mode", category=UserWarning)


def _container(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) or OmegaConf.is_list(node) else node


def stage1_key(cfg: DictConfig) -> str:
    """Hash of everything that determines a stage-1 result."""
    trainer = {k: v for k, v in _container(cfg.trainer).items() if k not in ("enable_progress_bar",)}
    data = {k: v for k, v in _container(cfg.data).items() if k not in ("progress", "num_workers", "build_workers", "cache_dir")}
    blob = json.dumps(
        {"kwargs": _container(cfg.model.kwargs), "data": data, "stage1": _container(cfg.stages.stage1), "trainer": trainer, "seed": cfg.seed},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _trainer(cfg: DictConfig, run_dir: Path, stage: int, epochs: int) -> L.Trainer:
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
    return hydra.utils.instantiate(
        cfg.trainer,
        max_epochs=epochs,
        callbacks=callbacks,
        logger=logger,
        default_root_dir=str(run_dir),
        plugins=[SealedCheckpointIO()],  # every checkpoint sealed, atomic, verified on resume
    )


def _usable(path: Path, what: str, consequence: str = "training it again") -> bool:
    """Whether ``path`` exists and passes :func:`check_torch_file`; a file that fails is reported and moved aside."""
    if not path.exists():
        return False
    problem = check_torch_file(path, allow_unsealed=True)
    if problem is None:
        return True
    aside = path.with_name(path.name + ".corrupt")
    os.replace(path, aside)
    log.warning("%s: %s; moved aside to %s, %s", what, problem, aside.name, consequence)
    return False


def _copy_verified(source: Path, target: Path) -> None:
    """Copy a verified torch file atomically (sealing an unsealed one on the way); the copy is verified before the rename."""
    data = read_sealed(source, allow_unsealed=True)
    if seal_state(data) == "unsealed":
        data = seal(data)
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(target, data, verify=lambda tmp: read_sealed(tmp))


def _module(cfg: DictConfig, stage: int) -> StageModule:
    settings = cfg.stages[f"stage{stage}"]
    return STAGES[stage](
        model=cfg.model.name,
        model_kwargs=_container(cfg.model.kwargs),
        lr=float(settings.lr),
        weight_decay=float(settings.get("weight_decay", 0.0)),
        patch={"nodes": int(cfg.data.nodes), "ring": int(cfg.data.ring)},
    )


def train(cfg: DictConfig) -> dict[str, Any]:
    """Run the configured stages; returns the run summary (also written to ``run_dir/summary.json``)."""
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True)
    needs = create_model(cfg.model.name, **_container(cfg.model.kwargs)).needs_stages
    stages = [int(cfg.stage)] if cfg.stage is not None else list(needs)
    wrong = [s for s in stages if s not in needs]
    if wrong:
        raise ValueError(f"model {cfg.model.name!r} has stages {needs}; cannot run {wrong}")
    if cfg.init_from is not None:  # refused before any data is built
        problem = check_torch_file(Path(cfg.init_from), allow_unsealed=True)
        if problem is not None:
            raise ValueError(f"init_from={problem}")
    if stages[0] != 1 and cfg.init_from is None:
        before = needs[needs.index(stages[0]) - 1]
        if not (run_dir / f"stage{before}" / "final.ckpt").exists():
            raise ValueError(f"stage {stages[0]} starts from stage {before}: give init_from=PATH of its checkpoint")

    datamodule = hydra.utils.instantiate(cfg.data)
    datamodule.setup("fit")
    summary: dict[str, Any] = {"model": cfg.model.name, "kwargs": _container(cfg.model.kwargs), "stages": {}}
    earlier = json.loads((run_dir / "summary.json").read_text())["stages"] if (run_dir / "summary.json").exists() else {}
    previous: Path | None = Path(cfg.init_from) if cfg.init_from else None
    features: tuple | None = None
    key = stage1_key(cfg)
    for stage in stages:
        stage_dir = run_dir / f"stage{stage}"
        final = stage_dir / "final.ckpt"
        settings = cfg.stages[f"stage{stage}"]
        stored = Path(cfg.stage1_store) / f"{key}.ckpt"
        done = _usable(final, f"stage {stage} final checkpoint {final}")
        if stage == 1 and not done and cfg.reuse_stage1 and _usable(stored, f"stage-1 store entry {stored}"):
            _copy_verified(stored, final)
            log.info("stage 1: reusing %s (same N_D, data and settings)", stored)
            summary["stages"]["stage1"] = {"reused": str(stored)}
            done = True
        if done:
            log.info("stage %d: done (%s), skipping", stage, final)
            # a resumed run keeps what the run that trained the stage recorded
            summary["stages"].setdefault(f"stage{stage}", earlier.get(f"stage{stage}", {"skipped": str(final)}))
            previous = final
            continue
        module = _module(cfg, stage)
        if previous is not None:
            load_net_weights(module.net, previous)
        if stage == 2 or (stage == 3 and 2 not in needs):
            module.net.init_candidates_from_base()
        start = time.perf_counter()
        if stage == 1:
            data: L.LightningDataModule = datamodule
        else:
            if features is None:
                cap = cfg.features.max_patches
                batch = default_batch_size(next(module.net.parameters()).device)
                features = (
                    extract_features(module.net, patch_batches(datamodule.train_dataset, batch, cap, cfg.seed), "M_FE features (train)"),
                    extract_features(module.net, patch_batches(datamodule.val_dataset, batch, cap and cap // 4, cfg.seed), "M_FE features (val)"),
                )
            data = FeatureDataModule(*features, batch_size=int(settings.batch_size), seed=cfg.seed)
        trainer = _trainer(cfg, run_dir, stage, int(settings.epochs))
        last = stage_dir / "last.ckpt"
        resume = _usable(last, f"stage {stage} last checkpoint {last}", "restarting that stage from its beginning")
        trainer.fit(module, datamodule=data, ckpt_path=str(last) if resume else None)
        trainer.save_checkpoint(final)
        seconds = time.perf_counter() - start
        val = trainer.callback_metrics.get("val/angle")
        summary["stages"][f"stage{stage}"] = {
            "seconds": seconds,
            "val_angle": None if val is None else float(val),
            "train_patches": len(data.train_set) if stage > 1 else len(datamodule.train_dataset),
        }
        log.info("stage %d: %.1f s, val angle %s", stage, seconds, summary["stages"][f"stage{stage}"]["val_angle"])
        if stage == 1 and cfg.reuse_stage1:
            _copy_verified(final, stored)
        previous = final

    net = create_model(cfg.model.name, **_container(cfg.model.kwargs))
    load_net_weights(net, previous)
    exported = save_model(
        run_dir / "model.pt",
        net,
        cfg.model.name,
        _container(cfg.model.kwargs),
        # denoising must cut the same patches the net was trained on
        {**_container(cfg.model.denoise), "nodes": int(cfg.data.nodes), "ring": int(cfg.data.ring)},
        meta={"data": _container(cfg.data), "stages": summary["stages"], "seed": cfg.seed},
    )
    summary["model_file"] = str(exported)
    atomic_write(run_dir / "summary.json", json.dumps(summary, indent=2, default=str))
    return summary


@hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name="fit")
def main(cfg: DictConfig) -> None:
    from ._cli import guard

    summary = guard(lambda: train(cfg))
    print(json.dumps(summary["stages"], indent=2, default=str))
    print(f"exported model: {summary['model_file']}")


if __name__ == "__main__":
    from ._cli import hydra_entry

    hydra_entry(main)
