"""LightningModules of the three training stages and the feature cache of stages 2 and 3."""

from .base import StageModule
from .features import FeatureDataModule, FeatureDataset, extract_features, patch_batches
from .stages import STAGES, CandidateStage, CascadeStage, DenoiserStage, HyperNetStage

__all__ = [
    "STAGES",
    "DenoiserStage",
    "CandidateStage",
    "CascadeStage",
    "FeatureDataModule",
    "FeatureDataset",
    "HyperNetStage",
    "StageModule",
    "extract_features",
    "patch_batches",
]
