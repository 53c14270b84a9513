"""Schedule tuning on held-out meshes, and the one seed rule of synthetic noise."""

from __future__ import annotations

import dataclasses
import json
import zlib

import numpy as np
import pytest
import torch

from hypermd import zoo
from hypermd.data.sources import NoiseProtocol, noise_seed
from hypermd.geometry import normalize_scale
from hypermd.inference import Schedule
from hypermd.inference.network import ring_spread
from hypermd.metrics import angular_error
from hypermd.models import create_model
from hypermd.tune import (
    choose_iterations,
    choose_schedule,
    noisy_cases,
    measure_schedule,
    schedule_search,
)


def test_schedule_search_scores_what_denoise_would_produce(box):
    v, f = box
    torch.manual_seed(0)
    net = create_model("hyper_md").eval()
    net.denoise_defaults = {"iterations": 3, "vertex_iterations": 5}
    grid = {"refine_iterations": (0, 2), "refine_sigma_r": (0.3,)}
    search = schedule_search(net, [("box", v, f)], iterations=(1, 2), grid=grid, noise=[("gaussian", 0.3)])
    rows = {(r["schedule"]["iterations"], r["schedule"]["refine_iterations"]): r for r in search["settings"]}
    assert sorted(rows) == [(1, 0), (1, 2), (2, 0), (2, 2)]
    assert [r["mean_E_a"] for r in search["settings"]] == sorted(r["mean_E_a"] for r in search["settings"])
    (case,) = noisy_cases([("box", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve(net)
    for (iterations, refine_iterations), row in rows.items():
        out, _ = runner.run(case["noisy"], f, iterations=iterations, refine_iterations=refine_iterations, refine_sigma_r=0.3)
        assert row["schedule"]["vertex_iterations"] == 5
        assert row["mean_E_a"] == pytest.approx(angular_error(out, f, case["clean"]), abs=2e-3)
    with pytest.raises(ValueError, match="needs a learned model"):
        schedule_search("bnf", [("box", v, f)])
    with pytest.raises(ValueError, match=r"refinement settings, views, network_light_ratio, network_light_iterations and network_facet_angle only; \[.vertex_iterations.\]"):
        schedule_search(net, [("box", v, f)], grid={"vertex_iterations": (2, 5)})  # the network phase runs once, with the model's


def test_schedule_search_tries_views_as_denoise_runs_them(box):
    v, f = box
    torch.manual_seed(0)
    net = create_model("gcn_denoiser").eval()
    net.denoise_defaults = {"iterations": 2, "vertex_iterations": 5}
    grid = {"views": (1, 2), "refine_iterations": (0, 2), "refine_sigma_r": (0.3,)}
    search = schedule_search(net, [("box", v, f)], iterations=(2,), grid=grid, noise=[("gaussian", 0.3)])
    rows = {(r["schedule"]["views"], r["schedule"]["refine_iterations"]): r for r in search["settings"]}
    assert sorted(rows) == [(1, 0), (1, 2), (2, 0), (2, 2)]
    (case,) = noisy_cases([("box", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve(net)
    for (views, refine_iterations), row in rows.items():
        out, _ = runner.run(case["noisy"], f, views=views, refine_iterations=refine_iterations, refine_sigma_r=0.3)
        assert row["mean_E_a"] == pytest.approx(angular_error(out, f, case["clean"]), abs=2e-3)
    assert rows[(1, 0)]["mean_E_a"] != rows[(2, 0)]["mean_E_a"]
    # without views in the grid the model's own count runs: the views=1 rows of the search above
    plain = schedule_search(net, [("box", v, f)], iterations=(2,), grid={"refine_iterations": (0, 2), "refine_sigma_r": (0.3,)},
                            noise=[("gaussian", 0.3)])
    assert {r["schedule"]["refine_iterations"]: r["mean_E_a"] for r in plain["settings"]} == {
        k[1]: r["mean_E_a"] for k, r in rows.items() if k[0] == 1
    }


@pytest.mark.parametrize("field, values", [("refine_flat_angle", (0.0, 5.0)), ("refine_trend_sigma", (0.0, 0.3))])
def test_schedule_search_tries_a_refinement_field_as_denoise_runs_it(box, field, values):
    v, f = box
    torch.manual_seed(0)
    net = create_model("hyper_md").eval()
    net.denoise_defaults = {"iterations": 1, "vertex_iterations": 5}
    grid = {"refine_iterations": (2,), "refine_sigma_r": (0.2,), field: values}
    search = schedule_search(net, [("box", v, f)], iterations=(1,), grid=grid, noise=[("gaussian", 0.3)])
    rows = {r["schedule"][field]: r for r in search["settings"]}
    assert sorted(rows) == list(values)
    (case,) = noisy_cases([("box", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve(net)
    for value, row in rows.items():
        out, _ = runner.run(case["noisy"], f, iterations=1, refine_iterations=2, refine_sigma_r=0.2, **{field: value})
        assert row["mean_E_a"] == pytest.approx(angular_error(out, f, case["clean"]), abs=2e-3)
    assert field in choose_schedule(search)  # what publish --retune stores in the entry's denoise defaults


def test_schedule_search_gates_the_light_ratio_as_denoise_runs_it(sphere):
    # On a sphere the noise ratio is finite: a 100 threshold gates every case, 0 none; 3 wanted steps run 2 when gated.
    v, f = sphere
    torch.manual_seed(0)
    net = create_model("hyper_md").eval()
    net.denoise_defaults = {"iterations": 1, "vertex_iterations": 5}
    grid = {"refine_iterations": (1, 3), "refine_sigma_r": (0.2,), "refine_light_ratio": (0.0, 100.0)}
    search = schedule_search(net, [("sphere", v, f)], iterations=(1,), grid=grid, noise=[("gaussian", 0.3)])
    rows = {(r["schedule"]["refine_iterations"], r["schedule"]["refine_light_ratio"]): r for r in search["settings"]}
    assert sorted(rows) == [(1, 0.0), (1, 100.0), (3, 0.0), (3, 100.0)]
    (case,) = noisy_cases([("sphere", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve(net)
    for (steps, ratio), row in rows.items():
        out, report = runner.run(case["noisy"], f, iterations=1, refine_iterations=steps, refine_sigma_r=0.2, refine_light_ratio=ratio)
        assert report.schedule["refine_iterations"] == (min(steps, 2) if ratio else steps)
        assert row["mean_E_a"] == pytest.approx(angular_error(out, f, case["clean"]), abs=2e-3)
    assert rows[(3, 100.0)]["mean_E_a"] != rows[(3, 0.0)]["mean_E_a"]


def _untrained_hyper_md(iterations: int):
    torch.manual_seed(0)
    net = create_model("hyper_md").eval()
    net.denoise_defaults = {"iterations": iterations, "vertex_iterations": 5}
    return net


def _search_sphere(net, sphere, iterations, grid):
    """schedule_search on the sphere at Gaussian 0.3 alone."""
    return schedule_search(net, [("sphere", *sphere)], iterations=iterations, grid=grid, noise=[("gaussian", 0.3)])


def test_schedule_search_tries_light_counts_as_denoise_runs_them(sphere):
    # Three iterations, the early stop after 1 or 2 with a ratio that stops every case (100) or none (0): every row is
    # denoise's own run of it (iterations that ran and E_a), the ungated rows appear once, and the passes counted are
    # the iterations that ran.
    v, f = sphere
    net = _untrained_hyper_md(iterations=3)
    grid = {"refine_iterations": (0, 2), "refine_sigma_r": (0.2,), "network_light_ratio": (0.0, 100.0), "network_light_iterations": (1, 2)}
    search = _search_sphere(net, sphere, (2, 3), grid)
    rows = {
        tuple(r["schedule"][k] for k in ("iterations", "refine_iterations", "network_light_ratio", "network_light_iterations")): r
        for r in search["settings"]
    }
    # ungated: 2 counts x 2 steps, one light count each; gated: 2 counts x 2 steps x 2 light counts
    assert len(rows) == len(search["settings"]) == 4 + 8
    assert {k[3] for k in rows if k[2] == 0.0} == {1}  # the model's own light count
    (case,) = noisy_cases([("sphere", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve(net)
    for (count, steps, gate, light), row in rows.items():
        out, report = runner.run(
            case["noisy"], f, iterations=count, refine_iterations=steps, refine_sigma_r=0.2, network_light_ratio=gate, network_light_iterations=light
        )
        ran = min(light, count) if gate else count
        assert report.iterations == ran and row["network_passes"] == pytest.approx(ran)
        assert row["mean_E_a"] == pytest.approx(angular_error(out, f, case["clean"]), abs=2e-3)
    assert rows[(3, 0, 100.0, 2)]["per_case"] == rows[(2, 0, 0.0, 1)]["per_case"]  # stopped after 2 of 3: the 2-count run
    with pytest.raises(ValueError, match="network_light_iterations must be counts >= 1"):
        _search_sphere(net, sphere, (2,), {**grid, "network_light_iterations": (0, 1)})


def test_schedule_search_stops_the_network_as_denoise_runs_it(sphere):
    # A 100 threshold stops every case after the first network iteration, 0 none; both rows match denoise's own runs.
    v, f = sphere
    net = _untrained_hyper_md(iterations=2)
    grid = {"refine_iterations": (0, 2), "refine_sigma_r": (0.2,), "refine_light_ratio": (0.0, 100.0), "network_light_ratio": (0.0, 100.0)}
    search = _search_sphere(net, sphere, (2,), grid)
    rows = {
        (r["schedule"]["refine_iterations"], r["schedule"]["refine_light_ratio"], r["schedule"]["network_light_ratio"]): r
        for r in search["settings"]
    }
    assert len(rows) == 8
    (case,) = noisy_cases([("sphere", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve(net)
    for (steps, light, gate), row in rows.items():
        out, report = runner.run(
            case["noisy"], f, iterations=2, refine_iterations=steps, refine_sigma_r=0.2, refine_light_ratio=light, network_light_ratio=gate
        )
        assert report.iterations == (1 if gate else 2)
        assert row["mean_E_a"] == pytest.approx(angular_error(out, f, case["clean"]), abs=2e-3)
    assert rows[(0, 0.0, 100.0)]["mean_E_a"] != rows[(0, 0.0, 0.0)]["mean_E_a"]
    # The gated rows are the one-iteration runs of a search that tries 1 iteration.
    ones = schedule_search(net, [("sphere", v, f)], iterations=(1,), grid={"refine_iterations": (0, 2), "refine_sigma_r": (0.2,)},
                           noise=[("gaussian", 0.3)])
    for r in ones["settings"]:
        assert rows[(r["schedule"]["refine_iterations"], 0.0, 100.0)]["per_case"] == r["per_case"]


def test_schedule_search_gates_facets_as_denoise_runs_it(box):
    # The facet gate changes the network's second pass: one network run per gate angle, each row what denoise gives,
    # and its network passes the facets that ran over the mesh's (1 for the first pass plus the second's share).
    v, f = box
    torch.manual_seed(0)
    net = create_model("hyper_md").eval()
    net.denoise_defaults = {"iterations": 2, "vertex_iterations": 5}
    (case,) = noisy_cases([("box", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve(net)
    # an angle that lets about half the facets through (the untrained net's first pass spreads widely)
    work, _ = normalize_scale(case["noisy"])
    steps = runner.network_steps(work, f, Schedule.from_mapping(runner.defaults))
    half = round(float(np.median(ring_spread(steps.network(work), steps.context.vertex_rings))), 3)
    grid = {"network_facet_angle": (0.0, half, 179.0), "refine_iterations": (0, 2), "refine_sigma_r": (0.3,)}
    search = schedule_search(net, [("box", v, f)], iterations=(2,), grid=grid, noise=[("gaussian", 0.3)])
    rows = {(r["schedule"]["network_facet_angle"], r["schedule"]["refine_iterations"]): r for r in search["settings"]}
    assert sorted(rows) == [(0.0, 0), (0.0, 2), (half, 0), (half, 2), (179.0, 0), (179.0, 2)]
    for (angle, refine_iterations), row in rows.items():
        out, report = runner.run(case["noisy"], f, network_facet_angle=angle, refine_iterations=refine_iterations, refine_sigma_r=0.3)
        assert row["mean_E_a"] == pytest.approx(angular_error(out, f, case["clean"]), abs=2e-3)
        assert row["network_passes"] == pytest.approx(sum(report.network_facets) / len(f), abs=1e-4)
    assert rows[(0.0, 0)]["network_passes"] == 2.0 and rows[(179.0, 0)]["network_passes"] == 1.0  # 179: nothing runs again
    assert 1.3 < rows[(half, 0)]["network_passes"] < 1.7


def test_choose_schedule_takes_the_cheapest_near_the_best():
    def row(iterations, refine, e_a):
        return {"schedule": {"iterations": iterations, "refine_iterations": refine}, "mean_E_a": e_a}

    search = {"settings": [row(4, 6, 3.000), row(2, 12, 3.010), row(2, 3, 3.012), row(1, 0, 3.5), row(4, 0, 3.2)]}
    assert choose_schedule(search, tolerance=0.005) == {"iterations": 2, "refine_iterations": 3}
    assert choose_schedule(search, tolerance=0.0) == {"iterations": 4, "refine_iterations": 6}
    # another score (here: E_a distance from 3.2) is minimized by the same cheapest-near-the-best rule
    assert choose_schedule(search, tolerance=0.0, score=lambda r: abs(r["mean_E_a"] - 3.2) + 1.0) == {"iterations": 4, "refine_iterations": 0}
    assert choose_iterations([10.0, 5.0, 4.02, 4.0, 4.1], tolerance=0.01) == 2
    # a network pass costs iterations x views: 2 iterations of 2 views cost as 4 iterations of 1, more than 3 of 1
    passes = {"settings": [{"schedule": {"iterations": 2, "views": 2, "refine_iterations": 0}, "mean_E_a": 3.00},
                           {"schedule": {"iterations": 3, "views": 1, "refine_iterations": 0}, "mean_E_a": 3.01},
                           {"schedule": {"iterations": 2, "views": 1, "refine_iterations": 0}, "mean_E_a": 3.10}]}
    assert choose_schedule(passes, tolerance=0.005)["iterations"] == 3
    assert choose_schedule(passes, tolerance=0.0)["views"] == 2
    # a row's measured network passes (the facet gate's share) rank before its nominal count: a gated 3 beats a plain 2
    gated = {"settings": [{"schedule": {"iterations": 3, "network_facet_angle": 8.0, "refine_iterations": 4}, "mean_E_a": 3.00,
                           "network_passes": 1.6},
                          {"schedule": {"iterations": 2, "refine_iterations": 0}, "mean_E_a": 3.01, "network_passes": 2.0}]}
    assert choose_schedule(gated, tolerance=0.005)["iterations"] == 3


def test_one_seed_rule_for_training_tuning_and_evaluation(box):
    v, f = box
    # the first Gaussian copy keeps the evaluation's original rule, so reported test cases stay the same
    assert noise_seed(0, "block", "gaussian", 0.2) == zlib.crc32(b"0:block:0.2")
    seeds = {noise_seed(0, "m", kind, level, copy) for kind in ("gaussian", "impulsive") for level in (0.1, 0.2) for copy in (0, 1)}
    assert len(seeds) == 8
    with pytest.raises(ValueError, match="noise kind"):
        noise_seed(0, "m", "uniform", 0.1)
    # adding levels never changes the copies of the others
    few = dict(NoiseProtocol(gaussian_levels=(0.3,), impulsive_fractions=(0.2,)).apply("m", v, f))
    many = dict(NoiseProtocol(gaussian_levels=(0.1, 0.3, 0.7), impulsive_fractions=(0.2, 0.6)).apply("m", v, f))
    for label, noisy in few.items():
        np.testing.assert_array_equal(many[label], noisy)
    # tuning cases are the training copies of the (scale-normalized) mesh
    (case,) = noisy_cases([("m", v, f)], [("impulsive", 0.2)], seed=0)
    normalized, _ = normalize_scale(v)
    np.testing.assert_array_equal(case["noisy"], dict(NoiseProtocol(seed=0).apply("m", normalized, f))["impulsive0.2#0"])


def tiny_zoo(tmp_path, monkeypatch, mesh, models: dict, mesh_name: str = "box") -> object:
    """A zoo of untrained models ``{name: (arch, denoise defaults)}`` whose held-out meshes are ``mesh`` alone."""
    import hypermd.publish as publish
    from hypermd.export import save_model

    root = tmp_path / "zoo"
    root.mkdir()
    for name, (arch, denoise) in models.items():
        torch.manual_seed(0)
        save_model(root / f"{name}.pt", create_model(arch), arch, {}, denoise)
        zoo.add_entry(
            zoo.ZooEntry(
                name=name, arch=arch, kwargs={}, file=f"{name}.pt", sha256=zoo.sha256_of(root / f"{name}.pt"),
                data="test", noise="test", command="test", denoise=denoise,
            ),
            root,
        )
    monkeypatch.setattr(zoo, "ZOO_DIR", root)
    monkeypatch.setattr(publish, "validation_meshes", lambda config: [(mesh_name, *mesh)])
    return root


def test_publish_retune_with_iterations_searches_only_that_count(tmp_path, monkeypatch, box):
    # `publish --retune NAME --iterations 2`: the network count is fixed, the refinement alone is searched
    import hypermd.publish as publish

    v, f = box
    root = tiny_zoo(tmp_path, monkeypatch, box, {"gcn_denoiser.t": ("gcn_denoiser", {"iterations": 3, "vertex_iterations": 5})})
    small = {"refine_iterations": (0, 1), "refine_sigma_r": (0.2,), "refine_flat_angle": (0.0,)}
    monkeypatch.setattr(publish, "schedule_search", lambda *a, **k: schedule_search(*a, **{"grid": small, "noise": [("gaussian", 0.3)], **k}))
    assert publish.main(["--retune", "gcn_denoiser.t", "--iterations", "2"]) == 0
    record = zoo.entries(root)["gcn_denoiser.t"].metrics["schedule_validation"]
    assert {row["schedule"]["iterations"] for row in record["best"]} == {2} and record["chosen"]["iterations"] == 2
    assert zoo.entries(root)["gcn_denoiser.t"].denoise["iterations"] == 2
    no_refinement = [r["mean_E_a"] for r in schedule_search(zoo.load("gcn_denoiser.t", root), [("box", v, f)], iterations=(2,), grid={"refine_iterations": (0,)}, noise=[("gaussian", 0.3)])["settings"]]
    assert record["without_refinement"] == {"2": no_refinement[0]}
    # per case, for studies by mesh type: the chosen schedule's and the network's alone
    assert record["without_refinement_per_case"] == [{"mesh": "box", "kind": "gaussian", "level": 0.3, "E_a": no_refinement[0]}]
    (chosen,) = record["chosen_per_case"]
    (row,) = [r for r in record["best"] if r["schedule"] == record["chosen"]]
    assert chosen["mesh"] == "box" and chosen["E_a"] == row["mean_E_a"]
    # the whole search beside the index: every setting with its per-case E_a, the entry's rows among them
    saved = json.loads((root / record["search_file"]).read_text())
    assert record["search_file"] == "searches/gcn_denoiser.t.json"
    assert saved["model"] == "gcn_denoiser.t" and saved["sha256"] == zoo.entries(root)["gcn_denoiser.t"].sha256
    assert saved["how"] == record["how"] and saved["meshes"] == ["box"] and saved["noise"] == [["gaussian", 0.3]]
    assert len(saved["settings"]) == 2 and all(len(r["per_case"]) == 1 for r in saved["settings"])
    assert [{k: v for k, v in r.items() if k != "per_case"} for r in saved["settings"]] == record["best"]
    assert choose_schedule(saved) == record["chosen"]
    with pytest.raises(SystemExit):
        publish.main(["--retune", "gcn_denoiser.t", "--iterations", "0"])
    # several counts: each searched (the search's rows hold both), the early stop's light count in the grid
    argv = ["--retune", "gcn_denoiser.t", "--iterations", "1", "2", "--grid", "refine_iterations=0", "network_light_ratio=0,100"]
    assert publish.main([*argv, "network_light_iterations=1"]) == 0
    saved = json.loads((root / "searches/gcn_denoiser.t.json").read_text())
    counts = {(r["schedule"]["iterations"], r["schedule"]["network_light_ratio"], r["schedule"]["network_light_iterations"]) for r in saved["settings"]}
    assert counts == {(1, 0.0, 1), (1, 100.0, 1), (2, 0.0, 1), (2, 100.0, 1)}
    stopped = next(r for r in saved["settings"] if r["schedule"]["iterations"] == 2 and r["schedule"]["network_light_ratio"] == 100.0)
    assert stopped["network_passes"] == 1.0


def test_publish_adding_a_run_takes_one_iteration_count(tmp_path, capsys):
    import hypermd.publish as publish

    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "model.pt").write_bytes(b"")
    with pytest.raises(SystemExit):
        publish.main([str(tmp_path / "run"), "--tag", "t", "--iterations", "2", "3"])
    assert "adding a run takes one count >= 1 (several only with --retune), got 2 3" in capsys.readouterr().err


def test_publish_retune_grid_searches_the_given_settings(tmp_path, monkeypatch, box, capsys):
    # `publish --retune NAME --grid refine_iterations=0,1 refine_sigma_r=0.2`: only those settings, recorded in `how`
    import hypermd.publish as publish

    v, f = box
    root = tiny_zoo(tmp_path, monkeypatch, box, {"gcn_denoiser.t": ("gcn_denoiser", {"iterations": 1, "vertex_iterations": 5})})
    monkeypatch.setattr(publish, "schedule_search", lambda *a, **k: schedule_search(*a, **{"noise": [("gaussian", 0.3)], **k}))
    argv = ["--retune", "gcn_denoiser.t", "--iterations", "1", "--grid"]
    assert publish.main([*argv, "refine_iterations=0,1", "refine_sigma_r=0.2", "refine_light_ratio=0,2.75"]) == 0
    record = zoo.entries(root)["gcn_denoiser.t"].metrics["schedule_validation"]
    settings = {(r["schedule"]["refine_iterations"], r["schedule"]["refine_sigma_r"], r["schedule"]["refine_light_ratio"]) for r in record["best"]}
    assert settings == {(0, 0.2, 0.0), (1, 0.2, 0.0), (0, 0.2, 2.75), (1, 0.2, 2.75)}
    assert "grid {'refine_iterations': (0, 1), 'refine_sigma_r': (0.2,), 'refine_light_ratio': (0.0, 2.75)}" in record["how"]
    for bad, message in [
        (["refine_sigma_r"], "--grid: 'refine_sigma_r' is not FIELD=V1,V2"),
        (["sigma=0.1"], "--grid: 'sigma' is not a schedule setting"),
        (["refine_iterations=1.5"], "--grid: 'refine_iterations=1.5': values must be integers"),
        (["vertex_iterations=2,5"], "--grid: schedule_search varies refinement settings, views, network_light_ratio, network_light_iterations and network_facet_angle only"),
        (["refine_sigma_r=3"], "--grid: refine_sigma_r must lie in (0, 2], got 3.0"),
    ]:
        with pytest.raises(SystemExit):
            publish.main([*argv, *bad])
        assert message in capsys.readouterr().err


def test_publish_retune_from_a_saved_search_chooses_on_the_held_out_meshes_alone(tmp_path, monkeypatch, box, sphere, capsys):
    # `publish --retune NAME --from-search FILE`: no search runs; the saved one (here over the held-out box and a
    # sphere the entry does not hold out) is read for the box's cases alone, and must be of the entry's model file.
    import hypermd.publish as publish

    v, f = box
    root = tiny_zoo(tmp_path, monkeypatch, box, {"gcn_denoiser.t": ("gcn_denoiser", {"iterations": 1, "vertex_iterations": 5})})
    entry = zoo.entries(root)["gcn_denoiser.t"]
    grid = {"refine_iterations": (0, 2), "refine_sigma_r": (0.2,), "refine_flat_angle": (0.0,)}
    search = schedule_search(zoo.load("gcn_denoiser.t", root), [("sphere", *sphere), ("box", v, f)], iterations=(1,), grid=grid,
                             noise=[("gaussian", 0.3)])
    path = tmp_path / "search.json"
    path.write_text(json.dumps({**search, "model": "gcn_denoiser.t", "sha256": entry.sha256}))
    monkeypatch.setattr(publish, "schedule_search", lambda *a, **k: pytest.fail("--from-search must not run a search"))
    assert publish.main(["--retune", "gcn_denoiser.t", "--from-search", str(path)]) == 0
    record = zoo.entries(root)["gcn_denoiser.t"].metrics["schedule_validation"]
    box_only = {r["schedule"]["refine_iterations"]: r["per_case"][1] for r in search["settings"]}
    assert record["meshes"] == ["box"] and f"read from {path.as_posix()}" in record["how"]
    assert {r["schedule"]["refine_iterations"]: r["mean_E_a"] for r in record["best"]} == pytest.approx(box_only, abs=1e-4)
    assert record["chosen"]["refine_iterations"] == min(box_only, key=box_only.get)
    assert zoo.entries(root)["gcn_denoiser.t"].denoise.get("refine_iterations", 0) == record["chosen"]["refine_iterations"]
    saved = json.loads((root / record["search_file"]).read_text())
    assert saved["meshes"] == ["box"] and all(len(r["per_case"]) == 1 for r in saved["settings"])
    other = tmp_path / "other.json"
    for body, message in [
        ({**search, "sha256": "0" * 64}, "a search of another model file"),
        ({k: x for k, x in search.items()}, "does not say which model file it measured"),
        ({**search, "sha256": entry.sha256, "meshes": ["sphere", "torus"]}, "no cases of the meshes ['box']"),
    ]:
        other.write_text(json.dumps(body))
        with pytest.raises(SystemExit):
            publish.main(["--retune", "gcn_denoiser.t", "--from-search", str(other)])
        assert message in capsys.readouterr().err
    for argv, message in [
        (["--from-search", str(tmp_path / "missing.json")], "no such file"),
        (["--from-search", str(path), "--grid", "refine_iterations=0"], "--from-search reads one model's saved search"),
    ]:
        with pytest.raises(SystemExit):
            publish.main(["--retune", "gcn_denoiser.t", *argv])
        assert message in capsys.readouterr().err


def test_publish_retune_schedule_from_measures_the_taken_schedule_on_held_out_cases(tmp_path, monkeypatch, box):
    # `publish --retune ABLATION --schedule-from FULL`: the full model's schedule is stored, and its held-out
    # E_a (and the network's alone) measured on the ablation's cases, so Table 3's rows compare on held-out data
    import hypermd.publish as publish

    v, f = box
    taken = {"iterations": 2, "vertex_iterations": 4, "refine_iterations": 2, "refine_sigma_r": 0.2, "refine_flat_angle": 0.0}
    models = {"hyper_md.t": ("hyper_md", taken), "gcn_denoiser.t": ("gcn_denoiser", {"iterations": 3, "vertex_iterations": 5})}
    root = tiny_zoo(tmp_path, monkeypatch, box, models)
    monkeypatch.setattr(publish, "measure_schedule", lambda *a, **k: measure_schedule(*a, **{"noise": [("gaussian", 0.3)], **k}))
    assert publish.main(["--retune", "gcn_denoiser.t", "--schedule-from", "hyper_md.t"]) == 0
    entry = zoo.entries(root)["gcn_denoiser.t"]
    record = entry.metrics["schedule_validation"]
    assert record["how"].startswith("taken from hyper_md.t") and {k: record["chosen"][k] for k in taken} == taken
    assert {k: Schedule.from_mapping(entry.denoise).asdict()[k] for k in taken} == taken  # what denoise runs from now on
    (case,) = noisy_cases([("box", v, f)], [("gaussian", 0.3)])
    runner = zoo.resolve("gcn_denoiser.t")
    refined, _ = runner.run(case["noisy"], f)
    alone, _ = runner.run(case["noisy"], f, refine_iterations=0)
    assert record["chosen_mean_E_a"] == pytest.approx(angular_error(refined, f, case["clean"]), abs=2e-3)
    assert record["without_refinement"]["2"] == pytest.approx(angular_error(alone, f, case["clean"]), abs=2e-3)
    assert [c["E_a"] for c in record["chosen_per_case"]] == [record["chosen_mean_E_a"]]
    assert len(record["best"]) == 2  # the taken schedule and its network alone: nothing else searched
    # Fields at their Schedule default are not added to the stored mapping (a missing field is its default): the
    # full model's entry, retuned onto its own schedule, keeps its mapping and so its evaluate results' identity.
    assert not {"cascade", "refine_light_ratio", "refine_flat_angle"} & set(entry.denoise)
    from hypermd.evaluation.methods import _stored_schedule

    before = _stored_schedule(zoo.load("hyper_md.t", root))
    assert publish.main(["--retune", "hyper_md.t", "--schedule-from", "hyper_md.t"]) == 0
    assert zoo.entries(root)["hyper_md.t"].denoise == taken and _stored_schedule(zoo.load("hyper_md.t", root)) == before


def test_unseen_shapes_are_of_a_seed_the_training_data_did_not_use():
    from hypermd.publish import procedural_shapes, unseen_shapes

    mixed = {"data": {"source": {"_target_": "hypermd.data.sources.MixedSource", "sources": [
        {"_target_": "hypermd.data.sources.FolderSource", "path": "train"},
        {"_target_": "hypermd.data.sources.SyntheticSource", "n_shapes": 16, "seed": 0},
    ]}}}
    with pytest.raises(ValueError, match=r"generator seed 0 is one the model's training data used \(\[0\]\)"):
        unseen_shapes(mixed, 1, seed=0)
    # a SyntheticSource without a seed draws from seed 0 (its default)
    with pytest.raises(ValueError, match="seed 0 is one"):
        unseen_shapes({"data": {"source": {"_target_": "hypermd.data.sources.SyntheticSource"}}}, 1, seed=0)
    with pytest.raises(ValueError, match="the count must be >= 1, got 0"):
        unseen_shapes(mixed, 0)
    with pytest.raises(ValueError, match="records no data source"):
        unseen_shapes({}, 1)
    (name, v, f), = unseen_shapes(mixed, 1, max_faces=3000)
    (same, v2, f2), = procedural_shapes(1, 1, max_faces=3000)
    assert name == same and name.endswith("_s1") and np.array_equal(v, v2) and np.array_equal(f, f2)
    assert 0 < len(f) <= 3000 and np.isfinite(v).all()


def test_publish_retune_unseen_chooses_on_the_held_out_meshes_and_the_shapes(tmp_path, monkeypatch, box, sphere, capsys):
    # `publish --retune NAME --unseen 1`: the search runs on the held-out mesh and one unseen procedural shape
    import hypermd.publish as publish

    root = tiny_zoo(tmp_path, monkeypatch, box, {"gcn_denoiser.t": ("gcn_denoiser", {"iterations": 1, "vertex_iterations": 3})})
    small = {"refine_iterations": (0, 1), "refine_sigma_r": (0.2,), "refine_flat_angle": (0.0,)}
    monkeypatch.setattr(publish, "schedule_search", lambda *a, **k: schedule_search(*a, **{"grid": small, "noise": [("gaussian", 0.3)], **k}))
    # the tiny entry records no data source: which seeds its training used is unknown, so nothing is searched
    with pytest.raises(SystemExit):
        publish.main(["--retune", "gcn_denoiser.t", "--unseen", "1", "--iterations", "1"])
    assert "--unseen 1 for gcn_denoiser.t: unseen shapes: the entry records no data source" in capsys.readouterr().err
    config = {"data": {"source": {"_target_": "hypermd.data.sources.SyntheticSource", "n_shapes": 4, "seed": 0}}}
    zoo.update_entry("gcn_denoiser.t", lambda now: dataclasses.replace(now, config=config), root)
    shapes = []
    monkeypatch.setattr(publish, "procedural_shapes", lambda seed, count, max_faces=15000: shapes.append((seed, count)) or [("shape_s1", *sphere)])
    assert publish.main(["--retune", "gcn_denoiser.t", "--unseen", "1", "--iterations", "1"]) == 0
    record = zoo.entries(root)["gcn_denoiser.t"].metrics["schedule_validation"]
    assert shapes == [(1, 1)] and record["meshes"] == ["box", "shape_s1"]
    assert record["how"].endswith("with 1 procedural shapes of generator seed 1 the model's data did not use")
    assert [c["mesh"] for c in record["chosen_per_case"]] == ["box", "shape_s1"]
    with pytest.raises(SystemExit):
        publish.main(["--unseen", "2", "--remeasure", "gcn_denoiser.t"])
    assert "--unseen adds shapes to a schedule search: it goes with --retune" in capsys.readouterr().err
