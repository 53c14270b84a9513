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
import shutil
import time
import warnings
from pathlib import Path
from typing import Any

import hydra
import lightning as L
from omegaconf import DictConfig, OmegaConf

from .inference import default_batch_size
from .export import load_net_weights, save_model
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
    return hydra.utils.instantiate(cfg.trainer, max_epochs=epochs, callbacks=callbacks, logger=logger, default_root_dir=str(run_dir))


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
        if stage == 1 and not final.exists() and cfg.reuse_stage1 and stored.exists():
            stage_dir.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(stored, final)
            log.info("stage 1: reusing %s (same N_D, data and settings)", stored)
            summary["stages"]["stage1"] = {"reused": str(stored)}
        if final.exists():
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
        trainer.fit(module, datamodule=data, ckpt_path=str(last) if last.exists() else None)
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
            stored.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(final, stored)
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
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


@hydra.main(version_base="1.3", config_path="../conf", config_name="fit")
def main(cfg: DictConfig) -> None:
    summary = train(cfg)
    print(json.dumps(summary["stages"], indent=2, default=str))
    print(f"exported model: {summary['model_file']}")


if __name__ == "__main__":
    main()
