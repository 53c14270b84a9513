"""``evaluate(cfg)`` end to end on a tiny test folder: tables against independently computed metrics, resuming, pictures."""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from conftest import shared_mesh
from hydra import compose, initialize_config_dir

from hypermd import zoo
from hypermd.baselines import create_baseline, list_baselines
from hypermd.data.sources import noise_seed
from hypermd.evaluate import evaluate
from hypermd.evaluation import ORACLE_MARK, Table, default_methods, resolve_methods, sharp_crease_kind, testsets, write_report
from hypermd.evaluation.pictures import wrap_title
from hypermd.evaluation.layout import level_average
from hypermd.evaluation.tables import grid_edges
from hypermd.export import save_model
from hypermd.geometry import add_gaussian_noise, facet_angles, load_mesh, normalize_scale, save_mesh
from hypermd.metrics import angular_error, face_angle_errors, mesh_errors
from hypermd.models import create_model

CONF = str(Path(__file__).resolve().parents[1] / "conf")
LEVELS = (0.1, 0.3)
MODEL_DEFAULTS = {"iterations": 1, "vertex_iterations": 5, "nodes": 32, "ring": 2}


def tiny_meshes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A box of 768 faces (sharp creases: simple) and an icosphere of 1280 faces (complex)."""
    box = trimesh.creation.box(extents=(1.0, 0.8, 0.6))
    v, f = box.vertices, box.faces
    for _ in range(3):
        v, f = trimesh.remesh.subdivide(v, f)
    ball = trimesh.creation.icosphere(subdivisions=3)
    return {"box": (np.asarray(v, float), np.asarray(f)), "ball": (np.asarray(ball.vertices), np.asarray(ball.faces))}


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """clean/ and noisy/ (published-style pairs at Gaussian 0.3) of the tiny meshes, and two untrained model files."""
    root = tmp_path_factory.mktemp("testset")
    (root / "clean").mkdir()
    (root / "noisy").mkdir()
    for name, (v, f) in tiny_meshes().items():
        save_mesh(root / "clean" / f"{name}.obj", v, f)
        save_mesh(root / "noisy" / f"{name}.obj", add_gaussian_noise(v, f, 0.3, seed=7), f)
    torch.manual_seed(0)
    save_model(root / "gcn.pt", create_model("gcn_denoiser"), "gcn_denoiser", {}, MODEL_DEFAULTS)
    save_model(root / "model.pt", create_model("hyper_md_no_hypernet"), "hyper_md_no_hypernet", {}, MODEL_DEFAULTS)
    return root


def eval_cfg(folder: Path, run_dir: Path, *overrides: str):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(
            "evaluate",
            overrides=[
                f"testsets.synthetic.clean={folder / 'clean'}",
                f"testsets.published.clean={folder / 'clean'}",
                f"testsets.published.noisy={folder / 'noisy'}",
                f"methods=[noisy,laplacian,bnf,{folder / 'gcn.pt'},ablation:{folder / 'model.pt'}]",
                "tune=grid",
                "tuned_methods=[laplacian]",
                "grids={laplacian:{iterations:[1,3]}}",
                f"levels=[{LEVELS[0]},{LEVELS[1]}]",
                f"picture_levels=[{LEVELS[1]}]",
                "picture_faces=1000",
                "progress=false",
                f"run_dir={run_dir}",
                *overrides,
            ],
        )


def read_csv(path: Path) -> tuple[list[str], dict[str, dict[str, str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], {row[0]: dict(zip(rows[0], row)) for row in rows[1:]}


def synthetic_truth(folder: Path, name: str, level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(noisy, clean, faces) of the paper's protocol, rebuilt here: normalized clean mesh, seeded Gaussian noise."""
    v, f = load_mesh(folder / "clean" / f"{name}.obj")
    clean, _ = normalize_scale(v)
    return add_gaussian_noise(clean, f, level, seed=noise_seed(0, name, "gaussian", level)), clean, f


LABELS = {"noisy": "noisy", "laplacian+grid": f"laplacian{ORACLE_MARK}", "bnf": "bnf", "gcn": "gcn", "ablation": "ablation"}
KINDS = {"box": "simple", "ball": "complex"}


