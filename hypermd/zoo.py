"""The model zoo: small checkpoints under the top-level ``zoo/`` folder, described by ``zoo/index.json``.

Names are ``arch.tag`` (e.g. ``hyper_md.shared_cpu``). Each entry records the
architecture and its kwargs, the file and its sha256, the training data and
noise protocol, the exact ``fit`` command and config, the denoising iteration
defaults, and E_a / E_v measured on ``../shared/meshes/test``.

A cascade entry (GCN-Denoiser's second network, :mod:`hypermd.cascade`)
shares its first network's file with that network's own entry and adds a
second-network file (``second_file`` / ``second_sha256``;
:func:`hypermd.export.save_second`), so the zoo holds each network once.

A routed entry (``route``: ``{"low": NAME, "high": NAME, "below": T}``, optionally ``"spread": "rms"``, written by ``python -m hypermd.publish
--route LOW HIGH --tag TAG``) names two other entries and a noise threshold: :func:`resolve` gives a
:class:`~hypermd.inference.NoiseRoute` that runs ``low`` on inputs whose estimated noise
(:func:`~hypermd.geometry.estimate_noise`) is below ``T`` and ``high`` on the others. It shares ``high``'s
files, so :func:`load` of a routed name gives the high side's network (a net alone cannot route). A route may run
a side at a schedule of its own (``"schedules": {"low": {...}, "high": {...}}``, schedule fields over that side's
stored ones: the schedule chosen on the noise the route sends that side, ``publish --route-schedules``); the side's
own entry keeps its schedule for inputs of every level.

Loading reads the file with ``torch.load(..., weights_only=True)`` (a
checkpoint never runs code), verifies the sha256 first, and raises
:class:`ZooError` with a clear message for an unknown name, a missing,
tampered or truncated file, or weights that do not fit the architecture.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from ._resources import zoo_dir
from .atomic import exclusive, sha256_of
from .data.facets import PatchSettings
from .export import ModelFileError, attach_cascade, load_model, load_second
from .models import HyperMD

if TYPE_CHECKING:
    from .inference import Denoiser

# The shipped zoo: top-level zoo/ of a checkout, package data hypermd/_zoo of a wheel; HYPERMD_ZOO overrides.
ZOO_DIR = Path(os.environ.get("HYPERMD_ZOO") or zoo_dir())
INDEX = "index.json"


class ZooError(ValueError):
    """A zoo model that cannot be listed or loaded."""


@dataclass(frozen=True)
class ZooEntry:
    """Metadata of one zoo model (one row of ``zoo/index.json``)."""

    name: str
    arch: str
    kwargs: dict[str, Any]
    file: str
    sha256: str
    data: str
    noise: str
    command: str
    config: dict[str, Any] = field(default_factory=dict)
    denoise: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    default: bool = False
    notes: str = ""
    #: a cascade's second network: its own file, bound to ``file`` (the first network) by ``sha256``; empty: none
    second_file: str = ""
    second_sha256: str = ""
    #: a route by noise level: ``{"low": NAME, "high": NAME, "below": T}`` (two other entries; optionally ``spread``
    #: and ``schedules``, see the module docstring); empty: none
    route: dict[str, Any] = field(default_factory=dict)

    @property
    def tag(self) -> str:
        return self.name.split(".", 1)[1] if "." in self.name else ""


def _index_path(zoo_dir: Path | None = None) -> Path:
    return (zoo_dir or ZOO_DIR) / INDEX


def entries(zoo_dir: str | os.PathLike | None = None) -> dict[str, ZooEntry]:
    """All entries of the index, by name."""
    path = _index_path(Path(zoo_dir) if zoo_dir else None)
    if not path.exists():
        return {}
    try:
        rows = json.loads(path.read_text())
        return {row["name"]: ZooEntry(**row) for row in rows}
    except (json.JSONDecodeError, TypeError, KeyError) as exc:
        raise ZooError(f"{path}: malformed zoo index ({exc})") from None


def list(pattern: str | None = None, zoo_dir: str | os.PathLike | None = None) -> list[str]:  # noqa: A001  (the zoo's public verb)
    """Names of the zoo models, sorted; ``pattern`` is a shell-style wildcard."""
    import fnmatch

    names = sorted(entries(zoo_dir))
    return names if pattern is None else fnmatch.filter(names, pattern)


def default_name(zoo_dir: str | os.PathLike | None = None) -> str:
    """The entry marked default (the best zoo model)."""
    found = [e.name for e in entries(zoo_dir).values() if e.default]
    if not found:
        raise ZooError(f"the zoo at {zoo_dir or ZOO_DIR} has no default model; pass a model name or file")
    return found[0]


def _attach(net: HyperMD, payload: dict[str, Any], name: str, index_defaults: dict[str, Any] | None = None) -> HyperMD:
    net.arch = payload["model"]
    net.model_kwargs = dict(payload.get("kwargs") or {})
    # The index is the zoo's record: a schedule validated after export lives there.
    net.denoise_defaults = {**payload.get("denoise", {}), **(index_defaults or {})}
    net.zoo_name = name
    net.meta = dict(payload.get("meta", {}))
    return net


def load(name_or_path: str | os.PathLike, zoo_dir: str | os.PathLike | None = None) -> HyperMD:
    """A zoo model (by name) or an exported model file (by path), in eval mode, ready for ``denoise``.

    The returned net carries ``arch`` (registry name), ``model_kwargs``, ``denoise_defaults`` (iterations),
    ``zoo_name``, ``meta`` and ``cascade`` (the second network of a trained cascade, or None).
    """
    return _load(name_or_path, entries(zoo_dir), zoo_dir)


def _load(name_or_path: str | os.PathLike, known: dict[str, ZooEntry], zoo_dir: str | os.PathLike | None) -> HyperMD:
    """:func:`load` with the index already read (``known``): :func:`resolve` reads it once for a route's sides too."""
    key = str(name_or_path)
    if key in known:
        entry = known[key]
        root = Path(zoo_dir) if zoo_dir else ZOO_DIR
        path = _verified(key, root / entry.file, entry.sha256)
        try:
            net, payload = load_model(path, trusted=True)  # its sha256 matched the index
            if entry.second_file:  # the file's own second network, if it has one, gives way to the entry's
                second = load_second(_verified(key, root / entry.second_file, entry.second_sha256), entry.sha256, trusted=True)
                attach_cascade(net, second)
        except ModelFileError as exc:
            raise ZooError(f"zoo model {key!r}: {exc}") from None
        if payload["model"] != entry.arch:
            raise ZooError(f"zoo model {key!r}: file holds architecture {payload['model']!r}, the index says {entry.arch!r}")
        return _attach(net, payload, key, entry.denoise)
    path = Path(key)
    if path.suffix in (".pt", ".ckpt") or path.exists():
        try:
            if path.suffix == ".ckpt":
                net, payload = _from_checkpoint(path)
            else:
                # a file without a seal is trusted only when its bytes are those of a zoo entry
                trusted = path.is_file() and sha256_of(path) in {e.sha256 for e in known.values()}
                net, payload = load_model(path, trusted=trusted)
        except ModelFileError as exc:
            raise ZooError(str(exc)) from None
        return _attach(net, payload, str(path))
    raise ZooError(f"unknown zoo model {key!r}; known: {list(zoo_dir=zoo_dir)} (or give a .pt model file or a .ckpt checkpoint)")


