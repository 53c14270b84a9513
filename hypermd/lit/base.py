"""The LightningModule every training stage shares: net from the registry, loss, metrics, optimizer.

Each stage module receives plain data — a registry name and its kwargs — builds
its net in ``__init__`` and calls ``save_hyperparameters()``, so
``Stage.load_from_checkpoint(path)`` rebuilds it without the caller
constructing networks.

Loss (section 3.1): MSE between the net's output and the ground-truth normal
mapped from (-1, 1) to (0, 1) (``loss="mse"``, the paper's). ``loss="distance"``
(our option, not the paper's) is the mean per-patch Euclidean distance between
the two instead, smoothed at zero (``sqrt(d^2 + eps^2) - eps``, eps = 1e-3): for
unit vectors the distance in (0, 1) space is ``sin(theta / 2)``, about half the
angle, so its mean follows the metric the method is judged by (E_a, the mean
angle), where the mean of squares weighs each patch by its angle again and lets
the few crease and outlier patches with large errors dominate the gradient.
``loss_power=p`` (1 to 2, default 1) raises the smoothed distance to the power p
(``(d^2 + eps^2)^(p/2) - eps^p``): between the two, p = 2 being MSE up to a
factor 3. ``docs/loss.md`` has the A/B that measured them.
Both keep the output's hard range constraint the paper prefers MSE for. Logged: ``{train,val}/loss``, ``{train,val}/angle``
(mean angular error of the decoded prediction in degrees) and
``val/angle/catNN`` per Table 1 category, the learning rate (LR monitor
callback), ``train/patches_per_s`` and ``train/cpu_minutes`` (CPU time of the
stage so far, all sessions of a resumed run: the x axis of the learning curves,
``benchmarks/learning_curve.py``).
"""

from __future__ import annotations

import functools
import logging
import re
import time
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import lightning as L
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..metrics import NormalAngleError
from ..models import create_model, decode_normal
from ..models.compile import compile_training

log = logging.getLogger(__name__)
#: The start of what Lightning says when it resumes inside an epoch with a loader it cannot position.
_LIGHTNING_RESTART_WARNING = "You're resuming from a checkpoint that ended before the epoch ended"


#: Smoothing of the distance loss at zero, in (0, 1)-space units (about 0.1 degrees).
DISTANCE_EPS = 1e-3


def distance_loss(out: Tensor, target: Tensor, power: float = 1.0) -> Tensor:
    """Mean over the batch of ``(|out - target|^2 + eps^2)^(p/2) - eps^p``: the per-row Euclidean distance, smooth at 0,
    to the power p (1: the distance itself)."""
    squared = (out - target).square().sum(dim=-1)
    return ((squared + DISTANCE_EPS**2) ** (0.5 * power) - DISTANCE_EPS**power).mean()


#: The training losses (``stages.stageK.loss``).
LOSSES = ("distance", "mse")


def stage_loss(settings: Mapping[str, Any]) -> tuple[str, float]:
    """``(loss, power)`` of a stage's settings or a checkpoint's hyperparameters; absent keys: the paper's MSE."""
    return str(settings.get("loss", "mse")), float(settings.get("loss_power", 1.0))


def loss_record(loss: Any, power: Any) -> str:
    """How a stage's loss is recorded in ``summary.json`` and the zoo: ``mse``, ``distance`` or ``distance^p``."""
    if str(loss) == "mse":
        return "mse"
    return "distance" if float(power) == 1.0 else f"distance^{float(power):g}"


def checkpoint_loss(checkpoint: Mapping[str, Any]) -> str:
    """The :func:`loss_record` of a stage checkpoint (one from before the option: the paper's MSE)."""
    return loss_record(*stage_loss(checkpoint.get("hyper_parameters") or {}))


def check_loss(loss: str, power: float) -> None:
    """Refuse an unknown loss or a power outside [1, 2] in one line."""
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {sorted(LOSSES)}, got {loss!r}")
    if not 1.0 <= float(power) <= 2.0:
        raise ValueError(f"loss_power must lie in [1, 2] (1: the distance, 2: MSE up to a factor), got {power}")


def loss_function(loss: str, power: float = 1.0) -> Callable[[Tensor, Tensor], Tensor]:
    """The training loss ``(out, target) -> scalar`` of a name and power (checked)."""
    check_loss(loss, power)
    return F.mse_loss if loss == "mse" else functools.partial(distance_loss, power=float(power))


