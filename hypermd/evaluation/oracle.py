"""Oracle search: a baseline's grid, then each axis carried past its end while the best setting sits there.

``evaluate tune=grid`` keeps the best setting of a baseline's fixed grid. On
the paper's test sets that best often lies at the end of an axis (every one of
the 23 BNF cases at the end of ``sigma_r`` or ``outer_iterations`` in
``docs/results.md``, 2026-12-25), so the grid understates the method: a
reviewer asks for the oracle to be an oracle. ``tune=search`` starts from the
same grid and then runs a coordinate search (:func:`coordinate_search`): for
each bounded axis (``register_baseline(..., bounds=...)``) it tries the best
setting's two neighbours on that axis, the other parameters held; past the
last value tried it steps on geometrically (the ratio of the axis's two
outermost values there; integers at least by one), clamped to the axis's
bounds; it moves to a neighbour that scores lower and repeats until no
neighbour does, an axis reaches its bound, or ``max_extra`` settings beyond the
grid have run. The result is a local minimum of E_a on the ladder of values,
so a choice left at the end of what was tried sits at a bound or at the cap
(the grid-edge table of the report lists them).

Two refinements (2026-12-25, second session). An iteration count whose runs
are prefixes of one another (``register_baseline(..., steps=...)``: BNF's outer
iterations, GNF's, BMF's passes) is not searched on a ladder: for each setting
of the other parameters one run goes on to the axis's bound and every count on
the way is scored (:class:`StepWatch`). It runs at least to the grid's largest
count (so it never scores a count of the grid worse than the grid did) and
stops early once E_a has not fallen by :data:`STEP_TOLERANCE` for
max(:data:`STEP_PATIENCE`, :data:`STEP_SHARE` x the best count so far)
iterations: a run of a filter that is still improving costs at most 4x its
best count, where the ladder 5, 10, 20, 40, 80, ... ran about 2x the largest
count it tried, for a best count only within a factor of 2. E_a along the
iterations is not always unimodal: on CAD parts at a small range sigma it
dips after tens of iterations, rises and falls again over hundreds (the
published twelve at BNF ``sigma_r`` 0.18: 5.25 at 88, 5.15 at 160, 4.92 at
320, 4.51 at 640), which a patience of half the best count missed; three
times it does not there. And once the coordinate moves stop, ``refine``
rounds try the midpoints between the best value and its neighbours on each
axis (geometric for positive values; integers rounded, when one lies
strictly between), moving where lower: each round halves the ladder's step
(BNF's ``sigma_r`` 0.35 -> 0.5 becomes 0.42, then 0.38 or 0.46).

Choices (the paper is silent beyond "fine-tuned parameters on each mesh"):
coordinate moves rather than a denser product, because a product grows with
the power of the axes while the best setting of these filters moves along one
axis at a time (the iterations at high noise, the range sigma on sharp
shapes); ties keep the setting found first (the grid's order), so a search
never changes a grid result it cannot improve.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

#: Settings a search may run beyond its grid, per case (the grids hold 12): bounds the cost of an axis with no minimum
#: in range (12 stopped 9 of the paper sets' 92 searches, 2026-12-25; CAD parts want hundreds of filter iterations).
MAX_EXTRA = 24
#: Significant digits of an extended float value (0.1786, not 0.17857142857142858).
DIGITS = 4
#: Midpoint rounds after the coordinate moves (``tune=search``).
REFINE = 2
#: A steps run stops once E_a has not fallen by STEP_TOLERANCE degrees for max(STEP_PATIENCE, STEP_SHARE x the best
#: step) iterations (module docstring), and not before the grid's largest count.
STEP_TOLERANCE = 1e-4
STEP_PATIENCE = 10
STEP_SHARE = 3.0


def setting_key(setting: Mapping[str, Any]) -> tuple:
    """A hashable, order-free key of a parameter setting."""
    return tuple(sorted(setting.items()))


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def extend(ladder: Sequence[float], bounds: tuple[float, float], up: bool) -> float | None:
    """The next value past the end of a sorted ``ladder`` (``up``: past its largest), or None at the bound.

    The step is geometric, the ratio of the two outermost values at that end
    (``(5, 10, 20, 40)`` goes on to 80 and down to 2); an all-integer ladder
    stays integer and moves by at least one; the value is clamped to
    ``bounds``, and a ladder already at its bound gives None.
    """
    if len(ladder) < 2:
        return None
    lo, hi = bounds
    end, inner = (ladder[-1], ladder[-2]) if up else (ladder[0], ladder[1])
    if end <= 0 or inner <= 0:  # geometric steps need positive values; an additive step of the end gap then
        value = end + (end - inner)
    else:
        value = end * (end / inner)
    if _numeric(ladder) and all(isinstance(v, int) for v in ladder):
        value = max(end + 1, round(value)) if up else min(end - 1, round(value))
        value = int(min(max(value, math.ceil(lo)), math.floor(hi)))
    else:
        value = min(max(value, lo), hi)
        value = float(f"{value:.{DIGITS}g}")
    if (up and value <= end) or (not up and value >= end):
        return None
    return value


def between(a: float, b: float) -> float | None:
    """The midpoint of two values of an axis (geometric when both are positive), or None when none lies strictly between.

    Integers give an integer; floats are rounded to :data:`DIGITS` significant digits.
    """
    lo, hi = min(a, b), max(a, b)
    value = math.sqrt(lo * hi) if lo > 0 else (lo + hi) / 2
    if isinstance(a, int) and isinstance(b, int):
        value = round(value)
    else:
        value = float(f"{value:.{DIGITS}g}")
    return value if lo < value < hi else None


def coordinate_search(
    grid: Sequence[Mapping[str, Any]],
    bounds: Mapping[str, tuple[float, float]],
    score: Callable[[dict[str, Any]], float],
    max_extra: int = MAX_EXTRA,
    refine: int = 0,
) -> tuple[dict[str, Any], float, int]:
    """The best setting found from ``grid`` by coordinate moves on the ``bounds`` axes (module docstring).

    Parameters
    ----------
    grid
        Full parameter settings, scored first in their order.
    bounds
        ``{param: (low, high)}`` of the axes the search may extend; other parameters keep the values the grid gives.
    score
        E_a of a setting (lower is better); called once per distinct setting.
    max_extra
        Most settings scored beyond the grid by the coordinate moves.
    refine
        Midpoint rounds after the moves (module docstring): at most two
        settings per axis and round, beyond ``max_extra``.

    Returns
    -------
    best, its score, the number of settings scored beyond the grid.
    """
    if not grid:
        raise ValueError("an oracle search needs at least one grid setting")
    scores: dict[tuple, float] = {}

    def scored(setting: dict[str, Any]) -> float:
        key = setting_key(setting)
        if key not in scores:
            scores[key] = float(score(dict(setting)))
        return scores[key]

    best = dict(grid[0])
    for setting in grid:
        if scored(dict(setting)) < scored(best):
            best = dict(setting)
    axes = [a for a in bounds if a in best and _numeric([s[a] for s in grid]) and len({s[a] for s in grid}) > 1]
    ladders = {a: sorted({s[a] for s in grid}) for a in axes}
    extra, moved = 0, True
    while moved:
        moved = False
        for axis in axes:
            ladder = ladders[axis]
            at = ladder.index(best[axis])
            for up in (False, True):
                step = at + (1 if up else -1)
                if 0 <= step < len(ladder):
                    value = ladder[step]
                else:
                    value = extend(ladder, bounds[axis], up)
                    if value is None:
                        continue
                candidate = {**best, axis: value}
                if setting_key(candidate) not in scores:
                    if extra >= max_extra:
                        continue
                    extra += 1
                    if value not in ladder:
                        bisect.insort(ladder, value)
                if scored(candidate) < scored(best):
                    best, moved = candidate, True
                    break  # re-read the ladder around the new best
            if moved:
                break
    for _ in range(refine):
        for axis in axes:
            ladder = ladders[axis]
            at = ladder.index(best[axis])
            candidates = [ladder[j] for j in (at - 1, at + 1) if 0 <= j < len(ladder)]
            for value in [v for v in (between(best[axis], c) for c in candidates) if v is not None]:
                candidate = {**best, axis: value}
                if setting_key(candidate) not in scores:
                    extra += 1
                    bisect.insort(ladder, value)
                if scored(candidate) < scored(best):
                    best = candidate
                    break
    return best, scores[setting_key(best)], extra


def profiles(grid: Sequence[Mapping[str, Any]], axis: str) -> list[dict[str, Any]]:
    """The settings of ``grid`` without ``axis``, each once, in the grid's order (a steps run covers the axis)."""
    out: dict[tuple, dict[str, Any]] = {}
    for setting in grid:
        rest = {k: v for k, v in setting.items() if k != axis}
        out.setdefault(setting_key(rest), rest)
    return list(out.values())


