"""The Hydra configs compose, and `fit` runs every registered model end to end with trainer=smoke."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from conftest import compose_fit
from hydra import compose, initialize_config_dir

from hypermd import zoo
from hypermd.atomic import load_torch
from hypermd.data.facets import PatchSettings
from hypermd.export import load_model
from hypermd.fit import UNITEMISED, _runs_behind, _stage1_from, stage1_key, train
from hypermd.geometry import add_gaussian_noise, save_mesh
from hypermd.models import list_models

CONF = str(Path(__file__).resolve().parents[1] / "conf")


@pytest.fixture(scope="module")
def mesh_folder(tmp_path_factory) -> Path:
    """Three small clean meshes: a sphere, a box and a cylinder (~1-2k faces each)."""
    folder = tmp_path_factory.mktemp("meshes")
    sphere = trimesh.creation.icosphere(subdivisions=3)
    box = trimesh.creation.box(extents=(1.0, 0.6, 0.4))
    v, f = box.vertices, box.faces
    for _ in range(4):
        v, f = trimesh.remesh.subdivide(v, f)
    cylinder = trimesh.creation.cylinder(radius=0.5, height=1.0, sections=48)
    v2, f2 = cylinder.vertices, cylinder.faces
    v2, f2 = trimesh.remesh.subdivide_to_size(v2, f2, max_edge=0.08)
    save_mesh(folder / "sphere.obj", sphere.vertices, sphere.faces)
    save_mesh(folder / "box.obj", v, f)
    save_mesh(folder / "cylinder.obj", v2, f2)
    return folder


def fit_cfg(tmp_path: Path, mesh_folder: Path, *overrides: str):
    return compose_fit(
        tmp_path.parent / "cache", tmp_path.parent / "store", tmp_path / "run",
        "data=folder", f"data.source.path={mesh_folder}", "data.faces_per_mesh=256", "data.noise.gaussian_levels=[0.2]",
        "data.noise.impulsive_fractions=[0.2]", "data.batch_size=64", *overrides,
    )


def _options(group: str) -> list[str]:
    """The choices of a config group, read from conf/ (``data/common.yaml`` is shared settings, not a choice)."""
    return sorted(p.stem for p in (Path(CONF) / group).glob("*.yaml") if p.stem != "common")


@pytest.mark.parametrize("group", ["model", "data", "noise", "trainer", "stages", "experiment"])
def test_every_config_group_composes(group):
    options = _options(group)
    assert options
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        for option in options:
            cfg = compose("fit", overrides=[f"{group}={option}", "run_dir=/tmp/x"])
            if group in ("data", "noise"):
                datamodule_settings = cfg.data
                assert datamodule_settings.noise.gaussian_levels and datamodule_settings.source._target_.startswith("hypermd.data.sources.")
            elif group != "experiment":
                assert cfg[group] is not None
            if group == "model":
                assert cfg.model.name == option and option in list_models()
                assert cfg.model.denoise.iterations > 0


def test_every_registered_model_has_a_config():
    assert set(list_models()) == set(_options("model"))


def test_patch_defaults_of_code_and_configs_agree():
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("fit", overrides=["run_dir=/tmp/x"])
    assert PatchSettings(int(cfg.data.nodes), int(cfg.data.ring)) == PatchSettings()


def test_checkpoint_model_file_and_zoo_name_denoise_alike(tmp_path, mesh_folder):
    # Trained on patch settings other than the defaults: every way of naming the model must cut those patches.
    train(fit_cfg(tmp_path, mesh_folder, "model=hyper_md", "reuse_stage1=false", "data.nodes=20", "data.ring=1"))
    run = tmp_path / "run"
    zoo_dir = tmp_path / "zoo"
    zoo_dir.mkdir()
    shutil.copyfile(run / "model.pt", zoo_dir / "hyper_md.t.pt")
    zoo.add_entry(
        zoo.ZooEntry(
            name="hyper_md.t", arch="hyper_md", kwargs={}, file="hyper_md.t.pt", sha256=zoo.sha256_of(zoo_dir / "hyper_md.t.pt"),
            data="test", noise="test", command="test",
        ),
        zoo_dir,
    )
    mesh = trimesh.load(mesh_folder / "box.obj", process=False)
    noisy = add_gaussian_noise(mesh.vertices, mesh.faces, 0.3, seed=2)
    # the checkpoint carries the schedule fit exported with model.pt (refinement included)
    assert zoo.load(run / "stage3" / "final.ckpt").denoise_defaults == zoo.load(run / "model.pt").denoise_defaults
    assert zoo.load(run / "model.pt").denoise_defaults["refine_iterations"] > 0
    outputs = []
    for name in (run / "stage3" / "final.ckpt", run / "model.pt", "hyper_md.t"):
        runner = zoo.resolve(zoo.load(name, zoo_dir))
        assert runner.patch == PatchSettings(20, 1), name
        outputs.append(runner.run(noisy, mesh.faces, iterations=2, device="cpu")[0])
    for out in outputs[1:]:
        np.testing.assert_array_equal(out, outputs[0])


@pytest.mark.parametrize("model", list_models())
def test_fit_smoke_runs_every_model(tmp_path, mesh_folder, model):
    cfg = fit_cfg(tmp_path, mesh_folder, f"model={model}", "reuse_stage1=false")
    summary = train(cfg)
    run = tmp_path / "run"
    net, payload = load_model(run / "model.pt")
    for stage in net.needs_stages:
        assert (run / f"stage{stage}" / "final.ckpt").exists()
        events = list((run / "tensorboard" / f"stage{stage}").glob("events.out.tfevents.*"))
        assert events, f"no TensorBoard events for stage {stage}"
    assert sorted(summary["stages"]) == [f"stage{s}" for s in net.needs_stages]
    assert payload["model"] == model and payload["denoise"]["iterations"] > 0
    assert json.loads((run / "summary.json").read_text())["model"] == model
    # the exported weights are those of the last stage's checkpoint
    ckpt = torch.load(run / f"stage{net.needs_stages[-1]}" / "final.ckpt", weights_only=True)["state_dict"]
    for key, value in net.state_dict().items():
        torch.testing.assert_close(value, ckpt[f"net.{key}"])


def test_stage1_is_shared_between_ablations_and_runs_resume(tmp_path, mesh_folder):
    first = train(fit_cfg(tmp_path / "a", mesh_folder, "model=hyper_md"))
    assert "seconds" in first["stages"]["stage1"]
    second = train(fit_cfg(tmp_path / "b", mesh_folder, "model=hyper_md_no_fine"))
    assert "reused" in second["stages"]["stage1"]
    # every stage records its CPU time; a reused stage 1 carries the CPU time of the run that trained it
    assert all(first["stages"][k]["cpu_minutes"] > 0 for k in first["stages"])
    trained = load_torch(tmp_path / "a" / "run" / "stage1" / "final.ckpt")["hypermd_cpu_seconds"]  # seal verified
    assert second["stages"]["stage1"]["cpu_minutes"] == pytest.approx(trained / 60.0)
    assert trained / 60.0 <= first["stages"]["stage1"]["cpu_minutes"]  # the summary's is taken after the save
    assert second["stages"]["stage2"]["cpu_minutes"] > 0
    # a store entry from before seals and CPU records (plain torch.save, no hypermd_cpu_seconds) is still reused
    store = tmp_path / "store"
    (entry,) = store.glob("*.ckpt")
    legacy = load_torch(entry)
    legacy.pop("hypermd_cpu_seconds")
    torch.save(legacy, entry)  # written the way checkpoints were before seals: plain and unsealed
    third = train(fit_cfg(tmp_path / "c", mesh_folder, "model=hyper_md_no_coarse"))
    assert "reused" in third["stages"]["stage1"] and "cpu_minutes" not in third["stages"]["stage1"]
    a = torch.load(tmp_path / "a" / "run" / "stage1" / "final.ckpt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "b" / "run" / "stage2" / "final.ckpt", weights_only=True)["state_dict"]
    for key in a:
        if key.startswith("net.denoiser."):
            torch.testing.assert_close(a[key], b[key])  # stage 2 left the frozen N_D untouched
    # a finished run is not trained again, and keeps the records of the run that trained it
    finals = {p: p.stat().st_mtime_ns for p in (tmp_path / "a" / "run").glob("stage*/final.ckpt")}
    again = train(fit_cfg(tmp_path / "a", mesh_folder, "model=hyper_md"))
    assert again["stages"] == json.loads(json.dumps(first["stages"]))
    assert {p: p.stat().st_mtime_ns for p in finals} == finals
    # a run whose last stage was interrupted continues from its last checkpoint
    (tmp_path / "a" / "run" / "stage3" / "final.ckpt").unlink()
    assert (tmp_path / "a" / "run" / "stage3" / "last.ckpt").exists()
    resumed = train(fit_cfg(tmp_path / "a", mesh_folder, "model=hyper_md"))
    assert "seconds" in resumed["stages"]["stage3"]


def test_single_stage_needs_init_from(tmp_path, mesh_folder):
    with pytest.raises(ValueError, match="init_from"):
        train(fit_cfg(tmp_path, mesh_folder, "model=hyper_md", "stage=3"))
    with pytest.raises(ValueError, match="cannot run"):
        train(fit_cfg(tmp_path, mesh_folder, "model=gcn_denoiser", "stage=2"))


def test_single_stage_from_checkpoint(tmp_path, mesh_folder):
    from hypermd.publish import loss_text

    loss = ("stages.stage1.loss=distance", "stages.stage1.loss_power=1.25")
    first = train(fit_cfg(tmp_path / "a", mesh_folder, "model=gcn_denoiser", "reuse_stage1=false", *loss))
    assert first["stages"]["stage1"]["loss"] == "distance^1.25"
    ckpt = tmp_path / "a" / "run" / "stage1" / "final.ckpt"
    summary = train(fit_cfg(tmp_path / "b", mesh_folder, "model=hyper_md_no_fine", "stage=2", f"init_from={ckpt}"))
    assert list(summary["stages"]) == ["stage1", "stage2"]
    # the stage 1 the head was trained on is recorded with its own CPU time, so the zoo's total counts it, and with
    # the loss it was trained on (read from its checkpoint: this run's stages.stage1 says nothing of it)
    own = load_torch(ckpt, allow_unsealed=True)["hypermd_cpu_seconds"] / 60.0
    assert summary["stages"]["stage1"] == {"from": str(ckpt), "cpu_minutes": pytest.approx(own), "loss": "distance^1.25"}
    assert summary["stages"]["stage2"]["seconds"] > 0 and summary["stages"]["stage2"]["loss"] == "mse"
    assert loss_text(summary["stages"]) == " Loss: distance^1.25 (stage1); the rest MSE."
    assert loss_text({"stage1": {"cpu_minutes": 1.0}, "stage2": {"loss": "mse"}}) == ""  # records from before the option


def test_a_list_of_stages_from_a_stage1_checkpoint(tmp_path, mesh_folder, monkeypatch):
    # stage=[2,3] trains the head on one feature extraction (e.g. on other data than stage 1's) and exports it
    import hypermd.fit as fit

    train(fit_cfg(tmp_path / "a", mesh_folder, "model=gcn_denoiser", "reuse_stage1=false"))
    ckpt = tmp_path / "a" / "run" / "stage1" / "final.ckpt"
    calls = []
    real = fit.extract_features
    monkeypatch.setattr(fit, "extract_features", lambda *a, **k: calls.append(a[2]) or real(*a, **k))
    summary = train(fit_cfg(tmp_path / "b", mesh_folder, "model=hyper_md", "stage=[2,3]", f"init_from={ckpt}"))
    assert list(summary["stages"]) == ["stage1", "stage2", "stage3"]
    assert summary["stages"]["stage1"]["from"] == str(ckpt)
    assert len(calls) == 2  # train and validation features, once for both stages
    run = tmp_path / "b" / "run"
    first, third = _weights(ckpt, "net.denoiser."), _weights(run / "stage3" / "final.ckpt", "net.denoiser.")
    assert first and all(torch.equal(first[k], third[k]) for k in first)  # N_D untouched by the head's stages
    assert (run / "model.pt").exists() and json.loads((run / "summary.json").read_text())["stages"]["stage1"]["from"] == str(ckpt)
    # rerun: both stages done, the records kept
    again = train(fit_cfg(tmp_path / "b", mesh_folder, "model=hyper_md", "stage=[2,3]", f"init_from={ckpt}"))
    assert again["stages"]["stage2"] == summary["stages"]["stage2"] and again["stages"]["stage1"] == summary["stages"]["stage1"]


@pytest.mark.parametrize(
    "stage, message",
    [("[3,2]", "consecutive stages"), ("[1,3]", "consecutive stages"), ("[2,4]", "cannot run \\[4\\]"), ("[]", "cannot run"), ("two", "expected null")],
)
def test_a_wrong_list_of_stages_is_refused(tmp_path, mesh_folder, stage, message):
    with pytest.raises(ValueError, match=message):
        train(fit_cfg(tmp_path, mesh_folder, "model=hyper_md", f"stage={stage}"))


def _weights(path: Path, prefix: str) -> dict[str, torch.Tensor]:
    state = load_torch(path, allow_unsealed=True)["state_dict"]
    return {k: v for k, v in state.items() if k.startswith(prefix)}


def test_a_later_stage_alone_continues_from_the_run_folders_stage_before(tmp_path, mesh_folder):
    # stage=2 then stage=3 in one run folder: stage 3 starts from stage 2's weights, not from a fresh net
    cfg = lambda *o: fit_cfg(tmp_path, mesh_folder, "model=hyper_md", "reuse_stage1=false", *o)
    train(cfg("stage=1"))
    second = train(cfg("stage=2"))
    third = train(cfg("stage=3"))
    run = tmp_path / "run"
    # each later run keeps the records of the stages before it, so the last summary is the whole run's
    assert list(third["stages"]) == ["stage1", "stage2", "stage3"]
    assert third["stages"]["stage2"] == second["stages"]["stage2"] and third["stages"]["stage1"] == second["stages"]["stage1"]
    s1, s2, s3 = (run / f"stage{k}" / "final.ckpt" for k in (1, 2, 3))
    for prefix in ("net.denoiser.", "net.candidates."):
        before, after = _weights(s2, prefix), _weights(s3, prefix)  # both frozen in stage 3
        assert before and all(torch.equal(before[k], after[k]) for k in before), prefix
    first, second = _weights(s1, "net.denoiser."), _weights(s2, "net.denoiser.")
    assert all(torch.equal(first[k], second[k]) for k in first)


def test_a_continued_stage_1_counts_the_cpu_time_of_its_start(tmp_path, mesh_folder):
    from hypermd.publish import _cpu_total

    train(fit_cfg(tmp_path / "a", mesh_folder, "model=gcn_denoiser", "reuse_stage1=false"))
    start = tmp_path / "a" / "run" / "stage1" / "final.ckpt"
    before = load_torch(start)["hypermd_cpu_seconds"] / 60.0
    trained = train(fit_cfg(tmp_path / "b", mesh_folder, "model=gcn_denoiser", f"init_from={start}"))["stages"]
    reused = train(fit_cfg(tmp_path / "c", mesh_folder, "model=hyper_md_no_fine", f"init_from={start}"))["stages"]  # from the store
    assert "reused" in reused["stage1"] and "reused" not in trained["stage1"]
    for stages in (trained, reused):
        assert stages["stage1"]["start_cpu_minutes"] == pytest.approx(before) and stages["stage1"]["start"] == str(start)
        assert _cpu_total(stages) == pytest.approx(before + sum(r["cpu_minutes"] for r in stages.values()))
    assert _cpu_total({"stage1": {"cpu_minutes": 1.0, "start": "x.ckpt"}}) is None  # a start of unknown cost
    # A continuation of the continuation counts the whole chain: b's own time and a's, which b's checkpoint carries.
    again = tmp_path / "b" / "run" / "stage1" / "final.ckpt"
    saved = load_torch(again)
    assert saved["hypermd_start_cpu_seconds"] / 60.0 == pytest.approx(before) and saved["hypermd_cpu_seconds"] > 0
    third = train(fit_cfg(tmp_path / "d", mesh_folder, "model=gcn_denoiser", f"init_from={again}", "reuse_stage1=false"))["stages"]
    assert third["stage1"]["start_cpu_minutes"] == pytest.approx(before + saved["hypermd_cpu_seconds"] / 60.0, rel=1e-9)
    # ... and itemises it, oldest first: each run with its own time, summing to the start's
    for stages in (trained, reused):
        assert stages["stage1"]["start_runs"] == [{"run": str(start), "cpu_minutes": pytest.approx(before)}]
    runs = third["stage1"]["start_runs"]
    assert [r["run"] for r in runs] == [str(start), str(again)]
    assert runs[1]["cpu_minutes"] == pytest.approx(saved["hypermd_cpu_seconds"] / 60.0)
    assert sum(r["cpu_minutes"] for r in runs) == pytest.approx(third["stage1"]["start_cpu_minutes"], rel=1e-9)
    # a head trained on a continued stage-1 file records the runs behind that file
    assert _stage1_from(again)["start_runs"] == [{"run": str(start), "cpu_minutes": pytest.approx(before)}]


def test_runs_behind_a_checkpoint_older_than_their_record_are_one_item_of_their_sum():
    assert _runs_behind({"hypermd_cpu_seconds": 60.0, "hypermd_start_cpu_seconds": 300.0}) == [{"run": UNITEMISED, "cpu_minutes": 5.0}]
    assert _runs_behind({"hypermd_cpu_seconds": 60.0, "hypermd_start_cpu_seconds": 0.0}) == []  # trained from scratch
    runs = [{"run": "a.ckpt", "cpu_minutes": 2.0}, {"run": "b.ckpt", "cpu_minutes": 3.0}]
    assert _runs_behind({"hypermd_start_cpu_seconds": 300.0, "hypermd_start_runs": runs}) == runs


def test_stage1_key_of_a_continued_stage_1_hashes_its_start(tmp_path, mesh_folder):
    base = stage1_key(fit_cfg(tmp_path, mesh_folder))
    a, b = tmp_path / "a.ckpt", tmp_path / "b.ckpt"
    a.write_bytes(b"first")
    b.write_bytes(b"second")
    key_a = stage1_key(fit_cfg(tmp_path, mesh_folder, f"init_from={a}"))
    assert key_a != base
    assert key_a != stage1_key(fit_cfg(tmp_path, mesh_folder, f"init_from={b}"))
    shutil.copyfile(a, tmp_path / "c.ckpt")  # the content counts, not the path
    assert key_a == stage1_key(fit_cfg(tmp_path, mesh_folder, f"init_from={tmp_path / 'c.ckpt'}"))


@pytest.mark.parametrize("experiment", sorted(p.stem for p in (Path(CONF) / "experiment").glob("*.yaml")))
def test_run_dir_override_moves_hydras_record_with_every_experiment(experiment, tmp_path):
    # an experiment's own run folder must not win over run_dir=: Hydra's record (.hydra/, which publish reads)
    # would land in the experiment's folder, another run's, while the artefacts went to run_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        given = compose("fit", overrides=[f"experiment={experiment}", f"run_dir={tmp_path}"], return_hydra_config=True)
        plain = compose("fit", overrides=[f"experiment={experiment}"], return_hydra_config=True)
    assert OmegaConf.select(given, "hydra.run.dir") == str(tmp_path)
    assert OmegaConf.select(plain, "hydra.run.dir").startswith("runs/")


def test_stage1_key_ignores_progress_but_not_data(tmp_path, mesh_folder):
    base = stage1_key(fit_cfg(tmp_path, mesh_folder))
    assert stage1_key(fit_cfg(tmp_path, mesh_folder, "data.progress=true")) == base
    assert stage1_key(fit_cfg(tmp_path, mesh_folder, "data.faces_per_mesh=128")) != base
    assert stage1_key(fit_cfg(tmp_path, mesh_folder, "model=hyper_md_no_fine")) == base


def test_a_wider_stage_1_grows_from_a_narrower_one_with_init_widen(tmp_path, mesh_folder):
    from hypermd.models.widen import widen_state

    narrow = ("+model.kwargs.static_widths=[16,16,16]", "+model.kwargs.dynamic_widths=[16,16,16]", "+model.kwargs.fusion_width=32")
    train(fit_cfg(tmp_path / "a", mesh_folder, "model=gcn_denoiser", "reuse_stage1=false", *narrow))
    start = tmp_path / "a" / "run" / "stage1" / "final.ckpt"
    with pytest.raises(ValueError, match=r"final.ckpt: its N_D has other widths than the model: static_widths \(16, 16, 16\) \(model: \(32, 32, 32\)\).*init_widen=true"):
        train(fit_cfg(tmp_path / "b", mesh_folder, "model=gcn_denoiser", f"init_from={start}", "stages.stage1.epochs=0"))
    with pytest.raises(ValueError, match="init_widen=true starts a wider stage 1 from a narrower N_D: give init_from"):
        train(fit_cfg(tmp_path / "c", mesh_folder, "model=gcn_denoiser", "init_widen=true"))
    with pytest.raises(ValueError, match=r"init_widen=true widens the N_D that stage 1 trains on; stage=2 starts at stage 2"):
        train(fit_cfg(tmp_path / "c", mesh_folder, "model=hyper_md", "stage=2", f"init_from={start}", "init_widen=true"))
    wide = fit_cfg(tmp_path / "d", mesh_folder, "model=gcn_denoiser", f"init_from={start}", "init_widen=true", "stages.stage1.lr=0.0")
    assert stage1_key(wide) != stage1_key(fit_cfg(tmp_path / "d", mesh_folder, "model=gcn_denoiser", f"init_from={start}"))
    summary = train(wide)
    assert summary["stages"]["stage1"]["start"] == str(start)
    # at learning rate 0 the weights stay the widened start (BatchNorm's running statistics move; the weights not)
    trained = _weights(tmp_path / "d" / "run" / "stage1" / "final.ckpt", "net.denoiser.")
    narrow_nd = {k[len("net.denoiser.") :]: v for k, v in _weights(start, "net.denoiser.").items()}
    expected = widen_state(narrow_nd, load_model(tmp_path / "d" / "run" / "model.pt")[0].denoiser.config)
    for key in ("static.0.linear.weight", "dynamic.2.linear.weight", "fusion.weight", "head.linears.3.weight", "head.norms.1.weight"):
        assert torch.equal(trained[f"net.denoiser.{key}"], expected[key]), key
    assert trained["net.denoiser.fusion.weight"].shape == (64, 6 * 32)


def test_stage1_key_keeps_earlier_store_entries_under_the_paper_loss(tmp_path, mesh_folder):
    from omegaconf import open_dict

    cfg = fit_cfg(tmp_path, mesh_folder)
    assert cfg.stages.stage1.loss == "mse"
    with open_dict(cfg):
        del cfg.stages.stage1["loss"]  # a configuration from before the loss option
    assert stage1_key(fit_cfg(tmp_path, mesh_folder)) == stage1_key(cfg)
    distance = stage1_key(fit_cfg(tmp_path, mesh_folder, "stages.stage1.loss=distance"))
    assert distance != stage1_key(cfg)
    assert stage1_key(fit_cfg(tmp_path, mesh_folder, "stages.stage1.loss=distance", "stages.stage1.loss_power=1.0")) == distance
    assert stage1_key(fit_cfg(tmp_path, mesh_folder, "stages.stage1.loss=distance", "stages.stage1.loss_power=1.5")) != distance
    assert stage1_key(fit_cfg(tmp_path, mesh_folder, "stages.stage1.loss_power=1.5")) == stage1_key(cfg)  # ignored by MSE


def test_an_unknown_loss_is_refused_in_one_line(tmp_path, mesh_folder):
    with pytest.raises(ValueError, match=r"stages.stage1: loss must be one of \['distance', 'mse'\], got 'l1'"):
        train(fit_cfg(tmp_path, mesh_folder, "model=gcn_denoiser", "stages.stage1.loss=l1"))
    with pytest.raises(ValueError, match=r"stages.stage2: loss_power must lie in \[1, 2\]"):
        train(fit_cfg(tmp_path, mesh_folder, "model=hyper_md", "stages.stage2.loss_power=0.5"))
