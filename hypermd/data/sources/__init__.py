"""Where training meshes come from: the :class:`MeshSource` protocol and its implementations.

A source is a small picklable object (it travels to the cache's worker
processes) with four methods: ``fingerprint()`` (a JSON-able description that
changes whenever the meshes do; the cache key is made from it), ``__len__``,
``describe(index)`` (a human name for messages) and ``load(index) ->
MeshSample``. ``load`` may raise :class:`~hypermd.geometry.MeshError`; the
cache builder then skips that mesh with a warning. An optional fifth,
``holdable(index) -> bool``, keeps meshes out of the validation split
(:func:`holdable`; without it every mesh may be held out).

Each implementation is one module with one small config in ``conf/data/source/``:

* :class:`SyntheticSource` (``synthetic.py``): the procedural generator
  :mod:`hypermd.data.synthetic` (imported when first used).
* :class:`FolderSource` (``folder.py``): a directory of clean meshes, optionally
  with paired noisy meshes in the CNR layout (``original/NAME.obj`` with
  ``noisy/NAME_n1.obj ...`` or ``noisy/NAME_noisy.obj``).
* :class:`MixedSource` (``mixed.py``): several sources as one.

:class:`NoiseProtocol` (``noise.py``) adds synthetic noise to meshes that come
without noisy partners.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class MeshSample:
    """A clean mesh and, optionally, noisy meshes with the same faces.

    Attributes
    ----------
    name : str
    vertices : (V, 3) float64
    faces : (F, 3) int64
    noisy : tuple of (label, (V, 3) float64)
        Paired noisy vertices; empty when noise is to be synthesized.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    noisy: tuple[tuple[str, np.ndarray], ...] = ()


@runtime_checkable
class MeshSource(Protocol):
    """What the patch cache needs of a collection of training meshes."""

    def fingerprint(self) -> dict: ...

    def __len__(self) -> int: ...

    def describe(self, index: int) -> str: ...

    def load(self, index: int) -> MeshSample: ...


def holdable(source: MeshSource, index: int) -> bool:
    """Whether the data split may hold mesh ``index`` of ``source`` out for validation (True unless the source has
    a ``holdable`` method that says no, e.g. a ``SyntheticSource(train_only=True)``)."""
    method = getattr(source, "holdable", None)
    return True if method is None else bool(method(index))


def resolve_path(path: str | os.PathLike) -> Path:
    """Absolute path, relative ones taken from the directory the program started in.

    Hydra's ``hydra.job.chdir=True`` moves the working directory into the run
    folder; ``hydra.utils.get_original_cwd`` still knows where we started.
    """
    p = Path(os.path.expanduser(str(path)))
    if p.is_absolute():
        return p
    from hydra.core.hydra_config import HydraConfig

    base = Path(HydraConfig.get().runtime.cwd) if HydraConfig.initialized() else Path.cwd()
    return (base / p).resolve()


from .folder import NOISY_NAME, FolderSource  # noqa: E402
from .mixed import MixedSource  # noqa: E402
from .noise import NoiseProtocol, noise_seed, noisy_copy  # noqa: E402
from .synthetic import SyntheticSource  # noqa: E402

__all__ = [
    "NOISY_NAME",
    "FolderSource",
    "MeshSample",
    "MeshSource",
    "MixedSource",
    "NoiseProtocol",
    "SyntheticSource",
    "holdable",
    "noise_seed",
    "noisy_copy",
    "resolve_path",
]