class StepWatch:
    """The best iteration count of one run along a steps axis, scored as it goes (module docstring).

    Pass as the run's ``observe``: each call scores the vertices after one
    more iteration and says whether to stop. A non-finite score (a filter
    that broke) stops the run; the counts before it stand.

    Parameters
    ----------
    score
        E_a of the vertices after an iteration.
    low
        The least count that may be chosen (the axis's lower bound).
    least
        The run goes on at least this far (the grid's largest count).
    keep
        Called as ``keep(step, vertices)`` when ``step`` becomes the best count (to copy the mesh).
    patience, share
        The run stops after max(``patience``, ``share`` x the best count) iterations without a fall
        (default :data:`STEP_PATIENCE`, :data:`STEP_SHARE`; other values replay a recorded trajectory under
        another rule, ``runs/steps_rule/simulate.py``).
    """

    def __init__(
        self, score: Callable[[Any], float], low: int = 1, least: int = 0, keep: Callable[[int, Any], None] | None = None,
        patience: int = STEP_PATIENCE, share: float = STEP_SHARE,
    ) -> None:
        self.score, self.low, self.least, self.keep = score, int(low), int(least), keep
        self.patience, self.share = int(patience), float(share)
        self.best, self.step, self.broken = math.inf, 0, False
        self.trajectory: list[float] = []

    def __call__(self, step: int, vertices: Any) -> bool:
        value = float(self.score(vertices))
        self.trajectory.append(value)
        if not math.isfinite(value):
            self.broken = True
            return True
        if step >= self.low and value < self.best - STEP_TOLERANCE:
            self.best, self.step = value, step
            if self.keep is not None:
                self.keep(step, vertices)
        patience = max(self.patience, math.ceil(self.share * self.step))
        return self.step > 0 and step >= self.least and step - self.step >= patience