@pytest.fixture(scope="module")
def run(folder, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    report = run_dir.parent / f"{run_dir.name}_docs" / "results.md"
    return run_dir, evaluate(eval_cfg(folder, run_dir, f"report={report}")), report


def test_tables_hold_the_metrics_of_the_saved_meshes(folder, run):
    run_dir, summary, _ = run
    assert summary["computed"] == 5 * (2 * len(LEVELS) + 2) and summary["reused"] == 0
    header, rows = read_csv(run_dir / "tables" / "table2_synthetic.csv")
    assert list(rows) == list(LABELS.values())
    records = {(r["mesh"], r["level"], r["method"]): r for r in summary["records"] if r["testset"] == "synthetic"}
    units = (("simple", 1e3, "x1e-3"), ("complex", 1e4, "x1e-4"))
    cols = [f"{lv:g}" for lv in LEVELS] + ["ave"]
    columns = [f"{kind} {metric} {col}" for kind, _, unit in units for metric in ("E_a", f"E_v {unit}") for col in cols]
    assert header == ["method", *columns]
    for kind, scale, unit in units:
        mesh = [m for m, k in KINDS.items() if k == kind][0]
        for key, label in LABELS.items():
            per_level = []
            for level in LEVELS:
                _, clean, f = synthetic_truth(folder, mesh, level)
                out, faces = load_mesh(run_dir / "meshes" / "synthetic" / f"{mesh}_{level:g}" / f"{key}.ply")
                np.testing.assert_array_equal(faces, f)
                errors = mesh_errors(out, f, clean, surface=False)
                record = records[(mesh, level, key)]
                assert (record["E_a"], record["E_v"], record["kind"]) == (errors.E_a, errors.E_v, kind)
                per_level.append((errors.E_a, errors.E_v * scale))
                assert float(rows[label][f"{kind} E_a {level:g}"]) == pytest.approx(errors.E_a, rel=1e-5)
                assert float(rows[label][f"{kind} E_v {unit} {level:g}"]) == pytest.approx(errors.E_v * scale, rel=1e-5)
            assert float(rows[label][f"{kind} E_a ave"]) == pytest.approx(np.mean([p[0] for p in per_level]), rel=1e-5)
            assert float(rows[label][f"{kind} E_v {unit} ave"]) == pytest.approx(np.mean([p[1] for p in per_level]), rel=1e-5)


def test_noisy_rows_are_the_noise_and_oracle_rows_the_best_of_the_grid(folder, run):
    run_dir, summary, _ = run
    for record in summary["records"]:
        if record["testset"] != "synthetic":
            continue
        noisy, clean, f = synthetic_truth(folder, record["mesh"], record["level"])
        if record["method"] == "noisy":  # the saved input is the noise, up to PLY's float32 coordinates
            assert record["E_a"] == pytest.approx(angular_error(noisy, f, clean), rel=1e-6)
            np.testing.assert_allclose(load_mesh(run_dir / record["mesh_file"])[0], noisy, rtol=0, atol=1e-7)
        if record["method"] == "laplacian+grid":
            tried = {k: angular_error(create_baseline("laplacian", iterations=k)(noisy, f), f, clean) for k in (1, 3)}
            best = min(tried, key=tried.get)
            assert record["oracle"] and record["params"]["iterations"] == best
            assert record["E_a"] == pytest.approx(tried[best], rel=1e-6)
            assert [t["params"]["iterations"] for t in record["tuning"]] == [1, 3]
    markdown = (run_dir / "tables" / "table2.md").read_text(encoding="utf-8")
    assert f"| laplacian{ORACLE_MARK} |" in markdown and f"{ORACLE_MARK} oracle-tuned" in markdown
    assert f"bnf{ORACLE_MARK}" not in markdown


def test_pairs_categories_ablations_and_times(folder, run):
    run_dir, summary, _ = run
    _, rows = read_csv(run_dir / "tables" / "pairs_E_a_published.csv")
    assert list(rows) == list(LABELS.values())
    for name, kind in KINDS.items():
        clean, f = load_mesh(folder / "clean" / f"{name}.obj")
        for key, label in LABELS.items():
            out, _ = load_mesh(run_dir / "meshes" / "published" / name / f"{key}.ply")
            assert float(rows[label][f"{name} ({kind})"]) == pytest.approx(mesh_errors(out, f, clean, surface=False).E_a, rel=1e-5)
    # E_a per Table 1 category of the noisy input, facets pooled over the synthetic cases
    sums, counts = np.zeros(13), np.zeros(13)
    for name in KINDS:
        for level in LEVELS:
            noisy, clean, f = synthetic_truth(folder, name, level)
            category = facet_angles(noisy, f).category
            out, _ = load_mesh(run_dir / "meshes" / "synthetic" / f"{name}_{level:g}" / "bnf.ply")
            angles = face_angle_errors(out, f, clean)
            for c in range(1, 13):
                sums[c] += angles[category == c].sum()
                counts[c] += np.sum(category == c)
    header, rows = read_csv(run_dir / "tables" / "categories_synthetic.csv")
    assert len(header) == 14 and header[1].startswith("1 weak noise, smooth") and header[12].startswith("12 strong noise, large edge")
    for c in range(1, 13):
        cell = rows["bnf"][header[c]]
        assert (cell == "") if counts[c] == 0 else float(cell) == pytest.approx(sums[c] / counts[c], rel=1e-5)
    assert float(rows["share of facets %"][header[13]]) == 100.0
    _, rows = read_csv(run_dir / "tables" / "table3_synthetic.csv")
    assert list(rows) == ["w/o N_M"] and rows["w/o N_M"]["method"] == "ablation"  # gcn_denoiser is not an ablation
    _, rows = read_csv(run_dir / "tables" / "table4.csv")
    assert list(rows) == [label for key, label in LABELS.items() if key != "noisy"]
    assert all(int(r["meshes"]) == 2 * len(LEVELS) + 2 and float(r["s / mesh"]) > 0 for r in rows.values())
    assert float(rows["gcn"]["iterations"]) == 1 and rows["bnf"]["tuning s / mesh"] == ""
    assert float(rows[LABELS["laplacian+grid"]]["tuning s / mesh"]) > 0


def test_grid_edges_flag_choices_at_an_axis_extreme(run):
    trace = [{"params": {"a": a, "b": 0.5, "mode": m}} for a in (1, 2, 3) for m in ("x", "y")]
    assert grid_edges({"tuning": trace, "params": {"a": 1, "b": 0.5, "mode": "y"}}) == [("a", 1, "lowest")]
    assert grid_edges({"tuning": trace, "params": {"a": 2, "b": 0.5, "mode": "x"}}) == []  # one-value and text axes never count
    assert grid_edges({"tuning": trace, "params": {"a": 3, "b": 0.5, "mode": "x"}}) == [("a", 3, "highest")]
    assert grid_edges({"tuning": [], "params": {"a": 1}}) == []
    run_dir, summary, report = run
    tuned = [r for r in summary["records"] if r["method"] == "laplacian+grid"]
    _, rows = read_csv(run_dir / "tables" / "grid_edges.csv")
    assert int(rows[LABELS["laplacian+grid"]]["tuned cases"]) == len(tuned)
    assert int(rows[LABELS["laplacian+grid"]]["at an edge"]) == sum(bool(grid_edges(r)) for r in tuned)
    with open(run_dir / "tables" / "grid_edges_detail.csv", newline="", encoding="utf-8") as fh:
        assert len(list(csv.reader(fh))) == 1 + sum(len(grid_edges(r)) for r in tuned)
    assert "## Oracle tuning at the edge of its grid" in report.read_text(encoding="utf-8")


def test_long_panel_titles_break_before_the_tag():
    assert wrap_title("hyper_md_no_hypernet.shared_cpu\nE_a 5.61") == "hyper_md_no_hypernet\n.shared_cpu\nE_a 5.61"
    assert wrap_title("bnf†") == "bnf†" and wrap_title("checkpoint-without-a-dot-or-underscore") == "checkpoint-without-a-dot-or-underscore"
    assert wrap_title("my_checkpoint_without_a_dot_in_it") == "my_checkpoint\n_without_a_dot_in_it"
    assert wrap_title("gcn_denoiser_head_retrained.wide_mid_long2_head4x\nE_a 5.65") == (
        "gcn_denoiser_head\n_retrained\n.wide_mid_long2\n_head4x\nE_a 5.65")
    assert wrap_title("hyper_md.wide_mid_long2_cascade") == "hyper_md\n.wide_mid_long2\n_cascade"
    # 22 characters do not fit a panel: the tag goes to its own line
    assert wrap_title("hyper_md.wide_mid_p125\nE_a 5.49") == "hyper_md\n.wide_mid_p125\nE_a 5.49"
    assert wrap_title("hyper_md.wide_mid_p125_cascade") == "hyper_md\n.wide_mid_p125\n_cascade"
    assert all(len(line) <= 20 for line in wrap_title("hyper_md_no_hypernet.wide_mid_cont8_p125").split("\n"))


def test_pictures_and_report(run):
    run_dir, summary, report = run
    pictures = run_dir / "pictures"
    for case in ["synthetic/box_0.3", "synthetic/ball_0.3", "published/box", "published/ball"]:
        assert (pictures / f"{case}_shaded.png").stat().st_size > 0 and (pictures / f"{case}_errors.png").stat().st_size > 0
    assert not (pictures / "synthetic" / "box_0.1_shaded.png").exists()  # not in picture_levels
    assert (pictures / "summary_E_a.png").exists()
    text = report.read_text(encoding="utf-8")
    assert "## Comparison on synthetic noise (Table 2)" in text and "## Denoising time (Table 4)" in text
    links = [line[line.index("](") + 2 : -1] for line in text.splitlines() if line.startswith("![")]
    assert links and all((report.parent / link).is_file() for link in links)
    assert json.loads((run_dir / "run.json").read_text(encoding="utf-8"))["results"] == len(summary["records"])


def test_second_run_reuses_everything_and_a_changed_grid_recomputes_only_its_method(folder, run, tmp_path):
    first = run[1]
    run_dir = tmp_path / "copy"  # a copy: the other tests keep the first run as it was
    shutil.copytree(run[0], run_dir)
    stamps = {p: p.stat().st_mtime_ns for p in (run_dir / "results").rglob("*.json")}
    tables = {p: p.read_text(encoding="utf-8") for p in (run_dir / "tables").glob("*.csv")}
    again = evaluate(eval_cfg(folder, run_dir))
    assert again["computed"] == 0 and again["reused"] == first["computed"]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert all(p.read_text(encoding="utf-8") == text for p, text in tables.items() if "table4" not in p.name)
    drawn = {p: p.stat().st_mtime_ns for p in (run_dir / "pictures").rglob("*_errors.png")}
    page = tmp_path / "page.md"
    changed = evaluate(eval_cfg(folder, run_dir, "grids={laplacian:{iterations:[1,2]}}", "pictures=false", f"report={page}"))
    assert changed["computed"] == 2 * len(LEVELS) + 2
    assert "![" not in page.read_text(encoding="utf-8") and not (tmp_path / "page_pictures").exists()
    assert {p: p.stat().st_mtime_ns for p in drawn} == drawn
    assert {r["method"] for r in changed["records"] if r["params"].get("iterations") == 2} <= {"laplacian+grid"}
    assert json.loads((run_dir / "run.json").read_text(encoding="utf-8"))["history"][-1]["computed"] == changed["computed"]
    evaluate(eval_cfg(folder, run_dir, "grids={laplacian:{iterations:[1,2]}}"))  # all reused: the stale pictures are redrawn
    assert all(p.stat().st_mtime_ns > drawn[p] for p in drawn)


def test_a_search_goes_on_from_the_stored_grid_results(folder, run, tmp_path):
    run_dir = tmp_path / "copy"
    shutil.copytree(run[0], run_dir)
    grid = {(r["testset"], r["mesh"], r["level"]): r for r in run[1]["records"] if r["method"] == "laplacian+grid"}
    searched = evaluate(eval_cfg(folder, run_dir, "tune=search", "methods=[noisy,laplacian]", "pictures=false"))
    assert searched["computed"] == len(grid)  # the searches only; noisy reused
    for record in (r for r in searched["records"] if r["method"] == "laplacian+search"):
        before = grid[(record["testset"], record["mesh"], record["level"])]
        head = record["tuning"][: len(before["tuning"])]
        assert [t["params"] for t in head] == [t["params"] for t in before["tuning"]] and all(t["reused"] for t in head)
        assert [t["E_a"] for t in head] == [t["E_a"] for t in before["tuning"]]
        assert record["E_a"] <= before["E_a"] + 1e-9 and record["label"] == f"laplacian{ORACLE_MARK}"
        tried = {t["params"]["iterations"] for t in record["tuning"]}
        assert {1, 3} <= tried and (9 in tried) == (before["params"]["iterations"] == 3)  # past the grid [1, 3] only from its top
        assert record["identity"]["method"]["search"]["bounds"]["iterations"] == [1, 300]
        assert record["params"]["iterations"] not in (1, 3) or record["E_a"] == before["E_a"]
    _, rows = read_csv(run_dir / "tables" / "grid_edges.csv")
    assert int(rows[f"laplacian{ORACLE_MARK}"]["tuned cases"]) == len(grid)
    assert "Searched (tune=search)" in (run_dir / "tables" / "table2.md").read_text(encoding="utf-8")
    assert "Searched (tune=search)" not in (run[0] / "tables" / "table2.md").read_text(encoding="utf-8")


def test_a_search_with_other_bounds_reuses_the_settings_an_earlier_search_ran(folder, run, tmp_path, monkeypatch):
    run_dir = tmp_path / "copy"
    shutil.copytree(run[0], run_dir)
    overrides = ("tune=search", "methods=[noisy,laplacian]", "pictures=false")
    first = {(r["testset"], r["mesh"], r["level"]): r for r in evaluate(eval_cfg(folder, run_dir, *overrides))["records"] if r["tuning"]}
    monkeypatch.setattr("hypermd.evaluation.methods.MAX_EXTRA", 40)  # another identity: every search runs again
    runs = []
    real = create_baseline("laplacian").__class__.__call__
    monkeypatch.setattr("hypermd.baselines.registry.Baseline.__call__", lambda self, v, f: runs.append(self.params) or real(self, v, f))
    again = evaluate(eval_cfg(folder, run_dir, *overrides))
    assert again["computed"] == len(first)
    for record in (r for r in again["records"] if r["tuning"]):
        before = first[(record["testset"], record["mesh"], record["level"])]
        assert [t["params"] for t in record["tuning"]] == [t["params"] for t in before["tuning"]]  # no new setting: the cap was not reached
        assert all(t["reused"] for t in record["tuning"]) and record["E_a"] == before["E_a"]
    assert len(runs) == len(first)  # only each chosen setting, run again for its mesh
    other = evaluate(eval_cfg(folder, run_dir, *overrides, "grids={laplacian:{iterations:[1,2]}}"))
    assert not any(t.get("reused") for r in other["records"] for t in r["tuning"])  # another grid: nothing of it is stored


def test_results_without_their_meshes_keep_their_pictures_or_are_left_out(folder, run, tmp_path, caplog):
    """A run folder whose records outlived their denoised meshes (a clone of committed records) reuses them:
    its pictures are kept, or drawn without those methods when forced, never a crash on the missing files."""
    run_dir = tmp_path / "copy"
    shutil.copytree(run[0], run_dir)
    gone = [run_dir / r["mesh_file"] for r in run[1]["records"] if r["method"] == "bnf"]
    assert gone and all(m.exists() for m in gone)
    for mesh in gone:
        mesh.unlink()
    later = time.time() + 100  # the other meshes newer than the pictures: a redraw is due
    for mesh in (run_dir / "meshes").rglob("*.*"):
        os.utime(mesh, (later, later))
    drawn = {p: p.stat().st_mtime_ns for p in (run_dir / "pictures").rglob("*_errors.png")}
    assert drawn
    with caplog.at_level(logging.WARNING, logger="hypermd.evaluate"):
        assert evaluate(eval_cfg(folder, run_dir))["computed"] == 0
    assert {p: p.stat().st_mtime_ns for p in drawn} == drawn
    kept = [m for m in caplog.messages if "pictures kept as they were" in m]
    assert len(kept) == len(drawn) and all("bnf" in m and "laplacian" not in m for m in kept)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="hypermd.evaluate"):
        assert evaluate(eval_cfg(folder, run_dir, "redraw_pictures=true"))["computed"] == 0
    assert all(p.stat().st_mtime_ns > drawn[p] for p in drawn)
    assert len([m for m in caplog.messages if "pictures drawn without bnf" in m]) == len(drawn)