class StageModule(L.LightningModule):
    """Shared training logic; subclasses set :attr:`stage` and define :meth:`predict`.

    Parameters
    ----------
    model
        Registry name (``hypermd.models.list_models()``).
    model_kwargs
        Keyword arguments of the registry factory (preset and width overrides).
    lr, weight_decay, betas
        Adam settings; the learning rate follows a cosine schedule to 1 % over the run.
    patch
        Patch settings of the training data (``{"nodes": N, "ring": r}``), kept in
        the checkpoint's hyperparameters so that denoising from a ``.ckpt`` cuts
        the patches the net was trained on.
    denoise
        The denoising schedule ``fit`` exports with the model (``model.denoise``),
        kept too so that a ``.ckpt`` denoises like the ``model.pt`` of its run.
    compiled
        Train the EdgeConv layers through ``torch.compile``
        (:func:`hypermd.models.compile.compile_training`; eager with a warning if
        compiling fails). Only stage 1 trains EdgeConvs; validation and the
        exported net stay eager.
    loss
        ``"mse"`` (the paper's) or ``"distance"`` (see the module docstring).
    loss_power
        The distance loss's power p.
    """

    def __init__(
        self,
        model: str,
        model_kwargs: Mapping[str, Any] | None = None,
        lr: float = 1e-3,
        weight_decay: float = 0.0,
        betas: tuple[float, float] = (0.9, 0.999),
        patch: Mapping[str, int] | None = None,
        denoise: Mapping[str, Any] | None = None,
        compiled: bool = False,
        loss: str = "mse",
        loss_power: float = 1.0,
    ) -> None:
        super().__init__()
        self._loss = loss_function(loss, loss_power)
        #: The loss as summary.json and the zoo record it (:func:`loss_record`).
        self.loss_name = loss_record(loss, loss_power)
        self.save_hyperparameters()
        self.net = create_model(model, **dict(model_kwargs or {}))
        if self.net_stage() is not None and self.stage not in self.net.needs_stages:
            raise ValueError(f"model {model!r} has no training stage {self.stage}; its stages are {self.net.needs_stages}")
        self.net.set_stage(self.net_stage())
        compile_training(self.net, compiled)
        self.train_angle = NormalAngleError()
        self.val_angle = NormalAngleError()
        self._epoch_start = 0.0
        self._epoch_samples = 0
        self._epoch_batches = 0  # training batches of the current epoch done (Lightning's batch_idx + 1)
        self._resumed_rng: Tensor | None = None  # the torch RNG state of a loaded checkpoint, set at on_train_start
        # CPU seconds of earlier sessions of this run (restored from the checkpoint) and where this one started.
        self._cpu_before = 0.0
        self._cpu_start = time.process_time()
        #: CPU seconds of the training this stage continued (a continued stage 1's start, with its own start's), saved
        #: with every checkpoint so that a chain of continuations keeps its whole cost (set by fit).
        self.start_cpu_seconds = 0.0
        #: The runs behind that start, oldest first, each ``{"run": checkpoint path, "cpu_minutes": its own}``: saved
        #: with every checkpoint, so a zoo entry itemises the whole chain of continuations (set by fit).
        self.start_runs: list[dict[str, Any]] = []

    #: The training stage (paper section 3.3) this module runs; set by subclasses.
    stage: int = 0

    def predict(self, batch: Mapping[str, Tensor]) -> Tensor:
        """(B, 3) outputs in (0, 1) space for a batch."""
        raise NotImplementedError

    def net_stage(self) -> int | None:
        """The net's stage (:meth:`~hypermd.models.HyperMD.set_stage`) whose modules this module trains; None: all of them."""
        return self.stage

    def trainable_parameters(self) -> list[nn.Parameter]:
        """The parameters this stage optimizes; the net keeps every other module frozen in eval mode."""
        stage = self.net_stage()
        return list(self.net.parameters()) if stage is None else self.net.stage_parameters(stage)

    def on_fit_start(self) -> None:
        self.net.set_stage(self.net_stage())

    def cpu_seconds(self) -> float:
        """CPU seconds this stage has used so far, over every session of a resumed run (all threads of the process)."""
        return self._cpu_before + time.process_time() - self._cpu_start

    def add_cpu_seconds(self, seconds: float) -> None:
        """Count CPU time spent for this stage in other processes (fresh noise's patch builders) in :meth:`cpu_seconds`."""
        self._cpu_before += float(seconds)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        # Later stages read which of the net's modules this checkpoint has trained.
        checkpoint["hypermd_stage"] = self.stage
        checkpoint["hypermd_cpu_seconds"] = self.cpu_seconds()
        checkpoint["hypermd_start_cpu_seconds"] = self.start_cpu_seconds
        checkpoint["hypermd_start_runs"] = [dict(run) for run in self.start_runs]
        if self._trainer is not None:
            # Where the training stands (the epoch and how many of its batches are done) and the torch RNG
            # (dropout) for the next batch: a resumed stage continues with the very batches and draws the
            # uninterrupted run would use (on_load_checkpoint, on_train_start).
            checkpoint["hypermd_position"] = {
                "epoch": int(self.current_epoch),
                "batches": int(self._epoch_batches),
                "torch_rng": torch.get_rng_state(),
            }

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self._cpu_before = float(checkpoint.get("hypermd_cpu_seconds", 0.0))
        self._cpu_start = time.process_time()
        self.start_cpu_seconds = float(checkpoint.get("hypermd_start_cpu_seconds", self.start_cpu_seconds))
        self.start_runs = [dict(run) for run in checkpoint.get("hypermd_start_runs", self.start_runs)]
        position = checkpoint.get("hypermd_position")  # absent in checkpoints of hypermd before it
        if position is None or self._trainer is None or self.trainer.world_size > 1:
            # One process only. Under DDP Lightning wraps the batch sampler in a distributed one that expects
            # whole epochs, the count is one rank's batches, and the RNG saved is rank 0's: such a run resumes
            # as Lightning resumes it (the epoch from its start, with its warning).
            return
        self._epoch_batches = int(position["batches"])
        self._resumed_rng = position["torch_rng"]
        data = self.trainer.datamodule
        if self._epoch_batches and hasattr(data, "resume_at"):
            # Lightning restores the module before it makes (or, for a module asked to count the steps, uses)
            # the training loader, so the loader starts at the first batch not trained on
            data.resume_at(int(position["epoch"]), self._epoch_batches)
            # Lightning warns that a loader it cannot position starts the epoch again; this one does not. fit
            # and the cascade call trainer.fit inside warnings.catch_warnings(), which scopes this to the call.
            warnings.filterwarnings("ignore", message=re.escape(_LIGHTNING_RESTART_WARNING))
            log.info("resuming epoch %d at its batch %d: the batches before it are not drawn again",
                     int(position["epoch"]) + 1, self._epoch_batches + 1)

    def on_train_start(self) -> None:
        if self._resumed_rng is not None:
            torch.set_rng_state(self._resumed_rng)
            self._resumed_rng = None

    def on_train_epoch_start(self) -> None:
        self._epoch_start = time.perf_counter()
        self._epoch_samples = 0
        self._epoch_batches = 0

    def _step(self, batch: Mapping[str, Tensor], stage: str) -> Tensor:
        out = self.predict(batch)
        loss = self._loss(out, (batch["target"] + 1.0) / 2.0)
        metric = self.train_angle if stage == "train" else self.val_angle
        metric.update(decode_normal(out.detach()), batch["target"], batch["category"])
        self.log(f"{stage}/loss", loss, prog_bar=True, on_step=stage == "train", on_epoch=True, batch_size=len(out))
        return loss

    def training_step(self, batch: Mapping[str, Tensor], batch_idx: int) -> Tensor:
        self._epoch_samples += len(batch["target"])
        self._epoch_batches = batch_idx + 1  # Lightning numbers a resumed epoch's batches on from the checkpoint's
        return self._step(batch, "train")

    def validation_step(self, batch: Mapping[str, Tensor], batch_idx: int) -> None:
        self._step(batch, "val")

    def on_train_epoch_end(self) -> None:
        elapsed = max(time.perf_counter() - self._epoch_start, 1e-9)
        self.log("train/patches_per_s", self._epoch_samples / elapsed)
        self.log("train/angle", self.train_angle.compute()["angle"])
        self.train_angle.reset()

    def on_validation_epoch_end(self) -> None:
        values = self.val_angle.compute()
        self.log("val/angle", values.pop("angle"), prog_bar=True)
        self.log("train/cpu_minutes", self.cpu_seconds() / 60.0)
        self.log_dict({f"val/{k}": v for k, v in values.items()})
        self.val_angle.reset()

    def configure_optimizers(self):
        optimizer = torch.optim.Adam(
            self.trainable_parameters(), lr=self.hparams.lr, betas=tuple(self.hparams.betas), weight_decay=self.hparams.weight_decay
        )
        steps = max(int(self.trainer.estimated_stepping_batches), 1)
        schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=steps, eta_min=0.01 * self.hparams.lr)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}
