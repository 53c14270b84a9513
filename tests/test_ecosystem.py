"""The package where users install it: configs and zoo in the wheel, samples, folders of meshes, clusters, fit UX."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from lightning.pytorch.callbacks import Callback
from test_fit import fit_cfg, mesh_folder  # noqa: F401  (mesh_folder is a fixture)

from hypermd import _resources, zoo
from hypermd.export import load_model
from hypermd.geometry import estimate_noise, load_mesh
from hypermd.inference import NoiseRoute
from hypermd.lit.features import patch_batches
from hypermd.lit.progress import RunProgressBar
from hypermd.metrics import mesh_errors

ROOT = Path(__file__).resolve().parents[1]
CONF = str(ROOT / "conf")


def run(args: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """``python ARGS`` with this checkout importable, in ``cwd``."""
    full = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", **(env or {})}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=full, capture_output=True, text=True, timeout=timeout)


# --- configs and zoo as package data --------------------------------------------------------------


def test_checkout_uses_its_own_conf_and_zoo():
    assert _resources.conf_dir() == ROOT / "conf"
    assert _resources.zoo_dir() == ROOT / "zoo"
    if not os.environ.get("HYPERMD_ZOO"):
        assert zoo.ZOO_DIR == ROOT / "zoo"


def test_hypermd_zoo_overrides_the_shipped_zoo(tmp_path):
    out = run(["-c", "from hypermd import zoo; print(zoo.ZOO_DIR); print(zoo.list())"], tmp_path, {"HYPERMD_ZOO": str(tmp_path)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == [str(tmp_path), "[]"]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of this checkout (built without isolation: setuptools of this environment)."""
    out_dir = tmp_path_factory.mktemp("wheel")
    build = tmp_path_factory.mktemp("build")  # keep build/ out of the checkout
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out_dir), str(ROOT)],
        capture_output=True, text=True, timeout=600, cwd=build,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {done.stderr.strip().splitlines()[-1:]}")
    return next(out_dir.glob("hypermd-*.whl"))


def test_wheel_carries_every_config_and_zoo_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    configs = {f"hypermd/_conf/{p.relative_to(ROOT / 'conf').as_posix()}" for p in (ROOT / "conf").rglob("*.yaml")}
    assert configs and configs <= names, sorted(configs - names)
    assert "hypermd/_conf/hydra/launcher/slurm.yaml" in names
    zoo_files = {"hypermd/_zoo/index.json", *(f"hypermd/_zoo/{f}" for e in zoo.entries(ROOT / "zoo").values() for f in zoo.files_of(e))}
    assert zoo_files <= names, sorted(zoo_files - names)
    assert not any(n.startswith(("conf/", "zoo/", "tests/")) for n in names)


def test_unpacked_wheel_finds_configs_and_zoo(wheel, tmp_path):
    """An installed (unzipped) hypermd, away from any checkout: Hydra apps and the zoo come from the package."""
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {"PYTHONPATH": str(site), "HYPERMD_ZOO": ""}
    probe = run(["-c", "import hypermd, hypermd.zoo as z, hypermd._resources as r; print(hypermd.__file__, r.conf_dir(), z.ZOO_DIR, z.default_name())"], empty, env)
    assert probe.returncode == 0, probe.stderr
    module, conf, zoo_dir, default = probe.stdout.split()
    assert module.startswith(str(site)) and conf == str(site / "hypermd" / "_conf") and zoo_dir == str(site / "hypermd" / "_zoo")
    from hypermd import zoo

    assert default == zoo.default_name()  # the wheel's index is the checkout's
    help_text = run(["-m", "hypermd.fit", "--help"], empty, env)
    assert help_text.returncode == 0, help_text.stderr
    assert "train a registered model" in help_text.stdout and "trainer: cpu, ddp, gpu, smoke" in help_text.stdout
    listed = run(["-m", "hypermd.denoise", "--list"], empty, env)
    assert f"{zoo.default_name()}  (default)" in listed.stdout
    assert sorted(p.name for p in empty.iterdir()) == []  # --help and --list leave nothing behind


