"""benchmarks/error_classes.py: facet classes of a clean surface and the per-class error table of saved outputs."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import load_benchmark

from hypermd.geometry import add_gaussian_noise, face_normals, normal_angles, save_mesh


@pytest.fixture(scope="module")
def ec():
    return load_benchmark("error_classes")


def box(subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.creation.box()
    for _ in range(subdivisions):
        mesh = mesh.subdivide()
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def test_box_facets_are_flat_or_on_a_crease_and_a_sphere_is_curved(ec) -> None:
    v, f = box()
    labels = ec.classes_of(v, f)
    # a facet is on a crease exactly when a facet sharing one of its vertices lies on another side of the box
    normals = face_normals(v, f)
    crease = np.array([any(normals[j] @ normals[i] < 0.5 for j in range(len(f)) if set(f[j]) & set(f[i])) for i in range(len(f))])
    np.testing.assert_array_equal(labels, np.where(crease, 3, 0))
    sphere = trimesh.creation.icosphere(subdivisions=3)  # neighbouring normals about 10 degrees apart
    assert set(ec.classes_of(np.asarray(sphere.vertices), np.asarray(sphere.faces))) == {1}


def test_class_means_split_the_mean_angle(ec) -> None:
    v, f = box()
    labels = ec.classes_of(v, f)
    noisy = add_gaussian_noise(v, f, level=0.2, seed=4)
    *means, total = ec.class_means(noisy, face_normals(v, f), f, labels)
    angles = normal_angles(face_normals(noisy, f), face_normals(v, f))
    assert total == pytest.approx(angles.mean())
    assert means[0] == pytest.approx(angles[labels == 0].mean()) and means[3] == pytest.approx(angles[labels == 3].mean())
    assert np.isnan(means[1]) and np.isnan(means[2])  # a box has no curved facets
    assert ec.class_means(v, face_normals(v, f), f, labels)[-1] == pytest.approx(0.0, abs=1e-6)


def test_table_of_saved_outputs(ec, tmp_path, capsys) -> None:
    v, f = box()
    clean, outputs = tmp_path / "clean", tmp_path / "outputs" / "cube"
    clean.mkdir()
    outputs.mkdir(parents=True)
    save_mesh(clean / "cube.obj", v, f)
    save_mesh(outputs / "noisy.ply", add_gaussian_noise(v, f, level=0.3, seed=1), f)
    save_mesh(outputs / "exact.ply", v, f)
    save_mesh(outputs / "other_faces.ply", v, f[::-1])
    assert ec.main(["--outputs", str(tmp_path / "outputs"), "--clean", str(clean)]) == 0
    out, err = capsys.readouterr()
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line and line.split()[0] in ("noisy", "exact")}
    assert float(rows["exact"][-1]) == pytest.approx(0.0, abs=1e-3) and float(rows["noisy"][-1]) > 5.0
    assert "other_faces.ply: faces differ" in err
    assert ec.main(["--outputs", str(tmp_path / "nothing"), "--clean", str(clean)]) == 2


def test_shares_of_clean_meshes(ec, tmp_path, capsys) -> None:
    v, f = box()
    save_mesh(tmp_path / "cube.obj", v, f)
    assert ec.main(["--shares", str(tmp_path)]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    labels = ec.classes_of(v, f)
    expected = [np.mean(labels == k) for k in range(4)]
    assert rows[0][0].endswith("cube.obj") and [float(x) for x in rows[0][2:]] == pytest.approx(expected, abs=0.005)
    assert rows[-1][:2] == ["all", "facets"] and int(rows[-1][2]) == len(f)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert ec.main(["--shares", str(empty)]) == 2
