"""A zoo entry that routes by noise level: publish --route, zoo.resolve, load, the table, remeasure, evaluate, denoise."""

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from hypermd import zoo
from hypermd.denoise import denoise
from hypermd.denoise import main as denoise_main
from hypermd.evaluation.methods import resolve_methods
from hypermd.export import save_model
from hypermd.geometry import add_gaussian_noise, estimate_noise, save_mesh
from hypermd.inference import NoiseRoute
from hypermd.metrics import mesh_errors
from hypermd.models import create_model
from hypermd.publish import main as publish_main
from hypermd.publish import publish_route, shared_stage1_minutes, zoo_table


def _entry(root, name, seed, minutes, training=None):
    torch.manual_seed(seed)
    net = create_model("hyper_md")
    path = save_model(root / f"{name}.pt", net, "hyper_md", {}, {"iterations": 1, "vertex_iterations": 3})
    zoo.add_entry(
        zoo.ZooEntry(
            name=name, arch="hyper_md", kwargs={}, file=path.name, sha256=zoo.sha256_of(path), data="none",
            noise="none", command="python -m hypermd.fit", denoise={"iterations": 1, "vertex_iterations": 3}, metrics={"training": {**(training or {}), "cpu_minutes_total": minutes}},
        ),
        root,
    )
    return net


@pytest.fixture
def two_models(tmp_path):
    root = tmp_path / "zoo"
    root.mkdir()
    return root, _entry(root, "hyper_md.narrow", 0, 10.0), _entry(root, "hyper_md.wide", 1, 20.0)


@pytest.fixture(scope="module")
def ball():
    m = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def test_a_routed_entry_resolves_to_a_route_of_its_two_models(two_models, ball):
    root, narrow, wide = two_models
    entry = publish_route("hyper_md.narrow", "hyper_md.wide", "routed", 0.26, None, zoo_dir=root, chosen={"by": "a command"})
    assert entry.name == "hyper_md.routed" and entry.file == "hyper_md.wide.pt" and not entry.default
    assert entry.route == {"low": "hyper_md.narrow", "high": "hyper_md.wide", "below": 0.26, "chosen": {"by": "a command"}}
    assert entry.metrics["training"]["cpu_minutes_total"] == 30.0
    route = zoo.resolve("hyper_md.routed", root)
    assert isinstance(route, NoiseRoute) and route.label == "hyper_md.routed" and route.below == 0.26
    assert (route.low.label, route.high.label) == ("hyper_md.narrow", "hyper_md.wide")
    v, f = ball
    for level, side in ((0.1, "hyper_md.narrow"), (0.5, "hyper_md.wide")):
        noisy = add_gaussian_noise(v, f, level, seed=3)
        assert (estimate_noise(noisy, f) < 0.26) == (side == "hyper_md.narrow")
        (out, _), report = denoise((noisy, f), route, return_report=True)
        (alone, _), _ = denoise((noisy, f), zoo.resolve(side, root), return_report=True)
        np.testing.assert_array_equal(out, alone)
        assert report.routed_to == side and report.noise_estimate == pytest.approx(estimate_noise(noisy, f))
        # the estimate's time is a phase of the route's report and part of its total
        assert report.phases["noise estimate"] > 0 and report.seconds >= sum(report.phases.values()) - 1e-9
    # as a network (a notebook's zoo.load), the name gives the high side's weights
    loaded = zoo.load("hyper_md.routed", root)
    for key, value in wide.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value)