# --- hypermd.sample -------------------------------------------------------------------------------


def test_sample_writes_noisy_mesh_and_clean_twin(tmp_path):
    out = run(["-m", "hypermd.sample", "gear", "-o", "noisy.ply", "--clean", "clean.obj", "--min-faces", "2000", "--max-faces", "3000", "--seed", "2"], tmp_path)
    assert out.returncode == 0, out.stderr
    noisy, faces = load_mesh(tmp_path / "noisy.ply")
    clean, clean_faces = load_mesh(tmp_path / "clean.obj")
    np.testing.assert_array_equal(faces, clean_faces)
    assert 2000 <= len(faces) <= 3000 and noisy.shape == clean.shape and not np.allclose(noisy, clean)
    again = run(["-m", "hypermd.sample", "gear", "-o", "again.ply", "--min-faces", "2000", "--max-faces", "3000", "--seed", "2"], tmp_path)
    assert again.returncode == 0
    np.testing.assert_array_equal(load_mesh(tmp_path / "again.ply")[0], noisy)  # seeded: shape and noise
    score = run(["-m", "hypermd.score", "noisy.ply", "clean.obj", "--json"], tmp_path)
    assert 10.0 < json.loads(score.stdout)["E_a"] < 60.0  # sigma 0.3 mean edge lengths by default


def test_sample_list_and_refusals(tmp_path, cli):
    from hypermd.sample import main as sample

    listed = run(["-m", "hypermd.sample", "--list"], tmp_path)
    assert "box  (CAD-like)" in listed.stdout and "torus  (organic)" in listed.stdout
    for args, message in [
        (["teapot", "-o", "a.obj"], "unknown shape 'teapot'"),
        (["box", "-o", "a.obj", "--clean", "a.obj"], "--clean equals -o"),
        (["box", "-o", "a.obj", "--gaussian", "nan"], "--gaussian must lie in [0, 10]"),
        (["box", "-o", "a.obj", "--max-faces", "2100"], "--max-faces must lie in"),
        (["box", "-o", "a.xyz"], "unsupported output format"),
        (["box"], "give NAME and -o OUTPUT"),
    ]:
        code, _, err = cli(sample, args, tmp_path)
        assert code == 2 and message in err, (args, err)
        assert err.count("\n") <= 2 and "Traceback" not in err
    assert not list(tmp_path.iterdir())


