"""benchmarks/refine_trend.py: its measure and table steps on a cached case (the cache step needs the shared meshes)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import load_benchmark

from hypermd import zoo
from hypermd.geometry import add_gaussian_noise, face_normals
from hypermd.inference import guided_refinement
from hypermd.metrics import angular_error


@pytest.fixture(scope="module")
def rt():
    return load_benchmark("refine_trend")


def test_measure_resumes_and_table_reads_it(rt, tmp_path, capsys) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=3)
    clean, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64)
    noisy = add_gaussian_noise(clean, faces, level=0.2, seed=3)
    guidance = face_normals(clean, faces)
    np.savez(tmp_path / "ball__gaussian_0.2.npz", vertices=noisy, guidance=guidance, input_normals=face_normals(noisy, faces),
             clean=clean, faces=faces, passes=2)
    out = tmp_path / "rows.tsv"
    rt.measure(tmp_path, out, [])
    rows = [line.split("\t") for line in out.read_text().splitlines()]
    assert [r[1] for r in rows] == list(rt.VARIANTS)
    # the model's own row is its refinement as denoise runs it (light-ratio gate included)
    schedule = zoo.resolve(rt.MODEL).schedule_of()
    own, taken, _ = guided_refinement(noisy, faces, guidance, schedule, None, face_normals(noisy, faces))
    assert int(rows[0][2]) == taken and float(rows[0][3]) == pytest.approx(angular_error(own, faces, clean), abs=1e-4)
    rt.measure(tmp_path, out, [])  # every row there already: nothing added
    assert len(out.read_text().splitlines()) == len(rt.VARIANTS)
    capsys.readouterr()
    rt.table([out])
    text = capsys.readouterr().out
    assert text.startswith("1 cases") and "ball" in text and all(label in text for label in rt.VARIANTS)