def test_restoring_an_oracle_tuned_mesh_runs_its_chosen_setting_alone(folder, run, tmp_path, monkeypatch):
    run_dir = tmp_path / "copy"
    shutil.copytree(run[0], run_dir)
    tuned = [r for r in run[1]["records"] if r["method"] == "laplacian+grid" and (r["testset"] == "published" or r["level"] == LEVELS[1])]
    saved = {r["mesh_file"]: load_mesh(run_dir / r["mesh_file"])[0] for r in tuned}
    for name in saved:
        (run_dir / name).unlink()
    runs = []
    real = create_baseline("laplacian").__class__.__call__
    monkeypatch.setattr("hypermd.baselines.registry.Baseline.__call__", lambda self, v, f: runs.append(self.params) or real(self, v, f))
    summary = evaluate(eval_cfg(folder, run_dir, "restore_meshes=true", "picture_methods=[noisy,laplacian]"))
    assert summary["computed"] == 0 and summary["restored_meshes"] == len(tuned) == 4
    assert sorted(map(str, runs)) == sorted(str(r["params"]) for r in tuned)  # one run each, of the chosen setting (not the grid)
    for name, vertices in saved.items():
        np.testing.assert_allclose(load_mesh(run_dir / name)[0], vertices, atol=1e-6)


