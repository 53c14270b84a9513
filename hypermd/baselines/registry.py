"""Registry of the classical denoisers: ``@register_baseline``, ``create_baseline``, ``list_baselines``.

A baseline is a plain function ``fn(vertices, faces, **params) -> vertices``
whose keyword defaults are its paper's parameters. Registering it also gives a
small parameter grid for oracle tuning (the paper compares against "fine-tuned
parameters on each mesh"): a dict of value lists whose product is the grid,
and optionally the range each grid axis may be extended to by an oracle search
(``bounds``; :func:`hypermd.evaluation.oracle.coordinate_search`), and which
of its parameters counts iterations whose runs are prefixes of one another
(``steps``): a run of k iterations is the first k of a run of K > k, so an
oracle scores every count up to K from one run (``observe``, below).
:class:`Baseline` binds a function to one parameter setting and enforces the
contract every caller relies on: float64 ``(V, 3)`` out, same vertex order, the
input never modified.
"""

from __future__ import annotations

import fnmatch
import inspect
import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hypermd.geometry import check_mesh

BaselineFn = Callable[..., np.ndarray]

#: Largest grid a baseline may register: oracle tuning runs every setting on every mesh.
MAX_GRID = 12
#: The keyword a baseline with a ``steps`` axis takes its observer by (not one of its parameters):
#: ``observe(step, vertices) -> bool`` after each of its iterations (1-based); True stops the run there.
OBSERVE = "observe"

Observer = Callable[[int, np.ndarray], bool]


@dataclass(frozen=True)
class _Entry:
    fn: BaselineFn
    defaults: dict[str, Any]
    grid: dict[str, tuple[Any, ...]]
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    steps: str | None = None


_REGISTRY: dict[str, _Entry] = {}


def _keyword_defaults(fn: BaselineFn) -> dict[str, Any]:
    """The keyword-only parameters of ``fn`` and their defaults (not :data:`OBSERVE`); every one needs a default."""
    out = {}
    for p in inspect.signature(fn).parameters.values():
        if p.kind is inspect.Parameter.KEYWORD_ONLY and p.name != OBSERVE:
            if p.default is inspect.Parameter.empty:
                raise TypeError(f"baseline parameter {p.name!r} of {fn.__name__} needs a default")
            out[p.name] = p.default
    return out


def register_baseline(
    name: str,
    grid: Mapping[str, Sequence[Any]] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    steps: str | None = None,
) -> Callable[[BaselineFn], BaselineFn]:
    """Decorator: register ``fn(vertices, faces, *, **params) -> vertices`` under ``name``.

    Parameters
    ----------
    name
        Registry name (``--model NAME`` of ``hypermd.denoise``); a duplicate is an error.
    grid
        Values to try per parameter for oracle tuning; the grid is their product
        (at most :data:`MAX_GRID` settings). Parameters not named keep their value.
    bounds
        ``{param: (low, high)}``: how far an oracle search (``evaluate tune=search``)
        may carry a grid axis past its grid when the best setting sits at the
        axis's end; the range where the method stays meaningful (a step size
        below 1, at least one iteration). Every named parameter must be a grid
        axis of at least two numbers, all inside the range. Axes without
        bounds keep their grid values.
    steps
        The parameter that counts the method's iterations, when a run of k
        iterations is exactly the first k of any longer run (the same state
        after each). The function then takes a keyword-only ``observe=None``
        (:data:`OBSERVE`) and calls ``observe(k, vertices)`` after iteration k,
        stopping when it returns True; an oracle search scores every count up to
        the axis's bound from one run (:mod:`hypermd.evaluation.oracle`). Must
        be a bounded axis of integers.
    """
    grid = {k: tuple(v) for k, v in (grid or {}).items()}
    bounds = {k: (lo, hi) for k, (lo, hi) in (bounds or {}).items()}

    def decorator(fn: BaselineFn) -> BaselineFn:
        if name in _REGISTRY:
            raise ValueError(f"baseline {name!r} is already registered")
        defaults = _keyword_defaults(fn)
        unknown = sorted(set(grid) - set(defaults))
        if unknown:
            raise TypeError(f"grid of baseline {name!r} names unknown parameters {unknown}")
        size = int(np.prod([len(v) for v in grid.values()])) if grid else 1
        if size > MAX_GRID:
            raise ValueError(f"grid of baseline {name!r} has {size} settings, more than {MAX_GRID}")
        for key, (lo, hi) in bounds.items():
            values = grid.get(key, ())
            if len(values) < 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in values):
                raise TypeError(f"bounds of baseline {name!r}: {key!r} is not a grid axis of two or more numbers")
            if not lo < hi or not all(lo <= x <= hi for x in values):
                raise ValueError(f"bounds of baseline {name!r}: {key!r} range {(lo, hi)} does not hold its grid {values}")
        if steps is not None:
            if steps not in bounds or not all(isinstance(x, int) and not isinstance(x, bool) for x in grid[steps]):
                raise TypeError(f"steps of baseline {name!r}: {steps!r} is not a bounded grid axis of integers")
            observe = inspect.signature(fn).parameters.get(OBSERVE)
            if observe is None or observe.kind is not inspect.Parameter.KEYWORD_ONLY or observe.default is not None:
                raise TypeError(f"baseline {name!r} declares steps {steps!r} but takes no keyword-only {OBSERVE}=None")
        _REGISTRY[name] = _Entry(fn=fn, defaults=defaults, grid=grid, bounds=bounds, steps=steps)
        return fn

    return decorator


