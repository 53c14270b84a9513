"""One model class for the whole zoo: N_D, optionally with coarse candidates and N_M offsets.

``gcn_denoiser`` and every Hyper-MD ablation are instances of :class:`HyperMD`
that differ in two switches and in N_M's inputs:

========================  ===============  ============  ============
variant                   uses_candidates  uses_offsets  needs_stages
========================  ===============  ============  ============
N_D alone (GCN, w/o N_M)  False            False         (1,)
N_D, M_NI retrained       False            False         (1, 2)
w/o fine-grained          True             False         (1, 2)
w/o coarse-grained        False            True          (1, 3)
Hyper-MD (and w/o alpha)  True             True          (1, 2, 3)
========================  ===============  ============  ============

"M_NI retrained" (``retrains_head``, the registry's ``gcn_denoiser_head_retrained``)
is not in the paper: a control for Table 3. It runs stage 2 with one candidate,
the stage-1 M_NI trained on for more epochs on the cached features, so that
what stages 2-3 add through the category candidates and N_M can be told apart
from what more training of the head alone adds.

Training stages (paper section 3.3), for the LightningModules:

1. ``model.denoiser(batch)`` (M_FE + M_NI) on all data.
2. ``model.init_candidates_from_base()``, then the candidates alone:
   ``model.head_forward(h, alpha, category)`` on cached ``h = model.extract(...)``
   (M_FE is frozen, so its features can be cached); all 12 train in one step.
3. N_M alone, on the same cached features (``init_candidates_from_base()`` first
   when there is no stage 2: the single base is the stage-1 M_NI).

``set_stage(s)`` freezes everything but that stage's modules and keeps the
frozen ones in eval mode (running BatchNorm statistics, no dropout) even when a
trainer calls ``model.train()``; ``stage_parameters(s)`` gives the optimizer's
parameters. ``model(batch)`` is the full prediction used in stages 2-3 and
denoising.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import Tensor, nn

from .denoiser import Denoiser
from .hypernet import ANGLES, CandidateBank, HyperNet
from .presets import ModelConfig


#: The module each training stage trains (paper section 3.3): 1 N_D, 2 the candidates, 3 N_M.
STAGE_MODULES = {1: "denoiser", 2: "candidates", 3: "hypernet"}


def trained_modules(stage: int) -> tuple[str, ...]:
    """State-dict prefixes of the modules trained by the end of ``stage`` (stages run in order)."""
    if stage not in STAGE_MODULES:
        raise ValueError(f"stage must be one of {sorted(STAGE_MODULES)}, got {stage}")
    return tuple(f"{STAGE_MODULES[s]}." for s in sorted(STAGE_MODULES) if s <= stage)


class HyperMD(nn.Module):
    """N_D with the customized M_NI of Hyper-MD; outputs in (0, 1) space.

    Parameters
    ----------
    config
        Widths.
    uses_candidates
        Coarse-grained base: one M_NI candidate per category, selected by ``category``.
    uses_offsets
        Fine-grained offsets predicted by N_M from ``alpha``; without candidates
        they are added to a single base (the stage-1 M_NI).
    angles
        N_M's inputs, a subset of ``("n", "g")``.
    retrains_head
        Without candidates and offsets: a single candidate, the stage-1 M_NI,
        trained on in stage 2 (the control described above).
    """

    def __init__(
        self,
        config: ModelConfig,
        uses_candidates: bool,
        uses_offsets: bool,
        angles: Sequence[str] = ANGLES,
        retrains_head: bool = False,
    ) -> None:
        super().__init__()
        self.config = config
        self.uses_candidates = uses_candidates
        self.uses_offsets = uses_offsets
        self.retrains_head = retrains_head
        self.denoiser = Denoiser(config)
        self.candidates: CandidateBank | None = None
        self.hypernet: HyperNet | None = None
        if retrains_head and (uses_candidates or uses_offsets):
            raise ValueError("retrains_head is the control without candidates and offsets")
        if uses_candidates or uses_offsets or retrains_head:
            self.candidates = CandidateBank(self.denoiser.head, config.n_categories if uses_candidates else 1)
        if uses_offsets:
            self.hypernet = HyperNet(
                self.candidates.shapes, angles, config.hyper_width, config.hyper_rank, config.negative_slope
            )
        self.needs_stages = (1,) + ((2,) if uses_candidates or retrains_head else ()) + ((3,) if uses_offsets else ())
        self._stage: int | None = None

    def extract(self, features: Tensor, neighbors: Tensor, mask: Tensor) -> Tensor:
        """M_FE, ``(B, N, C), (B, N, K), (B, N) -> (B, D)``; see :meth:`Denoiser.extract`."""
        return self.denoiser.extract(features, neighbors, mask)

    def head_forward(self, h: Tensor, alpha: Tensor | None = None, category: Tensor | None = None, offsets: bool = True) -> Tensor:
        """The (customized) M_NI on pooled features.

        Parameters
        ----------
        h : (B, D) float
            :meth:`extract` output.
        alpha : (B, 2) float
            alpha^n, alpha^g in degrees; needed when ``uses_offsets``.
        category : (B,) int64
            Table 1 category in 1..12; needed when ``uses_candidates``.
        offsets
            False: the candidates alone, without N_M's fine-grained offsets (what stage 2 left; diagnostics compare
            the two, ``benchmarks/alpha_sensitivity.py``); alpha is then not needed.

        Returns
        -------
        (B, 3) float, (0, 1) space.
        """
        if self.candidates is None:
            return self.denoiser.head(h)
        hypernet = self.hypernet if offsets else None
        if hypernet is not None and alpha is None:
            raise ValueError("this model's hyper-network needs alpha")
        if self.uses_candidates and category is None:
            raise ValueError("this model's candidates need category")
        if self.uses_candidates:
            index = category - 1
        else:
            index = torch.zeros(h.shape[0], dtype=torch.long, device=h.device)
        return self.candidates(h, index, hypernet, alpha)

    def forward(self, batch: Mapping[str, Tensor]) -> Tensor:
        """``(B, 3)`` prediction in (0, 1) space from a patch batch (alpha and category used when needed)."""
        h = self.extract(batch["features"], batch["neighbors"], batch["mask"])
        alpha = batch["alpha"] if self.uses_offsets else None
        category = batch["category"] if self.uses_candidates else None
        return self.head_forward(h, alpha, category)

    def init_candidates_from_base(self) -> None:
        """Copy the stage-1 M_NI (BatchNorm folded) into every candidate."""
        if self.candidates is None:
            raise ValueError("this model has no candidates (uses_candidates and uses_offsets are both False)")
        self.candidates.copy_from(self.denoiser.head)

    def candidate_head(self, category: int) -> nn.Sequential:
        """The candidate of a Table 1 category (1..12) as a standalone copy."""
        if not self.uses_candidates:
            raise ValueError("this model has no per-category candidates")
        if not 1 <= category <= self.candidates.n:
            raise ValueError(f"category must be in 1..{self.candidates.n}, got {category}")
        return self.candidates.export(category - 1)

    def _stage_module(self, stage: int) -> nn.Module:
        if stage not in self.needs_stages:
            raise ValueError(f"stage {stage} is not one of this model's stages {self.needs_stages}")
        return getattr(self, STAGE_MODULES[stage])

    def stage_parameters(self, stage: int) -> list[nn.Parameter]:
        """Parameters trained in ``stage`` (1: N_D, 2: the candidates, 3: N_M)."""
        return list(self._stage_module(stage).parameters())

    def set_stage(self, stage: int | None) -> None:
        """Train only ``stage``'s parameters; ``None`` makes everything trainable again.

        Frozen modules get ``requires_grad=False`` and stay in eval mode through
        later :meth:`train` calls.
        """
        active = None if stage is None else self._stage_module(stage)
        self._stage = stage
        for module in (self.denoiser, self.candidates, self.hypernet):
            if module is not None:
                module.requires_grad_(active is None or module is active)
        self.train(self.training)

    def train(self, mode: bool = True) -> HyperMD:
        super().train(mode)
        if self._stage is not None:
            active = self._stage_module(self._stage)
            for module in (self.denoiser, self.candidates, self.hypernet):
                if module is not None and module is not active:
                    module.eval()
        return self