def test_restore_meshes_recomputes_lost_meshes_for_the_pictures_and_keeps_the_records(folder, run, tmp_path, caplog):
    """restore_meshes=true: the reused results of pictured cases get their denoised meshes back (the same mesh, so
    the same E_a as the record), the pictures are redrawn with every method, and the records stay as measured."""
    run_dir = tmp_path / "copy"
    shutil.copytree(run[0], run_dir)
    lost = [r for r in run[1]["records"] if r["method"] in ("bnf", "gcn")]
    saved = {r["mesh_file"]: load_mesh(run_dir / r["mesh_file"])[0] for r in lost}
    for name in saved:
        (run_dir / name).unlink()
    results = {p: p.read_bytes() for p in (run_dir / "results").rglob("*.json")}
    drawn = {p: p.stat().st_mtime_ns for p in (run_dir / "pictures").rglob("*_errors.png")}
    pictured = [r for r in lost if r["testset"] == "published" or r["level"] == LEVELS[1]]  # picture_levels=[0.3]
    # Pictures of some methods only: only theirs are restored.
    summary = evaluate(eval_cfg(folder, run_dir, "restore_meshes=true", "picture_methods=[noisy,bnf]"))
    assert summary["computed"] == 0 and summary["restored_meshes"] == 2 + 2
    assert {r["method"] for r in pictured if (run_dir / r["mesh_file"]).exists()} == {"bnf"}
    with pytest.raises(ValueError, match=r"picture_methods \['gnf'\] are not among methods"):
        evaluate(eval_cfg(folder, run_dir, "picture_methods=[bnf,gnf]"))
    with caplog.at_level(logging.INFO, logger="hypermd.evaluate"):
        summary = evaluate(eval_cfg(folder, run_dir, "restore_meshes=true", "redraw_pictures=true"))
    assert summary["computed"] == 0
    assert summary["restored_meshes"] == 2 * 2  # gcn's: 2 published + 2 synthetic at 0.3
    for r in lost:
        path = run_dir / r["mesh_file"]
        assert path.exists() == (r in pictured)
        if path.exists():
            restored = load_mesh(path)[0]
            np.testing.assert_allclose(restored, saved[r["mesh_file"]], atol=1e-6)
    assert {p: p.read_bytes() for p in (run_dir / "results").rglob("*.json")} == results
    assert all(p.stat().st_mtime_ns > drawn[p] for p in drawn)
    assert not [m for m in caplog.messages if "pictures kept" in m or "drawn without" in m or "E_a" in m]
    assert len([m for m in caplog.messages if "denoised mesh restored" in m]) == len(pictured) // 2
    history = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))["history"]
    assert [h.get("restored_meshes") for h in history[-2:]] == [4, 4]
    # A record that no longer matches what its method gives: the mesh is restored all the same, with a warning.
    record = next(r for r in pictured if r["method"] == "bnf" and r["testset"] == "published")
    (run_dir / record["mesh_file"]).unlink()
    result = next(p for p in results if json.loads(p.read_text(encoding="utf-8"))["mesh_file"] == record["mesh_file"])
    changed = json.loads(result.read_text(encoding="utf-8"))
    changed["E_a"] += 1.0
    result.write_text(json.dumps(changed), encoding="utf-8")
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="hypermd.evaluate"):
        assert evaluate(eval_cfg(folder, run_dir, "restore_meshes=true"))["restored_meshes"] == 1
    warned = [m for m in caplog.messages if "restored mesh has E_a" in m]
    assert len(warned) == 1 and f"published/{record['mesh']}" in warned[0] and "bnf" in warned[0]

