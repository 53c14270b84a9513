"""The on-disk patch cache: contents, reuse, invalidation, atomic builds, bad meshes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hypermd.data import cache as cache_module
from hypermd.data.cache import CacheSettings, PatchArrays, build_cache, bytes_per_patch, cache_key
from hypermd.data.patches import PATCH_NODES, PatchTopology, extract_patches
from hypermd.data.sources import FolderSource, NoiseProtocol
from hypermd.geometry import face_normals, normalize_scale, save_mesh

NOISE = NoiseProtocol(gaussian_levels=(0.2,), impulsive_fractions=(0.1,), seed=3)


def _write_meshes(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    sphere = trimesh.creation.icosphere(2)
    save_mesh(folder / "sphere.obj", sphere.vertices, sphere.faces)
    box = trimesh.creation.box().subdivide().subdivide()
    save_mesh(folder / "box.ply", box.vertices, box.faces)
    return folder


def _settings(**kw) -> CacheSettings:
    return CacheSettings(noise=kw.pop("noise", NOISE), **kw)


def test_build_stores_contract_patches_and_reuses(tmp_path):
    source = FolderSource(_write_meshes(tmp_path / "meshes"))
    settings = _settings(faces_per_mesh=100)
    path, reused = build_cache(source, settings, tmp_path / "cache", workers=1, progress=False)
    assert not reused
    arrays = PatchArrays.open(path)
    f = arrays.fields
    # 2 meshes x 2 noise levels x 100 capped facets.
    assert len(arrays) == 400
    assert f["features"].dtype == np.float16 and f["features"].shape == (400, PATCH_NODES, 16)
    assert f["neighbors"].dtype == np.uint8 and isinstance(f["features"], np.memmap)
    assert arrays.nbytes >= 400 * bytes_per_patch() and arrays.nbytes < 400 * bytes_per_patch() + 50_000
    assert sorted(m["name"] for m in arrays.meta["meshes"]) == ["box", "sphere"]
    # what building cost is recorded once, for the cache (a reuse reports it), not per mesh record
    assert arrays.meta["build_cpu_seconds"] > 0 and not any("cpu_seconds" in m for m in arrays.meta["meshes"])
    assert ((f["category"] >= 1) & (f["category"] <= 12)).all()
    np.testing.assert_allclose(np.linalg.norm(f["target"], axis=1), 1.0, atol=1e-5)

    again, reused = build_cache(source, settings, tmp_path / "cache", workers=1, progress=False)
    assert reused and again == path


def test_stored_patches_equal_the_extractor(tmp_path):
    source = FolderSource(_write_meshes(tmp_path / "meshes"))
    arrays = PatchArrays.open(build_cache(source, _settings(), tmp_path / "cache", workers=1, progress=False)[0])
    f = arrays.fields
    sample = source.load(1)  # sphere.obj (files are sorted: box.ply, sphere.obj)
    clean, _ = normalize_scale(sample.vertices)
    label, noisy = NOISE.apply(sample.name, clean, sample.faces)[1]
    rows = np.flatnonzero((f["mesh"] == 1) & (f["copy"] == 1))
    facets = f["facet"][rows]
    assert sorted(facets.tolist()) == list(range(len(sample.faces)))  # no cap: every facet once
    want = extract_patches(PatchTopology(sample.faces, len(clean)), noisy, facets)
    np.testing.assert_allclose(f["features"][rows].astype(np.float32), want.features.numpy(), atol=1e-3)
    assert np.array_equal(f["neighbors"][rows], want.neighbors.numpy())
    assert np.array_equal(f["size"][rows], want.mask.sum(1).numpy())
    truth = want.to_patch(face_normals(clean, sample.faces)[facets]).numpy()
    np.testing.assert_allclose(f["target"][rows], truth, atol=1e-6)
    assert label.startswith("impulsive0.1")


def test_key_changes_with_mesh_content_and_config(tmp_path):
    folder = _write_meshes(tmp_path / "meshes")
    source = FolderSource(folder)
    key = cache_key(source, _settings())
    assert cache_key(FolderSource(folder), _settings()) == key
    assert cache_key(source, _settings(faces_per_mesh=50)) != key
    assert cache_key(source, _settings(noise=NoiseProtocol(gaussian_levels=(0.3,), impulsive_fractions=()))) != key
    assert cache_key(source, _settings(ring=3)) != key

    path, _ = build_cache(source, _settings(), tmp_path / "cache", workers=1, progress=False)
    v = trimesh.creation.icosphere(2).vertices * 1.5  # same file name, new content
    save_mesh(folder / "sphere.obj", v, trimesh.creation.icosphere(2).faces)
    assert cache_key(source, _settings()) != key
    rebuilt, reused = build_cache(source, _settings(), tmp_path / "cache", workers=1, progress=False)
    assert not reused and rebuilt != path


def _three_meshes(folder: Path) -> Path:
    _write_meshes(folder)
    cylinder = trimesh.creation.cylinder(radius=0.5, height=1.0, sections=24)
    save_mesh(folder / "cylinder.obj", cylinder.vertices, cylinder.faces)
    return folder


def _counting(monkeypatch, fail_at: int | None = None) -> list[int]:
    """Count (and optionally interrupt at the n-th call) the meshes build_cache builds."""
    real = cache_module.build_mesh_patches
    calls: list[int] = []

    def build(source, index, *args, **kwargs):
        calls.append(index)
        if fail_at is not None and len(calls) == fail_at:
            raise KeyboardInterrupt
        return real(source, index, *args, **kwargs)

    monkeypatch.setattr(cache_module, "build_mesh_patches", build)
    return calls


def test_interrupted_build_leaves_no_loadable_cache_and_resumes_from_its_finished_meshes(tmp_path, monkeypatch):
    source = FolderSource(_three_meshes(tmp_path / "meshes"))
    root = tmp_path / "cache"
    name = f"patches-{cache_key(source, _settings())[:16]}"
    _counting(monkeypatch, fail_at=3)
    with pytest.raises(KeyboardInterrupt):
        build_cache(source, _settings(), root, workers=1, progress=False)
    # no final directory, no private one: only the build folder, with the two finished meshes marked
    assert sorted(p.name for p in root.iterdir()) == [f".{name}.partial"]
    partial = root / f".{name}.partial"
    assert sorted(p.name for p in (partial / "done").iterdir()) == ["00000.json", "00001.json"]
    # a mesh cut off halfway left parts without a marker: the next build deletes them and builds that mesh again
    stray = np.zeros(3, dtype=np.uint8)
    np.save(partial / "parts" / "00002-0000.category.npy", stray)

    calls = _counting(monkeypatch)
    path, reused = build_cache(source, _settings(), root, workers=1, progress=False)
    assert not reused and path.name == name and calls == [2]  # only the mesh not finished before
    assert sorted(p.name for p in root.iterdir()) == [name]
    resumed = PatchArrays.open(path)
    assert resumed.meta["resumed_meshes"] == 2 and not (path / "done").exists() and not (path / "lock").exists()

    # the resumed cache is the one an uninterrupted build makes, field for field
    monkeypatch.undo()
    whole = PatchArrays.open(build_cache(source, _settings(), tmp_path / "other", workers=1, progress=False)[0])
    for field in whole.fields:
        assert np.array_equal(whole.fields[field], resumed.fields[field]), field
    assert resumed.meta["meshes"] == whole.meta["meshes"]
    assert resumed.meta["build_cpu_seconds"] > 0


def test_a_dead_builds_private_folder_is_removed_and_a_held_build_folder_is_left_alone(tmp_path, monkeypatch):
    import fcntl

    source = FolderSource(_write_meshes(tmp_path / "meshes"))
    root = tmp_path / "cache"
    name = f"patches-{cache_key(source, _settings())[:16]}"
    # A private build folder of a process that is gone: the next build removes it.
    dead = root / f".{name}.tmp-{2**22 + 12345}"
    (dead / "junk").mkdir(parents=True)
    # Another build of the same configuration holds the resumable folder: this one builds in a private folder
    # and leaves the other's folder and marks as they are.
    partial = root / f".{name}.partial"
    (partial / "done").mkdir(parents=True)
    (partial / "parts").mkdir()
    (partial / "done" / "00000.json").write_text("{}")
    with open(partial / "lock", "a") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        calls = _counting(monkeypatch)
        path, reused = build_cache(source, _settings(), root, workers=1, progress=False)
    assert not reused and path.name == name and sorted(calls) == [0, 1] and not dead.exists()
    assert sorted(p.name for p in root.iterdir()) == [f".{name}.partial", name]
    assert (partial / "done" / "00000.json").read_text() == "{}"
    assert PatchArrays.open(path).meta["resumed_meshes"] == 0


def test_bad_meshes_are_skipped_with_a_warning(tmp_path):
    folder = _write_meshes(tmp_path / "meshes")
    (folder / "broken.obj").write_text("this is not a mesh\n")
    with pytest.warns(UserWarning, match="broken.obj"):
        path, _ = build_cache(FolderSource(folder), _settings(), tmp_path / "cache", workers=1, progress=False)
    meta = json.loads((path / "meta.json").read_text())
    assert len(meta["meshes"]) == 2 and "broken.obj" in meta["skipped"][0]


def test_empty_or_unusable_folders_are_errors(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="holds no meshes"):
        build_cache(FolderSource(tmp_path / "empty"), _settings(), tmp_path / "cache", workers=1)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        build_cache(FolderSource(tmp_path / "missing"), _settings(), tmp_path / "cache", workers=1)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "a.obj").write_text("v 0 0 0\n")
    with pytest.warns(UserWarning), pytest.raises(ValueError, match="no usable meshes"):
        build_cache(FolderSource(tmp_path / "bad"), _settings(), tmp_path / "cache", workers=1, progress=False)
    assert not any(p.name.startswith("patches-") for p in (tmp_path / "cache").iterdir())


def test_paired_noisy_meshes_replace_synthetic_noise(tmp_path):
    original, noisy = tmp_path / "train" / "original", tmp_path / "train" / "noisy"
    noisy.mkdir(parents=True)
    _write_meshes(original)
    rng = np.random.default_rng(0)
    for name, suffix in [("sphere", ".obj"), ("box", ".ply")]:
        s = FolderSource(original).load([p.stem for p in FolderSource(original).files()].index(name))
        for tag in ("n1", "n2"):
            save_mesh(noisy / f"{name}_{tag}{suffix}", s.vertices + rng.normal(0, 0.01, s.vertices.shape), s.faces)
    source = FolderSource(original, noisy_path=noisy)
    arrays = PatchArrays.open(build_cache(source, _settings(), tmp_path / "cache", workers=1, progress=False)[0])
    meshes = {m["name"]: m for m in arrays.meta["meshes"]}
    assert meshes["box"]["copies"] == ["box_n1", "box_n2"]
    assert len(arrays) == 2 * sum(m["faces"] for m in meshes.values())


@pytest.mark.slow
def test_parallel_build_equals_serial(tmp_path):
    source = FolderSource(_write_meshes(tmp_path / "meshes"))
    serial = PatchArrays.open(build_cache(source, _settings(), tmp_path / "a", workers=1, progress=False)[0])
    parallel = PatchArrays.open(build_cache(source, _settings(), tmp_path / "b", workers=2, progress=False)[0])
    for name in serial.fields:
        assert np.array_equal(serial.fields[name], parallel.fields[name]), name
    assert os.path.basename(serial.path) == os.path.basename(parallel.path)
