"""The three training stages of Hyper-MD (paper section 3.3, Figure 4), one LightningModule each.

1. :class:`DenoiserStage` trains N_D (M_FE + M_NI) on all patches.
2. :class:`CandidateStage` fine-tunes the 12 candidate copies of M_NI, each on
   its own category's patches, with M_FE frozen: it trains on cached M_FE
   features (:mod:`hypermd.lit.features`) and all 12 candidates step together
   (a batch is grouped by category inside the net), so the stage costs a small
   fraction of stage 1 instead of the paper's 32 of 80 hours.
3. :class:`HyperNetStage` trains N_M with N_D and the candidates frozen, on the
   same cached features.

An optional fourth, :class:`CascadeStage` (``fit stage=cascade``,
:mod:`hypermd.cascade`), fine-tunes a copy of the whole trained net, every
parameter, on patches of the first network's output: GCN-Denoiser's
cascaded second network.

Stages 2 and 3 consume feature batches (``"h"``, ``"target"``, ``"alpha"``,
``"category"``); stages 1 and 4 consume patch batches of the data contract.
"""

from __future__ import annotations

from collections.abc import Mapping

from torch import Tensor

from .base import StageModule


class DenoiserStage(StageModule):
    """Stage 1: N_D on patches."""

    stage = 1

    def predict(self, batch: Mapping[str, Tensor]) -> Tensor:
        return self.net.denoiser(batch)


class CandidateStage(StageModule):
    """Stage 2: the 12 coarse-grained candidates on cached M_FE features, each on its own category."""

    stage = 2

    def predict(self, batch: Mapping[str, Tensor]) -> Tensor:
        return self.net.head_forward(batch["h"], batch["alpha"], batch["category"])


class HyperNetStage(StageModule):
    """Stage 3: N_M's fine-grained offsets on cached M_FE features, N_D and candidates frozen."""

    stage = 3

    def predict(self, batch: Mapping[str, Tensor]) -> Tensor:
        return self.net.head_forward(batch["h"], batch["alpha"], batch["category"])


class CascadeStage(StageModule):
    """Stage 4 (optional): the cascade's second network, the full net trained end to end on first-pass patches."""

    stage = 4  # hypermd.cascade.CASCADE_STAGE

    def net_stage(self) -> None:
        return None

    def predict(self, batch: Mapping[str, Tensor]) -> Tensor:
        return self.net(batch)


#: The stages every model runs in order (the cascade, optional, is run by ``stage=cascade`` alone).
STAGES: dict[int, type[StageModule]] = {1: DenoiserStage, 2: CandidateStage, 3: HyperNetStage}
