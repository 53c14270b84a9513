"""Fresh noise for stage 1 (hypermd/data/fresh.py): new noisy copies every epoch, the cache's patches otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import compose_fit
from hypermd.atomic import load_torch
from hypermd.data.cache import FIELDS
from hypermd.data.datamodule import PatchDataModule
from hypermd.data.fresh import FreshNoise, FreshNoiseData, fresh_mesh_patches
from hypermd.data.sources import FolderSource, NoiseProtocol
from hypermd.fit import preflight, stage1_key, train

NOISE = NoiseProtocol(gaussian_levels=(0.3,), impulsive_fractions=(0.2,), copies=2, seed=1)


def datamodule(meshes: Path, cache: Path, noise: NoiseProtocol = NOISE, **fresh) -> PatchDataModule:
    dm = PatchDataModule(
        FolderSource(meshes), noise, cache, batch_size=32, val_fraction=0.25, build_workers=1, progress=False,
        fresh={"patches_per_mesh": 40, **fresh},
    )
    dm.setup()
    return dm


def test_noise_copies_picked_by_number_are_the_protocols_own():
    v = trimesh.creation.icosphere(2).vertices
    f = trimesh.creation.icosphere(2).faces
    every = dict(NoiseProtocol(gaussian_levels=(0.3,), impulsive_fractions=(0.2,), copies=4, seed=1).apply("s", v, f))
    picked = NOISE.apply("s", v, f, copies=[3, 2])
    assert [label for label, _ in picked] == ["gaussian0.3#3", "gaussian0.3#2", "impulsive0.2#3", "impulsive0.2#2"]
    for label, noisy in picked:
        np.testing.assert_array_equal(noisy, every[label])
    with pytest.raises(ValueError, match="copy numbers must be non-negative"):
        NOISE.apply("s", v, f, copies=[-1])


def test_fresh_patches_equal_a_cache_of_that_copy(meshes, tmp_path):
    """Copy 2 built fresh holds, facet for facet, the patches a cache of three copies stores for copy 2."""
    three = PatchDataModule(
        FolderSource(meshes), NoiseProtocol(gaussian_levels=(0.3,), impulsive_fractions=(0.2,), copies=3, seed=1),
        tmp_path / "cache3", faces_per_mesh=None, batch_size=32, val_fraction=0.25, build_workers=1, progress=False,
    )
    three.setup()
    fields = three.arrays.fields
    parts = tmp_path / "parts"
    parts.mkdir()
    index = three.train_sources[0]
    done = fresh_mesh_patches(three.source, "k", index, three.settings, 2, 30, parts)
    assert done["index"] == index and done["patches"] == 60 and done["cpu_seconds"] > 0
    for level in (0, 1):  # gaussian 0.3, impulsive 0.2
        fresh = {name: np.load(parts / f"{index:05d}-{level:04d}.{name}.npy") for name in FIELDS}
        assert len(fresh["facet"]) == 30 and set(fresh["copy"]) == {2} and set(fresh["mesh"]) == {index}
        # the cache's copies run level by level, 3 copies each: copy 2 of this level is its (3 * level + 2)-th
        rows = np.flatnonzero((np.asarray(fields["mesh"]) == index) & (np.asarray(fields["copy"]) == 3 * level + 2))
        by_facet = dict(zip(np.asarray(fields["facet"])[rows].tolist(), rows.tolist()))
        for k, facet in enumerate(fresh["facet"].tolist()):
            row = by_facet[facet]
            for name in ("features", "neighbors", "size", "target", "alpha", "category"):
                np.testing.assert_array_equal(fresh[name][k], fields[name][row], err_msg=name)


def test_chunks_are_new_noise_every_epoch_and_reproducible(meshes, tmp_path):
    dm = datamodule(meshes, tmp_path / "cache")
    data = FreshNoiseData(dm)
    assert data.first_copy == NOISE.copies  # the first copy number the cache lacks
    try:
        first, second = data.chunk(0), data.chunk(1)
        assert data.chunk(1) is second and len(data.record["epochs"]) == 2  # asked again: not built again
        n = len(dm.train_sources) * 2 * 40  # meshes x levels x patches_per_mesh
        assert len(first) == len(second) == n
        assert set(np.asarray(first.fields["copy"])) == {2} and set(np.asarray(second.fields["copy"])) == {3}
        assert set(np.asarray(first.fields["mesh"])) == set(dm.train_sources)  # never a validation mesh
        assert not np.array_equal(np.asarray(first.fields["features"]), np.asarray(second.fields["features"]))
        assert data.record["epochs"]["1"]["copy"] == 3 and data.record["epochs"]["1"]["build_cpu_seconds"] > 0
        again = FreshNoiseData(datamodule(meshes, tmp_path / "cache", workers=2)).chunk(1)
        for name in FIELDS:
            np.testing.assert_array_equal(np.asarray(again.fields[name]), np.asarray(second.fields[name]), err_msg=name)
    finally:
        data.teardown()
    assert not data.root.exists()


def test_first_copy_is_taken_as_given(meshes, tmp_path):
    data = FreshNoiseData(datamodule(meshes, tmp_path / "cache", first_copy=7))
    try:
        assert set(np.asarray(data.chunk(2).fields["copy"])) == {9}
    finally:
        data.teardown()


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"patches_per_mesh": 0}, "data.fresh.patches_per_mesh must be null .off. or >= 1, got 0"),
        ({"patches_per_mesh": 8, "first_copy": -2}, "data.fresh.first_copy must be null or in 0..65535, got -2"),
        ({"patches_per_mesh": 8, "workers": 0}, "data.fresh.workers must be >= 1, got 0"),
        ({"patches": 8}, r"data.fresh has unknown keys \['patches'\]"),
    ],
)
def test_bad_fresh_settings_are_refused(values, message):
    with pytest.raises(ValueError, match=message):
        FreshNoise.from_mapping(values)


def test_fresh_needs_all_categories(meshes, tmp_path):
    common = int(np.bincount(datamodule(meshes, tmp_path / "cache").train_dataset.categories).argmax())
    dm = PatchDataModule(
        FolderSource(meshes), NOISE, tmp_path / "cache", category=common, val_fraction=0.25, build_workers=1, progress=False,
        fresh={"patches_per_mesh": 8},
    )
    dm.setup()
    with pytest.raises(ValueError, match=f"data.fresh does not combine with data.category={common}"):
        FreshNoiseData(dm)


def fresh_cfg(tmp_path: Path, meshes: Path, *overrides: str):
    return compose_fit(
        tmp_path / "cache", tmp_path / "store", tmp_path / "run", "model=gcn_denoiser", "data=folder",
        f"data.source.path={meshes}", "data.faces_per_mesh=128", "data.noise.gaussian_levels=[0.2]",
        "data.noise.impulsive_fractions=[0.2]", "data.batch_size=32", "threads=1", *overrides,
    )


def test_fit_trains_stage_1_on_a_new_copy_every_epoch(meshes, tmp_path):
    cfg = fresh_cfg(tmp_path, meshes, "data.fresh.patches_per_mesh=48", "stages.stage1.epochs=3", "trainer.max_epochs=3")
    summary = train(cfg)
    record = summary["stages"]["stage1"]["fresh"]
    assert record["first_copy"] == 1 and [e["copy"] for e in record["epochs"].values()] == [1, 2, 3]
    built = sum(e["build_cpu_seconds"] for e in record["epochs"].values())
    assert summary["stages"]["stage1"]["train_patches"] == sum(e["patches"] for e in record["epochs"].values())
    assert summary["stages"]["stage1"]["cpu_minutes"] * 60.0 > built  # the builders' CPU time is counted
    assert not list((tmp_path / "cache").glob(".fresh-*"))  # chunks removed at the end
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert saved["stages"]["stage1"]["fresh"]["epochs"]["2"]["copy"] == 3


def test_fresh_settings_key_the_stage_1_store_only_when_on(meshes, tmp_path):
    base = stage1_key(fresh_cfg(tmp_path, meshes))
    assert stage1_key(fresh_cfg(tmp_path, meshes, "data.fresh.workers=3")) == base  # off: the key of before
    on = stage1_key(fresh_cfg(tmp_path, meshes, "data.fresh.patches_per_mesh=48"))
    assert on != base
    assert stage1_key(fresh_cfg(tmp_path, meshes, "data.fresh.patches_per_mesh=48", "data.fresh.workers=2")) == on
    assert stage1_key(fresh_cfg(tmp_path, meshes, "data.fresh.patches_per_mesh=48", "data.fresh.first_copy=9")) != on


def test_fresh_with_the_cascade_is_refused_before_anything_runs(meshes, tmp_path):
    cfg = fresh_cfg(tmp_path, meshes, "data.fresh.patches_per_mesh=48", "stage=cascade")
    with pytest.raises(ValueError, match="data.fresh is for stage 1 .the N_D.; the cascade trains on its first network's output"):
        preflight(cfg)
    with pytest.raises(ValueError, match="data.fresh.patches_per_mesh must be null .off. or >= 1, got -1"):
        preflight(fresh_cfg(tmp_path, meshes, "data.fresh.patches_per_mesh=-1"))
    assert not (tmp_path / "run").exists()


def test_a_resumed_stage_records_the_chunks_of_every_session(meshes, tmp_path):
    """The chunk record travels in the stage's checkpoints: a stage resumed later lists the epochs before it too."""
    overrides = ("data.fresh.patches_per_mesh=48", "stages.stage1.epochs=2", "trainer.max_epochs=2", "reuse_stage1=false")
    first = train(fresh_cfg(tmp_path, meshes, *overrides))["stages"]["stage1"]
    stage = tmp_path / "run" / "stage1"
    (stage / "final.ckpt").unlink()  # as if the session had stopped after its last epoch's checkpoint
    ckpt = load_torch(stage / "last.ckpt")  # sealed by fit's checkpoint IO; weights_only
    assert ckpt["FreshNoiseData"]["record"]["epochs"] == json.loads(json.dumps(first["fresh"]["epochs"]))
    resumed = train(fresh_cfg(tmp_path, meshes, *overrides))
    record = resumed["stages"]["stage1"]["fresh"]
    assert [e["copy"] for e in record["epochs"].values()] == [1, 2]
    # epoch 0 is the first session's entry: a resume builds only the checkpoint's epoch (here the last) again
    assert record["epochs"]["0"] == first["fresh"]["epochs"]["0"]
    assert record["epochs"]["1"]["patches"] == first["fresh"]["epochs"]["1"]["patches"]
    assert resumed["stages"]["stage1"]["train_patches"] == first["train_patches"] > 0


