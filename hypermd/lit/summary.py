"""The model summary of a training stage: what this stage trains and what it keeps frozen, and why.

Lightning's own summary counts every parameter whose ``requires_grad`` is off
as "Non-trainable" (stage 1 of Hyper-MD printed ``568 K Non-trainable
params``), which reads like a defect. They are the modules of the *other*
stages: stage 1 trains N_D while the 12 candidates (stage 2) and N_M (stage 3)
wait; stage 3 trains N_M on top of the frozen N_D and candidates.
:class:`StageSummary` replaces that table with one row per stage module,
saying which stage trains it.
"""

from __future__ import annotations

import logging
from typing import Any

from lightning.pytorch.callbacks import ModelSummary

from ..models.hyper_md import STAGE_MODULES

log = logging.getLogger("hypermd.fit")

#: What each stage module is, in the paper's words.
MODULE_NAMES = {"denoiser": "N_D, the denoising network", "hypernet": "N_M, the hypernetwork"}


def _count(n: int) -> str:
    return f"{n / 1e6:.2f} M" if n >= 1e6 else f"{n / 1e3:.1f} K" if n >= 1e3 else str(n)


def stage_rows(net: Any, stage: int, everything: bool = False) -> list[tuple[str, int, str]]:
    """``(module, parameters, role)`` per module of ``net`` that some stage trains, in stage order.

    ``everything``: the stage trains every module (the cascade, :class:`~hypermd.lit.stages.CascadeStage`).
    """
    rows = []
    for s, name in sorted(STAGE_MODULES.items()):
        module = getattr(net, name, None)
        if module is None:
            continue
        n = sum(p.numel() for p in module.parameters())
        if s == stage or everything:
            role = "trained in this stage"
        elif s < stage:
            role = f"frozen: trained in stage {s}"
        else:
            role = f"frozen: trained later, in stage {s}" if s in net.needs_stages else "frozen: not trained by this model"
        rows.append((name, n, role))
    return rows


def module_name(net: Any, name: str) -> str:
    """What stage module ``name`` of ``net`` is: :data:`MODULE_NAMES`, and the candidates as ``net`` has them.

    Models without per-category candidates but with offsets (w/o coarse-grained) or a
    retrained head (the Table 3 control) hold one copy of M_NI in the candidates' place.
    """
    if name != "candidates":
        return MODULE_NAMES.get(name, name)
    n = net.candidates.n  # stage_rows lists only the modules the net has
    return "one copy of M_NI, no per-category candidates" if n == 1 else f"the {n} per-category candidates of M_NI"


def describe_stage(net: Any, stage: int, everything: bool = False) -> str:
    """The summary text of ``stage`` (a few lines, one per module); ``everything`` as in :func:`stage_rows`."""
    rows = stage_rows(net, stage, everything)
    trained = sum(n for _, n, role in rows if role == "trained in this stage")
    lines = [f"stage {stage} trains {_count(trained)} of {_count(sum(n for _, n, _ in rows))} parameters:"]
    width = max(len(name) for name, _, _ in rows)
    for name, n, role in rows:
        lines.append(f"  {name:<{width}}  {_count(n):>8}  {role} ({module_name(net, name)})")
    return "\n".join(lines)


class StageSummary(ModelSummary):
    """:class:`~lightning.pytorch.callbacks.ModelSummary` for a :class:`~hypermd.lit.base.StageModule`.

    Logs :func:`describe_stage` instead of Lightning's table; other modules
    (not a stage module) get Lightning's summary.
    """

    def on_fit_start(self, trainer: Any, pl_module: Any) -> None:
        net, stage = getattr(pl_module, "net", None), getattr(pl_module, "stage", None)
        if net is None or stage is None:
            return super().on_fit_start(trainer, pl_module)
        if trainer.is_global_zero:
            log.info("%s", describe_stage(net, stage, pl_module.net_stage() is None))
