"""The exported model file: weights plus everything needed to rebuild and use them.

A file is a plain dict saved by ``torch.save`` and read back in
weights-only mode (``weights_only=True``): tensors, strings, numbers, lists
and dicts only, so loading a model never runs code from the file::

    {"format": "hypermd-model/1",
     "model": registry name, "kwargs": factory kwargs,
     "state_dict": net weights,
     "denoise": {"iterations": ..., "vertex_iterations": ...},
     "meta": {free-form provenance: data, command, metrics, ...},
     "cascade": {"state_dict": second net weights}}      # optional

``cascade`` is present only in a model whose cascade was trained
(:mod:`hypermd.cascade`): the second network, of the same architecture and
kwargs. Readers that predate it ignore the key and get the first network.

The zoo stores a cascade without copying its first network: the entry names
the first network's file (shared with that network's own entry) and a
*second-network file* (:func:`save_second`), a model file whose weights are
the second network's and which is bound to its first network by that file's
sha256 (``"second_of": {"sha256": ...}``). Such a file is not a model by
itself: :func:`load_model` refuses it, :func:`load_second` reads it.

Every file is written sealed and atomically (:func:`hypermd.atomic.save_torch`):
the sha256 of all its bytes is stored in the file itself (the zip comment),
and :func:`read_model_file` checks it before anything is unpickled, so a
byte flipped anywhere or a truncated file is refused however the file is
named. A file without a seal (written by an older hypermd) is refused unless
the caller has verified it another way (``trusted=True``: the zoo checks its
files against the sha256 in its index).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from .atomic import IntegrityError, load_torch, load_torch_bytes, read_sealed, save_torch
from .models import HyperMD, create_model
from .models.hyper_md import trained_modules
from .models.widen import widen_state, widths_of

FORMAT = "hypermd-model/1"


class ModelFileError(ValueError):
    """An exported model file that cannot be used; the message names the file."""


def save_model(
    path: str | os.PathLike,
    net: HyperMD,
    model: str,
    kwargs: Mapping[str, Any],
    denoise: Mapping[str, Any],
    meta: Mapping[str, Any] | None = None,
    cascade: HyperMD | None = None,
) -> Path:
    """Write ``net`` with its registry name, kwargs, denoising defaults and provenance (atomically).

    ``cascade``: the cascade's second network (same architecture), stored with it.
    """
    path = Path(path)
    payload = _payload(net, model, kwargs, denoise, meta)
    if cascade is not None:
        payload["cascade"] = {"state_dict": _weights(cascade)}
    write_model_file(path, payload)
    return path


def save_second(
    path: str | os.PathLike,
    second: HyperMD,
    model: str,
    kwargs: Mapping[str, Any],
    first_sha256: str,
    meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write a cascade's second network alone, bound to the first network's file by its sha256 (atomically)."""
    path = Path(path)
    payload = {**_payload(second, model, kwargs, {}, meta), "second_of": {"sha256": str(first_sha256)}}
    write_model_file(path, payload)
    return path


def load_second(path: str | os.PathLike, first_sha256: str, trusted: bool = False) -> HyperMD:
    """The second network of a second-network file (:func:`save_second`), in eval mode.

    Raises
    ------
    ModelFileError
        Not a second-network file, or one bound to another first network than
        the file with sha256 ``first_sha256``, or weights that do not fit.
    """
    payload = read_model_file(path, trusted)
    bound = payload.get("second_of", {}).get("sha256")
    if bound is None:
        raise ModelFileError(f"{path}: not a cascade's second-network file (it has no second_of record)")
    if bound != first_sha256:
        raise ModelFileError(
            f"{path}: the second network of another first network (its file's sha256 {bound[:12]}..., "
            f"this entry's first network {first_sha256[:12]}...)"
        )
    return _build(Path(path), payload, payload["state_dict"], "second network's ")


def _payload(net: HyperMD, model: str, kwargs: Mapping[str, Any], denoise: Mapping[str, Any], meta: Mapping[str, Any] | None) -> dict[str, Any]:
    return {"format": FORMAT, "model": model, "kwargs": dict(kwargs), "state_dict": _weights(net), "denoise": dict(denoise), "meta": dict(meta or {})}


def _weights(net: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}


def attach_cascade(net: HyperMD, second: HyperMD | None) -> HyperMD:
    """Give ``net`` its cascade's second network as ``net.cascade`` (None: it has none); returns ``net``.

    Kept out of ``net``'s submodules on purpose: its ``state_dict`` (and every
    file written from it) stays the first network's alone.
    """
    net.__dict__["cascade"] = second
    return net


def write_model_file(path: str | os.PathLike, payload: Mapping[str, Any]) -> None:
    """Write a model payload sealed and atomically (temporary file, verified, renamed); also used to update a read payload."""
    save_torch(dict(payload), path)