def _verified(name: str, path: Path, sha256: str) -> Path:
    """``path`` if it exists with the sha256 the index records for it, else a :class:`ZooError` naming the model."""
    if not path.exists():
        raise ZooError(f"zoo model {name!r}: file {path} is missing")
    actual = sha256_of(path)
    if actual != sha256:
        raise ZooError(f"zoo model {name!r}: {path} is corrupted or tampered with (sha256 {actual[:12]}..., index says {sha256[:12]}...)")
    return path


def files_of(entry: ZooEntry) -> list[str]:
    """The zoo files an entry reads: its (first) network's, and its second network's when it has one."""
    return [entry.file, *([entry.second_file] if entry.second_file else [])]


def _from_checkpoint(path: Path) -> tuple[HyperMD, dict[str, Any]]:
    """A net from a stage checkpoint of ``fit`` (its hyperparameters name the architecture).

    A stage-1 checkpoint has trained N_D only, so it denoises as ``gcn_denoiser``
    whatever model it was the first stage of.
    """
    from .atomic import load_torch
    from .cascade import CASCADE_STAGE
    from .export import load_net_weights
    from .models import create_model

    if not path.is_file():
        raise ModelFileError(f"{path}: no such checkpoint")
    try:
        payload = load_torch(path, allow_unsealed=True)  # a seal, where there is one, is verified
        if int(payload.get("hypermd_stage", 3)) == CASCADE_STAGE:
            raise ValueError("a cascade-stage checkpoint holds the second network alone; denoise with its run's model.pt")
        hparams = payload["hyper_parameters"]
        arch = "gcn_denoiser" if int(payload.get("hypermd_stage", 3)) == 1 else hparams["model"]
        net = create_model(arch, **dict(hparams.get("model_kwargs") or {}))
        load_net_weights(net, path)
        # Checkpoints written before patch settings were recorded used the defaults, as every config did.
        patch = PatchSettings.from_mapping(hparams.get("patch")).asdict()
    except Exception as exc:
        raise ModelFileError(f"{path}: not a usable hypermd checkpoint ({type(exc).__name__}: {exc})") from None
    net.eval()
    # the schedule fit stored with the stage (older checkpoints have none: the Schedule defaults apply)
    schedule = {**dict(hparams.get("denoise") or {}), **patch}
    kwargs = dict(hparams.get("model_kwargs") or {})
    return attach_cascade(net, None), {"model": arch, "kwargs": kwargs, "denoise": schedule, "meta": {"checkpoint": str(path)}}


