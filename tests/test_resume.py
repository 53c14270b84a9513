"""A stage resumed inside an epoch trains on exactly the batches, and with the draws, of the uninterrupted run."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from test_ecosystem import _Terminate
from test_fit import fit_cfg, mesh_folder  # noqa: F401  (mesh_folder is a fixture)

from hypermd.data.sampling import PatchBatchSampler
from hypermd.lit.base import _LIGHTNING_RESTART_WARNING
from hypermd.lit.features import FeatureDataModule, FeatureDataset


def _batches(sampler: PatchBatchSampler) -> list[np.ndarray]:
    return [b.copy() for b in sampler]


@pytest.mark.parametrize("balance", ["none", "category"])
def test_start_at_yields_the_rest_of_that_epoch_then_whole_epochs(balance):
    categories = np.random.default_rng(0).integers(1, 13, size=1000)
    whole = PatchBatchSampler(categories, 64, balance, seed=3)
    whole.set_epoch(4)
    epoch4 = _batches(whole)
    whole.set_epoch(5)
    epoch5 = _batches(whole)
    resumed = PatchBatchSampler(categories, 64, balance, seed=3)
    resumed.start_at(4, 6)
    assert resumed.epoch == 4 and len(resumed) == len(epoch4) == 15  # len stays the whole epoch's
    tail = _batches(resumed)
    assert len(tail) == 9 and all(np.array_equal(a, b) for a, b in zip(tail, epoch4[6:]))
    again = _batches(resumed)  # the start applies once: the same epoch iterated again is whole
    assert len(again) == 15 and all(np.array_equal(a, b) for a, b in zip(again, epoch4))
    resumed.set_epoch(5)
    assert all(np.array_equal(a, b) for a, b in zip(_batches(resumed), epoch5))


def test_start_at_an_epochs_end_starts_the_next_whole_and_bad_positions_are_refused():
    sampler = PatchBatchSampler(np.ones(100, dtype=int), 10, seed=0)
    sampler.start_at(2, 10)  # saved after the epoch's last batch
    assert sampler.epoch == 3 and len(_batches(sampler)) == 10
    sampler.start_at(2, 4)
    sampler.set_epoch(3)  # iterated for another epoch than the start's: whole
    assert len(_batches(sampler)) == 10
    for epoch, batch in ((0, 11), (0, -1), (-1, 0)):
        with pytest.raises(ValueError, match=f"cannot start epoch {epoch} at batch {batch}: an epoch here has 10 batches"):
            sampler.start_at(epoch, batch)


def test_feature_epochs_are_permutations_of_seed_and_epoch():
    n = 300
    rows = {"h": torch.arange(n, dtype=torch.float32)[:, None], "target": torch.zeros(n, 3),
            "alpha": torch.zeros(n, 2), "category": torch.ones(n, dtype=torch.long)}
    data = FeatureDataModule(FeatureDataset(rows), FeatureDataset(rows), batch_size=64, seed=1)
    loader = data.train_dataloader()

    def epoch(loader, e):
        loader.sampler.set_epoch(e)
        return [b["h"][:, 0].long() for b in loader]

    first, second = epoch(loader, 0), epoch(loader, 1)
    seen = torch.cat(first)
    assert len(first) == 4 and len(seen) == 256 and len(set(seen.tolist())) == 256  # drops the short last batch
    assert not torch.equal(seen, torch.cat(second))
    again = FeatureDataModule(FeatureDataset(rows), FeatureDataset(rows), batch_size=64, seed=1)
    again.resume_at(1, 3)  # as a stage resumed after 3 batches of its second epoch
    tail = epoch(again.train_dataloader(), 1)
    assert len(tail) == 1 and torch.equal(tail[0], second[3])


def _stop_inside_epoch_2(fit, monkeypatch, cfg, stage: int) -> None:
    """Run ``cfg`` until SIGTERM comes after batch 2 of stage ``stage``'s second epoch (fit exits 143)."""
    made = fit._trainer

    def with_terminate(*args, **kwargs):
        trainer = made(*args, **kwargs)
        trainer.callbacks.append(_Terminate(stage, batch=1))
        return trainer

    monkeypatch.setattr(fit, "_trainer", with_terminate)
    with pytest.raises(SystemExit):
        fit.train(cfg)
    monkeypatch.setattr(fit, "_trainer", made)


@pytest.mark.parametrize("model, stage", [("gcn_denoiser", 1), ("hyper_md", 2)])
def test_a_stage_resumed_inside_an_epoch_ends_as_the_uninterrupted_run(tmp_path, mesh_folder, monkeypatch, caplog, model, stage):
    import hypermd.fit as fit

    # last.ckpt after every step, so the interrupted run's is the batch the signal came in; several feature batches
    # per epoch; one thread in both runs (the default follows the machine's load, and 1 or 2 threads may round apart)
    overrides = (f"model={model}", "trainer.max_epochs=2", "reuse_stage1=false", "callbacks.last.every_n_train_steps=1",
                 "stages.stage2.batch_size=64", "stages.stage3.batch_size=64", "threads=1")
    fit.train(fit_cfg(tmp_path / "whole", mesh_folder, *overrides))
    cfg = fit_cfg(tmp_path / "cut", mesh_folder, *overrides)
    _stop_inside_epoch_2(fit, monkeypatch, cfg, stage)
    saved = torch.load(tmp_path / "cut" / "run" / f"stage{stage}" / "last.ckpt", weights_only=True)
    assert {k: saved["hypermd_position"][k] for k in ("epoch", "batches")} == {"epoch": 1, "batches": 2}
    with warnings.catch_warnings(record=True) as caught, caplog.at_level("INFO", logger="hypermd.lit.base"):
        warnings.simplefilter("always")
        fit.train(cfg)
    assert not [w for w in caught if _LIGHTNING_RESTART_WARNING in str(w.message)]
    assert "resuming epoch 2 at its batch 3" in caplog.text
    for name in [f"stage{s}" for s in ((1,) if model == "gcn_denoiser" else (1, 2, 3))]:
        whole = torch.load(tmp_path / "whole" / "run" / name / "final.ckpt", weights_only=True)["state_dict"]
        resumed = torch.load(tmp_path / "cut" / "run" / name / "final.ckpt", weights_only=True)["state_dict"]
        assert whole.keys() == resumed.keys()
        for key in whole:
            assert torch.equal(whole[key], resumed[key]), f"{name} {key}"


