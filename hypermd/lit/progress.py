"""A progress bar that shows the whole ``fit`` run: stage k of n, epoch e of E, and an ETA of the run.

Lightning's own bar shows the current epoch only (``Epoch 2: 2%| 20/1248``).
:class:`RunProgressBar` names the stage and the epoch out of the stage's
epochs, and its postfix carries ``stage ETA`` (batches left in this stage at
the pace measured so far, validation included in that pace) and ``run ETA``
(plus the later stages: the feature extraction of stages 2-3 at a third of the
measured time per training patch, a forward pass without backward, and the
head stages, whose epochs over cached features are small next to stage 1; once
in stage 2 the remaining head stage is estimated from stage 2's own pace).
"""

from __future__ import annotations

import time
from typing import Any

from lightning.pytorch.callbacks import TQDMProgressBar

#: Share of a training step's time that a forward pass (feature extraction) takes.
FORWARD_SHARE = 1.0 / 3.0


def _clock(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _batch_size(loader: Any) -> int:
    """Patches per training batch: a loader built on a batch sampler has ``batch_size=None``."""
    for source in (loader, getattr(loader, "batch_sampler", None)):
        size = getattr(source, "batch_size", None)
        if size:
            return int(size)
    return 1


class RunProgressBar(TQDMProgressBar):
    """:class:`~lightning.pytorch.callbacks.TQDMProgressBar` over a multi-stage run (``fit`` calls :meth:`set_run`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.stage, self.position, self.stages = 1, 1, 1
        self.later_forward_patches = 0
        self.later_epochs_ratio = 0.0
        self._started: float | None = None

    def set_run(self, stage: int, position: int, stages: int, later_forward_patches: int = 0, later_epochs_ratio: float = 0.0) -> None:
        """Stage ``stage`` is number ``position`` of ``stages``; what remains after it, for the run ETA.

        ``later_forward_patches``: patches the later stages pass through the feature extractor once;
        ``later_epochs_ratio``: epochs of the later head stages over this stage's epochs (head stages only).
        """
        self.stage, self.position, self.stages = stage, position, stages
        self.later_forward_patches, self.later_epochs_ratio = later_forward_patches, later_epochs_ratio

    def describe(self, trainer: Any) -> str:
        return f"stage {self.stage} ({self.position} of {self.stages}), epoch {trainer.current_epoch + 1} of {trainer.max_epochs}"

    def on_train_start(self, trainer: Any, pl_module: Any) -> None:
        super().on_train_start(trainer, pl_module)
        self._started = time.perf_counter()
        self._done_at_start = trainer.global_step
        if getattr(trainer.fit_loop, "restarted_mid_epoch", False):
            # Lightning skips on_train_epoch_start when it resumes inside an epoch (a run killed and
            # resumed from last.ckpt): without this the bar reads "Training: 60/?" until the next epoch.
            self.on_train_epoch_start(trainer, pl_module)

    def on_train_epoch_start(self, trainer: Any, *_: Any) -> None:
        super().on_train_epoch_start(trainer)
        self.train_progress_bar.set_description(self.describe(trainer))

    def estimates(self, trainer: Any) -> tuple[float, float] | None:
        """(seconds left in this stage, seconds left in the run), or None before the first batch."""
        done = trainer.global_step - getattr(self, "_done_at_start", 0)
        if self._started is None or done <= 0:
            return None
        per_batch = (time.perf_counter() - self._started) / done
        total = trainer.num_training_batches * trainer.max_epochs if trainer.max_epochs and trainer.max_epochs > 0 else float("nan")
        left_batches = max(total - trainer.global_step, 0)
        stage_left = left_batches * per_batch
        batch_size = _batch_size(trainer.train_dataloader)
        later = self.later_forward_patches * per_batch / batch_size * FORWARD_SHARE
        later += self.later_epochs_ratio * total * per_batch
        return stage_left, stage_left + later

    def get_metrics(self, trainer: Any, pl_module: Any) -> dict[str, Any]:
        metrics = super().get_metrics(trainer, pl_module)
        eta = self.estimates(trainer)
        if eta is not None and eta[0] == eta[0]:  # not NaN
            metrics["stage ETA"] = _clock(eta[0])
            if self.position < self.stages:
                metrics["run ETA"] = "~" + _clock(eta[1])
        return metrics
