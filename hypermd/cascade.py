"""The cascade (GCN-Denoiser's optional second network): its training data and its ``fit`` stage.

GCN-Denoiser may run two cascaded networks, the second on the first's result
(``shared/REFERENCE.md``, "Denoising"). Here the second network has the first
one's architecture and starts from its weights; it is fine-tuned, every
parameter at once (M_FE, M_NI and, for Hyper-MD, the candidates and N_M), on
patches cut from the **first pass's output** on the training noisy meshes:

1. :class:`FirstPassSource` wraps the training source: each mesh's noisy
   copies (its paired noisy meshes, or the noise protocol the first network
   was trained with, same seeds) are replaced by the first network's output
   after ``iterations`` network iterations + vertex updates, the clean mesh
   kept, so the cache builder (:mod:`hypermd.data.cache`, the one patch
   extractor) pairs every first-pass facet with its clean normal, face for
   face. ``copies_per_mesh`` keeps a few copies of each mesh, spread over the
   protocol's levels and rotated by mesh, so the whole noise range is covered
   at a fraction of the first-pass cost.
2. :func:`train_cascade` is ``python -m hypermd.fit stage=cascade``: it
   trains :class:`~hypermd.lit.stages.CascadeStage` (``run_dir/stage4``) and
   exports ``run_dir/model.pt`` with both networks
   (:func:`hypermd.export.save_model` ``cascade=``) and the first model's
   schedule, ``cascade`` set to ``stages.cascade.use_by_default``.

The mesh split is the first network's (the source has the same meshes in the
same order), so the held-out meshes stay held out: their first-pass patches
are the stage's validation set, monitored only (the last epoch is exported,
as in every stage). Why fine-tuning rather than
training from scratch: the first pass removes most of the noise, so the second
network's task is the first's on milder inputs; starting from the first's
weights costs a few epochs instead of a full stage 1 on this project's CPU
budget.

Examples::

    python -m hypermd.fit experiment=zoo_wide_cpu stage=cascade init_from=hyper_md.wide_cpu_adaptive run_dir=runs/cascade/x
    python -m hypermd.fit model=gcn_denoiser stage=cascade run_dir=outputs/fit/gcn_denoiser/<time>   # on that run's model.pt
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf

from .data.sources import MeshSample

log = logging.getLogger("hypermd.fit")

#: The stage number of the cascade in ``fit`` (folders ``stage4/``, ``tensorboard/stage4``, checkpoints' ``hypermd_stage``).
CASCADE_STAGE = 4
#: Bump when what :class:`FirstPassSource` produces changes for the same inputs (part of its fingerprint).
FIRST_PASS_VERSION = 1


def is_cascade(stage: Any) -> bool:
    """Whether a ``stage=`` value of ``fit`` asks for the cascade (``cascade`` or 4)."""
    return str(stage) in ("cascade", str(CASCADE_STAGE))


def weights_digest(net: Any) -> str:
    """sha256 (hex, 16 digits) of a net's state dict: names, dtypes, shapes and values, in name order."""
    digest = hashlib.sha256()
    for name, tensor in sorted(net.state_dict().items()):
        value = tensor.detach().cpu().contiguous()
        digest.update(f"{name}:{value.dtype}:{tuple(value.shape)}".encode())
        digest.update(value.numpy().tobytes())
    return digest.hexdigest()[:16]


