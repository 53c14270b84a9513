"""benchmarks/heldout_filters.py: the model's held-out cases from its search record, the filters' oracle runs and
their resume, and the comparison."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import load_benchmark

from hypermd import zoo
from hypermd.baselines.registry import create_baseline
from hypermd.metrics import angular_error
from hypermd.tune import noisy_cases


@pytest.fixture(scope="module")
def hf():
    return load_benchmark("heldout_filters")


CHOSEN = {"iterations": 2, "refine_iterations": 8}


def _entry(search_file: str = "searches/x.json") -> zoo.ZooEntry:
    return zoo.ZooEntry(name="hyper_md.x", arch="hyper_md", kwargs={}, file="hyper_md.x.pt", sha256="s", data="d",
                        noise="n", command="c", metrics={"schedule_validation": {"search_file": search_file, "chosen": CHOSEN}})


def _search(tmp_path, per_case, chosen=CHOSEN):
    (tmp_path / "searches").mkdir(exist_ok=True)
    other = {**chosen, "refine_iterations": 0}
    record = {"meshes": ["a", "b"], "noise": [["gaussian", 0.1], ["impulsive", 0.3]],
              "settings": [{"schedule": other, "mean_E_a": 9.0, "per_case": [9.0] * 4},
                           {"schedule": chosen, "mean_E_a": float(np.mean(per_case)), "per_case": per_case}]}
    (tmp_path / "searches" / "x.json").write_text(json.dumps(record))


def test_model_cases_are_the_chosen_rows_results_in_case_order(hf, tmp_path):
    _search(tmp_path, [1.0, 2.0, 3.0, 4.0])
    cases = hf.model_cases(_entry(), tmp_path)
    # mesh-major, as tune.noisy_cases builds them (the schedule search's order)
    assert cases == {("a", "gaussian", 0.1): 1.0, ("a", "impulsive", 0.3): 2.0,
                     ("b", "gaussian", 0.1): 3.0, ("b", "impulsive", 0.3): 4.0}


def test_model_cases_refuses_a_record_that_does_not_fit(hf, tmp_path):
    _search(tmp_path, [1.0, 2.0, 3.0])
    with pytest.raises(SystemExit, match="3 per-case results for 4 cases"):
        hf.model_cases(_entry(), tmp_path)
    _search(tmp_path, [1.0, 2.0, 3.0, 4.0], chosen={"iterations": 3})
    with pytest.raises(SystemExit, match="no row has hyper_md.x's chosen schedule"):
        hf.model_cases(_entry(), tmp_path)
    bare = zoo.ZooEntry(name="hyper_md.y", arch="hyper_md", kwargs={}, file="f", sha256="s", data="d", noise="n", command="c")
    with pytest.raises(SystemExit, match="no schedule search recorded"):
        hf.model_cases(bare, tmp_path)


def test_filters_keep_their_best_grid_setting_and_a_run_resumes(hf, sphere, tmp_path, monkeypatch):
    vertices, faces = sphere
    noise = [("gaussian", 0.3)]
    out = tmp_path / "record.json"
    record = hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], out)
    (row,) = record["cases"]
    case = noisy_cases([("s", vertices, faces)], noise)[0]
    assert row["noisy"] == pytest.approx(angular_error(case["noisy"], faces, case["clean"]), abs=1e-4)
    # the best of the grid by E_a against the clean mesh, each setting run here as a plain filter
    errors = []
    for setting in create_baseline("laplacian").grid():
        smoothed = create_baseline("laplacian", **setting)(case["noisy"], faces)
        errors.append(angular_error(smoothed, faces, case["clean"]))
    assert row["filters"]["laplacian"]["E_a"] == pytest.approx(min(errors), abs=1e-4)
    assert row["filters"]["laplacian"]["E_a"] < row["noisy"]
    assert json.loads(out.read_text()) == record
    # a second run with one more filter runs only that one
    calls = []
    real = hf.run_method
    monkeypatch.setattr(hf, "run_method", lambda method, *a, **k: calls.append(method.spec) or real(method, *a, **k))
    again = hf.run_filters([("s", vertices, faces)], noise, ["laplacian", "taubin"], out)
    assert calls == ["taubin"]
    assert set(again["cases"][0]["filters"]) == {"laplacian", "taubin"}
    with pytest.raises(SystemExit, match="noise seed 1234, not 7"):
        hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], out, seed=7)


def test_a_searched_record_goes_past_the_grid_and_keeps_to_its_tune(hf, sphere, tmp_path):
    vertices, faces = sphere
    noise = [("gaussian", 0.3)]
    grid = hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], tmp_path / "grid.json")
    searched = hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], tmp_path / "search.json", tune="search")
    (g,), (s,) = grid["cases"], searched["cases"]
    assert searched["tune"] == "search" and s["filters"]["laplacian"]["E_a"] <= g["filters"]["laplacian"]["E_a"]
    assert len(s["filters"]["laplacian"]["tuning"]) > len(g["filters"]["laplacian"]["tuning"]) == len(create_baseline("laplacian").grid())
    with pytest.raises(SystemExit, match="tune=search, not grid"):
        hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], tmp_path / "search.json")
    assert searched["identities"]["laplacian"]["search"]["refine"] == 2
    stale = json.loads((tmp_path / "search.json").read_text())
    del stale["identities"]  # a record of the search before its identity was stored: never resumed into
    (tmp_path / "stale.json").write_text(json.dumps(stale))
    with pytest.raises(SystemExit, match="laplacian was recorded with no method identity"):
        hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], tmp_path / "stale.json", tune="search")
    stale["identities"] = {"laplacian": {**searched["identities"]["laplacian"], "search": {}}}
    (tmp_path / "stale.json").write_text(json.dumps(stale))
    with pytest.raises(SystemExit, match="another method identity"):
        hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], tmp_path / "stale.json", tune="search")
    bare = json.loads((tmp_path / "grid.json").read_text())
    del bare["identities"]  # a grid record from before: resumed as it is
    (tmp_path / "bare.json").write_text(json.dumps(bare))
    assert hf.run_filters([("s", vertices, faces)], noise, ["laplacian"], tmp_path / "bare.json")["cases"] == grid["cases"]


def test_compare_counts_cases_where_the_model_is_ahead(hf):
    model = {("a", "gaussian", 0.1): 1.0, ("a", "gaussian", 0.3): 2.0, ("b", "gaussian", 0.1): 5.0}
    record = {"cases": [
        {"mesh": "a", "kind": "gaussian", "level": 0.1, "shape": "simple", "noisy": 9.0,
         "filters": {"bnf": {"E_a": 0.8}, "gnf": {"E_a": 1.2}}},
        {"mesh": "a", "kind": "gaussian", "level": 0.3, "shape": "simple", "noisy": 19.0,
         "filters": {"bnf": {"E_a": 3.0}, "gnf": {"E_a": 2.5}}},
        {"mesh": "b", "kind": "gaussian", "level": 0.1, "shape": "complex", "noisy": 8.0,
         "filters": {"bnf": {"E_a": 6.0}}},
        {"mesh": "c", "kind": "gaussian", "level": 0.1, "shape": "complex", "noisy": 8.0,  # the model has no such case
         "filters": {"bnf": {"E_a": 6.0}}},
    ]}
    result = hf.compare(model, record)
    assert [(r["mesh"], r["best"], r["margin"]) for r in result["rows"]] == [("a", "bnf", -0.2), ("a", "gnf", 0.5), ("b", "bnf", 1.0)]
    groups = result["groups"]
    assert groups["all"] == {"cases": 3, "model": pytest.approx(8 / 3), "best_filter": pytest.approx(9.3 / 3), "ahead": 2}
    assert groups["shape simple"]["ahead"] == 1 and groups["shape complex"]["cases"] == 1
    assert groups["noise gaussian 0.1"] == {"cases": 2, "model": 3.0, "best_filter": pytest.approx(3.4), "ahead": 1}
    text = hf.table(result, "hyper_md.x")
    assert "a                        simple   gaussian 0.1" in text and "2 of 3" in text
