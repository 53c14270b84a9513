"""``evaluate jobs=N``: worker processes give the serial run's records and meshes, resume, and fail as the serial path does."""

from __future__ import annotations

import logging
import os
import runpy
import shutil
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
import torch
import trimesh
from hydra import compose, initialize_config_dir

from hypermd.evaluate import evaluate
from hypermd.evaluation import jobs, testsets
from hypermd.evaluation.methods import resolve_methods
from hypermd.evaluation.runner import CaseError, CaseFailure
from hypermd.export import save_model
from hypermd.geometry import add_gaussian_noise, save_mesh
from hypermd.models import create_model

CONF = str(Path(__file__).resolve().parents[1] / "conf")
#: Times, and the pool size itself: the only fields a pooled record may differ in.
TIMING = ("seconds", "tuning_seconds", "jobs")


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """test/clean and test/noisy of a box (768 faces) and a ball (320 faces), a scan, and an untrained model file."""
    root = tmp_path_factory.mktemp("jobs_meshes")
    box = trimesh.creation.box(extents=(1.0, 0.8, 0.6))
    bv, bf = box.vertices, box.faces
    for _ in range(3):
        bv, bf = trimesh.remesh.subdivide(bv, bf)
    ball = trimesh.creation.icosphere(subdivisions=2)
    for sub in ("test/clean", "test/noisy", "scans"):
        (root / sub).mkdir(parents=True)
    for name, (v, f) in {"box": (np.asarray(bv, float), np.asarray(bf)), "ball": (np.asarray(ball.vertices), np.asarray(ball.faces))}.items():
        save_mesh(root / "test" / "clean" / f"{name}.obj", v, f)
        save_mesh(root / "test" / "noisy" / f"{name}.obj", add_gaussian_noise(v, f, 0.3, seed=7), f)
    shutil.copy(root / "test" / "noisy" / "ball.obj", root / "scans" / "ball.obj")
    torch.manual_seed(0)
    defaults = {"iterations": 1, "vertex_iterations": 5, "nodes": 32, "ring": 2}
    save_model(root / "model.pt", create_model("gcn_denoiser"), "gcn_denoiser", {}, defaults)
    return root


def cfg(folder: Path, run_dir: Path, *overrides: str):
    """2 synthetic cases + 2 published pairs + 1 scan; noisy, an oracle-tuned baseline, a plain one and a learned model."""
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(
            "evaluate",
            overrides=[
                f"meshes_root={folder}",
                f"methods=[noisy,laplacian,taubin,mine:{folder / 'model.pt'}]",
                "tune=grid",
                "tuned_methods=[laplacian]",
                "grids={laplacian:{iterations:[1,3]}}",
                "levels=[0.2]",
                "scans=true",
                "pictures=false",
                "progress=false",
                f"run_dir={run_dir}",
                *overrides,
            ],
        )


UNITS = 4 * 4 + 3  # 4 cases x 4 methods, and the scan (no noisy row)


