"""benchmarks/selection_criterion.py: the two criteria, leave-one-mesh-out, and the analysis of a saved search."""

from __future__ import annotations

import json
import math

import pytest
from conftest import load_benchmark


@pytest.fixture(scope="module")
def sel():
    return load_benchmark("selection_criterion")


def _schedule(steps: int) -> dict:
    return {"iterations": 2, "refine_iterations": steps, "refine_sigma_r": 0.1, "refine_flat_angle": 5.0, "refine_light_ratio": 0.0}


def _search() -> dict:
    # Two noise settings per mesh. "big" is at 20 degrees and likes 16 steps; "a" and "b" sit at 1-2 degrees and
    # like none: the mean follows "big", the geometric mean the two small meshes.
    per_case = {
        0: [1.0, 1.0, 2.0, 2.0, 20.0, 20.0],
        16: [1.5, 1.5, 3.0, 3.0, 18.0, 18.0],
    }
    rows = [{"schedule": _schedule(k), "mean_E_a": sum(v) / len(v), "per_case": v} for k, v in per_case.items()]
    return {"meshes": ["a", "b", "big"], "noise": [["gaussian", 0.1], ["gaussian", 0.3]], "settings": rows}


def test_the_mean_follows_the_large_mesh_and_the_geometric_mean_the_small_ones(sel):
    search = _search()
    by_mean = sel.choose(search["settings"], lambda r: sel.CRITERIA["mean"](r["per_case"]))
    by_geo = sel.choose(search["settings"], lambda r: sel.geometric(r["per_case"]))
    assert by_mean["schedule"]["refine_iterations"] == 16  # mean 7.50 against 7.67 for 0 steps
    assert by_geo["schedule"]["refine_iterations"] == 0
    assert sel.geometric([1.0, 4.0]) == pytest.approx(2.0)


def test_leave_one_mesh_out_by_hand(sel):
    lomo = sel.leave_one_mesh_out(_search())
    # without "a": the mean over b, big is 11.0 for 0 steps and 10.5 for 16 -> 16; a then scores 1.5
    # without "b": 10.5 (0) vs 9.75 (16) -> 16; b scores 3.0. Without "big": 1.5 (0) vs 2.25 (16) -> 0; big scores 20.
    mean = lomo["mean"]["per_mesh"]
    assert [mean[m]["schedule"]["refine_iterations"] for m in ("a", "b", "big")] == [16, 16, 0]
    assert [mean[m]["E_a"] for m in ("a", "b", "big")] == [[1.5, 1.5], [3.0, 3.0], [20.0, 20.0]]
    assert lomo["mean"]["mean"] == pytest.approx((1.5 * 2 + 3.0 * 2 + 20.0 * 2) / 6)
    # the geometric mean: without "a", sqrt(2*20)=6.32 (0) vs sqrt(3*18)=7.35 (16) -> 0, and so on: 0 everywhere
    geo = lomo["geomean"]["per_mesh"]
    assert [geo[m]["schedule"]["refine_iterations"] for m in ("a", "b", "big")] == [0, 0, 0]
    assert lomo["geomean"]["geomean"] == pytest.approx(math.exp((2 * math.log(1) + 2 * math.log(2) + 2 * math.log(20)) / 6))


def test_main_analyses_a_saved_search_and_refuses_bad_arguments(sel, tmp_path, capsys):
    path = tmp_path / "search.json"
    path.write_text(json.dumps(_search()))
    assert sel.main(["--search", str(path)]) == 0
    out = capsys.readouterr().out
    assert "chosen by mean    : 2 it, 16 steps" in out and "chosen by geomean : 2 it, 0 steps" in out
    assert "mean without big: 2 it, 0 steps" in out
    for argv, message in [
        ([], "give a zoo MODEL to search, or --search FILE or --merge FILES to analyse"),
        (["some.model", "--search", str(path)], "give a zoo MODEL to search, or --search FILE or --merge FILES to analyse"),
        (["--search", str(path), "--iterations", "3"], "--iterations set what is searched; a saved search has its own"),
        (["--search", str(path), "--grid", "refine_iterations=0,4"], "--grid set what is searched; a saved search has its own"),
    ]:
        with pytest.raises(SystemExit):
            sel.main(argv)
        assert message in capsys.readouterr().err
    one = _search()
    one["meshes"], one["noise"] = ["a"], [["gaussian", 0.1]]
    path.write_text(json.dumps(one))
    with pytest.raises(SystemExit):
        sel.main(["--search", str(path)])
    assert "leaving one mesh out needs at least 2 held-out meshes" in capsys.readouterr().err