@dataclass(frozen=True)
class Baseline:
    """One classical denoiser with one parameter setting.

    Attributes
    ----------
    name
        Registry name.
    params
        Every parameter of the method, defaults filled in.
    """

    name: str
    params: dict[str, Any] = field(default_factory=dict)

    def __call__(self, vertices: np.ndarray, faces: np.ndarray, observe: Observer | None = None) -> np.ndarray:
        """Denoise a mesh.

        Parameters
        ----------
        vertices : (V, 3) float
        faces : (F, 3) int
        observe
            Only for a method with a :meth:`steps` axis: ``observe(k, vertices)``
            after its iteration k (the array may be a later step's input: copy it
            to keep it); True stops the run there, whose output is then that
            iteration's.

        Returns
        -------
        (V, 3) float64
            New vertex positions in the input order; faces are unchanged.

        Raises
        ------
        hypermd.geometry.MeshError
            If the arrays cannot describe a triangle mesh.
        FloatingPointError
            If the method produced NaN or Inf (a bug, reported instead of returned).
        """
        entry = _REGISTRY[self.name]
        if observe is not None and entry.steps is None:
            raise TypeError(f"baseline {self.name!r} has no steps axis to observe")
        check_mesh(vertices, faces, source=f"input of baseline {self.name!r}")
        v = np.array(vertices, dtype=np.float64, copy=True)
        f = np.array(faces, dtype=np.int64, copy=True)
        extra = {OBSERVE: observe} if observe is not None else {}
        out = np.asarray(entry.fn(v, f, **self.params, **extra), dtype=np.float64)
        if out.shape != v.shape:
            raise RuntimeError(f"baseline {self.name!r} returned shape {out.shape}, expected {v.shape}")
        if not np.isfinite(out).all():
            # A bug, never a property of the input: every method is written to stay finite.
            raise FloatingPointError(f"baseline {self.name!r} produced non-finite vertices with params {self.params}")
        return out

    def grid(self) -> list[dict[str, Any]]:
        """Parameter settings for oracle tuning: ``self.params`` with each grid combination applied."""
        spec = _REGISTRY[self.name].grid
        keys = list(spec)
        return [{**self.params, **dict(zip(keys, values))} for values in itertools.product(*spec.values())]

    def bounds(self) -> dict[str, tuple[float, float]]:
        """The range an oracle search may extend each bounded grid axis to (``register_baseline``'s ``bounds``)."""
        return dict(_REGISTRY[self.name].bounds)

    def steps(self) -> str | None:
        """The parameter counting iterations that are prefixes of longer runs (``register_baseline``'s ``steps``), or None."""
        return _REGISTRY[self.name].steps


def create_baseline(name: str, **params: Any) -> Baseline:
    """Build a registered baseline; ``params`` override its defaults.

    Raises
    ------
    KeyError
        Unknown name (the message lists the registered ones).
    TypeError
        A parameter the method does not have.
    """
    if name not in _REGISTRY:
        raise KeyError(f"unknown baseline {name!r}; registered: {', '.join(list_baselines())}")
    defaults = _REGISTRY[name].defaults
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise TypeError(f"baseline {name!r} has no parameters {unknown}; its parameters: {sorted(defaults)}")
    return Baseline(name=name, params={**defaults, **params})


def list_baselines(pattern: str | None = None) -> list[str]:
    """Sorted registered names, optionally filtered by a shell-style ``pattern`` (``"meshlab_*"``)."""
    names = sorted(_REGISTRY)
    return fnmatch.filter(names, pattern) if pattern else names


def core_baselines() -> list[str]:
    """The registered baselines that need no optional package (every name but the ``meshlab_*`` ones)."""
    return [name for name in list_baselines() if not name.startswith("meshlab_")]