def test_bad_routes_are_refused_with_the_reason(two_models):
    root, _, _ = two_models
    for low, high, below, message in (
        ("hyper_md.narrow", "hyper_md.nope", 0.26, "high model 'hyper_md.nope' is not in the zoo"),
        ("hyper_md.narrow", "hyper_md.narrow", 0.26, "the same model"),
        ("hyper_md.narrow", "hyper_md.wide", 0.0, r"must lie in \(0, 5\)"),
        ("hyper_md.narrow", "hyper_md.wide", float("nan"), r"must lie in \(0, 5\)"),
    ):
        with pytest.raises(ValueError, match=message):
            publish_route(low, high, "r", below, None, zoo_dir=root)
    with pytest.raises(ValueError, match="already a zoo model"):
        publish_route("hyper_md.narrow", "hyper_md.wide", "wide", 0.26, None, zoo_dir=root)
    publish_route("hyper_md.narrow", "hyper_md.wide", "routed", 0.26, None, zoo_dir=root)
    with pytest.raises(ValueError, match="itself a route"):
        publish_route("hyper_md.routed", "hyper_md.wide", "nested", 0.26, None, zoo_dir=root)
    # an index edited by hand to a route that no longer fits: resolve names the entry and the fault
    zoo.update_entry("hyper_md.routed", lambda e: replace(e, route={"low": "hyper_md.gone", "high": "hyper_md.wide", "below": 0.3}), root)
    with pytest.raises(zoo.ZooError, match="zoo model 'hyper_md.routed': the route's low model 'hyper_md.gone'"):
        zoo.resolve("hyper_md.routed", root)
    zoo.update_entry("hyper_md.routed", lambda e: replace(e, route={"low": "hyper_md.narrow"}), root)
    with pytest.raises(zoo.ZooError, match="a route is"):
        zoo.resolve("hyper_md.routed", root)
    spoiled = {"low": "hyper_md.narrow", "high": "hyper_md.wide", "below": 0.3, "spread": "mean"}
    zoo.update_entry("hyper_md.routed", lambda e: replace(e, route=spoiled), root)
    with pytest.raises(zoo.ZooError, match="zoo model 'hyper_md.routed': the route's spread must be one of robust, rms, got 'mean'"):
        zoo.resolve("hyper_md.routed", root)


def test_a_route_by_the_root_mean_square_estimate(two_models, ball, monkeypatch, tmp_path, capsys):
    from hypermd.geometry import add_impulsive_noise

    root, _, _ = two_models
    robust = publish_route("hyper_md.narrow", "hyper_md.wide", "robust", 0.26, None, zoo_dir=root)
    entry = publish_route("hyper_md.narrow", "hyper_md.wide", "power", 0.26, None, zoo_dir=root, spread="rms")
    assert "spread" not in robust.route and entry.route["spread"] == "rms"
    route = zoo.resolve("hyper_md.power", root)
    assert isinstance(route, NoiseRoute) and route.spread == "rms" and zoo.resolve("hyper_md.robust", root).spread == "robust"
    v, f = ball
    strong = add_impulsive_noise(v, f, 0.5, seed=3)  # reads low to the robust estimate, high to its power
    assert route.pick(strong, f)[0].label == "hyper_md.wide"
    assert zoo.resolve("hyper_md.robust", root).pick(strong, f)[0].label == "hyper_md.narrow"
    row = next(line for line in zoo_table(root).splitlines() if "`hyper_md.power`" in line)
    assert "a route by estimated noise (its root mean square): `hyper_md.narrow` below 0.26" in row
    # evaluate: the spread is part of an rms route's identity, and absent from a robust one's (their records stay)
    monkeypatch.setattr(zoo, "ZOO_DIR", root)
    (power,), (plain,) = resolve_methods(["hyper_md.power"]), resolve_methods(["hyper_md.robust"])
    assert power.identity["route"]["spread"] == "rms" and "spread" not in plain.identity["route"]
    assert power.runner.spread == "rms"
    # the CLI runs the side the rms estimate picks and says so (the printed level stays the Gaussian estimate)
    # from one measurement of the mesh (hypermd.geometry.noise_levels), in one-mesh and folder mode alike
    import hypermd.geometry

    calls = []
    measure = hypermd.geometry.noise_levels
    monkeypatch.setattr(hypermd.geometry, "noise_levels", lambda *a, **k: calls.append(1) or measure(*a, **k))
    save_mesh(tmp_path / "strong.obj", strong, f)
    assert denoise_main([str(tmp_path / "strong.obj"), "-o", str(tmp_path / "out.ply"), "--model", "hyper_md.power"]) == 0
    printed = capsys.readouterr().out
    assert "model hyper_md.wide" in printed and f"above 0.26 by its rms estimate ({estimate_noise(strong, f, spread='rms'):.2f})" in printed
    assert len(calls) == 1
    (tmp_path / "many").mkdir()
    weak = add_gaussian_noise(v, f, 0.1, seed=3)
    for name, mesh in (("strong", strong), ("weak", weak)):
        save_mesh(tmp_path / "many" / f"{name}.obj", mesh, f)
    assert denoise_main([str(tmp_path / "many"), "--output-dir", str(tmp_path / "out"), "--model", "hyper_md.power"]) == 0
    assert len(calls) == 3
    rows = {Path(r["file"]).stem: r for r in csv.DictReader(open(tmp_path / "out" / "summary.csv"))}
    assert rows["strong"]["model"] == "hyper_md.wide" and rows["weak"]["model"] == "hyper_md.narrow"
    assert float(rows["strong"]["noise"]) == pytest.approx(estimate_noise(strong, f), abs=5e-4)  # the Gaussian level
    # the CLI's pick is the route's own: the same output as NoiseRoute.run
    out, report = route.run(strong, f)
    assert report.routed_to == "hyper_md.wide"
    np.testing.assert_allclose(hypermd.geometry.load_mesh(tmp_path / "out" / "strong.obj")[0], out, atol=1e-5, rtol=0)


