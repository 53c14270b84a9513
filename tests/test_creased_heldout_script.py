"""benchmarks/creased_heldout.py: its table and the merge with another search (on hand-made records; the search
and filters steps run the model and the oracle grids, minutes each)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import load_benchmark

from hypermd import zoo
from hypermd.tune import TUNING_NOISE, choose_schedule


@pytest.fixture(scope="module")
def ch():
    return load_benchmark("creased_heldout")


def _search(ch, meshes: list[str], scores: dict[str, list[float]], passes: dict[str, float]) -> dict:
    """A search record with one row per variant of the default's chosen schedule (per-case E_a given)."""
    chosen = dict(zoo.entries()[ch.MODEL].metrics["schedule_validation"]["chosen"])
    variants = {"chosen": chosen, "two": {**chosen, "iterations": 2}, "ungated": {**chosen, "network_light_ratio": 0.0},
                "r15": {**chosen, "network_light_ratio": 1.5}, "norefine": {**chosen, "refine_iterations": 0}}
    settings = [{"schedule": variants[k], "mean_E_a": round(float(np.mean(v)), 4), "per_case": v,
                 "network_passes": passes[k]} for k, v in scores.items()]
    return {"meshes": meshes, "noise": [list(n) for n in TUNING_NOISE],
            "settings": sorted(settings, key=lambda r: r["mean_E_a"])}


def test_table_compares_the_chosen_schedule_with_filters_variants_and_the_merged_rule(ch):
    n = 2 * len(TUNING_NOISE)
    scores = {"chosen": [2.0] * n, "two": [1.8] * n, "ungated": [2.2] * n, "r15": [2.1] * n, "norefine": [3.0] * n}
    passes = {"chosen": 2.5, "two": 2.0, "ungated": 3.0, "r15": 2.8, "norefine": 2.5}
    record = _search(ch, ["creased_a", "creased_b"], scores, passes)
    cases = [{"mesh": m, "kind": k, "level": lv, "shape": "complex", "faces": 100, "noisy": 9.0,
              "filters": {"bnf": {"E_a": 1.9 if m == "creased_a" else 2.5}, "taubin": {"E_a": 2.6}}}
             for m in record["meshes"] for k, lv in TUNING_NOISE]
    filters = {"seed": 1234, "cases": cases}
    # the other search: the chosen schedule best there, two passes worse, so together the rule's pick moves
    other = _search(ch, ["cad"], {k: [v[0] * (0.8 if k == "chosen" else 1.0)] * len(TUNING_NOISE) for k, v in scores.items()},
                    passes)
    text = ch.table(ch.MODEL, record, filters, other)
    # per case: the chosen schedule's 2.0 against bnf's 1.9 (creased_a, behind) or 2.5 (creased_b, ahead)
    assert "bnf" in text and "-0.10" in text and "+0.50" in text
    assert "all" in text and "4 of 8" in text
    lines = {line.split("  ")[0].strip(): line for line in text.splitlines()}
    assert lines["two passes"].split()[-3:] == ["1.800", "1.800", "2.00"]
    assert lines["the stored schedule"].split()[-3:] == ["2.000", "2.000", "2.50"]
    assert "oracle filters alone: bnf\u2020 2.200, taubin\u2020 2.600" in text
    # the rule: on `other` alone the chosen schedule (1.6) wins; with the creased shapes two passes do
    assert "1 meshes     picks 3 it" in text
    merged = ch.merge([other, record])
    assert merged["meshes"] == ["cad", "creased_a", "creased_b"]
    two = next(r for r in merged["settings"] if r["schedule"]["iterations"] == 2)
    assert two["mean_E_a"] == pytest.approx(1.8) and len(two["per_case"]) == 3 * len(TUNING_NOISE)
    assert choose_schedule(merged)["iterations"] == 2
    assert "3 meshes     picks 2 it" in text


def test_table_names_a_missing_schedule(ch):
    record = {"meshes": ["a"], "noise": [list(n) for n in TUNING_NOISE], "settings": []}
    with pytest.raises(SystemExit, match="no row of the search has the schedule"):
        ch.table(ch.MODEL, record, {"cases": []}, None)


def test_creased_shapes_are_the_generators(ch):
    from hypermd.data.synthetic import generate_creased_shape
    from hypermd.publish import CREASED_FACES, creased_shapes

    shapes = creased_shapes(ch.SEED, 1, first=1)
    name, v, f = generate_creased_shape(1, ch.SEED, *CREASED_FACES)
    assert [s[0] for s in shapes] == [name] and np.array_equal(shapes[0][1], v)
    assert CREASED_FACES[0] <= len(f) <= CREASED_FACES[1] and ch.FACES == CREASED_FACES
    json.dumps(ch.GRID)  # the grid is recorded in the search's `how`
