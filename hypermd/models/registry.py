"""The model registry: named factories, each a small configuration of :class:`HyperMD`.

Every factory takes ``preset=`` a key of :data:`~.presets.PRESETS` (cpu, mid, large, paper) and :class:`ModelConfig` field
overrides, and returns a :class:`HyperMD`, so every registered model has the
same API. The ablations are those of the paper's Table 3.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .hyper_md import HyperMD
from .presets import model_config

ModelFactory = Callable[..., HyperMD]


@dataclass(frozen=True)
class ModelInfo:
    """What the registry knows of a model besides its factory.

    Attributes
    ----------
    name
        Registry name (the factory's function name).
    factory
        ``factory(preset="cpu", **overrides) -> HyperMD``.
    table3
        Its row label in the paper's Table 3 (ablations), or None when it is not a row there.
    summary
        First line of the factory's docstring.
    """

    name: str
    factory: ModelFactory
    table3: str | None = None
    summary: str = ""


_REGISTRY: dict[str, ModelInfo] = {}


def register_model(factory: ModelFactory | None = None, *, table3: str | None = None) -> Any:
    """Register a factory under its function name: ``@register_model`` or ``@register_model(table3="w/o N_M")``.

    Raises
    ------
    ValueError
        The name is already registered.
    """

    def add(fn: ModelFactory) -> ModelFactory:
        name = fn.__name__
        if name in _REGISTRY:
            raise ValueError(f"model {name!r} is already registered")
        _REGISTRY[name] = ModelInfo(name, fn, table3, (fn.__doc__ or "").strip().splitlines()[0] if fn.__doc__ else "")
        return fn

    return add(factory) if factory is not None else add


def list_models(pattern: str | None = None) -> list[str]:
    """Registered names, sorted; ``pattern`` is a shell-style wildcard such as ``"hyper_md*"``."""
    names = sorted(_REGISTRY)
    return names if pattern is None else fnmatch.filter(names, pattern)


def model_info(name: str) -> ModelInfo:
    """The registry's record of ``name`` (KeyError listing the known names when unknown)."""
    if name not in _REGISTRY:
        raise KeyError(f"unknown model {name!r}; known models: {list_models()}")
    return _REGISTRY[name]


def table3_rows() -> dict[str, str]:
    """Registry name -> Table 3 row label, in registration order (the ablations, then the full model last)."""
    rows = {info.name: info.table3 for info in _REGISTRY.values() if info.table3}
    full = [name for name, label in rows.items() if not label.startswith("w/o")]
    return {**{k: v for k, v in rows.items() if k not in full}, **{k: rows[k] for k in full}}


def create_model(name: str, **kwargs: object) -> HyperMD:
    """Build a registered model.

    Parameters
    ----------
    name
        A name from :func:`list_models`.
    **kwargs
        ``preset`` and width overrides, passed to the factory.

    Raises
    ------
    KeyError
        Unknown name; the message lists the known ones.
    """
    return model_info(name).factory(**kwargs)


@register_model
def gcn_denoiser(preset: str = "cpu", **overrides: object) -> HyperMD:
    """N_D alone: the GCN-Denoiser baseline."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=False, uses_offsets=False)


@register_model(table3="Hyper-MD")
def hyper_md(preset: str = "cpu", **overrides: object) -> HyperMD:
    """Hyper-MD: category candidates plus N_M offsets from (alpha^n, alpha^g)."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=True, uses_offsets=True)


@register_model(table3="w/o N_M")
def hyper_md_no_hypernet(preset: str = "cpu", **overrides: object) -> HyperMD:
    """Table 3, w/o N_M: N_D's own M_NI trained on all data (the same network as ``gcn_denoiser``)."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=False, uses_offsets=False)


@register_model(table3="w/o N_M, M_NI retrained (control)")
def gcn_denoiser_head_retrained(preset: str = "cpu", **overrides: object) -> HyperMD:
    """Control for Table 3: N_D with its M_NI trained on in stage 2, without candidates or N_M."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=False, uses_offsets=False, retrains_head=True)


@register_model(table3="w/o coarse-grained")
def hyper_md_no_coarse(preset: str = "cpu", **overrides: object) -> HyperMD:
    """Table 3, w/o coarse-grained: one base (the stage-1 M_NI) plus N_M offsets."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=False, uses_offsets=True)


@register_model(table3="w/o fine-grained")
def hyper_md_no_fine(preset: str = "cpu", **overrides: object) -> HyperMD:
    """Table 3, w/o fine-grained: the category's candidate, no offsets."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=True, uses_offsets=False)


@register_model(table3="w/o alpha^n")
def hyper_md_no_alpha_n(preset: str = "cpu", **overrides: object) -> HyperMD:
    """Table 3, w/o alpha^n: N_M sees alpha^g only."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=True, uses_offsets=True, angles=("g",))


@register_model(table3="w/o alpha^g")
def hyper_md_no_alpha_g(preset: str = "cpu", **overrides: object) -> HyperMD:
    """Table 3, w/o alpha^g: N_M sees alpha^n only."""
    return HyperMD(model_config(preset, **overrides), uses_candidates=True, uses_offsets=True, angles=("n",))
