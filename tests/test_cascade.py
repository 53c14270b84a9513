"""The cascade: its schedule field, the second network in the denoising loop and the model file, and ``fit stage=cascade``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import compose_fit

from hypermd import zoo
from hypermd.atomic import load_torch
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.cascade import FirstPassSource, spread_copies
from hypermd.data.facets import FacetContext, PatchSettings
from hypermd.data.sources import NoiseProtocol, SyntheticSource
from hypermd.denoise import denoise
from hypermd.denoise import main as denoise_main
from hypermd.export import load_model, read_model_file, save_model
from hypermd.fit import train
from hypermd.geometry import add_gaussian_noise, face_normals, normalize_scale, save_mesh, vertex_adjacency_faces
from hypermd.inference import LearnedDenoiser, NetworkNormals, NoiseRoute, Schedule, noise_ratio, refine
from hypermd.inference.network import ring_spread
from hypermd.lit import CascadeStage
from hypermd.lit.base import checkpoint_loss
from hypermd.lit.summary import describe_stage
from hypermd.metrics import angular_error
from hypermd.models import create_model

CONF = str(Path(__file__).resolve().parents[1] / "conf")
DEFAULTS = {"iterations": 2, "vertex_iterations": 5, "nodes": 32, "ring": 2}


def untrained(name: str, seed: int):
    torch.manual_seed(seed)
    return create_model(name).eval()


def test_cascade_field_is_validated_and_off_by_default():
    assert Schedule().cascade is False and "cascade" in Schedule.fields()
    for kwargs, message in [
        ({"cascade": 1}, "cascade must be True or False, got 1"),
        ({"cascade": "yes"}, "cascade must be True or False"),
    ]:
        with pytest.raises(ValueError, match=message):
            Schedule(**kwargs)
    assert Schedule(cascade=np.bool_(True)).cascade is True
    assert Schedule(cascade=True, iterations=1).cascade is True  # allowed: the second network just never runs
    assert Schedule.from_mapping({**DEFAULTS, "cascade": True}).cascade is True
    assert Schedule.from_mapping({**DEFAULTS, "cascade": True}, cascade=False).cascade is False
    # a stored mapping without the field keeps its identity (evaluation's model key, publish --schedule-from)
    assert "cascade" not in Schedule.stored(DEFAULTS)


def test_cascade_of_a_model_without_second_network_is_a_clear_error(box):
    v, f = box
    runner = LearnedDenoiser(untrained("gcn_denoiser", 0), DEFAULTS, "plain")
    for call in (
        lambda: runner.planned_steps(cascade=True),
        lambda: runner.run(v, f, cascade=True, device="cpu"),
        lambda: runner.network_steps(v, f, Schedule(iterations=2, cascade=True)),
        lambda: denoise((v, f), runner, cascade=True),
    ):
        with pytest.raises(ValueError, match="cascade: model 'plain' has no second network .*stage=cascade"):
            call()


def test_one_iteration_of_a_cascade_model_is_its_first_network_alone(box, one_thread):
    # the default zoo model has its cascade on: denoise(..., iterations=1) must still work, with net 1 only
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=4)
    first, second = untrained("gcn_denoiser", 0), untrained("gcn_denoiser", 1)
    pair = LearnedDenoiser(first, {**DEFAULTS, "cascade": True}, "pair", cascade=second)
    alone = LearnedDenoiser(first, DEFAULTS, "alone")
    np.testing.assert_array_equal(pair.run(noisy, f, iterations=1, device="cpu")[0], alone.run(noisy, f, iterations=1, device="cpu")[0])


@pytest.mark.parametrize("name", ["gcn_denoiser", "hyper_md"])
def test_cascade_runs_the_second_network_from_iteration_two(box, one_thread, name):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=4)
    first, second = untrained(name, 0), untrained(name, 1)
    runner = LearnedDenoiser(first, DEFAULTS, "pair", cascade=second)
    out, report = runner.run(noisy, f, cascade=True, refine_iterations=2, device="cpu")
    assert report.schedule["cascade"] is True
    # by hand: iteration 1 the first network, iteration 2 the second, refinement guided by the second's normals
    schedule = Schedule.from_mapping(DEFAULTS, refine_iterations=1)
    work, normalization = normalize_scale(noisy)
    context = FacetContext(f, len(work), PatchSettings())
    for net in (first, second):
        guidance = NetworkNormals(net, context, torch.device("cpu"))(work)
        work = context.updater(work, guidance, schedule.vertex_iterations)
    refiner = GuidedFiltering(f, len(work), radius=schedule.refine_radius)
    for _ in range(2):
        work = refine(work, f, guidance, schedule, refiner)
    np.testing.assert_array_equal(out, normalization.invert(work))
    # off: the first network alone, exactly as a model without a second one
    off, _ = runner.run(noisy, f, refine_iterations=2, device="cpu")
    alone, _ = LearnedDenoiser(first, DEFAULTS, "alone").run(noisy, f, refine_iterations=2, device="cpu")
    np.testing.assert_array_equal(off, alone)
    assert not np.allclose(off, out)


def test_zoo_entries_denoise_as_before(box, one_thread):
    # only the *_cascade entries carry and run a second network; the default model's output is the
    # plain loop of its networks (iteration 1 the first, later ones the second when its cascade is on)
    for name in zoo.list():
        runner = zoo.resolve(name)
        if isinstance(runner, NoiseRoute):  # its two sides are zoo entries of their own (tests/test_zoo_route.py)
            continue
        if name.endswith("_cascade"):
            assert runner.cascade is not None and runner.schedule.cascade is True, name
        else:
            assert runner.cascade is None and runner.schedule.cascade is False, name
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=6)
    default = zoo.resolve(zoo.default_name())
    # a default that routes by noise runs the side it picks for this input: that side is what the loop below follows
    runner = default.pick(noisy, f)[0] if isinstance(default, NoiseRoute) else default
    out, _ = runner.run(noisy, f, device="cpu")
    if runner is not default:
        np.testing.assert_array_equal(default.run(noisy, f, device="cpu")[0], out)
    schedule = runner.schedule
    work, normalization = normalize_scale(noisy)
    context = FacetContext(f, len(work), runner.patch)
    networks = [NetworkNormals(net, context, torch.device("cpu")) for net in (runner.net, runner.cascade) if net is not None]
    rings = vertex_adjacency_faces(f, len(work))
    inputs = face_normals(work, f)
    for i in range(schedule.iterations):
        network = networks[min(i, len(networks) - 1) if schedule.cascade else 0]
        if i > 0 and schedule.network_facet_angle > 0:  # the facet gate: the settled facets keep their prediction
            through = np.flatnonzero(ring_spread(guidance, rings) > schedule.network_facet_angle)
            gated = network(work, None, through, guidance)
            # (the facets that ran get the full pass's normals, up to float32 rounding of other batches)
            np.testing.assert_allclose(gated[through], network(work)[through], atol=1e-5)
            guidance = gated
        else:
            guidance = network(work)
        work = context.updater(work, guidance, schedule.vertex_iterations)
        # the network's early stop: after its light count, below its noise ratio
        if i + 1 == schedule.network_light_iterations and schedule.network_stops(noise_ratio(inputs, guidance, rings)):
            break
    refiner = GuidedFiltering(f, len(work), radius=schedule.refine_radius, updater=context.updater)
    # the refinement's light gate on the same ratio, of the prediction it follows
    steps = schedule.refine_steps(noise_ratio(inputs, guidance, rings) if schedule.refine_light_ratio else None)
    for _ in range(steps):
        work = refine(work, f, guidance, Schedule.from_mapping(runner.defaults, refine_iterations=1), refiner)
    np.testing.assert_array_equal(out, normalization.invert(work))
    plain = runner.run(noisy, f, device="cpu", cascade=False)[0]
    if schedule.cascade:
        assert not np.allclose(plain, out)  # the second network really ran
    else:
        np.testing.assert_array_equal(plain, out)


def test_model_file_round_trips_the_second_network(tmp_path, box, one_thread):
    first, second = untrained("hyper_md", 0), untrained("hyper_md", 1)
    save_model(tmp_path / "pair.pt", first, "hyper_md", {}, {**DEFAULTS, "cascade": True}, cascade=second)
    save_model(tmp_path / "single.pt", first, "hyper_md", {}, DEFAULTS)
    net, payload = load_model(tmp_path / "pair.pt")
    assert "cascade" not in payload and set(net.state_dict()) == set(first.state_dict())  # the first net's weights only
    for key, value in second.state_dict().items():
        torch.testing.assert_close(net.cascade.state_dict()[key], value)
    assert load_model(tmp_path / "single.pt")[0].cascade is None
    assert "cascade" not in read_model_file(tmp_path / "single.pt")
    # the stored default runs the cascade; --no-cascade / cascade=False runs the first network alone
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=7)
    stored = denoise((noisy, f), str(tmp_path / "pair.pt"))[0]
    explicit = LearnedDenoiser(first, DEFAULTS, cascade=second).run(noisy, f, cascade=True)[0]
    np.testing.assert_array_equal(stored, explicit)
    np.testing.assert_array_equal(denoise((noisy, f), str(tmp_path / "pair.pt"), cascade=False)[0], denoise((noisy, f), str(tmp_path / "single.pt"))[0])


def test_cli_cascade_flag(tmp_path, sphere, capsys):
    v, f = sphere
    save_mesh(tmp_path / "in.obj", add_gaussian_noise(v, f, 0.2, seed=1), f)
    first, second = untrained("gcn_denoiser", 0), untrained("gcn_denoiser", 1)
    save_model(tmp_path / "pair.pt", first, "gcn_denoiser", {}, DEFAULTS, cascade=second)
    save_model(tmp_path / "single.pt", first, "gcn_denoiser", {}, DEFAULTS)
    base = [str(tmp_path / "in.obj"), "--model", str(tmp_path / "pair.pt")]
    assert denoise_main([*base, "-o", str(tmp_path / "on.ply"), "--cascade"]) == 0
    assert "(cascade: the second network from iteration 2)" in capsys.readouterr().out
    assert denoise_main([*base, "-o", str(tmp_path / "off.ply"), "--no-cascade"]) == 0
    assert "(cascade:" not in capsys.readouterr().out
    for argv, message in [
        ([str(tmp_path / "in.obj"), "-o", str(tmp_path / "x.ply"), "--model", str(tmp_path / "single.pt"), "--cascade"], "has no second network"),
        ([*base, "-o", str(tmp_path / "x.ply"), "--cascade", "--iterations", "1"], "--cascade needs --iterations >= 2"),
    ]:
        with pytest.raises(SystemExit) as info:
            denoise_main(argv)
        assert info.value.code == 2 and message in capsys.readouterr().err


def test_spread_copies_covers_the_levels():
    assert spread_copies(13, None, 5) == list(range(13))
    assert spread_copies(13, 2, 0) == [0, 6] and spread_copies(13, 2, 12) == [5, 12]
    assert {k for i in range(13) for k in spread_copies(13, 1, i)} == set(range(13))
    with pytest.raises(ValueError, match="copies_per_mesh"):
        spread_copies(13, 0, 0)


def cascade_cfg(tmp_path: Path, *overrides: str):
    return compose_fit(
        tmp_path / "cache", tmp_path / "store", tmp_path / "run",
        "model=gcn_denoiser", "data=synthetic", "data.source.n_shapes=3", "data.source.min_faces=2000", "data.source.max_faces=2500",
        "data.faces_per_mesh=128", "data.noise.gaussian_levels=[0.2,0.4]", "data.noise.impulsive_fractions=[0.2]", "data.batch_size=32",
        *overrides,
    )


def test_fit_cascade_stage_trains_exports_and_denoises(tmp_path, box, one_thread):
    with pytest.raises(ValueError, match="init_from"):
        train(cascade_cfg(tmp_path, "stage=cascade"))  # no run yet, no model.pt
    train(cascade_cfg(tmp_path))
    run = tmp_path / "run"
    first = zoo.resolve(str(run / "model.pt"))
    # on the run's own model.pt, with its own training loss
    summary = train(cascade_cfg(tmp_path, "stage=cascade", "stages.cascade.loss=distance", "stages.cascade.loss_power=1.5"))
    assert (run / "stage4" / "final.ckpt").exists() and list((run / "tensorboard" / "stage4").glob("events.out.tfevents.*"))
    assert summary["stages"]["cascade"]["loss"] == "distance^1.5" and summary["stages"]["stage1"]["loss"] == "mse"
    checkpoint = load_torch(run / "stage4" / "final.ckpt", allow_unsealed=True)  # weights_only, as fit reads one
    assert checkpoint["hyper_parameters"]["loss_power"] == 1.5 and checkpoint_loss(checkpoint) == "distance^1.5"
    assert summary["stages"]["cascade"]["cpu_minutes"] > 0 and "stage1" in summary["stages"]
    built = summary["stages"]["cascade"]["first_pass_cpu_minutes"]
    assert built > 0
    assert json.loads((run / "summary.json").read_text())["stages"]["cascade"]["train_patches"] > 0
    runner = zoo.resolve(str(run / "model.pt"))
    assert runner.schedule.cascade is True and runner.cascade is not None
    for key, value in first.net.state_dict().items():  # the first network is kept as it was
        torch.testing.assert_close(runner.net.state_dict()[key], value)
    assert any(not torch.equal(runner.cascade.state_dict()[k], v) for k, v in first.net.state_dict().items())
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=8)
    on, report = runner.run(noisy, f, device="cpu")
    off, _ = runner.run(noisy, f, device="cpu", cascade=False)
    np.testing.assert_array_equal(off, first.run(noisy, f, device="cpu")[0])
    assert report.schedule["cascade"] and np.isfinite(on).all() and not np.allclose(on, off)
    # a finished cascade is not trained again; its checkpoint is not a model by itself
    mtime = (run / "stage4" / "final.ckpt").stat().st_mtime_ns
    train(cascade_cfg(tmp_path, "stage=cascade"))
    assert (run / "stage4" / "final.ckpt").stat().st_mtime_ns == mtime
    # trained again on the first-pass cache it left: the cache's build cost is still what is reported
    shutil.rmtree(run / "stage4")
    again = train(cascade_cfg(tmp_path, "stage=cascade"))  # (model.pt's first network is the same: the same cache)
    assert again["stages"]["cascade"]["first_pass_cpu_minutes"] == built
    with pytest.raises(zoo.ZooError, match="cascade-stage checkpoint"):
        zoo.load(run / "stage4" / "final.ckpt")


def test_first_pass_source_keeps_clean_mesh_and_runs_the_first_network(tmp_path, one_thread):
    source = SyntheticSource(n_shapes=1, min_faces=2000, max_faces=2500)
    noise = NoiseProtocol(gaussian_levels=(0.3,), impulsive_fractions=(0.3,))
    net = untrained("gcn_denoiser", 0)
    save_model(tmp_path / "m.pt", net, "gcn_denoiser", {}, {**DEFAULTS, "refine_iterations": 3})
    passed = FirstPassSource(source, noise, str(tmp_path / "m.pt")).load(0)
    sample = source.load(0)
    np.testing.assert_array_equal(passed.vertices, sample.vertices)
    clean, normalization = normalize_scale(sample.vertices)
    runner = zoo.resolve(str(tmp_path / "m.pt"))
    for (label, out), (noisy_label, noisy) in zip(passed.noisy, noise.apply(sample.name, clean, sample.faces), strict=True):
        assert label == noisy_label
        expected, _ = runner.run(noisy, sample.faces, iterations=1, refine_iterations=0, device="cpu")
        # one iteration, no refinement; run() normalizes by the noisy mesh's box, the source by the clean one's
        assert angular_error(normalization.apply(out), sample.faces, expected) < 1e-3


def test_cascade_stage_trains_every_parameter():
    lit = CascadeStage(model="hyper_md")
    params = lit.trainable_parameters()
    assert len(params) == len(list(lit.net.parameters())) and all(p.requires_grad for p in params)
    lit.net.train()
    assert all(m.training for m in lit.net.modules())  # nothing kept frozen in eval mode
    text = describe_stage(lit.net, 4, lit.net_stage() is None)
    assert text.count("trained in this stage") == 3 and "frozen" not in text


def test_zoo_entry_and_evaluate_use_a_stored_cascade(tmp_path, box, one_thread):
    from hypermd.evaluation.methods import resolve_methods

    first, second = untrained("gcn_denoiser", 0), untrained("gcn_denoiser", 1)
    zoo_dir = tmp_path / "zoo"
    zoo_dir.mkdir()
    save_model(zoo_dir / "g.pt", first, "gcn_denoiser", {}, DEFAULTS, cascade=second)
    zoo.add_entry(
        zoo.ZooEntry(
            name="gcn_denoiser.t", arch="gcn_denoiser", kwargs={}, file="g.pt", sha256=zoo.sha256_of(zoo_dir / "g.pt"),
            data="test", noise="test", command="test", denoise={**DEFAULTS, "cascade": True},
        ),
        zoo_dir,
    )
    runner = zoo.resolve("gcn_denoiser.t", zoo_dir)  # the index's schedule turns the file's cascade on
    assert runner.schedule.cascade and runner.cascade is not None
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=9)
    expected, _ = LearnedDenoiser(first, DEFAULTS, cascade=second).run(noisy, f, cascade=True)
    np.testing.assert_array_equal(runner.run(noisy, f)[0], expected)
    (method,) = resolve_methods([str(zoo_dir / "g.pt")])
    assert zoo.resolve(method.runner).cascade is not None and method.identity["schedule"] == Schedule.stored(DEFAULTS)


def _hydra_record(run: Path, overrides: list[str], cfg) -> None:
    """What Hydra's app runner writes into a run folder (train() called directly writes none)."""
    from omegaconf import OmegaConf

    (run / ".hydra").mkdir(exist_ok=True)
    (run / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    (run / ".hydra" / "config.yaml").write_text(OmegaConf.to_yaml(cfg))


def test_publish_a_cascade_run_shares_its_first_networks_zoo_file(tmp_path, box, one_thread):
    from hypermd.publish import publish

    cfg = cascade_cfg(tmp_path)
    train(cfg)
    run, zoo_dir = tmp_path / "run", tmp_path / "zoo"
    zoo_dir.mkdir()
    _hydra_record(run, ["model=gcn_denoiser"], cfg)
    shutil.copytree(run, tmp_path / "plain")
    train(cascade_cfg(tmp_path, "stage=cascade"))  # on the run's own model.pt, which then holds both networks
    _hydra_record(run, ["model=gcn_denoiser", "stage=cascade"], cfg)
    with pytest.raises(ValueError, match="not in the zoo; publish its run first"):
        publish(run, "t_cascade", None, False, zoo_dir=zoo_dir)
    first = publish(tmp_path / "plain", "t", None, False, zoo_dir=zoo_dir)
    with pytest.raises(ValueError, match="first network's own entry"):
        publish(run, "t", None, False, zoo_dir=zoo_dir)
    entry = publish(run, "t_cascade", None, False, zoo_dir=zoo_dir)
    # one copy of each network: the first entry's file, and the second network alone
    assert (entry.file, entry.sha256, entry.second_file) == (first.file, first.sha256, "gcn_denoiser.t_cascade.second.pt")
    assert sorted(p.name for p in zoo_dir.glob("*.pt")) == sorted([first.file, entry.second_file])
    assert entry.second_sha256 == zoo.sha256_of(zoo_dir / entry.second_file)
    assert entry.denoise["cascade"] is True and entry.command == f"{first.command} && python -m hypermd.fit model=gcn_denoiser stage=cascade"
    assert entry.metrics["training"]["cascade"]["train_patches"] > 0
    # it denoises as the run's own two-network model.pt, and its first entry is unchanged
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=10)
    runner, own = zoo.resolve(entry.name, zoo_dir), zoo.resolve(str(run / "model.pt"))
    np.testing.assert_array_equal(runner.run(noisy, f, device="cpu")[0], own.run(noisy, f, device="cpu", cascade=True)[0])
    assert zoo.resolve(first.name, zoo_dir).cascade is None
    # the second file alone is no model; a tampered one is refused; the shared first file is not overwritten
    with pytest.raises(zoo.ZooError, match="second network only"):
        zoo.load(zoo_dir / entry.second_file)
    with pytest.raises(ValueError, match=r"also read by the zoo entries \['gcn_denoiser.t_cascade'\]"):
        publish(tmp_path / "plain", "t", None, False, zoo_dir=zoo_dir)
    data = bytearray((zoo_dir / entry.second_file).read_bytes())
    data[len(data) // 2] ^= 1
    (zoo_dir / entry.second_file).write_bytes(bytes(data))
    with pytest.raises(zoo.ZooError, match="corrupted or tampered"):
        zoo.load(entry.name, zoo_dir)


def test_a_second_network_file_is_bound_to_its_first(tmp_path):
    from hypermd.export import ModelFileError, load_second, save_second

    second = untrained("gcn_denoiser", 1)
    save_second(tmp_path / "s.pt", second, "gcn_denoiser", {}, "a" * 64)
    net = load_second(tmp_path / "s.pt", "a" * 64)
    for key, value in second.state_dict().items():
        torch.testing.assert_close(net.state_dict()[key], value)
    with pytest.raises(ModelFileError, match="another first network"):
        load_second(tmp_path / "s.pt", "b" * 64)
    save_model(tmp_path / "m.pt", second, "gcn_denoiser", {}, DEFAULTS)
    with pytest.raises(ModelFileError, match="not a cascade's second-network file"):
        load_second(tmp_path / "m.pt", "a" * 64)
    with pytest.raises(ModelFileError, match="second network only"):
        load_model(tmp_path / "s.pt")