# --- folders of meshes ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def noisy_folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("folder")
    (root / "in").mkdir()
    (root / "clean").mkdir()
    for name, suffix in (("box", ".obj"), ("torus", ".ply")):
        out = run(["-m", "hypermd.sample", name, "-o", f"in/{name}{suffix}", "--clean", f"clean/{name}.off", "--min-faces", "2000", "--max-faces", "2600"], root)
        assert out.returncode == 0, out.stderr
    (root / "in" / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    (root / "in" / "notes.txt").write_text("not a mesh")
    return root


@pytest.mark.parametrize("model", ["laplacian", None])
def test_denoise_folder(noisy_folder, tmp_path, model):
    extra = ["--model", model] if model else []
    out = run(["-m", "hypermd.denoise", str(noisy_folder / "in"), "--output-dir", str(tmp_path / "out"), "--clean-dir", str(noisy_folder / "clean"), *extra], tmp_path)
    assert out.returncode == 2, out.stderr  # one file failed
    assert "broken.obj" in out.stderr and "skipped" in out.stderr and "Traceback" not in out.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["box.obj", "summary.csv", "torus.ply"]  # formats kept
    rows = {Path(r["file"]).name: r for r in csv.DictReader(open(tmp_path / "out" / "summary.csv"))}
    assert set(rows) == {"box.obj", "torus.ply", "broken.obj"}
    assert rows["broken.obj"]["error"] and not rows["broken.obj"]["faces"]
    default = zoo.resolve(None) if model is None else None
    for name in ("box.obj", "torus.ply"):
        row = rows[name]
        mesh = load_mesh(noisy_folder / "in" / name)
        # a routed default records the side it picked, and the Gaussian (robust) estimate whatever it routed by
        runs = default.pick(*mesh)[0] if isinstance(default, NoiseRoute) else default
        assert not row["error"] and int(row["faces"]) > 2000 and float(row["seconds"]) > 0
        assert row["model"] == (model or runs.label) and float(row["noise"]) == pytest.approx(estimate_noise(*mesh), abs=5e-4)
        noisy_ea = mesh_errors(*mesh, *load_mesh(noisy_folder / "clean" / (Path(name).stem + ".off")), surface=False).E_a
        assert float(row["E_a"]) < noisy_ea  # denoised is closer to the ground truth
        if model is None:  # the iterations that ran: the default may stop its network early (network_light_ratio)
            _, report = runs.run(*mesh)
            assert int(row["iterations"]) == report.iterations
            assert report.iterations in {runs.schedule.network_light_iterations, runs.schedule.iterations}
    assert "2 of 3 meshes denoised" in out.stdout


def test_denoise_pattern_and_refusals(noisy_folder, tmp_path, cli):
    from hypermd.denoise import main as denoise_cli

    out = run(["-m", "hypermd.denoise", str(noisy_folder / "in" / "*.ply"), "--output-dir", "out", "--model", "taubin"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["summary.csv", "torus.ply"]
    for args, message in [
        ([str(noisy_folder / "in"), "-o", "x.obj"], "give --output-dir"),
        ([str(noisy_folder / "in"), "--output-dir", str(noisy_folder / "in")], "would overwrite the input"),
        ([str(noisy_folder / "in"), "--output-dir", "o2", "-o", "x.obj"], "not both"),
        ([str(tmp_path / "nothing*.obj"), "--output-dir", "o3"], "no mesh files"),
        ([str(noisy_folder / "in"), "--output-dir", "o4", "--clean-dir", "missing"], "--clean-dir missing: no such folder"),
        ([str(noisy_folder / "in"), "--output-dir", "o5", "--model", "nosuchmodel"], "unknown zoo model"),
    ]:
        code, _, err = cli(denoise_cli, args, tmp_path)
        assert code == 2 and message in err and "Traceback" not in err, (args, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no refusal left a folder behind


# --- configs: smoke limits, SLURM, help -----------------------------------------------------------


def test_smoke_trainer_caps_features_and_cache():
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        smoke = compose("fit", overrides=["trainer=smoke", "run_dir=/tmp/x"])
        default = compose("fit", overrides=["run_dir=/tmp/x"])
        mine = compose("fit", overrides=["trainer=smoke", "features.max_patches=10", "data.faces_per_mesh=64", "run_dir=/tmp/x"])
    assert smoke.features.max_patches == 2048 and smoke.data.faces_per_mesh == 1024
    assert default.features.max_patches == 150000 and default.data.faces_per_mesh == 4096
    assert mine.features.max_patches == 10 and mine.data.faces_per_mesh == 64  # the command line still wins
    assert "caps" not in smoke.trainer and smoke.trainer.limit_train_batches == 3


@pytest.mark.parametrize("app", ["fit", "evaluate"])
def test_slurm_launcher_preset_composes(app):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="hydra-submitit-launcher not installed (pip install 'hypermd[cluster]')")
    overrides = ["hydra/launcher=slurm", *(["run_dir=/tmp/x"] if app == "fit" else [])]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(app, overrides=overrides, return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("submitit_launcher.SlurmLauncher")
    assert launcher.timeout_min == 240 and launcher.gpus_per_node == 1 and launcher.max_num_timeout == 3
    assert str(launcher.submitit_folder).endswith(".submitit/%j")


@pytest.mark.parametrize("app, words", [
    ("fit", ["train a registered model", "trainer=cpu | gpu | ddp | smoke", "run_dir="]),
    ("evaluate", ["the paper's tables", "methods=", "tune=grid"]),
    ("prepare", ["build the patch cache", "data=synthetic"]),
])
def test_help_is_short_and_human(app, words, tmp_path):
    out = run(["-m", f"hypermd.{app}", "--help"], tmp_path)
    assert out.returncode == 0, out.stderr
    head = "\n".join(out.stdout.splitlines()[:25])
    for word in words:
        assert word in head, (app, word)
    if app != "fit":  # the groups that app does not use are not listed
        assert "Config groups" not in out.stdout and "model: gcn_denoiser" not in out.stdout


# --- fit: errors, interruption, schedule, progress --------------------------------------------------


@pytest.mark.parametrize("overrides, message", [
    (["data=folder"], "data.source.path: no value given"),
    (["data=folder", "data.source.path=no_such_folder"], "data.source.path=no_such_folder: no such folder"),
    (["trainer=gpu"], "CUDA is not available"),
])
def test_fit_config_errors_are_one_line_and_leave_no_folder(tmp_path, overrides, message):
    if "trainer=gpu" in overrides and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    out = run(["-m", "hypermd.fit", *overrides], tmp_path, {"HYPERMD_CACHE": str(tmp_path / "cache")}, timeout=300)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [f"error: {out.stderr.strip()[7:]}"] and message in out.stderr
    assert not (tmp_path / "outputs").exists()


class _Terminate(Callback):
    """Sends SIGTERM to this process at a chosen training batch of a chosen stage (as a scheduler would)."""

    def __init__(self, stage: int, batch: int) -> None:
        self.stage, self.batch = stage, batch

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        if pl_module.stage == self.stage and trainer.current_epoch == 1 and batch_idx == self.batch:
            os.kill(os.getpid(), signal.SIGTERM)


def test_sigterm_exits_nonzero_exports_best_and_says_how_to_resume(tmp_path, mesh_folder, monkeypatch, capsys):
    import hypermd.fit as fit

    made = fit._trainer

    def with_terminate(*args, **kwargs):
        trainer = made(*args, **kwargs)
        trainer.callbacks.append(_Terminate(stage=2, batch=0))
        return trainer

    monkeypatch.setattr(fit, "_trainer", with_terminate)
    # two epochs, so stage 2 has a validated best epoch before the signal comes in its second epoch
    cfg = fit_cfg(tmp_path, mesh_folder, "model=hyper_md", "trainer.max_epochs=2", "reuse_stage1=false")
    with pytest.raises(SystemExit) as stopped:
        fit.train(cfg)
    assert stopped.value.code == fit.EXIT_INTERRUPTED != 0
    err = capsys.readouterr().err
    run_dir = tmp_path / "run"
    assert "stopped by SIGTERM in stage 2 (2 of 3)" in err and f"run_dir={run_dir}" in err
    net, payload = load_model(run_dir / "model.pt")
    assert payload["model"] == "hyper_md" and payload["meta"]["interrupted"]["stage"] == 2
    assert "stage2/best-" in payload["meta"]["interrupted"]["from"]
    # conf/model/hyper_md.yaml stores hyper_md.shared_cpu's validated schedule, refinement included
    shared = zoo.entries()["hyper_md.shared_cpu"].denoise
    assert {k: payload["denoise"][k] for k in shared} == shared
    assert not (run_dir / "stage2" / "final.ckpt").exists() and (run_dir / "stage1" / "final.ckpt").exists()
    # the resumed run finishes and overwrites the interim export
    monkeypatch.setattr(fit, "_trainer", made)
    summary = fit.train(cfg)
    assert sorted(summary["stages"]) == ["stage1", "stage2", "stage3"]
    assert "interrupted" not in load_model(run_dir / "model.pt")[1]["meta"]
    assert [p.name for p in (run_dir / "stage2").glob("best-*")] and not list(run_dir.glob("stage*/best-*-v1.ckpt"))


def test_sigterm_in_stage1_before_a_best_epoch_exports_nothing(tmp_path, mesh_folder, monkeypatch, capsys):
    import hypermd.fit as fit

    made = fit._trainer

    def with_terminate(*args, **kwargs):
        trainer = made(*args, **kwargs)
        callback = _Terminate(stage=1, batch=0)
        callback.on_train_batch_end = lambda trainer, *a: os.kill(os.getpid(), signal.SIGTERM)
        trainer.callbacks.append(callback)
        return trainer

    monkeypatch.setattr(fit, "_trainer", with_terminate)
    with pytest.raises(SystemExit) as stopped:
        fit.train(fit_cfg(tmp_path, mesh_folder, "model=gcn_denoiser", "reuse_stage1=false"))
    assert stopped.value.code == fit.EXIT_INTERRUPTED
    assert "nothing to export yet" in capsys.readouterr().err
    assert not (tmp_path / "run" / "model.pt").exists()


def test_fit_records_the_schedule_it_stored(tmp_path, mesh_folder):
    import hypermd.fit as fit

    summary = fit.train(fit_cfg(tmp_path, mesh_folder, "model=gcn_denoiser", "reuse_stage1=false"))
    _, payload = load_model(tmp_path / "run" / "model.pt")
    zoo_iterations = zoo.entries()["gcn_denoiser.shared_cpu"].denoise["iterations"]
    assert payload["denoise"]["iterations"] == summary["denoise"]["iterations"] == zoo_iterations
    assert "not validated" in json.loads((tmp_path / "run" / "summary.json").read_text())["denoise"]["source"]
    events = list((tmp_path / "run" / "tensorboard" / "stage1").glob("events.out.tfevents.*"))
    assert events and b"about/tags" in events[0].read_bytes() and b"mean E_a of the validation patches" in events[0].read_bytes()


class _FakeTrainer:
    def __init__(self, step: int, batches: int, epochs: int, epoch: int = 0) -> None:
        self.global_step, self.num_training_batches, self.max_epochs, self.current_epoch = step, batches, epochs, epoch
        self.train_dataloader = type("Loader", (), {"batch_size": 100})()


def test_run_progress_bar_names_stage_epoch_and_estimates_the_run(monkeypatch):
    import hypermd.lit.progress as progress

    bar = RunProgressBar()
    bar.set_run(stage=1, position=1, stages=3, later_forward_patches=3000)
    assert bar.describe(_FakeTrainer(0, 10, 6, epoch=2)) == "stage 1 (1 of 3), epoch 3 of 6"
    assert bar.estimates(_FakeTrainer(0, 10, 6)) is None  # before training starts
    bar._started, bar._done_at_start = 100.0, 0
    monkeypatch.setattr(progress.time, "perf_counter", lambda: 110.0)
    stage_left, run_left = bar.estimates(_FakeTrainer(10, 10, 6))  # 10 batches in 10 s
    assert stage_left == pytest.approx(50.0)  # 50 batches left at 1 s each
    assert run_left == pytest.approx(50.0 + 30 * progress.FORWARD_SHARE)  # 3000 patches = 30 batches forward only
    assert progress._clock(3725) == "1:02:05"


def test_run_eta_reads_the_batch_size_of_the_real_training_loader(monkeypatch):
    # fit's loader is built on PatchBatchSampler, so DataLoader.batch_size is None: the estimate must
    # read the sampler's (with 1 it counted every later patch as a whole batch: an ETA of 2 h for 20 min)
    from torch.utils.data import DataLoader

    import hypermd.lit.progress as progress
    from hypermd.data.sampling import PatchBatchSampler

    loader = DataLoader(list(range(1000)), batch_sampler=PatchBatchSampler(np.zeros(1000, int), 100), collate_fn=lambda b: b)
    assert loader.batch_size is None
    trainer = _FakeTrainer(10, 10, 6)
    trainer.train_dataloader = loader
    bar = RunProgressBar()
    bar.set_run(stage=1, position=1, stages=3, later_forward_patches=3000)
    bar._started, bar._done_at_start = 100.0, 0
    monkeypatch.setattr(progress.time, "perf_counter", lambda: 110.0)
    assert bar.estimates(trainer)[1] == pytest.approx(50.0 + 30 * progress.FORWARD_SHARE)


def test_feature_batches_have_a_length():
    data = np.arange(1000)
    batches = patch_batches(data, batch_size=128, max_patches=300)
    assert len(batches) == 3 and sum(len(b) for b in batches) == 300 and len(list(batches)) == 3


class _RandomPatches:
    """A stand-in for PatchDataset: ``dataset[int_array]`` gives a contract batch of seeded random patches."""

    def __init__(self, n: int, nodes: int = 8, k: int = 4) -> None:
        g = torch.Generator().manual_seed(0)
        self.features = torch.randn(n, nodes, 16, generator=g)
        self.neighbors = torch.randint(0, nodes, (n, nodes, k), generator=g)
        self.target = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
        self.alpha = torch.rand(n, 2, generator=g) * 90
        self.category = torch.randint(1, 13, (n,), generator=g)

    def __len__(self) -> int:
        return len(self.target)

    def __getitem__(self, rows):
        rows = torch.as_tensor(rows)
        return {
            "features": self.features[rows], "neighbors": self.neighbors[rows],
            "mask": torch.ones(len(rows), self.features.shape[1], dtype=torch.bool),
            "target": self.target[rows], "alpha": self.alpha[rows], "category": self.category[rows],
        }


class _Announced:
    """Patch batches that announce ``patches`` in all, whatever they yield."""

    def __init__(self, batches: list, patches: int) -> None:
        self.batches, self.patches = batches, patches

    def __len__(self) -> int:
        return len(self.batches)

    def __iter__(self):
        return iter(self.batches)


def test_extracted_features_equal_a_loop_over_the_batches_and_follow_the_index():
    from hypermd.lit.features import extract_features
    from hypermd.models import create_model

    net = create_model("hyper_md", preset="cpu")
    net.train()
    data = _RandomPatches(300)
    batches = patch_batches(data, batch_size=64, max_patches=200, seed=3)
    assert batches.patches == 200
    out = extract_features(net, batches)
    assert net.training  # the mode is restored
    net.eval()
    with torch.inference_mode():  # the reference: each batch through M_FE, pieces concatenated
        pieces = [(net.extract(b["features"], b["neighbors"], b["mask"]), b) for b in batches]
    reference = {"h": torch.cat([h for h, _ in pieces]), **{k: torch.cat([b[k] for _, b in pieces]) for k in ("target", "alpha", "category")}}
    assert len(out) == 200 and out.tensors["h"].shape == (200, 2 * net.config.fusion_width)
    for key, value in reference.items():
        assert out.tensors[key].dtype == value.dtype
        assert torch.equal(out.tensors[key], value), key
    # row i is patch batches.index[i]
    assert torch.equal(out.tensors["category"], data.category[torch.as_tensor(batches.index)])
    with torch.inference_mode():
        one = net.extract(*(data[batches.index[:1]][k] for k in ("features", "neighbors", "mask")))
    torch.testing.assert_close(out.tensors["h"][:1], one, rtol=1e-5, atol=1e-6)


def test_extract_features_refuses_a_loader_that_breaks_or_lacks_its_count():
    from hypermd.lit.features import extract_features
    from hypermd.models import create_model

    net = create_model("gcn_denoiser", preset="cpu")
    batches = list(patch_batches(_RandomPatches(50), batch_size=32))  # 32 + 18 patches
    with pytest.raises(ValueError, match="yielded 50 patches, not the 80 it announced"):
        extract_features(net, _Announced(batches, 80))
    with pytest.raises(ValueError, match="yielded more than the 40 patches it announced"):
        extract_features(net, _Announced(batches, 40))
    with pytest.raises(TypeError, match="announce their patch count"):
        extract_features(net, batches)


# --- slow: whole runs as users start them ---------------------------------------------------------


@pytest.mark.slow
def test_resumed_cli_run_leaves_no_stray_folder(tmp_path, mesh_folder):
    common = ["model=gcn_denoiser", "trainer=smoke", "data=folder", f"data.source.path={mesh_folder}", "data.faces_per_mesh=256", "reuse_stage1=false"]
    env = {"HYPERMD_CACHE": str(tmp_path / "cache")}
    first = run(["-m", "hypermd.fit", *common], tmp_path, env)
    assert first.returncode == 0, first.stderr[-2000:]
    (run_dir,) = (tmp_path / "outputs" / "fit" / "gcn_denoiser").iterdir()
    (run_dir / "stage1" / "final.ckpt").unlink()
    again = run(["-m", "hypermd.fit", *common, f"run_dir={run_dir}"], tmp_path, env)
    assert again.returncode == 0, again.stderr[-2000:]
    assert [p.name for p in (tmp_path / "outputs" / "fit" / "gcn_denoiser").iterdir()] == [run_dir.name]
    assert (run_dir / ".hydra" / "config.yaml").exists() and list((run_dir / ".hydra").glob("resumed-*"))
    assert not list(run_dir.glob("stage*/best-*-v1.ckpt"))


@pytest.mark.slow
def test_ddp_preset_on_cpu_with_two_gloo_processes(tmp_path, mesh_folder):
    """trainer=ddp, on CPU: Lightning starts the second process itself; gloo is its CPU backend."""
    overrides = [
        "model=hyper_md", "trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2", "trainer.precision=32-true",
        "trainer.sync_batchnorm=false", "trainer.max_epochs=1", "+trainer.limit_train_batches=3", "+trainer.limit_val_batches=2",
        "trainer.enable_progress_bar=false", "data=folder", f"data.source.path={mesh_folder}", "data.faces_per_mesh=256",
        "features.max_patches=1024", "reuse_stage1=false", "run_dir=ddp_run",
    ]
    out = run(["-m", "hypermd.fit", *overrides], tmp_path, {"HYPERMD_CACHE": str(tmp_path / "cache")})
    assert out.returncode == 0, (out.stdout[-2000:], out.stderr[-3000:])
    assert "gloo" in out.stdout + out.stderr or "Initializing distributed: GLOBAL_RANK: 1, MEMBER: 2/2" in out.stdout + out.stderr
    load_model(tmp_path / "ddp_run" / "model.pt")
    assert all((tmp_path / "ddp_run" / f"stage{k}" / "final.ckpt").exists() for k in (1, 2, 3))


def test_sigterm_outside_the_training_loop_still_stops_the_run(tmp_path, mesh_folder, monkeypatch, capsys):
    """A signal as stage 2's loop ends is seen after that stage: stage 3 does not start, stage 2 is exported."""
    import hypermd.fit as fit

    made = fit._trainer

    def with_terminate(*args, **kwargs):
        trainer = made(*args, **kwargs)
        callback = Callback()
        callback.on_train_end = lambda trainer, module: module.stage == 2 and os.kill(os.getpid(), signal.SIGTERM)
        trainer.callbacks.append(callback)
        return trainer

    monkeypatch.setattr(fit, "_trainer", with_terminate)
    with pytest.raises(SystemExit) as stopped:
        fit.train(fit_cfg(tmp_path, mesh_folder, "model=hyper_md", "trainer.max_epochs=2", "reuse_stage1=false"))
    assert stopped.value.code == fit.EXIT_INTERRUPTED
    assert "in stage 3 (3 of 3)" in capsys.readouterr().err
    assert (tmp_path / "run" / "stage2" / "final.ckpt").exists() and not (tmp_path / "run" / "stage3").exists()
    assert load_model(tmp_path / "run" / "model.pt")[1]["meta"]["interrupted"]["from"].endswith("stage2/final.ckpt")


def test_sigterm_that_breaks_the_cache_build_is_an_interruption(tmp_path, mesh_folder, monkeypatch, capsys):
    """A stop sent to the process group kills the cache's builder processes too: the build's failure is reported as
    the interruption it is (exit 143, how to resume), not as an error of the data. Without the signal the same failure
    is the error it is."""
    from concurrent.futures.process import BrokenProcessPool

    import hypermd.fit as fit
    from hypermd.data.datamodule import PatchDataModule

    def broken_by_the_stop(self, stage=None):
        os.kill(os.getpid(), signal.SIGTERM)  # the group's signal reaches the training process...
        raise BrokenProcessPool("A process in the process pool was terminated abruptly")  # ...and kills the builders

    monkeypatch.setattr(PatchDataModule, "setup", broken_by_the_stop)
    with pytest.raises(SystemExit) as stopped:
        fit.train(fit_cfg(tmp_path, mesh_folder, "reuse_stage1=false"))
    assert stopped.value.code == fit.EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "fit stopped by SIGTERM while the patch cache was being built" in err and f"run_dir={tmp_path / 'run'}" in err

    def broken(self, stage=None):
        raise BrokenProcessPool("A process in the process pool was terminated abruptly")

    monkeypatch.setattr(PatchDataModule, "setup", broken)
    with pytest.raises(BrokenProcessPool):
        fit.train(fit_cfg(tmp_path, mesh_folder, "reuse_stage1=false"))


def test_denoise_and_score_do_not_import_lightning():
    # Lightning costs seconds of import; only fit (and the checkpoint plugin it asks for) needs it
    code = "import sys, hypermd.denoise, hypermd.score, hypermd.evaluation.jobs; print('lightning' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
    from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO

    from hypermd.atomic import SealedCheckpointIO

    assert issubclass(SealedCheckpointIO, TorchCheckpointIO) and SealedCheckpointIO.__name__ == "SealedCheckpointIO"


class _TinyModule(__import__("lightning").pytorch.LightningModule):
    def __init__(self) -> None:
        super().__init__()
        self.layer = torch.nn.Linear(2, 1)

    def training_step(self, batch, _):
        return self.layer(batch).pow(2).mean()

    def train_dataloader(self):
        return torch.utils.data.DataLoader(torch.randn(10, 2), batch_size=1)

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.01)


def test_a_run_resumed_inside_an_epoch_names_stage_and_epoch(tmp_path):
    # Lightning calls no on_train_epoch_start when it resumes mid-epoch; the bar must still say where it is
    from lightning.pytorch import Trainer
    from lightning.pytorch.callbacks import ModelCheckpoint

    def trainer(**kwargs):
        bar = RunProgressBar()
        bar.set_run(stage=1, position=1, stages=3)
        every = ModelCheckpoint(dirpath=tmp_path, save_last=True, save_top_k=0, every_n_train_steps=3)
        return bar, Trainer(callbacks=[bar, every], logger=False, enable_model_summary=False, max_epochs=2, **kwargs)

    _, first = trainer(max_steps=14)  # stops inside epoch 2 (batch 4 of 10); last.ckpt at step 12
    first.fit(_TinyModule())
    bar, again = trainer()
    descriptions = []
    original = bar.on_train_batch_end

    def record(trainer_, *args):
        descriptions.append((bar.train_progress_bar.desc.rstrip(": "), bar.train_progress_bar.total))
        return original(trainer_, *args)

    bar.on_train_batch_end = record
    again.fit(_TinyModule(), ckpt_path=tmp_path / "last.ckpt")
    assert again.fit_loop.epoch_loop.batch_progress.current.completed == 10
    assert descriptions and descriptions[0] == ("stage 1 (1 of 3), epoch 2 of 2", 10)