def resolve(model: Any = None, zoo_dir: str | os.PathLike | None = None) -> Denoiser:
    """The :class:`~hypermd.inference.Denoiser` for anything a user may name.

    Parameters
    ----------
    model
        ``None`` (the zoo's default model), a zoo name (a routed entry's gives its
        :class:`~hypermd.inference.NoiseRoute`), an exported model file
        (``.pt``), a stage checkpoint (``.ckpt``), a baseline name (``"gnf"``),
        a net from :func:`load` or :func:`~hypermd.models.create_model`, a
        :class:`~hypermd.baselines.Baseline` or any callable
        ``(vertices, faces) -> vertices``, or a denoiser already.

    Raises
    ------
    ZooError
        A name that is neither a baseline nor a zoo model nor a usable file.
    """
    from .baselines import create_baseline, list_baselines
    from .inference import BaselineDenoiser, Denoiser

    if model is None:
        model = default_name(zoo_dir)
    if isinstance(model, Denoiser):
        return model
    if isinstance(model, HyperMD):
        return learned(model)
    if isinstance(model, (str, os.PathLike)):
        if isinstance(model, str) and model in list_baselines():
            return BaselineDenoiser(create_baseline(model))
        known = entries(zoo_dir)
        if isinstance(model, str) and model in known and known[model].route:
            return _routed(known[model], known, zoo_dir)
        return learned(_load(model, known, zoo_dir))
    if callable(model):
        return BaselineDenoiser(model)
    raise ZooError(f"cannot denoise with a {type(model).__name__}: give a zoo name, a model file, a baseline name or a net")


class RouteSpec(NamedTuple):
    """A checked route (:func:`check_route`)."""

    low: str
    high: str
    below: float
    spread: str
    #: per side (``"low"`` / ``"high"``), the schedule fields the route runs it at over its stored ones; {}: none
    schedules: dict[str, dict[str, Any]]

    def side_defaults(self, side: str, known: dict[str, ZooEntry]) -> dict[str, Any]:
        """The stored defaults ``side`` runs at in this route: its entry's, with the route's schedule for it on top."""
        return {**known[getattr(self, side)].denoise, **self.schedules.get(side, {})}


def check_route(route: Any, known: dict[str, ZooEntry], name: str = "the route") -> RouteSpec:
    """``route`` checked against the index ``known``: its :class:`RouteSpec` (spread ``"robust"`` when absent).

    Raises
    ------
    ZooError
        A route that is not ``{"low": NAME, "high": NAME, "below": T}``, names a model the index does not hold or
        another route (routes do not nest), names one model twice, has a threshold outside (0, 5), an unknown
        spread, or a side schedule that is not a mapping of valid schedule fields for a side.
    """
    if not isinstance(route, dict) or not {"low", "high", "below"} <= set(route):
        raise ZooError(f"{name}: a route is {{'low': NAME, 'high': NAME, 'below': T}}, got {route!r}")
    spread = _route_spread(route, name)
    low, high = str(route["low"]), str(route["high"])
    from .inference.route import check_below

    try:
        below = check_below(route["below"], f"{name}: the route's threshold")
    except ValueError as exc:
        raise ZooError(str(exc)) from None
    if low == high:
        raise ZooError(f"{name}: the route's two sides are the same model ({low})")
    for side, other in (("low", low), ("high", high)):
        if other not in known:
            raise ZooError(f"{name}: the route's {side} model {other!r} is not in the zoo")
        if known[other].route:
            raise ZooError(f"{name}: the route's {side} model {other!r} is itself a route (routes do not nest)")
    sides = {"low": known[low], "high": known[high]}
    return RouteSpec(low, high, below, spread, _route_schedules(route.get("schedules", {}), sides, name))


