"""The oracle search of ``evaluate tune=search``: axis extension, the coordinate search, and a searched baseline's run."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hypermd.baselines import create_baseline, list_baselines, register_baseline
from hypermd.baselines import registry as registry_module
from hypermd.evaluation import resolve_methods, run_method
from hypermd.evaluation.oracle import MAX_EXTRA, coordinate_search, extend, setting_key
from hypermd.metrics import angular_error


def test_extend_steps_geometrically_within_the_bounds():
    assert extend([5, 10, 20, 40], (1, 160), up=True) == 80
    assert extend([5, 10, 20, 40, 80], (1, 100), up=True) == 100  # clamped to the bound
    assert extend([5, 10, 20, 40, 100], (1, 100), up=True) is None  # at the bound
    assert extend([5, 10, 20, 40], (1, 160), up=False) == 2
    assert extend([2, 5, 10], (1, 160), up=False) == 1
    assert extend([1, 2, 5], (1, 160), up=False) is None
    assert extend([1, 3], (1, 300), up=True) == 9
    assert extend([10, 11], (1, 300), up=True) == 12  # an integer axis moves by at least one
    assert extend([0.25, 0.35, 0.5], (0.05, 1.5), up=True) == 0.7143  # 4 significant digits
    assert extend([0.25, 0.35, 0.5], (0.05, 1.5), up=False) == 0.1786
    assert extend([0.3, 0.5, 0.7], (0.05, 1.0), up=True) == 0.98
    assert extend([0.3, 0.5, 0.98], (0.05, 1.0), up=True) == 1.0
    assert extend([0.0, 0.5], (-1.0, 1.0), up=False) == -0.5  # no geometric step through zero: the end gap
    assert extend([3], (1, 10), up=True) is None


def _product(a: list, b: list) -> list[dict]:
    return [{"a": x, "b": y, "fixed": "k"} for x, y in itertools.product(a, b)]


def test_search_finds_a_minimum_off_the_grid_and_scores_each_setting_once():
    calls = []

    def score(s):
        calls.append(setting_key(s))
        return (np.log2(s["a"]) - np.log2(64)) ** 2 + (s["b"] - 0.2) ** 2 * 10  # minimum at a = 64, b = 0.2

    grid = _product([1, 2, 4], [0.4, 0.6])
    best, value, extra = coordinate_search(grid, {"a": (1, 1000), "b": (0.05, 2.0)}, score)
    assert best["fixed"] == "k" and best["a"] == 64  # 4 -> 8 -> 16 -> 32 -> 64, then 128 is worse
    assert best["b"] == 0.1778  # 0.4 -> 0.2667 -> 0.1778 (0.1185 worse)
    assert len(calls) == len(set(calls))  # every setting once
    assert extra == len(calls) - len(grid) <= MAX_EXTRA
    assert value == pytest.approx(score(best)) and value < min(score(s) for s in grid)


def test_search_stops_at_an_interior_grid_minimum_without_running_anything_more():
    grid = _product([1, 2, 4], [0.2, 0.4, 0.6])
    seen = []
    best, _, extra = coordinate_search(grid, {"a": (1, 100), "b": (0.05, 2.0)}, lambda s: seen.append(s) or (s["a"] - 2) ** 2 + (s["b"] - 0.4) ** 2)
    assert (best["a"], best["b"], extra) == (2, 0.4, 0) and len(seen) == len(grid)


def test_search_ends_at_a_bound_or_at_its_cap():
    grid = _product([1, 2], [0.5])
    best, _, extra = coordinate_search(grid, {"a": (1, 20)}, lambda s: -s["a"])  # better without end
    assert best["a"] == 20 and extra == 4  # 4, 8, 16, 20
    best, _, extra = coordinate_search(grid, {"a": (1, 10**9)}, lambda s: -s["a"], max_extra=3)
    assert best["a"] == 16 and extra == 3
    # an axis without bounds, or with one value, keeps its grid
    best, _, extra = coordinate_search(grid, {"b": (0.05, 1.0)}, lambda s: -s["a"])
    assert best["a"] == 2 and extra == 0
    with pytest.raises(ValueError, match="at least one"):
        coordinate_search([], {}, lambda s: 0.0)


def test_ties_keep_the_grid_choice():
    grid = _product([1, 2, 4], [0.5])
    best, _, extra = coordinate_search(grid, {"a": (1, 100)}, lambda s: 1.0)
    assert best == grid[0] and extra == 0  # a = 1 is at its bound; its upper neighbour (2) is in the grid and no better


def test_registered_bounds_are_checked():
    def fn(vertices, faces, *, k: int = 1, s: float = 0.5, mode: str = "x"):
        return vertices

    try:
        with pytest.raises(TypeError, match="'mode' is not a grid axis"):
            register_baseline("_test_b1", grid={"k": (1, 2), "mode": ("x", "y")}, bounds={"mode": (0, 1)})(fn)
        with pytest.raises(TypeError, match="'s' is not a grid axis"):
            register_baseline("_test_b2", grid={"k": (1, 2), "s": (0.5,)}, bounds={"s": (0.1, 1.0)})(fn)
        with pytest.raises(ValueError, match="does not hold its grid"):
            register_baseline("_test_b3", grid={"k": (1, 2, 8)}, bounds={"k": (1, 4)})(fn)
        register_baseline("_test_b4", grid={"k": (1, 2)}, bounds={"k": (1, 9)})(fn)
        assert create_baseline("_test_b4").bounds() == {"k": (1, 9)}
    finally:
        for name in ("_test_b1", "_test_b2", "_test_b3", "_test_b4"):
            registry_module._REGISTRY.pop(name, None)


@pytest.mark.parametrize("name", list_baselines())
def test_every_bound_holds_its_grid_and_keeps_the_method_running(name):
    b = create_baseline(name)
    for key, (lo, hi) in b.bounds().items():
        values = sorted({s[key] for s in b.grid()})
        assert lo <= values[0] and values[-1] <= hi and lo > 0


def test_a_searched_baseline_goes_on_from_its_grid_and_reuses_a_stored_grid(noisy_box):
    noisy, clean, f = noisy_box
    grids = {"laplacian": {"lamb": [0.3, 0.5], "iterations": [1, 3]}}
    (grid,) = resolve_methods(["laplacian"], tune="grid", grids=grids)
    (search,) = resolve_methods(["laplacian"], tune="search", grids=grids)
    assert (grid.key, search.key) == ("laplacian+grid", "laplacian+search")
    assert search.identity["search"]["bounds"] == {"lamb": [0.05, 1.0], "iterations": [1, 300]}
    assert search.grid_identity() == grid.identity and grid.grid_identity() is None
    plain = run_method(grid, noisy, f, clean)
    alone = run_method(search, noisy, f, clean)
    reused = run_method(search, noisy, f, clean, prior=plain.tuning)
    for out in (alone, reused):  # the search is never worse than its grid, and its mesh is its chosen setting's
        e_a = angular_error(out.vertices, f, clean)
        assert e_a <= angular_error(plain.vertices, f, clean) + 1e-12
        assert e_a == pytest.approx(angular_error(create_baseline("laplacian", **out.params)(noisy, f), f, clean), abs=1e-12)
        assert min(t["E_a"] for t in out.tuning) == pytest.approx(e_a, abs=1e-9)
    assert alone.params == reused.params and len(alone.tuning) == len(reused.tuning) > len(plain.tuning)
    assert [t.get("reused", False) for t in reused.tuning[: len(plain.tuning)]] == [True] * len(plain.tuning)
    assert not any(t.get("reused") for t in alone.tuning + reused.tuning[len(plain.tuning):])
    tried = {t["params"]["iterations"] for t in alone.tuning} | {t["params"]["lamb"] for t in alone.tuning}
    assert tried - {0.3, 0.5, 1, 3}  # something beyond the grid was tried
    with pytest.raises(ValueError, match="'none', 'grid' or 'search'"):
        resolve_methods(["bnf"], tune="widest")


def test_a_setting_that_breaks_the_filter_is_skipped_with_a_warning(noisy_box, caplog):
    noisy, clean, f = noisy_box

    def fragile(vertices, faces, *, steps: int = 1):
        if steps > 4:  # past the grid the filter breaks: a bug the search reports and steps over
            return np.full_like(vertices, np.nan)
        return clean + (vertices - clean) / steps  # better with every step up to there

    try:
        register_baseline("_test_fragile", grid={"steps": (1, 2)}, bounds={"steps": (1, 100)})(fragile)
        (method,) = resolve_methods(["_test_fragile"], tune="search")
        with caplog.at_level("WARNING"):
            out = run_method(method, noisy, f, clean)
    finally:
        registry_module._REGISTRY.pop("_test_fragile", None)
    tried = {t["params"]["steps"]: t for t in out.tuning}
    assert set(tried) >= {1, 2, 4} and out.params["steps"] <= 4 and np.isfinite(out.vertices).all()
    broken = [t for t in out.tuning if t.get("error")]
    assert broken and all(t["E_a"] is None and t["params"]["steps"] > 4 for t in broken)
    assert "oracle tuning of _test_fragile" in caplog.text and "non-finite" in caplog.text