def test_max_faces_mesh_filter_and_scans(folder, tmp_path):
    overrides = ["max_faces=1000", "scans=true", f"scans_dir={folder / 'noisy'}", "methods=[noisy,taubin]", "tune=none", "picture_levels=null"]
    summary = evaluate(eval_cfg(folder, tmp_path / "run", *overrides))
    assert summary["skipped_meshes"] == ["synthetic/ball", "published/ball", "scans/ball"]  # 1280 faces > 1000
    assert {r["mesh"] for r in summary["records"]} == {"box"}
    assert [(r["mesh"], r["method"]) for r in summary["scans"]] == [("box", "taubin")]  # no ground truth: no noisy row, no metrics
    assert "E_a" not in summary["scans"][0] and summary["scans"][0]["seconds"] > 0
    assert (tmp_path / "run" / "tables" / "scans.md").exists() and (tmp_path / "run" / "pictures" / "scans" / "box_shaded.png").exists()
    page = write_report(tmp_path / "run", tmp_path / "docs" / "results.md")
    assert "![scans_box_shaded.png](results_pictures/scans_box_shaded.png)" in page.read_text(encoding="utf-8")
    assert (tmp_path / "docs" / "results_pictures" / "scans_box_shaded.png").is_file()
    picture = tmp_path / "run" / "pictures" / "synthetic" / "box_0.1_shaded.png"
    assert picture.exists()  # picture_levels=null: every level
    stamp = picture.stat().st_mtime_ns
    assert evaluate(eval_cfg(folder, tmp_path / "run", *overrides))["computed"] == 0 and picture.stat().st_mtime_ns == stamp
    assert evaluate(eval_cfg(folder, tmp_path / "run", *overrides, "redraw_pictures=true"))["computed"] == 0
    assert picture.stat().st_mtime_ns > stamp
    only = testsets.testset_entries("synthetic", {"clean": str(folder / "clean")}, LEVELS, meshes=["b?x"])
    assert [e.name for e in only] == ["box"] and only[0].levels == LEVELS