def test_publish_cli_adds_measures_and_tables_a_route(two_models, ball, tmp_path, monkeypatch, capsys):
    root, _, _ = two_models
    monkeypatch.setattr(zoo, "ZOO_DIR", root)
    v, f = ball
    test = tmp_path / "test"
    for part in ("clean", "noisy"):
        (test / part).mkdir(parents=True)
    for name, level in (("quiet", 0.1), ("loud", 0.5)):
        save_mesh(test / "clean" / f"{name}.obj", v, f)
        save_mesh(test / "noisy" / f"{name}.obj", add_gaussian_noise(v, f, level, seed=5), f)
    argv = ["--route", "hyper_md.narrow", "hyper_md.wide", "--tag", "routed", "--below", "0.3", "--chosen-by", "route.py table", "--test", str(test)]
    assert publish_main(argv) == 0
    assert "hyper_md.routed: hyper_md.narrow below 0.3, else hyper_md.wide" in capsys.readouterr().out
    entry = zoo.entries(root)["hyper_md.routed"]
    assert entry.route["below"] == 0.3 and entry.route["chosen"] == {"by": "route.py table"}
    # each pair measured with the model its estimate picks
    for name, side in (("quiet", "hyper_md.narrow"), ("loud", "hyper_md.wide")):
        noisy = add_gaussian_noise(v, f, {"quiet": 0.1, "loud": 0.5}[name], seed=5)
        out, _ = denoise((noisy, f), zoo.resolve(side, root))
        assert entry.metrics["per_mesh"][name]["E_a"] == pytest.approx(mesh_errors(out, f, v).E_a, abs=2e-4)
    row = next(line for line in zoo_table(root).splitlines() if "`hyper_md.routed`" in line)
    assert "`hyper_md.narrow` below 0.3 mean edge lengths, else `hyper_md.wide`" in row and "30.0 (both)" in row
    assert f"{entry.metrics['mean_E_a']:.2f}°" in row
    for bad, message in (
        (["--below", "0.3"], "--below, --chosen-by, --route-spread and --route-schedules go with --route"),
        (["--route-spread", "rms"], "--below, --chosen-by, --route-spread and --route-schedules go with --route"),
        (["--route-schedules", "x.json"], "--below, --chosen-by, --route-spread and --route-schedules go with --route"),
        (["--route", "hyper_md.narrow", "hyper_md.wide"], "--route LOW HIGH takes --tag"),
        (["--route", "hyper_md.narrow", "hyper_md.x", "--tag", "t"], "'hyper_md.x' is not in the zoo"),
        (["--retune", "hyper_md.routed"], "hyper_md.routed is a route: retune its two models"),
    ):
        with pytest.raises(SystemExit) as info:
            publish_main(bad)
        assert info.value.code == 2 and message in capsys.readouterr().err