def test_a_loader_asked_for_after_the_last_epoch_builds_no_chunk(meshes, tmp_path):
    """Lightning counts a finished stage's steps with a loader; the cache's serves, and nothing is built."""
    from types import SimpleNamespace

    fresh = FreshNoiseData(datamodule(meshes, tmp_path / "cache"))
    fresh.trainer = SimpleNamespace(current_epoch=3, max_epochs=3)
    loader = fresh.train_dataloader()
    assert len(loader) == len(fresh.base.train_dataloader()) and next(iter(loader))["target"].shape[0] == 32
    assert fresh.record["epochs"] == {} and not fresh.root.exists()
    fresh.teardown()


def _worker_pid() -> int:
    import os

    return os.getpid()


def test_builders_leave_the_group_stop_signals_to_the_training_process():
    """A scheduler's SIGTERM or a Ctrl-C reaches every process of the group: the builders carry on (the training
    process stops them itself), so their pool does not break under it."""
    import multiprocessing
    import os
    import signal
    from concurrent.futures import ProcessPoolExecutor

    from hypermd.data.fresh import _builder_init

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=_builder_init) as pool:
        pid = pool.submit(_worker_pid).result()
        os.kill(pid, signal.SIGTERM)
        os.kill(pid, signal.SIGINT)
        assert pool.submit(_worker_pid).result(timeout=60) == pid