def test_methods_fail_early_and_defaults_follow_the_zoo():
    with pytest.raises(ValueError, match="'nope'"):
        resolve_methods(["noisy", "nope"])
    with pytest.raises(ValueError, match="tune"):
        resolve_methods(["bnf"], tune="always")
    with pytest.raises(TypeError, match="no parameters"):
        resolve_methods(["bnf"], tune="grid", grids={"bnf": {"radius": [1.0]}})
    with pytest.raises(ValueError, match="not baselines among the methods"):
        resolve_methods(["noisy", "bnf"], tune="grid", tuned=["gnf"])
    with pytest.raises(ValueError, match="twice"):
        resolve_methods(["bnf", "bnf"])
    core = [b for b in list_baselines() if not b.startswith("meshlab_")]
    assert default_methods() == ["noisy", *core, *zoo.list()]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("evaluate", overrides=["run_dir=/tmp/unused"])
    assert cfg.methods is None and list(cfg.levels) == [0.1, 0.2, 0.3] and cfg.tune == "none" and set(cfg.testsets) == {"synthetic", "published"}


def test_simple_or_complex(tmp_path):
    meshes = tiny_meshes()
    assert sharp_crease_kind(*meshes["box"]) == "simple" and sharp_crease_kind(*meshes["ball"]) == "complex"
    (tmp_path / "sets" / "clean").mkdir(parents=True)
    path = tmp_path / "sets" / "clean" / "box.obj"
    save_mesh(path, *meshes["box"])
    (tmp_path / "MANIFEST.tsv").write_text("path\tkind\nsets/clean/box.obj\tcomplex\n", encoding="utf-8")
    assert testsets.manifest_kind(path) == "complex"  # two folders up
    assert testsets.mesh_kind("box", path, *meshes["box"]) == "complex"
    assert testsets.mesh_kind("box", path, *meshes["box"], kinds={"box": "simple"}) == "simple"  # the config mapping wins
    with pytest.raises(ValueError, match="kind"):
        testsets.mesh_kind("box", path, *meshes["box"], kinds={"box": "cad"})


