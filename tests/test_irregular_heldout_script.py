"""benchmarks/irregular_heldout.py: its shapes, the models part on a tiny zoo (resumed, checked) and its table on
hand-made records (the real parts run mid-preset models and the filters' oracle grids, minutes each)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import load_benchmark

from hypermd import zoo
from hypermd.data.synthetic.checks import defect
from hypermd.export import save_model
from hypermd.models import create_model
from hypermd.tune import TUNING_NOISE, measure_schedule


@pytest.fixture(scope="module")
def ih():
    return load_benchmark("irregular_heldout")


def test_shapes_are_unseen_flipped_and_paired_with_their_regular_selves(ih, monkeypatch):
    import hypermd.publish as publish

    monkeypatch.setattr(ih, "COUNT", 1)
    regular, irregular, graded = ih.shapes("regular"), ih.shapes(), ih.shapes("graded")
    assert [n for n, _, _ in regular] == ["creased_grooved_000000_s1", "cad_box_000000_s1"]
    assert [n for n, _, _ in irregular] == [n + "_irregular" for n, _, _ in regular]
    assert [n for n, _, _ in graded] == [n + "_graded_irregular" for n, _, _ in regular]
    assert ih.SEED == publish.UNSEEN_SEED
    for (_, v, f), (_, w, g) in zip(regular, graded, strict=True):
        assert np.array_equal(w[: len(v)], v) and len(g) > 1.3 * len(f) and defect(w, g) is None
    with pytest.raises(ValueError, match="connectivity must be one of"):
        ih.shapes("remeshed")
    for (_, v, f), (_, w, g) in zip(regular, irregular, strict=True):
        assert np.array_equal(v, w) and f.shape == g.shape and defect(w, g) is None
        assert (np.sort(f, axis=1) != np.sort(g, axis=1)).any(axis=1).mean() > 0.3


def _tiny_zoo(tmp_path, monkeypatch, names):
    torch.manual_seed(0)
    for name in names:
        path = save_model(tmp_path / f"{name}.pt", create_model("gcn_denoiser"), "gcn_denoiser", {},
                          {"iterations": 1, "vertex_iterations": 3, "refine_iterations": 1})
        zoo.add_entry(zoo.ZooEntry(name=name, arch="gcn_denoiser", kwargs={}, file=path.name, sha256=zoo.sha256_of(path),
                                   data="none", noise="none", command="test"), tmp_path)
    monkeypatch.setattr(zoo, "ZOO_DIR", tmp_path)


def test_models_part_measures_each_stored_schedule_once_and_keeps_its_record(ih, tmp_path, monkeypatch, sphere):
    _tiny_zoo(tmp_path, monkeypatch, ["gcn_denoiser.a", "gcn_denoiser.b"])
    v, f = sphere
    monkeypatch.setattr(ih, "shapes", lambda connectivity="flipped": [("ball", v, f)])
    calls = []

    def one_case(net, meshes, schedule, **k):
        calls.append(schedule)
        return measure_schedule(net, meshes, schedule, **{"noise": [("gaussian", 0.3)], **k})

    monkeypatch.setattr(ih, "measure_schedule", one_case)
    out = tmp_path / "runs" / "models.json"
    ih.main(["models", str(out), "--models", "gcn_denoiser.a"])
    ih.main(["models", str(out), "--models", "gcn_denoiser.a", "gcn_denoiser.b"])  # a is in the record: skipped
    assert len(calls) == 2 and calls[0]["iterations"] == 1 and calls[0]["refine_iterations"] == 1
    # a retuned schedule is measured again, the other model is not
    import dataclasses

    zoo.update_entry("gcn_denoiser.a", lambda e: dataclasses.replace(e, denoise={**e.denoise, "refine_iterations": 2}), tmp_path)
    ih.main(["models", str(out), "--models", "gcn_denoiser.a", "gcn_denoiser.b"])
    assert len(calls) == 3 and calls[2]["refine_iterations"] == 2
    record = json.loads(out.read_text())
    assert list(record["models"]) == ["gcn_denoiser.a", "gcn_denoiser.b"] and record["connectivity"] == "flipped"
    cases = ih.model_cases(record, "gcn_denoiser.a")
    assert list(cases) == [("ball", "gaussian", 0.3)] and 0 < cases[("ball", "gaussian", 0.3)] < 90
    with pytest.raises(SystemExit, match="recorded with flipped shapes, not regular"):
        ih.main(["models", str(out), "--models", "gcn_denoiser.a", "--connectivity", "regular"])
    with pytest.raises(SystemExit, match="no model 'other' in the record"):
        ih.model_cases(record, "other")


def test_table_groups_by_noise_and_compares_models_case_by_case(ih):
    noise = [list(n) for n in TUNING_NOISE]
    schedule = {"iterations": 2, "refine_iterations": 4}

    def run(scores):
        row = {"schedule": schedule, "mean_E_a": float(np.mean(scores)), "per_case": scores}
        return {"sha256": "x", "schedule": schedule, "meshes": ["m"], "noise": noise, "settings": [row]}

    record = {"connectivity": "flipped", "models": {"ref": run([2.0, 3.0, 4.0, 2.0]), "new": run([1.5, 3.5, 3.0, 1.0])}}
    filters = {"seed": 1234, "cases": [
        {"mesh": "m", "kind": k, "level": lv, "shape": "simple", "faces": 10, "noisy": 9.0, "filters": {"bnf": {"E_a": 2.5}}}
        for k, lv in TUNING_NOISE]}
    text = ih.table(record, filters, "ref")
    first = next(line for line in text.splitlines() if line.startswith("noise gaussian 0.1"))
    assert "flipped (irregular)" in text
    assert first.split()[3:6] == ["1", "2.500", "2.000"]  # gaussian 0.1: one case, best filter, ref
    all_line = next(line for line in text.splitlines() if line.startswith("all"))
    assert all_line.split()[1:4] == ["4", "2.500", "2.750"] and all_line.count("( 2 of  4)") == 2
    # new - ref per case: -0.5, +0.5, -1.0, -1.0
    assert "-0.500 ± 0.354, lower on 3 of 4" in text


def test_table_joins_the_models_of_several_records_and_refuses_to_mix_connectivities(ih, tmp_path, capsys):
    noise = [list(n) for n in TUNING_NOISE]
    schedule = {"iterations": 2}

    def record(name, scores, connectivity="flipped"):
        row = {"schedule": schedule, "mean_E_a": float(np.mean(scores)), "per_case": scores}
        run = {"sha256": "x", "schedule": schedule, "meshes": ["m"], "noise": noise, "settings": [row]}
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps({"connectivity": connectivity, "models": {name: run}}))
        return str(path)

    filters = tmp_path / "filters.json"
    filters.write_text(json.dumps({"seed": 1234, "cases": [
        {"mesh": "m", "kind": k, "level": lv, "shape": "simple", "faces": 10, "noisy": 9.0, "filters": {"gnf": {"E_a": 3.0}}}
        for k, lv in TUNING_NOISE]}))
    ih.main(["table", record("ref", [2.0] * 4), record("new", [1.0, 2.0, 3.0, 4.0]), str(filters), "--reference", "ref"])
    text = capsys.readouterr().out
    assert "ref" in text.splitlines()[2] and "new" in text.splitlines()[2]
    assert "+0.500 ± 0.645, lower on 1 of 4" in text
    with pytest.raises(SystemExit, match=r"mix connectivities \(\['flipped', 'regular'\]\)"):
        ih.main(["table", record("ref", [2.0] * 4), record("reg", [2.0] * 4, "regular"), str(filters)])
    with pytest.raises(SystemExit, match="table needs MODELS.json"):
        ih.main(["table", str(filters)])