def test_a_route_runs_a_side_at_its_own_schedule(two_models, ball, tmp_path, monkeypatch, capsys):
    root, _, _ = two_models
    monkeypatch.setattr(zoo, "ZOO_DIR", root)
    plain = publish_route("hyper_md.narrow", "hyper_md.wide", "plain", 0.26, None)
    assert "schedules" not in plain.route
    own = {"refine_iterations": 2, "iterations": 2, "refine_sigma_r": 0.1}
    (tmp_path / "s.json").write_text(json.dumps({"low": own}))
    argv = ["--route", "hyper_md.narrow", "hyper_md.wide", "--tag", "tuned", "--route-schedules", str(tmp_path / "s.json")]
    assert publish_main(argv) == 0
    entry = zoo.entries()["hyper_md.tuned"]
    assert entry.route["schedules"] == {"low": dict(sorted(own.items()))}
    assert zoo.entries()["hyper_md.narrow"].denoise == {"iterations": 1, "vertex_iterations": 3}  # the side's entry is untouched
    route = zoo.resolve("hyper_md.tuned")
    assert route.low.schedule.iterations == 2 and route.low.schedule.refine_iterations == 2 and route.low.schedule.vertex_iterations == 3
    assert route.high.schedule == zoo.resolve("hyper_md.wide").schedule
    # loaded as a network (a notebook's zoo.load), a route is its high side at the route's schedule for it
    both = publish_route("hyper_md.narrow", "hyper_md.wide", "both", 0.26, None, schedules={"high": {"iterations": 3}, "low": own})
    assert zoo.load("hyper_md.both").denoise_defaults == {"iterations": 3, "vertex_iterations": 3} == both.denoise
    assert zoo.load("hyper_md.tuned").denoise_defaults == zoo.entries()["hyper_md.wide"].denoise
    v, f = ball
    noisy = add_gaussian_noise(v, f, 0.1, seed=3)  # goes low
    (out, _), report = denoise((noisy, f), route, return_report=True)
    (alone, _), _ = denoise((noisy, f), "hyper_md.narrow", return_report=True, **own)
    assert report.routed_to == "hyper_md.narrow" and report.iterations == 2
    np.testing.assert_array_equal(out, alone)
    # the CLI runs the same, and a CLI override still wins over the route's schedule
    save_mesh(tmp_path / "quiet.obj", noisy, f)
    assert denoise_main([str(tmp_path / "quiet.obj"), "-o", str(tmp_path / "out.ply"), "--model", "hyper_md.tuned"]) == 0
    assert "2 iterations" in capsys.readouterr().out
    assert denoise_main([str(tmp_path / "quiet.obj"), "-o", str(tmp_path / "out.ply"), "--model", "hyper_md.tuned", "--iterations", "1"]) == 0
    assert "1 iterations" in capsys.readouterr().out
    # evaluate: the side's identity carries the schedule it runs at; a route without schedules keeps its identity
    (tuned,), (untuned,) = resolve_methods(["hyper_md.tuned"]), resolve_methods(["hyper_md.plain"])
    assert tuned.identity["route"]["low"]["schedule"] == {"iterations": 2, "refine_iterations": 2, "refine_sigma_r": 0.1, "vertex_iterations": 3}
    assert untuned.identity["route"]["low"]["schedule"] == {"iterations": 1, "vertex_iterations": 3}
    assert tuned.identity["route"]["high"] == untuned.identity["route"]["high"]
    assert tuned.runner.low.schedule == route.low.schedule
    assert (tuned.spec, tuned.label, untuned.spec) == ("hyper_md.tuned", "hyper_md.tuned", "hyper_md.plain")
    row = next(line for line in zoo_table(root).splitlines() if "`hyper_md.tuned`" in line)
    assert "| low 2 + 2 (σ_r 0.1); high 1 + 0 (its own) |" in row
    # refused with the reason, before anything is written
    for schedules, message in (
        ({"middle": {}}, "a route's schedules are"),
        ({"low": {"iterationz": 2}}, r"the route's low schedule: unknown schedule settings \['iterationz'\]"),
        ({"low": {"iterations": -1}}, "the route's low schedule: iterations"),
        ({"high": {"cascade": True}}, "cascade on, but hyper_md.wide has no second network"),
        ({"low": [2]}, "must map schedule fields to values"),
    ):
        with pytest.raises(ValueError, match=message):
            publish_route("hyper_md.narrow", "hyper_md.wide", "bad", 0.26, None, schedules=schedules)
    assert "hyper_md.bad" not in zoo.entries()
    for content, message in (("{", "not JSON"), (None, "cannot read it")):
        if content is not None:
            (tmp_path / "bad.json").write_text(content)
        bad = ["--route", "hyper_md.narrow", "hyper_md.wide", "--tag", "bad", "--route-schedules", str(tmp_path / ("bad.json" if content else "none.json"))]
        with pytest.raises(SystemExit) as info:
            publish_main(bad)
        assert info.value.code == 2 and message in capsys.readouterr().err