def test_noise_depends_on_seed_mesh_and_level_only(folder):
    entry = testsets.testset_entries("synthetic", {"clean": str(folder / "clean")}, LEVELS, meshes=["box"])[0]
    first, second = testsets.load_cases(entry), testsets.load_cases(entry, seed=1)
    assert [c.name for c in first] == ["box_0.1", "box_0.3"] and [c.kind for c in first] == ["simple", "simple"]
    noisy, clean, _ = synthetic_truth(folder, "box", 0.1)
    np.testing.assert_array_equal(first[0].vertices, noisy)
    np.testing.assert_array_equal(first[0].clean, clean)
    assert not np.allclose(first[0].vertices, second[0].vertices)


def test_table_formats_and_level_average():
    table = Table("t", "T", ["method", "x"], [["a", 1.23456789], ["b", None]], notes=["note"])
    assert "| a | 1.23 |" in table.markdown() and "| b | \u2013 |" in table.markdown() and "note" in table.markdown()
    assert table.csv() == "method,x\na,1.23457\nb,\n"
    records = [{"level": 0.1, "E_a": 1.0}, {"level": 0.1, "E_a": 3.0}, {"level": 0.3, "E_a": 10.0}]
    assert level_average(records, "E_a", [0.1, 0.2, 0.3]) == pytest.approx(6.0)  # (2 + 10) / 2; 0.2 has no meshes


@pytest.mark.slow
def test_published_pair_from_shared_meshes(tmp_path):
    noisy_path = shared_mesh("test", "noisy", "twelve.obj")
    clean_path = shared_mesh("test", "clean", "twelve.obj")
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("evaluate", overrides=[f"meshes_root={noisy_path.parents[2]}", "~testsets.synthetic", "meshes=[twelve]",
                                             "methods=[noisy,bnf]", "pictures=false", "progress=false", f"run_dir={tmp_path}"])
    summary = evaluate(cfg)
    clean, f = load_mesh(clean_path)
    noisy, _ = load_mesh(noisy_path)
    by_method = {r["method"]: r for r in summary["records"]}
    assert by_method["noisy"]["kind"] == "simple"  # from MANIFEST.tsv
    assert by_method["noisy"]["E_a"] == pytest.approx(angular_error(noisy, f, clean))
    assert by_method["bnf"]["E_a"] < by_method["noisy"]["E_a"]


def test_high_noise_sets_add_impulsive_cases_and_a_noise_level_table(folder, tmp_path):
    from hypermd.data.sources import noisy_copy

    run_dir = tmp_path / "run"
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                "testsets=high_noise",
                f"testsets.high_gaussian.clean={folder / 'clean'}",
                f"testsets.high_impulsive.clean={folder / 'clean'}",
                "methods=[noisy,laplacian]",
                "pictures=false",
                "progress=false",
                f"run_dir={run_dir}",
            ],
        )
    assert set(cfg.testsets) == {"high_gaussian", "high_impulsive"}
    summary = evaluate(cfg)
    assert summary["computed"] == 2 * 2 * 3  # 2 methods x 2 meshes x (Gaussian 0.5, 0.7 + impulsive 0.5)
    header, rows = read_csv(run_dir / "tables" / "noise_levels.csv")
    assert header == ["method", "high_gaussian 0.5", "high_gaussian 0.7", "high_impulsive 0.5", "mean"]
    # the impulsive column scores the inputs the one seed rule makes, impulsive noise on half the vertices
    expected = []
    for name in ("ball", "box"):
        v, f = load_mesh(folder / "clean" / f"{name}.obj")
        clean, _ = normalize_scale(v)
        noisy = noisy_copy(clean, f, "impulsive", 0.5, noise_seed(0, name, "impulsive", 0.5))
        assert 0.4 < np.mean(np.any(noisy != clean, axis=1)) < 0.6
        expected.append(angular_error(noisy, f, clean))
    assert float(rows["noisy"]["high_impulsive 0.5"]) == pytest.approx(np.mean(expected), rel=1e-5)
    columns = [float(rows["laplacian"][c]) for c in header[1:4]]
    assert float(rows["laplacian"]["mean"]) == pytest.approx(np.mean(columns), rel=1e-5)
    assert float(rows["laplacian"]["high_gaussian 0.7"]) < float(rows["noisy"]["high_gaussian 0.7"])