def test_a_dead_builder_is_a_clear_error_and_stops_the_others(meshes, tmp_path):
    import os
    import signal

    fresh = FreshNoiseData(datamodule(meshes, tmp_path / "cache", workers=2))
    fresh._submit(0)
    for worker in list(fresh._pool._processes.values())[:1]:  # killed while it still imports (spawn): nothing built
        os.kill(worker.pid, signal.SIGKILL)
    with pytest.raises(RuntimeError, match="fresh noise of epoch 0: a builder process died .* data.fresh.workers=2.*run_dir="):
        fresh.chunk(0)
    assert fresh._pool is None and not fresh.root.exists()


def test_a_sigterm_in_stage_1_stops_the_builders_and_ends_as_an_interruption(meshes, tmp_path, monkeypatch, capsys):
    """The next epoch's noise is being built when the signal comes: the run stops at once, as an interrupted run
    (exit 143, the resume hint), with no builder left running and the chunks removed."""
    import multiprocessing
    import os
    import signal

    import hypermd.fit as fit
    from lightning.pytorch.callbacks import Callback

    class Terminate(Callback):
        def on_train_batch_end(self, trainer, *args):
            os.kill(os.getpid(), signal.SIGTERM)

    made = fit._trainer

    def with_terminate(*args, **kwargs):
        trainer = made(*args, **kwargs)
        trainer.callbacks.append(Terminate())
        return trainer

    monkeypatch.setattr(fit, "_trainer", with_terminate)
    cfg = fresh_cfg(tmp_path, meshes, "data.fresh.patches_per_mesh=48", "stages.stage1.epochs=3", "trainer.max_epochs=3", "reuse_stage1=false")
    with pytest.raises(SystemExit) as stopped:
        fit.train(cfg)
    assert stopped.value.code == 143
    assert "stopped by SIGTERM in stage 1" in capsys.readouterr().err
    assert multiprocessing.active_children() == []
    assert not list((tmp_path / "cache").glob(".fresh-*"))