def test_evaluate_and_denoise_take_a_routed_name(two_models, ball, tmp_path, monkeypatch, capsys):
    root, _, _ = two_models
    monkeypatch.setattr(zoo, "ZOO_DIR", root)
    publish_route("hyper_md.narrow", "hyper_md.wide", "routed", 0.26, None)
    (method,) = resolve_methods(["hyper_md.routed"])
    assert isinstance(method.runner, NoiseRoute) and method.kind == "model"
    sides = method.identity["route"]
    assert sides["below"] == 0.26
    assert sides["low"]["sha256"] == zoo.entries()["hyper_md.narrow"].sha256
    assert sides["high"]["sha256"] == zoo.entries()["hyper_md.wide"].sha256
    v, f = ball
    save_mesh(tmp_path / "quiet.obj", add_gaussian_noise(v, f, 0.1, seed=2), f)
    assert denoise_main([str(tmp_path / "quiet.obj"), "-o", str(tmp_path / "out.ply"), "--model", "hyper_md.routed"]) == 0
    printed = capsys.readouterr().out
    assert "hyper_md.narrow" in printed and "routed below 0.26 to the low-noise model" in printed
    with pytest.raises(SystemExit):
        denoise_main([str(tmp_path / "quiet.obj"), "-o", str(tmp_path / "b.ply"), "--model", "hyper_md.routed", "--low-noise-model", "bnf"])
    err = capsys.readouterr().err
    assert "hyper_md.routed is already a route by noise level" in err and "--model hyper_md.wide, its high side" in err


def test_a_route_counts_the_stage1_history_of_its_sides_once(tmp_path):
    # the low side continued the high side's N_D (its start chain holds the high side's own stage-1 run)
    chain = [{"run": "(earlier runs, not itemised)", "cpu_minutes": 300.0}, {"run": "runs/a/stage1/final.ckpt", "cpu_minutes": 50.0}]
    high = {"stage1": {"from": "runs/b/stage1/final.ckpt", "cpu_minutes": 20.0, "start_runs": chain}, "stage2": {"cpu_minutes": 30.0}}
    low = {
        "stage1": {"from": "runs/c/stage1/final.ckpt", "cpu_minutes": 10.0, "start_runs": [*chain, {"run": "runs/b/stage1/final.ckpt", "cpu_minutes": 20.0}]},
        "stage2": {"cpu_minutes": 5.0},
    }
    assert shared_stage1_minutes(low, high) == shared_stage1_minutes(high, low) == 370.0
    # the same run name with other minutes (retrained in place) is another run; a stage-1 store hit is named by its file
    assert shared_stage1_minutes(high, {"stage1": {"from": "runs/b/stage1/final.ckpt", "cpu_minutes": 21.0}}) == 0.0
    assert shared_stage1_minutes({"stage1": {"reused": "s.ckpt", "cpu_minutes": 9.0}}, {"stage1": {"reused": "s.ckpt", "cpu_minutes": 9.0}}) == 9.0
    assert shared_stage1_minutes({}, high) == 0.0
    root = tmp_path / "zoo"
    root.mkdir()
    _entry(root, "hyper_md.narrow", 0, 385.0, low)
    _entry(root, "hyper_md.wide", 1, 400.0, high)
    entry = publish_route("hyper_md.narrow", "hyper_md.wide", "routed", 0.26, None, zoo_dir=root)
    assert entry.metrics["training"] == {"cpu_minutes_total": 415.0, "sides": {"low": 385.0, "high": 400.0}, "shared_stage1": 370.0}
    row = next(line for line in zoo_table(root).splitlines() if "`hyper_md.routed`" in line)
    assert "| 415.0 (both, their shared stage 1 (370.0) once) |" in row
