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


def test_interrupted_build_leaves_no_loadable_cache(tmp_path, monkeypatch):
    source = FolderSource(_write_meshes(tmp_path / "meshes"))
    root = tmp_path / "cache"
    real = cache_module.build_mesh_patches
    calls = []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(cache_module, "build_mesh_patches", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build_cache(source, _settings(), root, workers=1, progress=False)
    assert list(root.iterdir()) == []  # neither a final nor a temporary directory

    # A build killed outright leaves its temporary directory; the next build removes it.
    name = f"patches-{cache_key(source, _settings())[:16]}"
    dead = root / f".{name}.tmp-{2**22 + 12345}"
    (dead / "junk").mkdir(parents=True)
    monkeypatch.setattr(cache_module, "build_mesh_patches", real)
    path, reused = build_cache(source, _settings(), root, workers=1, progress=False)
    assert not reused and path.name == name and not dead.exists()
    assert sorted(p.name for p in root.iterdir()) == [name]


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