def test_a_checkpoint_without_a_position_still_resumes_with_lightnings_warning(tmp_path, mesh_folder, monkeypatch):
    # checkpoints written before the position was saved: Lightning's own resume, and its warning, as before
    import hypermd.fit as fit

    overrides = ("model=gcn_denoiser", "trainer.max_epochs=2", "reuse_stage1=false", "callbacks.last.every_n_train_steps=1")
    cfg = fit_cfg(tmp_path, mesh_folder, *overrides)
    _stop_inside_epoch_2(fit, monkeypatch, cfg, 1)
    last = tmp_path / "run" / "stage1" / "last.ckpt"
    old = torch.load(last, weights_only=True)
    del old["hypermd_position"]
    torch.save(old, last)  # unsealed, as older checkpoints are
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        summary = fit.train(cfg)
    assert [w for w in caught if _LIGHTNING_RESTART_WARNING in str(w.message)]
    assert summary["stages"]["stage1"]["val_angle"] > 0


def test_fresh_noise_resumed_inside_an_epoch_ends_as_the_uninterrupted_run(tmp_path, meshes, monkeypatch):
    # fresh noise makes a loader per epoch (and one more to count the steps): each loader of the resumed epoch starts there
    import hypermd.fit as fit
    from test_fresh import fresh_cfg

    overrides = ("data.fresh.patches_per_mesh=48", "stages.stage1.epochs=2", "trainer.max_epochs=2", "reuse_stage1=false",
                 "callbacks.last.every_n_train_steps=1")
    fit.train(fresh_cfg(tmp_path / "whole", meshes, *overrides))
    cfg = fresh_cfg(tmp_path / "cut", meshes, *overrides)
    _stop_inside_epoch_2(fit, monkeypatch, cfg, 1)
    fit.train(cfg)
    whole = torch.load(tmp_path / "whole" / "run" / "stage1" / "final.ckpt", weights_only=True)["state_dict"]
    resumed = torch.load(tmp_path / "cut" / "run" / "stage1" / "final.ckpt", weights_only=True)["state_dict"]
    for key in whole:
        assert torch.equal(whole[key], resumed[key]), key


def test_a_run_of_several_processes_leaves_the_loader_and_rng_alone():
    # under DDP the distributed sampler Lightning wraps around the batch sampler expects whole epochs
    from types import SimpleNamespace

    from hypermd.lit import STAGES

    calls = []
    module = STAGES[1](model="gcn_denoiser")
    checkpoint = {"hypermd_position": {"epoch": 1, "batches": 3, "torch_rng": torch.get_rng_state()}}
    for world, expected in ((2, []), (1, [(1, 3)])):
        module._trainer = SimpleNamespace(world_size=world, datamodule=SimpleNamespace(resume_at=lambda *a: calls.append(a)))
        module._resumed_rng = None
        module.on_load_checkpoint(checkpoint)
        assert calls == expected and (module._resumed_rng is None) == (world > 1)
        calls.clear()


def test_a_position_reaches_a_sampler_made_before_it_and_only_its_epochs_loaders():
    from hypermd.data.sampling import ResumePosition

    categories = np.ones(100, dtype=int)
    position = ResumePosition()
    early = position.positioned(PatchBatchSampler(categories, 10, seed=0))  # made before the checkpoint is read
    position.resume_at(2, 4)
    assert early.epoch == 2 and len(_batches(early)) == 6
    other = position.positioned(PatchBatchSampler(categories, 10, seed=0), for_epoch=3)  # a loader of another epoch
    assert other.epoch == 0 and len(_batches(other)) == 10
    same = position.positioned(PatchBatchSampler(categories, 10, seed=0), for_epoch=2)
    assert len(_batches(same)) == 6


def test_a_finished_stage_keeps_its_cpu_time_when_the_run_that_trained_it_left_no_summary(tmp_path, mesh_folder):
    # the process was killed after the stage's final.ckpt and before summary.json: the rerun reads the checkpoint
    import hypermd.fit as fit

    cfg = fit_cfg(tmp_path, mesh_folder, "model=gcn_denoiser", "trainer.max_epochs=1", "reuse_stage1=false", "threads=1")
    first = fit.train(cfg)["stages"]["stage1"]
    (tmp_path / "run" / "summary.json").unlink()
    again = fit.train(cfg)["stages"]["stage1"]
    assert again["skipped"].endswith("final.ckpt") and again["loss"] == first["loss"]
    saved = torch.load(tmp_path / "run" / "stage1" / "final.ckpt", weights_only=True)["hypermd_cpu_seconds"]
    # the checkpoint's record, written at the stage's last step: the summary's adds only the stage's close
    assert again["cpu_minutes"] == pytest.approx(saved / 60.0, rel=1e-9) and 0.5 * first["cpu_minutes"] < again["cpu_minutes"] <= first["cpu_minutes"]
