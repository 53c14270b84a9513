"""PatchDataModule: mesh-level split, category filter, batches, balanced sampling, configs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from hypermd.data.datamodule import PatchDataModule, held_out_meshes, split_meshes, validation_positions
from hypermd.data.patches import NODE_FEATURES, PATCH_NODES
from hypermd.data.sampling import PatchBatchSampler, stratified_subset
from hypermd.data.sources import FolderSource, MixedSource, NoiseProtocol, SyntheticSource, holdable

CONF = Path(__file__).resolve().parents[1] / "conf"
NOISE = NoiseProtocol(gaussian_levels=(0.3,), impulsive_fractions=(0.2,), seed=1)


@pytest.fixture(scope="module")
def datamodule(meshes, tmp_path_factory) -> PatchDataModule:
    dm = PatchDataModule(
        FolderSource(meshes), NOISE, tmp_path_factory.mktemp("cache"), batch_size=32, val_fraction=0.25,
        build_workers=1, progress=False,
    )
    dm.setup()
    return dm


def test_split_is_by_mesh(datamodule):
    train, val = datamodule.train_dataset, datamodule.val_dataset
    assert len(val.meshes) == 1 and len(train.meshes) == 3 and not set(train.meshes) & set(val.meshes)
    mesh = np.asarray(datamodule.arrays.fields["mesh"])
    assert not set(mesh[train.index]) & set(mesh[val.index])
    assert len(train) + len(val) == len(datamodule.arrays)
    assert split_meshes(14, 0.2, 0).tolist() == split_meshes(14, 0.2, 0).tolist()
    assert len(split_meshes(14, 0.2, 0)) == 3 and len(split_meshes(2, 0.01, 0)) == 1
    assert len(split_meshes(1, 0.5, 0)) == 0  # never every mesh


def test_batches_follow_the_contract(datamodule):
    batch = next(iter(datamodule.train_dataloader()))
    b = 32
    assert batch["features"].shape == (b, PATCH_NODES, NODE_FEATURES) and batch["features"].dtype == torch.float32
    assert batch["neighbors"].shape == (b, PATCH_NODES, 3) and batch["neighbors"].dtype == torch.int64
    assert batch["mask"].dtype == torch.bool and batch["target"].shape == (b, 3)
    assert batch["alpha"].shape == (b, 2) and batch["category"].dtype == torch.int64
    assert ((batch["neighbors"] >= 0) & (batch["neighbors"] < PATCH_NODES)).all()
    assert (batch["features"][~batch["mask"]] == 0).all() and batch["mask"][:, 0].all()
    torch.testing.assert_close(batch["target"].norm(dim=1), torch.ones(b), atol=1e-5, rtol=0)
    single = datamodule.train_dataset[5]
    many = datamodule.train_dataset[np.array([5, 6])]
    for key in single:
        assert torch.equal(single[key], many[key][0]), key


def test_val_loader_visits_every_patch_once_and_its_cap_is_a_fixed_subset(datamodule):
    seen = torch.cat([b["category"] for b in datamodule.val_dataloader()])
    assert torch.equal(seen, torch.from_numpy(datamodule.val_dataset.categories))
    assert datamodule.train_dataset.alpha.shape == (len(datamodule.train_dataset), 2)
    capped = [
        PatchDataModule(datamodule.source, NOISE, datamodule.cache_dir, batch_size=32, val_fraction=0.25, val_max_patches=50, build_workers=1)
        for _ in range(2)
    ]
    for dm in capped:
        dm.setup()
    full = PatchDataModule(datamodule.source, NOISE, datamodule.cache_dir, batch_size=32, val_fraction=0.25, build_workers=1)
    full.setup()
    assert len(capped[0].val_dataset) == 50 and np.array_equal(capped[0].val_dataset.index, capped[1].val_dataset.index)
    assert set(capped[0].val_dataset.index) <= set(full.val_dataset.index)
    assert np.array_equal(capped[0].train_dataset.index, full.train_dataset.index)  # the cap never touches training
    # the held-out clean meshes are those of the split, found without the cache
    held = [name for name, _, _ in full.held_out_meshes()]
    assert held == full.val_dataset.meshes
    with pytest.raises(ValueError, match="val_max_patches must be None or >= 1"):
        PatchDataModule(datamodule.source, val_max_patches=0)


def test_category_filter(datamodule):
    counts = np.bincount(datamodule.train_dataset.categories, minlength=13)
    category = int(np.argmax(counts[1:])) + 1
    dm = PatchDataModule(
        datamodule.source, NOISE, datamodule.cache_dir, category=category, val_fraction=0.25, build_workers=1
    )
    dm.setup()
    assert len(dm.train_dataset) == counts[category]
    assert (dm.train_dataset.categories == category).all() and (dm.val_dataset.categories == category).all()
    assert all((b["category"] == category).all() for b in dm.train_dataloader())
    with pytest.raises(ValueError, match="category"):
        PatchDataModule(datamodule.source, category=13)


def test_balanced_sampling_evens_out_categories():
    categories = np.repeat([1, 2, 7], [9000, 900, 100])
    balanced = PatchBatchSampler(categories, 100, "category", samples=30000, seed=0)
    drawn = np.bincount(categories[balanced.draw()], minlength=8)[[1, 2, 7]]
    assert (np.abs(drawn / 30000 - 1 / 3) < 0.02).all()
    plain = PatchBatchSampler(categories, 100, "none", seed=0)
    assert sorted(plain.draw().tolist()) == list(range(10000))  # one epoch: every patch once
    first = balanced.draw()
    balanced.set_epoch(1)
    assert not np.array_equal(first, balanced.draw())
    balanced.set_epoch(0)
    assert np.array_equal(first, balanced.draw())
    assert len(balanced) == 300 and all(len(b) == 100 for b in balanced)


def test_stratified_subset_spreads_the_cap():
    rng = np.random.default_rng(0)
    category = np.repeat([1, 2, 3, 4], [1000, 50, 20, 5])
    chosen = stratified_subset(category, 100, rng)
    assert len(chosen) == 100 and len(np.unique(chosen)) == 100 and np.all(np.diff(chosen) > 0)
    counts = np.bincount(category[chosen], minlength=5)[1:]
    # Quota 37 for the two large categories, the one spare facet to either.
    assert sorted(counts[:2].tolist()) == [37, 38] and counts[2:].tolist() == [20, 5]
    assert stratified_subset(category, None, rng).tolist() == list(range(len(category)))


@pytest.mark.parametrize("name", ["synthetic", "folder", "shared"])
def test_data_configs_instantiate_a_datamodule(name, meshes, tmp_path):
    overrides = [f"data={name}", f"data.cache_dir={tmp_path}"]
    if name == "folder":
        overrides.append(f"data.source.path={meshes}")
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="prepare", overrides=overrides)
    dm = instantiate(cfg.data)
    assert isinstance(dm, PatchDataModule) and dm.cache_dir == tmp_path
    expected = {"synthetic": SyntheticSource, "folder": FolderSource, "shared": FolderSource}[name]
    assert isinstance(dm.source, expected) and isinstance(dm.settings.noise, NoiseProtocol)
    if name == "shared":
        assert dm.source.path.parts[-2:] == ("meshes", "train") and dm.source.path.is_absolute()


def test_relative_folder_paths_start_from_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert FolderSource("a/b").path == tmp_path / "a" / "b"


@pytest.mark.parametrize("option", sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "conf" / "data" / "source").glob("*.yaml")))
def test_every_source_config_names_a_mesh_source(option):
    import hydra
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(Path(__file__).resolve().parents[1] / "conf"), version_base="1.3"):
        cfg = compose("fit", overrides=["data=synthetic", f"data/source={option}", "run_dir=/tmp/x"])
    cls = hydra.utils.get_class(cfg.data.source._target_)
    for method in ("fingerprint", "__len__", "describe", "load"):
        assert callable(getattr(cls, method, None)), f"{cls.__name__} lacks {method} of the MeshSource protocol"


def test_irregular_synthetic_shapes_are_flipped_named_and_keyed_apart():
    regular, flipped = SyntheticSource(2, seed=2, min_faces=2000, max_faces=2600), SyntheticSource(2, seed=2, min_faces=2000, max_faces=2600, irregular=0.5)
    # a regular source's cache key is the one it had before the option existed
    assert regular.fingerprint() == {"kind": "synthetic", "generator": "1", "n_shapes": 2, "seed": 2, "faces": [2000, 2600]}
    assert flipped.fingerprint() == {**regular.fingerprint(), "irregular": {"share": 0.5, "version": "1"}}
    assert SyntheticSource(2, seed=2, train_only=True).fingerprint() == SyntheticSource(2, seed=2).fingerprint()
    a, b = regular.load(1), flipped.load(1)
    assert b.name == a.name + "_irregular" and np.array_equal(a.vertices, b.vertices) and a.faces.shape == b.faces.shape
    assert not np.array_equal(np.sort(a.faces, axis=1), np.sort(b.faces, axis=1))
    assert np.array_equal(flipped.load(1).faces, b.faces)
    assert "flipped at share 0.5" in flipped.describe(1) and "irregular=0.5" in repr(flipped)
    with pytest.raises(ValueError, match=r"irregular must lie in \[0, 1\]"):
        SyntheticSource(2, irregular=1.5)
    graded = SyntheticSource(2, seed=2, min_faces=2000, max_faces=2600, irregular=0.5, grading=0.35)
    assert graded.fingerprint() == {**flipped.fingerprint(), "grading": {"finest": 0.35, "version": "1"}}
    c = graded.load(1)
    assert c.name == a.name + "_graded_irregular" and np.array_equal(c.vertices[: len(a.vertices)], a.vertices)
    assert len(c.faces) > 1.3 * len(a.faces) and "graded to 0.35" in graded.describe(1)
    with pytest.raises(ValueError, match=r"grading must lie in \[0, 1\]"):
        SyntheticSource(2, grading=-0.1)


def test_train_only_meshes_never_enter_the_validation_split_and_leave_it_unchanged():
    base = SyntheticSource(5, seed=0, min_faces=2000, max_faces=2600)
    extra = SyntheticSource(3, seed=2, min_faces=2000, max_faces=2600, irregular=0.5, train_only=True)
    mixed = MixedSource([base, extra])
    assert [holdable(mixed, k) for k in range(8)] == [True] * 5 + [False] * 3
    assert holdable(FolderSource("."), 0)  # sources without the method hold every mesh
    for fraction, seed in ((0.2, 0), (0.4, 1), (0.6, 3)):
        alone = validation_positions(base, range(5), fraction, seed)
        assert alone == split_meshes(5, fraction, seed).tolist()
        assert validation_positions(mixed, range(8), fraction, seed) == alone
        # train-only meshes placed first shift the positions, not the meshes drawn
        first = MixedSource([extra, base])
        assert validation_positions(first, range(8), fraction, seed) == [k + 3 for k in alone]
    assert [n for n, _, _ in held_out_meshes(mixed, 0.2, 0)] == [n for n, _, _ in held_out_meshes(base, 0.2, 0)]


class _Folder14:
    """Stands for the shared training folder (14 meshes), which the core tests may not read."""

    def __len__(self) -> int:
        return 14

    def fingerprint(self) -> dict:
        return {"kind": "folder"}


def test_the_irregular_data_configs_hold_out_what_data_mixed_holds_out(tmp_path):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        configs = {name: compose(config_name="prepare", overrides=[f"data={name}", f"data.cache_dir={tmp_path}"])
                   for name in ("mixed", "mixed_irregular", "mixed_graded", "mixed_both")}
    sources = {}
    for name, cfg in configs.items():
        parts = cfg.data.source.sources
        assert parts[0]._target_.endswith("FolderSource") and parts[0].path.endswith("/train")
        sources[name] = MixedSource([_Folder14(), *(instantiate(p) for p in parts[1:])])
    base, irregular, graded, both = (sources[k] for k in ("mixed", "mixed_irregular", "mixed_graded", "mixed_both"))
    assert irregular.sources[2].irregular == 0.5 and irregular.sources[2].train_only and irregular.sources[2].seed not in (0, 1)
    assert graded.sources[2].grading == 0.35 and graded.sources[2].irregular == 0.5 and graded.sources[2].train_only
    assert [(p.irregular, p.train_only) for p in both.sources[2:]] == [(0.0, True), (0.5, True)]
    for extra in (irregular, graded, both):
        assert extra.fingerprint()["parts"][:2] == base.fingerprint()["parts"]
        n = len(base)
        assert [holdable(extra, k) for k in range(len(extra))] == [True] * n + [False] * (len(extra) - n)
        assert validation_positions(extra, range(len(extra)), 0.2, 0) == validation_positions(base, range(n), 0.2, 0)
