"""Steps axes of the oracle search: runs that pass through every shorter run, the step watch, midpoint rounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from hypermd.baselines import create_baseline, list_baselines, register_baseline
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.baselines import registry as registry_module
from hypermd.evaluation import resolve_methods, run_method
from hypermd.evaluation.oracle import STEP_PATIENCE, STEP_SHARE, STEP_TOLERANCE, StepWatch, between, coordinate_search, profiles
from hypermd.evaluation.tables import grid_edges
from hypermd.inference import Schedule, refine
from hypermd.metrics import angular_error

STEPPED = [name for name in list_baselines() if create_baseline(name).steps()]


def test_the_iterative_filters_declare_their_steps():
    assert {name: create_baseline(name).steps() for name in STEPPED} == {"bmf": "iterations", "bnf": "outer_iterations", "gnf": "iterations"}
    assert all("observe" not in create_baseline(name).params for name in list_baselines())


@pytest.mark.parametrize("name", STEPPED)
def test_a_steps_run_passes_through_every_shorter_run_and_stops_when_told(name, noisy_box):
    noisy, _, f = noisy_box
    axis = create_baseline(name).steps()
    seen = {}

    def observe(step, v):
        seen[step] = np.array(v)
        return step == 4

    out = create_baseline(name, **{axis: 9})(noisy, f, observe=observe)
    assert sorted(seen) == [1, 2, 3, 4]
    np.testing.assert_array_equal(out, seen[4])
    for k in (1, 4):
        np.testing.assert_allclose(seen[k], create_baseline(name, **{axis: k})(noisy, f), rtol=0, atol=1e-12)


def test_steps_are_checked_when_registered_and_when_observed(noisy_box):
    noisy, _, f = noisy_box

    def counted(vertices, faces, *, k: int = 1, s: float = 0.5, observe=None):
        return vertices

    def blind(vertices, faces, *, k: int = 1):
        return vertices

    try:
        with pytest.raises(TypeError, match="'s' is not a bounded grid axis of integers"):
            register_baseline("_test_s1", grid={"k": (1, 2), "s": (0.5, 0.6)}, bounds={"s": (0.1, 1.0)}, steps="s")(counted)
        with pytest.raises(TypeError, match="'k' is not a bounded grid axis"):
            register_baseline("_test_s2", grid={"k": (1, 2)}, steps="k")(counted)
        with pytest.raises(TypeError, match="takes no keyword-only observe=None"):
            register_baseline("_test_s3", grid={"k": (1, 2)}, bounds={"k": (1, 9)}, steps="k")(blind)
        register_baseline("_test_s4", grid={"k": (1, 2)}, bounds={"k": (1, 9)}, steps="k")(counted)
        assert create_baseline("_test_s4").params == {"k": 1, "s": 0.5}
    finally:
        for name in ("_test_s1", "_test_s2", "_test_s3", "_test_s4"):
            registry_module._REGISTRY.pop(name, None)
    with pytest.raises(TypeError, match="'laplacian' has no steps axis"):
        create_baseline("laplacian")(noisy, f, observe=lambda k, v: False)


def _watch(values, low=1, least=0, **rule):
    watch = StepWatch(lambda e: e, low=low, least=least, **rule)
    for step, value in enumerate(values, 1):
        if watch(step, value):
            break
    return watch


def test_the_step_watch_keeps_the_best_count_and_stops_after_its_patience():
    watch = _watch([5.0, 4.0, 3.0, 2.0, 1.0] + [1.0 - STEP_TOLERANCE / 2] * 200)  # a plateau: a fall below the tolerance is none
    assert (watch.step, watch.best) == (5, 1.0)
    assert len(watch.trajectory) == 5 + max(STEP_PATIENCE, math.ceil(STEP_SHARE * 5))
    rising = [3.0, 2.0] + [2.5] * 30 + [1.0]  # a second dip past the patience is not seen ...
    assert _watch(rising).step == 2 and len(_watch(rising).trajectory) == 2 + STEP_PATIENCE
    assert _watch(rising, least=len(rising)).step == len(rising)  # ... unless the run must go that far (the grid's top)
    assert _watch([1.0, 2.0, 0.5, 3.0], low=2).step == 3  # counts below the axis's bound are never chosen
    broken = _watch([3.0, 2.0, float("nan"), 1.0])
    assert broken.broken and broken.step == 2 and len(broken.trajectory) == 3
    falling = [10.0 - k for k in range(8)] + [3.0] * 40  # best count 8, then a plateau
    assert len(_watch(falling, patience=4, share=2.0).trajectory) == 8 + 16  # another rule: max(4, 2 x 8)
    assert len(_watch(falling, patience=20, share=1.0).trajectory) == 8 + 20  # max(20, 1 x 8)
    assert len(_watch(falling).trajectory) == 8 + max(STEP_PATIENCE, math.ceil(STEP_SHARE * 8))


def test_between_gives_the_midpoint_or_none():
    assert between(1, 3) == 2 and between(3, 1) == 2 and between(10, 40) == 20
    assert between(1, 2) is None and between(5, 5) is None
    assert between(0.35, 0.5) == 0.4183  # geometric, 4 significant digits
    assert between(0.0, 0.5) == 0.25 and between(-1.0, 1.0) == 0.0  # not both positive: arithmetic


def test_midpoint_rounds_find_a_minimum_between_ladder_values():
    grid = [{"b": x, "fixed": 1} for x in (0.25, 0.35, 0.5)]
    bounds = {"b": (0.05, 1.5)}

    def score(s):
        return (math.log(s["b"]) - math.log(0.41)) ** 2

    best, _, extra = coordinate_search(grid, bounds, score)
    assert best["b"] == 0.35 and extra == 0  # an interior minimum of the grid: the moves end there
    calls = []
    best, value, extra = coordinate_search(grid, bounds, lambda s: calls.append(s["b"]) or score(s), refine=2)
    # round 1: 0.2958 (worse), 0.4183 (better: moved); round 2 around 0.4183: 0.3826, 0.4573 (both worse)
    assert best["b"] == 0.4183 and extra == 4 and calls[3:] == [0.2958, 0.4183, 0.3826, 0.4573]
    assert len(calls) == len(set(calls)) and value == pytest.approx(score(best))


def test_profiles_drop_the_steps_axis_once_per_setting():
    grid = [{"s": s, "k": k} for s in (0.2, 0.3) for k in (5, 10)]
    assert profiles(grid, "k") == [{"s": 0.2}, {"s": 0.3}]


def test_a_searched_steps_axis_scores_every_count_from_one_run(noisy_box):
    noisy, clean, f = noisy_box
    (method,) = resolve_methods(["bnf"], tune="search", grids={"bnf": {"sigma_r": [0.35], "outer_iterations": [2, 4]}})
    assert method.identity["search"]["steps"]["axis"] == "outer_iterations"
    assert method.bounds["outer_iterations"] == (1, 2000)
    method.bounds["outer_iterations"] = (1, 40)  # a short run: the reference below runs every count on its own
    out = run_method(method, noisy, f, clean)
    (entry,) = out.tuning  # one sigma_r, no other axis: one run
    steps = entry["steps"]
    assert steps["bounds"] == [1, 40] and steps["run"] == len(steps["trajectory"]) >= 4
    reference = [angular_error(create_baseline("bnf", sigma_r=0.35, outer_iterations=k)(noisy, f), f, clean) for k in range(1, steps["run"] + 1)]
    np.testing.assert_allclose(steps["trajectory"], reference, rtol=0, atol=5.1e-5)  # each count's E_a, as its own run gives it
    chosen = out.params["outer_iterations"]
    assert chosen == entry["params"]["outer_iterations"] and reference[chosen - 1] <= min(reference) + STEP_TOLERANCE
    if steps["stopped"] == "patience":
        assert steps["run"] - chosen == max(STEP_PATIENCE, math.ceil(STEP_SHARE * chosen))
    else:
        assert steps["stopped"] == "bound" and steps["run"] == 40
    np.testing.assert_allclose(out.vertices, create_baseline("bnf", **out.params)(noisy, f), rtol=0, atol=1e-12)
    assert 0 < out.seconds <= entry["seconds"]  # the filter's time to the chosen count, within the whole run's


def test_a_steps_run_that_breaks_keeps_the_counts_before(noisy_box, caplog):
    noisy, clean, f = noisy_box

    def fragile(vertices, faces, *, steps: int = 1, observe=None):
        v = vertices
        for step in range(1, steps + 1):
            v = np.full_like(vertices, np.nan) if step > 6 else clean + (vertices - clean) / (step + 1)
            if observe is not None and observe(step, v):
                break
        return v

    try:
        register_baseline("_test_fragile_steps", grid={"steps": (1, 2)}, bounds={"steps": (1, 100)}, steps="steps")(fragile)
        (method,) = resolve_methods(["_test_fragile_steps"], tune="search")
        out = run_method(method, noisy, f, clean)
    finally:
        registry_module._REGISTRY.pop("_test_fragile_steps", None)
    (entry,) = out.tuning
    assert entry["steps"]["stopped"] == "broken" and entry["steps"]["run"] == 7 and entry["steps"]["trajectory"][-1] is None
    assert out.params["steps"] == 6 and np.isfinite(out.vertices).all()


def test_grid_edges_of_a_steps_axis_are_its_bounds():
    def entry(s, k):
        return {"params": {"s": s, "k": k}, "E_a": 1.0, "steps": {"axis": "k", "bounds": [1, 100]}}

    tuning = [entry(0.3, 12), entry(0.5, 100)]
    assert grid_edges({"tuning": tuning, "params": {"s": 0.3, "k": 12}}) == [("s", 0.3, "lowest")]
    assert grid_edges({"tuning": tuning, "params": {"s": 0.5, "k": 100}}) == [("s", 0.5, "highest"), ("k", 100, "highest")]


def test_a_callback_stops_guided_filtering_but_never_a_refinement(noisy_box):
    noisy, _, f = noisy_box
    calls = []
    GuidedFiltering(f, len(noisy))(noisy, lambda n, v: n, 0.35, 5, 2, callback=lambda k, v: calls.append(k) or k == 2)
    assert calls == [1, 2]
    calls.clear()
    guidance = trimesh.Trimesh(noisy, f, process=False).face_normals
    refine(noisy, f, guidance, Schedule(refine_iterations=3), callback=lambda k, v: calls.append(k) or True)
    assert calls == [1, 2, 3]
