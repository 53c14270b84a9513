"""The networks of hypermd (pure ``nn.Module``s) and the model registry.

Layers: :mod:`.edgeconv` (dense masked EdgeConv, kNN), :mod:`.denoiser` (N_D =
M_FE + M_NI), :mod:`.hypernet` (N_M and the category candidates),
:mod:`.hyper_md` (the one model class of the zoo), :mod:`.presets` (widths),
:mod:`.registry` (named factories: ``create_model("hyper_md", preset="cpu")``).
"""

from .denoiser import Denoiser, NormalHead, decode_normal
from .edgeconv import EdgeConv, fold_batch_norm, knn_indices, masked_batch_norm, real_rows
from .hyper_md import HyperMD
from .hypernet import ANGLES, CandidateBank, HyperNet
from .presets import PRESETS, ModelConfig, model_config
from .registry import ModelInfo, create_model, list_models, model_info, register_model, table3_rows

__all__ = [
    "ANGLES",
    "PRESETS",
    "CandidateBank",
    "Denoiser",
    "EdgeConv",
    "HyperMD",
    "HyperNet",
    "ModelConfig",
    "NormalHead",
    "create_model",
    "decode_normal",
    "fold_batch_norm",
    "knn_indices",
    "list_models",
    "masked_batch_norm",
    "real_rows",
    "model_config",
    "register_model",
]