def test_a_retuned_zoo_entry_does_not_reuse_its_old_results(tmp_path, monkeypatch):
    # same model file, another stored schedule: another identity, so evaluate computes it again
    from hypermd import zoo as zoo_module
    from hypermd.evaluation.methods import resolve_methods

    root = tmp_path / "zoo"
    root.mkdir()
    torch.manual_seed(0)
    save_model(root / "gcn_denoiser.t.pt", create_model("gcn_denoiser"), "gcn_denoiser", {}, MODEL_DEFAULTS)
    entry = zoo_module.ZooEntry(
        name="gcn_denoiser.t", arch="gcn_denoiser", kwargs={}, file="gcn_denoiser.t.pt",
        sha256=zoo_module.sha256_of(root / "gcn_denoiser.t.pt"), data="test", noise="test", command="test",
        denoise={"iterations": 2, "vertex_iterations": 5},
    )
    zoo_module.add_entry(entry, root)
    monkeypatch.setattr(zoo_module, "ZOO_DIR", root)
    (before,) = resolve_methods(["gcn_denoiser.t"], "none", [], {}, None)
    zoo_module.add_entry(zoo_module.ZooEntry(**{**entry.__dict__, "denoise": {**entry.denoise, "refine_iterations": 4}}), root)
    (after,) = resolve_methods(["gcn_denoiser.t"], "none", [], {}, None)
    assert before.identity["sha256"] == after.identity["sha256"]
    assert before.identity["schedule"] == {"iterations": 2, "vertex_iterations": 5}
    assert after.identity["schedule"]["refine_iterations"] == 4 and before.identity != after.identity


def test_a_report_shows_only_the_test_sets_of_its_own_invocation(folder, run, tmp_path):
    # The run folder holds published-pair results of an earlier invocation; one on the synthetic test set alone
    # must not show their table (its pairs.md) as its own.
    run_dir = tmp_path / "run"
    shutil.copytree(run[0], run_dir)
    assert (run_dir / "tables" / "pairs.md").exists()
    page = tmp_path / "synthetic.md"
    plain = ("tune=none", "tuned_methods=[]", "grids={}", "pictures=false", "methods=[noisy,bnf]")
    summary = evaluate(eval_cfg(folder, run_dir, *plain, "~testsets.published", f"report={page}"))
    assert summary["computed"] == 0 and "pairs" not in summary["tables"]
    text = page.read_text()
    assert "## Comparison on synthetic noise (Table 2)" in text and "## Published noisy/clean pairs" not in text
    assert not (run_dir / "tables" / "pairs.md").exists()


def test_two_invocations_on_one_run_dir_write_their_outputs_one_at_a_time(folder, run, tmp_path, monkeypatch):
    # A stalls after writing its tables; B runs meanwhile. Unlocked, B's tables and run.json land before A's
    # report, which then shows B's methods; locked, B waits until A has written its report.
    import threading

    import hypermd.evaluate as app

    run_dir = tmp_path / "run"
    shutil.copytree(run[0], run_dir)  # every result is there: both invocations only reuse
    plain_methods = ("tune=none", "tuned_methods=[]", "grids={}", "pictures=false")
    cfg_a = eval_cfg(folder, run_dir, "methods=[noisy,bnf]", *plain_methods, f"report={tmp_path / 'a.md'}")
    cfg_b = eval_cfg(folder, run_dir, f"methods=[noisy,{folder / 'gcn.pt'}]", *plain_methods, f"report={tmp_path / 'b.md'}")
    written, b_done = threading.Event(), threading.Event()
    plain = app.write_tables

    def stalling(*args, **kwargs):
        out = plain(*args, **kwargs)
        if threading.current_thread().name == "A":
            written.set()
            b_done.wait(3)  # B cannot finish while A holds the lock: give up waiting after 3 s
        return out

    monkeypatch.setattr(app, "write_tables", stalling)
    a = threading.Thread(target=evaluate, args=(cfg_a,), name="A")
    a.start()
    assert written.wait(60)
    b = threading.Thread(target=lambda: (evaluate(cfg_b), b_done.set()), name="B")
    b.start()
    a.join(60)
    b.join(60)
    assert b_done.is_set()
    report_a = (tmp_path / "a.md").read_text()
    assert "bnf" in report_a and "| gcn |" not in report_a
    history = json.loads((run_dir / "run.json").read_text())["history"]
    assert [h["command"] for h in history[-2:]] and len(history) == len(json.loads((run[0] / "run.json").read_text())["history"]) + 2