@pytest.fixture(scope="module")
def serial(folder, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("serial")
    return run_dir, evaluate(cfg(folder, run_dir))


class Bar:
    """Stands in for tqdm: records every step."""

    made: ClassVar[list[Bar]] = []

    def __init__(self, total=None, **_):
        self.total, self.steps = total, []
        Bar.made.append(self)

    def __enter__(self):
        return self

    def __exit__(self, *_):
        return False

    def update(self, n=1):
        self.steps.append(n)

    def set_postfix_str(self, text):
        pass


@pytest.fixture(scope="module")
def pooled(folder, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("pooled")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr("hypermd.evaluate.tqdm", Bar)
        summary = evaluate(cfg(folder, run_dir, "jobs=2"))
    return run_dir, summary, Bar.made[-1]


def without_times(record: dict) -> dict:
    out = {k: v for k, v in record.items() if k not in TIMING}
    out["tuning"] = [{k: v for k, v in t.items() if k != "seconds"} for t in record["tuning"]]
    return out


def test_workers_give_the_serial_records_and_meshes(serial, pooled):
    (serial_dir, one), (pooled_dir, two, bar) = serial, pooled
    assert bar.total == UNITS and bar.steps == [0] + [1] * UNITS  # nothing stored before; then one step per finished result
    assert one["computed"] == two["computed"] == UNITS and two["reused"] == 0
    records = one["records"] + one["scans"]
    assert [without_times(r) for r in two["records"] + two["scans"]] == [without_times(r) for r in records]
    assert any(r["tuning"] for r in records) and any(r["arch"] == "gcn_denoiser" for r in records)
    assert all("jobs" not in r for r in records) and all(r["jobs"] == 2 for r in two["records"] + two["scans"])
    meshes = sorted(p.relative_to(serial_dir) for p in (serial_dir / "meshes").rglob("*.ply"))
    assert len(meshes) == UNITS and meshes == sorted(p.relative_to(pooled_dir) for p in (pooled_dir / "meshes").rglob("*.ply"))
    assert all((serial_dir / p).read_bytes() == (pooled_dir / p).read_bytes() for p in meshes)
    for table in (serial_dir / "tables").glob("*.csv"):
        if table.name not in ("table4.csv", "scans.csv"):  # times
            assert (pooled_dir / "tables" / table.name).read_text() == table.read_text(), table.name
    # the time tables say that the seconds were measured side by side
    assert "computed with jobs=2" in (pooled_dir / "tables" / "table4.md").read_text()
    assert "computed with jobs=2" in (pooled_dir / "tables" / "scans.md").read_text()
    assert "jobs=" not in (serial_dir / "tables" / "table4.md").read_text()


def test_a_pooled_rerun_of_a_serial_run_computes_nothing(folder, serial, tmp_path, monkeypatch):
    run_dir = tmp_path / "copy"
    shutil.copytree(serial[0], run_dir)
    stamps = {p: p.stat().st_mtime_ns for p in (run_dir / "results").rglob("*.json")}
    monkeypatch.setattr("hypermd.evaluate.compute_units", lambda *a, **k: pytest.fail("a pool was started with nothing to compute"))
    again = evaluate(cfg(folder, run_dir, "jobs=2"))
    assert again["computed"] == 0 and again["reused"] == UNITS
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps


def test_a_search_in_workers_reuses_the_grid_and_gives_the_serial_search(folder, serial, tmp_path):
    dirs = {}
    for name, extra in (("serial", ()), ("pooled", ("jobs=2",))):
        dirs[name] = tmp_path / name
        shutil.copytree(serial[0], dirs[name])
        summary = evaluate(cfg(folder, dirs[name], "tune=search", "methods=[noisy,laplacian]", *extra))
        searched = [r for r in summary["records"] if r["method"] == "laplacian+search"]
        # the searches and the scan's row (a scan has no clean mesh: its defaults, under the new key); noisy is stored
        assert summary["computed"] == len(searched) + 1 and len(searched) == 4
        assert [r["tuning"] for r in summary["scans"] if r["method"] == "laplacian+search"] == [[]]
        assert all(t["reused"] for r in searched for t in r["tuning"][:2])  # the grid part came from the stored grid
        dirs[name] = searched
    assert [without_times(r) for r in dirs["pooled"]] == [without_times(r) for r in dirs["serial"]]


def blocked(folder: Path, run_dir: Path) -> Path:
    """Make the mesh file of (synthetic/box_0.2, taubin) unwritable: a folder stands where it goes."""
    target = run_dir / "meshes" / "synthetic" / "box_0.2" / "taubin.ply"
    target.mkdir(parents=True)
    return target


@pytest.mark.parametrize("count", [1, 2])
def test_a_failing_method_names_case_and_method_and_a_rerun_resumes(folder, tmp_path, count):
    run_dir = tmp_path / "run"
    target = run_dir / "meshes" / "synthetic" / "box_0.2" / "taubin.ply"
    target.mkdir(parents=True)  # a folder where the mesh of (synthetic/box_0.2, taubin) goes: it cannot be saved
    with pytest.raises(CaseError) as caught:
        evaluate(cfg(folder, run_dir, f"jobs={count}"))
    message = str(caught.value)
    assert message.startswith("case synthetic/box_0.2, method taubin: IsADirectoryError: ") and len(message.splitlines()) == 1
    stored = len(list((run_dir / "results").rglob("*.json")))
    assert 6 <= stored < UNITS  # every result before it (ball_0.2, then box_0.2's noisy and laplacian) is kept
    target.rmdir()
    again = evaluate(cfg(folder, run_dir))
    assert again["computed"] == UNITS - stored and again["reused"] == stored


def die_on_ball(settings, unit):
    """A worker that is killed on one unit (as by the OOM killer) and works normally on the others."""
    if unit.case == "ball_0.2" and unit.key == "taubin":
        os._exit(9)
    return jobs._work(settings, unit)


@pytest.mark.slow  # a third pool of workers (about 10 s of start-up on two busy cores)
def test_a_dead_worker_is_named(folder, tmp_path):
    methods = resolve_methods(["noisy", "taubin"])
    entries = testsets.testset_entries("synthetic", {"clean": str(folder / "test" / "clean")}, [0.2])
    settings = jobs.Settings(tmp_path, 0, "normal", None, None, "none", None, None, None, False, None, 2)
    units, _ = jobs.missing_units(entries, methods, settings)
    assert [u.name for u in units] == [f"case synthetic/{c}, method {m}" for c in ("ball_0.2", "box_0.2") for m in ("noisy", "taubin")]
    with pytest.raises(CaseFailure, match=r"worker process of jobs=2 died .*: (.*; )?case synthetic/ball_0.2, method taubin"):
        jobs.compute_units(units, settings, work=die_on_ball)


@pytest.mark.parametrize("value, expected", [("auto", jobs.available_cores()), ("3", 3), (1, 1), (4, 4)])
def test_jobs_values(value, expected):
    assert jobs.parse_jobs(value) == expected


@pytest.mark.parametrize("value", ["0", "-2", "1.5", "two", "true", "null"])
def test_bad_jobs_is_one_line_before_any_work(tmp_path, monkeypatch, capsys, value):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, "hypermd.evaluate")  # runpy runs a fresh copy as __main__
    monkeypatch.setattr(sys, "argv", ["hypermd.evaluate", f"jobs={value}", f"run_dir={tmp_path / 'run'}", f"meshes_root={tmp_path}"])
    try:
        runpy.run_module("hypermd.evaluate", run_name="__main__", alter_sys=False)
        code = 0
    except SystemExit as exc:
        code = exc.code
    finally:
        logging.getLogger().handlers.clear()
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert err.strip().splitlines() == [err.strip()] and err.startswith("error: jobs must be a whole number >= 1")
    assert not (tmp_path / "run").exists()
