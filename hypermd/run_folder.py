"""A fit run's folder: verified artefacts, interruption, resumption, and what its logs mean.

* :func:`usable` / :func:`copy_verified`: a checkpoint or stage-1 store entry is
  trusted only after :func:`hypermd.atomic.check_torch_file`; a bad one is
  reported and moved aside as ``<name>.corrupt`` (the stage is then trained
  again), and copies are sealed, verified and renamed into place atomically.
* :class:`SigtermWatch`, :data:`EXIT_INTERRUPTED`, :func:`resume_hint`: a run
  stopped by SIGTERM exits 143 and prints the command that resumes it.
* :func:`remove_if_empty`: a run that failed before training leaves no folder.
* :func:`fit_stage`: a stage's ``trainer.fit``, resumed from its ``last.ckpt`` at the very batch it
  stopped after (the epoch's batches before it are not drawn again, the torch RNG is restored).
* Hydra's run-folder resolvers (``hypermd_run_dir``, ``hypermd_hydra_subdir``:
  ``run_dir=`` resumes into that folder and keeps its original ``.hydra``), and
  :data:`TAG_DESCRIPTIONS`, the TensorBoard tags' meaning (the run's ``about/tags`` text).
"""

from __future__ import annotations

import logging
import os
import shutil
import warnings
from pathlib import Path
from typing import Any

import lightning as L
from omegaconf import OmegaConf

from .atomic import atomic_write, check_torch_file, read_sealed, seal, seal_state

log = logging.getLogger("hypermd.fit")

#: Exit code of a fit stopped by SIGTERM (128 + 15, the shell's convention for a process ended by that signal).
EXIT_INTERRUPTED = 143


#: What the TensorBoard tags of a stage mean (written as the run's "about/tags" text).
TAG_DESCRIPTIONS = {
    "val/angle": "mean E_a of the validation patches, degrees: angle between predicted and ground-truth facet normal",
    "val/angle/catNN": "the same for the validation patches of Table 1 category NN (1..12)",
    "val/loss": "the training loss (stages.stageK.loss) of the validation patches' predicted normals (mapped to [0, 1])",
    "train/loss": "the stage's loss (stages.stageK.loss: mean squared error, the paper's, or the per-patch distance) of the training batch (per step) and of the epoch (train/loss_epoch)",
    "train/angle": "mean E_a of the epoch's training patches, degrees",
    "train/patches_per_s": "training throughput of the epoch, patches per second",
    "lr-Adam": "learning rate (cosine schedule over the stage), per step",
    "train/cpu_minutes": "CPU time of the stage so far, all sessions of a resumed run (learning curves)",
}


def _run_dir_choice(overrides: Any, default: str) -> str:
    """``hydra.run.dir``: the ``run_dir=`` override where one is given (a resumed run logs into it), else ``default``."""
    for item in overrides or ():
        if str(item).startswith("run_dir="):
            return str(item).split("=", 1)[1]
    return default


def _hydra_subdir_choice(overrides: Any, stamp: str) -> str:
    """``hydra.output_subdir``: ``.hydra``; a resumed run's own record goes below it, keeping the original config."""
    given = _run_dir_choice(overrides, "")
    resumed = bool(given) and (Path(given) / ".hydra" / "config.yaml").is_file()
    return f".hydra/resumed-{stamp}" if resumed else ".hydra"


for _resolver, _function in (("hypermd_run_dir", _run_dir_choice), ("hypermd_hydra_subdir", _hydra_subdir_choice)):
    if not OmegaConf.has_resolver(_resolver):
        OmegaConf.register_new_resolver(_resolver, _function)


def usable(path: Path, what: str, consequence: str = "training it again") -> bool:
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


def fit_stage(trainer: L.Trainer, module: L.LightningModule, data: L.LightningDataModule, last: Path, resume: bool) -> None:
    """``trainer.fit`` of one stage, from ``last`` when ``resume``.

    A stage module (:class:`hypermd.lit.StageModule`) resumed inside an epoch positions the data module's
    training loader at the checkpoint's batch and drops Lightning's warning that it cannot; the warning
    filters are restored when the fit returns, so the drop stays inside this call.
    """
    with warnings.catch_warnings():
        trainer.fit(module, datamodule=data, ckpt_path=str(last) if resume else None)


def copy_verified(source: Path, target: Path) -> None:
    """Copy a verified torch file atomically (sealing an unsealed one on the way); the copy is verified before the rename."""
    data = read_sealed(source, allow_unsealed=True)
    if seal_state(data) == "unsealed":
        data = seal(data)
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(target, data, verify=lambda tmp: read_sealed(tmp))


def resume_hint(run_dir: Path) -> str:
    """The command that resumes this run: the overrides it was started with, ``run_dir`` set to it."""
    overrides: list[str] = []
    try:
        from hydra.core.hydra_config import HydraConfig

        overrides = [o for o in HydraConfig.get().overrides.task if not o.startswith("run_dir=")]
    except ValueError:  # not under hydra.main (a test or a notebook)
        pass
    return " ".join(["python -m hypermd.fit", *overrides, f"run_dir={run_dir}"])


def read_torch_stage(path: Path) -> int:
    """The stage (1, 2, 3) a checkpoint of ``fit`` was written by."""
    from .atomic import load_torch

    return int(load_torch(path, allow_unsealed=True).get("hypermd_stage", 3))


def describe_tags(trainer: L.Trainer) -> None:
    experiment = getattr(trainer.logger, "experiment", None)
    if experiment is not None and hasattr(experiment, "add_text"):
        table = "\n".join(["| tag | meaning |", "|---|---|", *(f"| `{k}` | {v} |" for k, v in TAG_DESCRIPTIONS.items())])
        experiment.add_text("about/tags", table, 0)


class SigtermWatch:
    """Notes a SIGTERM that arrives outside ``trainer.fit`` (data building, feature extraction, between stages).

    Inside ``trainer.fit`` Lightning's own handler runs too (it calls the one it found) and stops the loop
    with ``SIGTERMException``; outside, this flag is checked after each step of the run.
    """

    def __init__(self) -> None:
        self.received = False
        self._previous: Any = None

    def __enter__(self) -> SigtermWatch:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, self._note)
        return self

    def _note(self, signum: int, frame: Any) -> None:
        self.received = True

    def __exit__(self, *exc: Any) -> None:
        import signal

        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)


def remove_if_empty(run_dir: Path) -> None:
    """Remove a run folder that holds nothing but Hydra's record and the log (a run that failed before training)."""
    if not run_dir.is_dir():
        return
    kept = [p for p in run_dir.iterdir() if p.name != ".hydra" and not (p.suffix == ".log" and p.is_file())]
    if kept:
        return
    shutil.rmtree(run_dir, ignore_errors=True)
    here = Path.cwd().resolve()
    for parent in run_dir.resolve().parents:  # outputs/fit/<model>/ of a first attempt, up to the working folder
        if parent == here or here not in parent.parents or any(parent.iterdir()):
            break
        parent.rmdir()