def test_geometric_mean_takes_a_perfect_case(sel):
    assert sel.geometric([2.0, 8.0]) == pytest.approx(4.0)
    # statistics.geometric_mean alone raises on an exact 0; the criterion counts it as 1e-9
    assert sel.geometric([0.0, 4.0]) == pytest.approx(math.sqrt(1e-9 * 4.0))


def test_merge_joins_searches_over_other_meshes(sel, tmp_path, capsys):
    whole = _search()
    parts = []
    for meshes, cut in ((["a", "b"], slice(0, 4)), (["big"], slice(4, 6))):
        rows = [{**r, "per_case": r["per_case"][cut]} for r in whole["settings"]]
        parts.append({**whole, "meshes": meshes, "settings": rows[::-1] if meshes == ["big"] else rows})
    merged = sel.merge(parts)
    assert merged["meshes"] == ["a", "b", "big"]
    assert {r["schedule"]["refine_iterations"]: r["per_case"] for r in merged["settings"]} == {
        r["schedule"]["refine_iterations"]: r["per_case"] for r in whole["settings"]
    }
    assert sel.leave_one_mesh_out(merged) == sel.leave_one_mesh_out(whole)
    with pytest.raises(ValueError, match=r"cannot merge: \['big'\] in more than one search"):
        sel.merge([whole, parts[1]])
    with pytest.raises(ValueError, match="different noise cases"):
        sel.merge([parts[0], {**parts[1], "noise": [["gaussian", 0.5]]}])
    with pytest.raises(ValueError, match="different grids"):
        sel.merge([parts[0], {**parts[1], "settings": parts[1]["settings"][:1]}])
    # network passes (the rule's cost) carry over as their mean over all cases: 4 cases at 2.0 and 2 at 3.5 give 2.5
    with_passes = [{**part, "settings": [{**r, "network_passes": p} for r in part["settings"]]}
                   for part, p in zip(parts, (2.0, 3.5))]
    assert {r["network_passes"] for r in sel.merge(with_passes)["settings"]} == {2.5}
    assert all("network_passes" not in r for r in sel.merge([with_passes[0], parts[1]])["settings"])
    paths = [tmp_path / "ab.json", tmp_path / "big.json"]
    for p, part in zip(paths, parts):
        p.write_text(json.dumps(part))
    assert sel.main(["--merge", *map(str, paths)]) == 0
    assert "mean without big: 2 it, 0 steps" in capsys.readouterr().out


def test_short_names_the_network_early_stop_and_the_facet_gate(sel):
    assert sel.short_name(_schedule(16)) == "2 it, 16 steps, sigma_r 0.1, flat 5, light 0"
    assert sel.short_name({**_schedule(16), "network_light_ratio": 1.5}).endswith(", network light 1.5 after 1")
    gated = {**_schedule(16), "iterations": 3, "network_light_ratio": 4.0, "network_light_iterations": 2, "network_facet_angle": 12.0}
    assert sel.short_name(gated) == "3 it, 16 steps, sigma_r 0.1, flat 5, light 0, network light 4 after 2, facet gate 12"
    light = {**_schedule(16), "refine_light_ratio": 2.75, "refine_light_iterations": 4}
    assert sel.short_name(light) == "2 it, 16 steps, sigma_r 0.1, flat 5, light 2.75 (4 steps)"
    old = {k: v for k, v in light.items() if k != "refine_light_iterations"}  # a search saved before the field
    assert sel.short_name(old).endswith("light 2.75 (2 steps)")


def test_where_keeps_the_settings_with_the_given_values(sel, tmp_path, capsys):
    search = _search()
    gated = [{**r, "schedule": {**r["schedule"], "network_light_ratio": 1.5}} for r in search["settings"]]
    both = {**search, "settings": search["settings"] + gated}
    assert sel.where(both, ["network_light_ratio=0"])["settings"] == search["settings"]  # absent reads as 0, the default
    assert sel.where(both, ["network_light_ratio=1.5", "refine_iterations=16"])["settings"] == gated[1:]
    with pytest.raises(SystemExit, match="'sigma' is not a schedule setting"):
        sel.where(both, ["sigma=1"])
    path = tmp_path / "both.json"
    path.write_text(json.dumps(both))
    assert sel.main(["--search", str(path), "--where", "network_light_ratio=1.5"]) == 0
    assert "network light 1.5" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        sel.main(["--search", str(path), "--where", "network_light_ratio=2"])
    assert "no setting of the search has these values" in capsys.readouterr().err


def test_creased_shapes_are_searched_not_analysed(sel, tmp_path, capsys):
    """``--creased N`` adds shapes to a search it runs; with a saved search it is refused, as --fresh is."""
    path = tmp_path / "s.json"
    path.write_text(json.dumps(_search()))
    with pytest.raises(SystemExit):
        sel.main(["--search", str(path), "--creased", "2"])
    assert "--creased set what is searched; a saved search has its own" in capsys.readouterr().err