def read_model_file(path: str | os.PathLike, trusted: bool = False) -> dict[str, Any]:
    """The payload of an exported model file, its seal verified, checked for the keys :func:`save_model` writes.

    ``trusted``: the caller verified the file's bytes already (the zoo, by
    sha256), so a file without a seal is accepted.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file")
    try:
        payload = load_torch_bytes(read_sealed(path, allow_unsealed=trusted), path)
    except IntegrityError as exc:  # truncated, flipped bytes, no seal, pickled code refused by weights_only
        reason = str(exc).removeprefix(f"{path}: ")
        raise ModelFileError(f"{path}: not a readable hypermd model file ({reason})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not a hypermd model file (expected format {FORMAT!r})")
    missing = [k for k in ("model", "kwargs", "state_dict", "denoise") if k not in payload]
    if missing:
        raise ModelFileError(f"{path}: model file lacks {missing}")
    if "cascade" in payload and not (isinstance(payload["cascade"], dict) and "state_dict" in payload["cascade"]):
        raise ModelFileError(f"{path}: model file's cascade lacks its state_dict")
    if "second_of" in payload and not (isinstance(payload["second_of"], dict) and isinstance(payload["second_of"].get("sha256"), str)):
        raise ModelFileError(f"{path}: second-network file's second_of lacks the first network's sha256")
    return payload


def load_model(path: str | os.PathLike, trusted: bool = False) -> tuple[HyperMD, dict[str, Any]]:
    """Rebuild the net of an exported file in eval mode; returns ``(net, payload without the weights)``.

    ``trusted`` as in :func:`read_model_file`. The net carries ``cascade``
    (:func:`attach_cascade`): the file's second network in eval mode, or None.

    Raises
    ------
    ModelFileError
        Unreadable file, unknown architecture, or weights that do not fit the architecture.
    """
    payload = read_model_file(path, trusted)
    if "second_of" in payload:
        raise ModelFileError(
            f"{path}: holds a cascade's second network only, not a model by itself; load the zoo entry that names it "
            f"(its first network is the file with sha256 {payload['second_of']['sha256'][:12]}...)"
        )
    net = _build(path, payload, payload["state_dict"])
    second = _build(path, payload, payload["cascade"]["state_dict"], "cascade ") if "cascade" in payload else None
    return attach_cascade(net, second), {k: v for k, v in payload.items() if k not in ("state_dict", "cascade")}


def _build(path: Path, payload: dict[str, Any], state: dict[str, torch.Tensor], what: str = "") -> HyperMD:
    try:
        net = create_model(payload["model"], **payload["kwargs"])
    except (KeyError, ValueError, TypeError) as exc:
        raise ModelFileError(f"{path}: cannot build architecture {payload['model']!r} ({exc})") from None
    try:
        net.load_state_dict(state)
    except RuntimeError as exc:
        raise ModelFileError(f"{path}: {what}weights do not match architecture {payload['model']!r}: {str(exc).splitlines()[0]}") from None
    return net.eval()



def load_net_weights(net: torch.nn.Module, checkpoint: str | Path, widen: bool = False) -> int:
    """Copy into ``net`` the weights a stage checkpoint has trained; returns that stage.

    A stage-1 checkpoint of ``hyper_md`` also holds the untrained initial
    candidates and N_M; only N_D is taken from it, so it can start any model.
    The file's seal is verified (:func:`hypermd.atomic.load_torch`); an
    unsealed checkpoint of an older hypermd is accepted if it loads with
    ``weights_only``.

    With ``widen``, a checkpoint whose N_D is narrower than ``net``'s starts
    ``net``'s N_D through :func:`hypermd.models.widen.widen_state` (the same
    function, new units near zero); only its N_D is taken, whatever its stage
    (the later stages' modules are shaped by N_D's widths), and 1 is returned.
    Without it, other widths are refused in one line that names them.
    """
    payload = load_torch(checkpoint, allow_unsealed=True)
    stage = int(payload.get("hypermd_stage", 3))
    state = {
        k[len("net.") :]: v
        for k, v in payload["state_dict"].items()
        if k.startswith("net.") and k[len("net.") :].startswith(trained_modules(stage))
    }
    state, stage = _fit_widths(net, state, stage, checkpoint, widen)
    result = net.load_state_dict(state, strict=False)
    if result.unexpected_keys:
        raise ValueError(f"{checkpoint}: weights {result.unexpected_keys[:3]} do not belong to model {type(net).__name__}")
    missing = [k for k in result.missing_keys if k.startswith(trained_modules(stage))]
    if missing:
        raise ValueError(f"{checkpoint}: lacks the weights {missing[:3]} that its stage {stage} trains")
    return stage


def _fit_widths(
    net: torch.nn.Module, state: dict[str, torch.Tensor], stage: int, checkpoint: str | Path, widen: bool
) -> tuple[dict[str, torch.Tensor], int]:
    """``state`` as it is when its N_D has ``net``'s widths; widened (N_D only, stage 1) with ``widen``; else refused."""
    prefix = "denoiser."
    denoiser = getattr(net, "denoiser", None)
    if denoiser is None or f"{prefix}fusion.weight" not in state:
        return state, stage  # no N_D here, or an incomplete one: load_state_dict's checks report it
    nd = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
    config = denoiser.config
    theirs = widths_of(nd)
    if theirs == {f: getattr(config, f) for f in theirs}:
        return state, stage  # the same widths (with widen: nothing to widen)
    if not widen:
        differ = ", ".join(f"{f} {theirs[f]} (model: {getattr(config, f)})" for f in theirs if theirs[f] != getattr(config, f))
        raise ValueError(
            f"{checkpoint}: its N_D has other widths than the model: {differ}; "
            "to start a wider stage 1 from it, add init_widen=true (hypermd.models.widen)"
        )
    try:
        wide = widen_state(nd, config)
    except ValueError as exc:
        raise ValueError(f"{checkpoint}: {exc}") from None
    return {f"{prefix}{k}": v for k, v in wide.items()}, 1