def spread_copies(n_copies: int, keep: int | None, offset: int) -> list[int]:
    """Which of a mesh's ``n_copies`` noisy copies to keep: ``keep`` of them evenly spaced, rotated by ``offset``.

    ``None`` (or ``keep >= n_copies``) keeps all. Rotating by the mesh index
    makes the meshes of a source cover every level of the protocol.
    """
    if keep is None or keep >= n_copies:
        return list(range(n_copies))
    if keep < 1:
        raise ValueError(f"copies_per_mesh must be None or >= 1, got {keep}")
    return sorted({(offset + j * n_copies // keep) % n_copies for j in range(keep)})


class FirstPassSource:
    """A mesh source whose noisy meshes are a first network's output on another source's noisy meshes.

    Parameters
    ----------
    source
        The training source of the first network (:mod:`hypermd.data.sources`).
    noise
        Its noise protocol (:class:`~hypermd.data.sources.NoiseProtocol`), for meshes without paired noisy copies.
    model
        The first network: a zoo name or an exported model file; its stored
        vertex updates and patch settings are used.
    iterations
        Network iterations of the first pass (GCN-Denoiser's cascade: 1).
    copies_per_mesh
        Noisy copies kept per mesh (:func:`spread_copies`); ``None`` keeps all.

    The net is loaded on first use and not pickled (the cache builder's
    worker processes load their own).
    """

    def __init__(self, source: Any, noise: Any, model: str, iterations: int = 1, copies_per_mesh: int | None = None) -> None:
        if iterations < 1:
            raise ValueError(f"the first pass needs iterations >= 1, got {iterations}")
        self.source, self.noise, self.model = source, noise, str(model)
        self.iterations, self.copies_per_mesh = int(iterations), copies_per_mesh
        self._runner: Any = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_runner": None}

    def runner(self) -> Any:
        """The first network as a :class:`~hypermd.inference.LearnedDenoiser`."""
        if self._runner is None:
            from . import zoo

            runner = zoo.resolve(self.model)
            if runner.kind != "model":
                raise ValueError(f"the cascade's first network must be a learned model, got {self.model!r}")
            self._runner = runner
        return self._runner

    def fingerprint(self) -> dict:
        runner = self.runner()
        return {
            "kind": "first_pass",
            "version": FIRST_PASS_VERSION,
            "source": self.source.fingerprint(),
            "noise": self.noise.describe(),
            "weights": weights_digest(runner.net),
            "patch": runner.patch.asdict(),
            "iterations": self.iterations,
            "vertex_iterations": int(runner.schedule.vertex_iterations),
            "copies_per_mesh": self.copies_per_mesh,
        }

    def __len__(self) -> int:
        return len(self.source)

    def describe(self, index: int) -> str:
        return self.source.describe(index)

    def load(self, index: int) -> MeshSample:
        """The clean mesh of ``index`` with the first pass's output on its kept noisy copies (in the source's frame)."""
        from .geometry import normalize_scale
        from .inference import Schedule

        sample = self.source.load(index)
        clean, normalization = normalize_scale(sample.vertices, source=self.source.describe(index))
        # the cache builder's own rule: paired noisy meshes, else the protocol on the normalized clean mesh
        if sample.noisy:
            noisy = [(label, normalization.apply(v)) for label, v in sample.noisy]
        else:
            noisy = self.noise.apply(sample.name, clean, sample.faces)
        runner = self.runner()
        schedule = Schedule.from_mapping(
            runner.defaults, iterations=self.iterations, refine_iterations=0, cascade=False, network_light_ratio=0.0
        )
        outputs = []
        for k in spread_copies(len(noisy), self.copies_per_mesh, index):
            label, work = noisy[k]
            for work, _, _ in runner.network_steps(work, sample.faces, schedule):
                pass
            outputs.append((label, normalization.invert(work)))
        return MeshSample(sample.name, sample.vertices, sample.faces, tuple(outputs))


def first_model(cfg: DictConfig) -> str:
    """The first network of a cascade run: ``init_from`` (a zoo name or model file), else ``run_dir/model.pt``."""
    if cfg.init_from is not None:
        return str(cfg.init_from)
    path = Path(cfg.run_dir) / "model.pt"
    if not path.is_file():
        raise ValueError(f"stage=cascade trains on a first network's output: give init_from=ZOO_NAME|MODEL.pt (no {path})")
    return str(path)


def cascade_datamodule(cfg: DictConfig, model: str) -> Any:
    """The run's data module (``cfg.data``) on the first pass of ``model`` over its source."""
    settings = cfg.stages.cascade
    data = OmegaConf.to_container(cfg.data, resolve=True)
    source = FirstPassSource(
        hydra.utils.instantiate(data.pop("source")),
        hydra.utils.instantiate(data["noise"]),
        model,
        iterations=int(settings.first_iterations),
        copies_per_mesh=settings.copies_per_mesh,
    )
    if settings.get("samples_per_epoch") is not None:
        data["samples_per_epoch"] = int(settings.samples_per_epoch)
    return hydra.utils.instantiate(data, source=source)


def _second_network(runner: Any, checkpoint: Path) -> Any:
    """The second network: the first's architecture with the cascade checkpoint's weights, in eval mode."""
    from .atomic import load_torch
    from .models import create_model

    net = create_model(runner.net.arch, **runner.net.model_kwargs)
    state = load_torch(checkpoint, allow_unsealed=True)["state_dict"]
    net.load_state_dict({k[len("net.") :]: v for k, v in state.items() if k.startswith("net.")})
    return net.eval()


def train_cascade(cfg: DictConfig, watch: Any, make_trainer: Callable[..., Any]) -> dict[str, Any]:
    """``fit stage=cascade``: train the second network of ``first_model(cfg)`` and export both; returns the run summary.

    ``make_trainer(cfg, run_dir, stage, epochs)`` is ``fit``'s Trainer
    factory. A finished ``stage4/final.ckpt`` is not trained again (the
    export is redone), a ``stage4/last.ckpt`` is resumed; a SIGTERM leaves
    ``model.pt`` as it was and prints the command that resumes the run.
    """
    import lightning as L
    from lightning.pytorch.utilities.exceptions import SIGTERMException

    from . import zoo
    from .atomic import atomic_write
    from .export import save_model
    from .inference import Schedule
    from .lit import CascadeStage
    from .lit.base import stage_loss
    from .run_folder import EXIT_INTERRUPTED, fit_stage, resume_hint, usable

    run_dir = Path(cfg.run_dir)
    model = first_model(cfg)
    runner = zoo.resolve(model)
    if runner.kind != "model":
        raise ValueError(f"init_from={model}: the cascade's first network must be a learned model")
    patch = {"nodes": int(cfg.data.nodes), "ring": int(cfg.data.ring)}
    if patch != runner.patch.asdict():
        raise ValueError(f"data.nodes/ring {patch} differ from the first network's patch settings {runner.patch.asdict()}")
    settings = cfg.stages.cascade
    run_dir.mkdir(parents=True, exist_ok=True)
    L.seed_everything(cfg.seed, workers=True)
    stage_dir = run_dir / f"stage{CASCADE_STAGE}"
    final, last = stage_dir / "final.ckpt", stage_dir / "last.ckpt"
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {"model": runner.net.arch, "stages": {}}
    if not usable(final, f"cascade final checkpoint {final}"):
        datamodule = cascade_datamodule(cfg, model)
        start, cpu = time.perf_counter(), time.process_time()
        datamodule.setup("fit")  # builds the first-pass patch cache (or finds it)
        # the cache's own record of what building it cost, also when this run found it built; caches
        # older than that record (and this process's time, which misses build workers) fall back
        cache_cpu = float(datamodule.arrays.meta.get("build_cpu_seconds", time.process_time() - cpu))
        log.info("cascade: %d training patches of the first pass of %s, held out: %s",
                 len(datamodule.train_dataset), model, datamodule.val_dataset.meshes)
        loss, loss_power = stage_loss(settings)
        module = CascadeStage(
            model=runner.net.arch,
            model_kwargs=runner.net.model_kwargs,
            lr=float(settings.lr),
            weight_decay=float(settings.get("weight_decay", 0.0)),
            patch=patch,
            denoise=runner.defaults,
            compiled=bool(cfg.get("compile", False)),
            loss=loss,
            loss_power=loss_power,
        )
        module.net.load_state_dict(runner.net.state_dict())  # the second network starts as the first
        trainer = make_trainer(cfg, run_dir, CASCADE_STAGE, int(settings.epochs))
        resume = usable(last, f"cascade last checkpoint {last}", "restarting the cascade stage from its beginning")
        try:
            fit_stage(trainer, module, datamodule, last, resume)
        except SIGTERMException:
            print(f"error: fit stopped by SIGTERM in the cascade stage; model.pt unchanged\nresume with: {resume_hint(run_dir)}", file=sys.stderr)
            raise SystemExit(EXIT_INTERRUPTED) from None
        trainer.save_checkpoint(final, weights_only=False)
        val = trainer.callback_metrics.get("val/angle")
        summary["stages"]["cascade"] = {
            "first": model,
            "seconds": time.perf_counter() - start,  # the first-pass cache included
            "val_angle": None if val is None else float(val),
            "train_patches": len(datamodule.train_dataset),
            "cpu_minutes": module.cpu_seconds() / 60.0,  # training only; the cache is built before the module exists
            "first_pass_cpu_minutes": cache_cpu / 60.0,  # building the first-pass cache (the cache's record of it)
            "settings": OmegaConf.to_container(settings, resolve=True),
            "loss": module.loss_name,
        }
    if watch.received:
        log.warning("SIGTERM received at the end of the cascade stage; exporting the finished run")
    second = _second_network(runner, final)
    denoise = dict(runner.defaults)
    denoise["cascade"] = bool(settings.use_by_default)
    if denoise["cascade"] and Schedule.from_mapping(denoise, cascade=False).iterations < 2:
        denoise["iterations"] = 2  # GCN-Denoiser's cascade: the first network once, then the second
    meta = {**runner.net.meta, "cascade": {"first": model, "stage": summary["stages"].get("cascade", {}), "data": OmegaConf.to_container(cfg.data, resolve=True)}}
    exported = save_model(run_dir / "model.pt", runner.net, runner.net.arch, runner.net.model_kwargs, denoise, meta=meta, cascade=second)
    summary["model_file"] = str(exported)
    summary["denoise"] = {**denoise, "source": f"the first network's schedule ({model}), cascade {denoise['cascade']}; not validated on this run"}
    atomic_write(summary_path, json.dumps(summary, indent=2, default=str))
    return summary