def _route_schedules(schedules: Any, sides: dict[str, ZooEntry], name: str) -> dict[str, dict[str, Any]]:
    """A route's side schedules as ``{side: fields}`` (fields in name order; a null field is not set), each checked
    as the schedule that side's networks would run (:meth:`Schedule.from_mapping <hypermd.inference.Schedule.from_mapping>`
    over the side's stored one), else a ZooError naming ``name``."""
    from .inference import Schedule

    if not isinstance(schedules, dict) or not set(schedules) <= set(sides):
        raise ZooError(f"{name}: a route's schedules are {{'low': {{FIELD: VALUE}}, 'high': {{...}}}}, got {schedules!r}")
    out = {}
    for side, fields in schedules.items():
        what, entry = f"{name}: the route's {side} schedule", sides[side]
        if not isinstance(fields, dict):
            raise ZooError(f"{what} must map schedule fields to values, got {fields!r}")
        try:
            schedule = Schedule.from_mapping(entry.denoise, **fields)
        except ValueError as exc:  # an unknown field or a value out of range
            raise ZooError(f"{what}: {exc}") from None
        if schedule.cascade and not entry.second_file:
            raise ZooError(f"{what}: cascade on, but {entry.name} has no second network")
        out[side] = Schedule.stored({k: v for k, v in fields.items() if v is not None})
    return out


def _route_spread(route: dict[str, Any], name: str) -> str:
    """How a route's estimate measures the noise: its optional ``spread`` (``"robust"`` when absent, as every
    route published before the option), else a ZooError naming ``name``."""
    from .geometry.noise import check_spread

    try:
        return check_spread(route.get("spread", "robust"), f"{name}: the route's spread")
    except ValueError as exc:
        raise ZooError(str(exc)) from None


def _routed(entry: ZooEntry, known: dict[str, ZooEntry], zoo_dir: str | os.PathLike | None) -> Denoiser:
    """The :class:`~hypermd.inference.NoiseRoute` of a routed entry, its two sides loaded from the zoo."""
    from .inference import NoiseRoute

    spec = check_route(entry.route, known, f"zoo model {entry.name!r}")
    # checked above: two entries that do not route, at schedules they can run
    sides = [learned(_load(getattr(spec, side), known, zoo_dir), spec.schedules.get(side)) for side in ("low", "high")]
    return NoiseRoute(*sides, spec.below, label=entry.name, spread=spec.spread)


def learned(net: HyperMD, schedule: dict[str, Any] | None = None) -> Denoiser:
    """The :class:`~hypermd.inference.LearnedDenoiser` of a net, at its stored schedule with ``schedule``'s fields
    on top (a route's schedule for the side); a net not loaded from the zoo or a file (e.g.
    :func:`~hypermd.models.create_model`'s) runs the :class:`~hypermd.inference.Schedule` defaults as ``"model"``."""
    from .inference import LearnedDenoiser

    defaults = {**getattr(net, "denoise_defaults", {}), **(schedule or {})}
    return LearnedDenoiser(net, defaults, getattr(net, "zoo_name", "model"), getattr(net, "cascade", None))


def _index_lock(root: Path) -> contextlib.AbstractContextManager[None]:
    """Hold an exclusive lock on ``root``'s index for one read-modify-write.

    The zoo scripts publish and retune several models in parallel processes;
    without the lock two of them read the same index and the later write drops
    the other's entry.
    """
    return exclusive(root / f".{INDEX}.lock")


def _write_index(current: dict[str, ZooEntry], root: Path) -> None:
    rows = [asdict(e) for e in sorted(current.values(), key=lambda e: e.name)]
    tmp = root / f".{INDEX}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(rows, indent=2) + "\n")
    os.replace(tmp, root / INDEX)


def add_entry(entry: ZooEntry, zoo_dir: str | os.PathLike | None = None, *, only_default: bool = False) -> None:
    """Insert or replace an entry in the index (used by the zoo training scripts).

    ``only_default``: the entry becomes the zoo's one default (every other entry's ``default`` is cleared
    in the same locked update). Safe against other processes updating the index at the same time.
    """
    root = Path(zoo_dir) if zoo_dir else ZOO_DIR
    with _index_lock(root):
        current = entries(root)
        if only_default:
            current = {name: replace(e, default=False) for name, e in current.items()}
        current[entry.name] = entry
        _write_index(current, root)


def update_entry(name: str, change: Callable[[ZooEntry], ZooEntry], zoo_dir: str | os.PathLike | None = None) -> ZooEntry:
    """Replace entry ``name`` by ``change(entry)``, applied to the index as it is now, under the index lock.

    For updates computed over minutes (a retune, a remeasure): whatever another
    process wrote to the index meanwhile stays.
    """
    root = Path(zoo_dir) if zoo_dir else ZOO_DIR
    with _index_lock(root):
        current = entries(root)
        if name not in current:
            raise ZooError(f"{name!r} is no longer in {root / INDEX}")
        current[name] = updated = change(current[name])
        _write_index(current, root)
    return updated
