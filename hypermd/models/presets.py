"""Layer widths of the networks: one frozen config, four named presets.

``paper`` reproduces GCN-Denoiser's widths (the project's reference notes on GCN-Denoiser's code, ``shared/REFERENCE.md``), which
the Hyper-MD paper builds on; the paper does not publish its hyper-network
widths, so ours (trunk 64, rank 16) are a choice.

``cpu`` keeps the architecture and shrinks the widths for this project's
2-core budget. Measured with ``benchmarks/bench_models.py --threads 1``
(N = 64, one core; 2 threads are slower on the shared machine): N_D has 51k
parameters and runs about 4k patches/s in inference and 740 patches/s in a
stage-1 training step, against 300 and 64 for ``paper``. Narrower layers buy
little more (all widths 16: 1.4x) because the kNN selection, whose cost does
not depend on the widths, and the per-edge gathers dominate. Dropout is 0.1
rather than 0.5: the nets are 50x smaller and get far fewer training steps.

``mid`` (about 3x ``cpu``'s FLOP per patch) is the zoo's width since the
learning curves of ``docs/learning_curve.md``; on fresh noise it plateaus near
validation 7.15 after about 640 CPU-minutes, so it is bound by capacity, not by
data or epochs. ``large`` is the next step towards ``paper``: ``paper``'s layer
shapes for the static EdgeConvs and M_NI, half its dynamic widths and a quarter
of its fusion width, 3.5x ``mid``'s N_D parameters (702k against 201k). Per
CPU-second, side by side (``benchmarks/bench_models.py --presets mid large
--nodes 32 --threads 1``, ``runs/bench/bench_models_2026-12-22_mid_vs_large.txt``):
1.9x ``mid``'s stage-1 training cost per patch, 2.0x its inference cost, and
2.9-3.1x in stages 2-3, whose 12 candidate heads and N_M grow with M_NI (Hyper-MD
12.6M parameters against 3.3M); ``paper`` costs about 4x ``mid`` in stage 1. A ``large`` stage 1 starts from a trained ``mid`` one
with ``init_widen=true`` (:mod:`.widen`), keeping the dropout of ``mid``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from ..geometry.agent import N_CATEGORIES

NODE_FEATURES = 16
"""C of the patch contract (``hypermd.data.patches.NODE_FEATURES``); models stay importable without the data package."""


@dataclass(frozen=True)
class ModelConfig:
    """Widths of N_D (M_FE and M_NI) and of the hyper-network N_M.

    Attributes
    ----------
    in_channels
        Node features C.
    static_widths, dynamic_widths
        Output widths of the static (patch graph) and dynamic (kNN) EdgeConv layers.
    knn
        K of the dynamic layers, the node itself included.
    fusion_width
        Width F of the linear fusion of the concatenated EdgeConv outputs;
        max and mean pooling make the M_FE output 2 F wide.
    head_widths
        Hidden widths of M_NI; with the final 3-vector layer it has
        ``len(head_widths) + 1`` fully connected layers (the paper: 4).
    head_dropout
        Dropout after each hidden layer of M_NI.
    negative_slope
        Of every LeakyReLU.
    hyper_width
        Width of the two trunk layers of N_M.
    hyper_rank
        Width r of each N_M branch's features: a layer's weight offset is
        ``sum_k h_k U_k`` over r learned matrices plus a constant one.
    n_categories
        Candidates of the coarse-grained base (Table 1: 12).
    """

    in_channels: int = NODE_FEATURES
    static_widths: tuple[int, ...] = (32, 32, 32)
    dynamic_widths: tuple[int, ...] = (32, 32, 32)
    knn: int = 8
    fusion_width: int = 64
    head_widths: tuple[int, ...] = (128, 64, 32)
    head_dropout: tuple[float, ...] = (0.1, 0.1, 0.0)
    negative_slope: float = 0.2
    hyper_width: int = 32
    hyper_rank: int = 8
    n_categories: int = N_CATEGORIES

    def __post_init__(self) -> None:
        if len(self.head_dropout) != len(self.head_widths):
            raise ValueError(
                f"head_dropout {self.head_dropout} needs one rate per hidden layer of head_widths {self.head_widths}"
            )


PRESETS: dict[str, ModelConfig] = {
    "cpu": ModelConfig(),
    # About 3x the cpu preset's FLOP per patch (wider EdgeConvs and fusion, a 256-wide head):
    # the second point of the learning-curve benchmark (benchmarks/learning_curve.py).
    "mid": ModelConfig(
        static_widths=(64, 64, 64),
        dynamic_widths=(64, 64, 64),
        fusion_width=128,
        head_widths=(256, 128, 64),
        head_dropout=(0.1, 0.1, 0.0),
        hyper_width=64,
        hyper_rank=16,
    ),
    # Between mid and paper (the module docstring); widened from a trained mid N_D (init_widen).
    "large": ModelConfig(
        static_widths=(64, 64, 128),
        dynamic_widths=(128, 128, 128),
        fusion_width=256,
        head_widths=(512, 256, 64),
        head_dropout=(0.1, 0.1, 0.0),
        hyper_width=64,
        hyper_rank=16,
    ),
    "paper": ModelConfig(
        static_widths=(64, 64, 128),
        dynamic_widths=(256, 256, 256),
        fusion_width=1024,
        head_widths=(512, 256, 64),
        head_dropout=(0.5, 0.5, 0.0),
        hyper_width=64,
        hyper_rank=16,
    ),
}


def model_config(preset: str = "cpu", **overrides: object) -> ModelConfig:
    """A preset with some fields replaced.

    Parameters
    ----------
    preset
        A key of :data:`PRESETS`.
    **overrides
        :class:`ModelConfig` fields; sequences (e.g. Hydra list nodes) become tuples.

    Raises
    ------
    ValueError
        Unknown preset or field, naming the valid ones.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; known presets: {sorted(PRESETS)}")
    fields = {f.name for f in dataclasses.fields(ModelConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f"unknown model config fields {unknown}; valid fields: {sorted(fields)}")
    clean = {k: tuple(v) if isinstance(v, Sequence) and not isinstance(v, str) else v for k, v in overrides.items()}
    return dataclasses.replace(PRESETS[preset], **clean)
