import json
import time
from pathlib import Path

import pytest
import torch
import trimesh

from hypermd import zoo
from hypermd.denoise import denoise
from hypermd.export import ModelFileError, load_model, save_model
from hypermd.geometry import add_gaussian_noise, load_mesh, save_mesh
from hypermd.inference import default_batch_size, pick_device
from hypermd.metrics import mesh_errors
from hypermd.models import create_model
from hypermd.publish import main as publish_main
from hypermd.publish import remeasure
from hypermd.tune import choose_iterations


@pytest.fixture
def tiny_zoo(tmp_path):
    torch.manual_seed(0)
    net = create_model("hyper_md")
    path = save_model(tmp_path / "hyper_md.test.pt", net, "hyper_md", {}, {"iterations": 4, "vertex_iterations": 10})
    zoo.add_entry(
        zoo.ZooEntry(
            name="hyper_md.test", arch="hyper_md", kwargs={}, file=path.name, sha256=zoo.sha256_of(path),
            data="none", noise="none", command="python -m hypermd.fit", default=True,
        ),
        tmp_path,
    )
    return tmp_path, net


def test_list_and_load_verified(tiny_zoo):
    root, net = tiny_zoo
    assert zoo.list(zoo_dir=root) == ["hyper_md.test"]
    assert zoo.default_name(root) == "hyper_md.test"
    loaded = zoo.load("hyper_md.test", zoo_dir=root)
    assert loaded.denoise_defaults["iterations"] == 4 and not loaded.training
    for key, value in net.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value)


def test_tampered_and_truncated_files_are_refused(tiny_zoo):
    root, _ = tiny_zoo
    path = root / "hyper_md.test.pt"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(zoo.ZooError, match="corrupted or tampered"):
        zoo.load("hyper_md.test", zoo_dir=root)
    path.write_bytes(bytes(data[: len(data) // 3]))
    with pytest.raises(zoo.ZooError, match="corrupted or tampered"):
        zoo.load("hyper_md.test", zoo_dir=root)
    with pytest.raises(ModelFileError, match="not a readable"):
        load_model(path)  # by path (no index): the truncated archive itself is refused
    path.unlink()
    with pytest.raises(zoo.ZooError, match="missing"):
        zoo.load("hyper_md.test", zoo_dir=root)


def test_unknown_name_and_architecture_mismatch(tiny_zoo, tmp_path):
    root, _ = tiny_zoo
    with pytest.raises(zoo.ZooError, match="unknown zoo model 'nope'.*hyper_md.test"):
        zoo.load("nope", zoo_dir=root)
    rows = json.loads((root / "index.json").read_text())
    rows[0]["arch"] = "gcn_denoiser"
    (root / "index.json").write_text(json.dumps(rows))
    with pytest.raises(zoo.ZooError, match="architecture 'hyper_md'.*index says 'gcn_denoiser'"):
        zoo.load("hyper_md.test", zoo_dir=root)
    # weights of another width do not fit
    wide = create_model("hyper_md", fusion_width=96)
    save_model(tmp_path / "wide.pt", wide, "hyper_md", {}, {})
    with pytest.raises(zoo.ZooError, match="do not match architecture"):
        zoo.load(tmp_path / "wide.pt")


def test_model_file_never_runs_code(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    torch.save({"format": "hypermd-model/1", "model": Evil()}, tmp_path / "evil.pt")
    with pytest.raises(ModelFileError, match="not a readable"):
        load_model(tmp_path / "evil.pt")


def test_choose_iterations_takes_the_first_within_tolerance():
    assert choose_iterations([30.0, 10.0, 5.0, 4.02, 4.0, 4.1]) == 3
    assert choose_iterations([30.0, 10.0, 12.0]) == 1


def test_committed_zoo_index_is_complete():
    for name, entry in zoo.entries().items():
        assert name == f"{entry.arch}.{entry.tag}"
        assert (zoo.ZOO_DIR / entry.file).exists()
        assert zoo.sha256_of(zoo.ZOO_DIR / entry.file) == entry.sha256
        if entry.second_file:  # a cascade: its second network's file, bound to the first network's
            assert zoo.sha256_of(zoo.ZOO_DIR / entry.second_file) == entry.second_sha256
            assert entry.denoise["cascade"] is True and zoo.load(name).cascade is not None
        assert entry.command.startswith("python -m hypermd.fit")
        if entry.route:  # a route shares its high side's files; both sides are entries that do not route
            high = zoo.check_route(entry.route, zoo.entries(), name).high
            assert (entry.file, entry.sha256) == (zoo.entries()[high].file, zoo.entries()[high].sha256)
        assert entry.denoise["iterations"] >= 1
        assert "mean_E_a" in entry.metrics
    # every file in the zoo folder is read by some entry (no orphan after a removal or a split)
    read = {f for e in zoo.entries().values() for f in zoo.files_of(e)}
    assert {p.name for p in zoo.ZOO_DIR.glob("*.pt")} == read


def test_remeasure_replaces_only_the_test_metrics(tiny_zoo, tmp_path, capsys):
    root, net = tiny_zoo
    box = trimesh.creation.box(extents=(1.0, 0.8, 0.6))
    v, f = trimesh.remesh.subdivide(*trimesh.remesh.subdivide(box.vertices, box.faces))
    test = tmp_path / "test"
    for part in ("clean", "noisy"):
        (test / part).mkdir(parents=True)
    save_mesh(test / "clean" / "box.obj", v, f)
    save_mesh(test / "noisy" / "box.obj", add_gaussian_noise(v, f, 0.3, seed=1), f)
    before = zoo.entries(root)["hyper_md.test"]
    entry = remeasure("hyper_md.test", test, root)
    noisy, faces = load_mesh(test / "noisy" / "box.obj")
    expected = mesh_errors(denoise((noisy, faces), zoo.load("hyper_md.test", root))[0], faces, load_mesh(test / "clean" / "box.obj")[0])
    assert entry.metrics["per_mesh"]["box"]["E_a"] == pytest.approx(expected.E_a, abs=1e-4)
    assert entry.metrics["mean_E_a"] == entry.metrics["per_mesh"]["box"]["E_a"] and entry.metrics["measured"]["device"] == str(pick_device())
    assert entry.metrics["measured"]["batch_size"] == default_batch_size(pick_device())
    stored = zoo.entries(root)["hyper_md.test"]
    assert stored.metrics == entry.metrics
    assert {k: v for k, v in stored.__dict__.items() if k != "metrics"} == {k: v for k, v in before.__dict__.items() if k != "metrics"}
    with pytest.raises(zoo.ZooError, match="unknown zoo model 'nope'"):
        remeasure("nope", test, root)
    for argv, message in [(["--remeasure", "nope", "--test", str(test)], "nope: not in the zoo"), ([], "give RUN_DIR and --tag")]:
        with pytest.raises(SystemExit) as info:
            publish_main(argv)
        assert info.value.code == 2 and message in capsys.readouterr().err


def test_cpu_total_of_the_stages():
    from hypermd.publish import _cpu_total

    assert _cpu_total({"stage1": {"cpu_minutes": 30.5}, "stage2": {"cpu_minutes": 2.0, "seconds": 9.0}}) == pytest.approx(32.5)
    assert _cpu_total({"stage1": {"reused": "x.ckpt"}, "stage2": {"cpu_minutes": 2.0}}) is None  # unknown stays unknown


def test_wide_zoo_entries_record_schedule_cpu_time_data_and_command():
    wide = {n: e for n, e in zoo.entries().items() if n.endswith(".wide_cpu")}
    assert wide
    for name, entry in wide.items():
        training = entry.metrics["training"]
        stages = [k for k in training if k.startswith("stage")]
        assert training["cpu_minutes_total"] == pytest.approx(sum(training[k]["cpu_minutes"] for k in stages)), name
        assert training["cpu_minutes_total"] > 30, name  # stage 1 alone is the ~38 CPU-minute learning-curve run
        assert entry.denoise["refine_iterations"] >= 0 and entry.denoise["iterations"] >= 1, name
        assert entry.data == "MixedSource" and "0.7" in entry.noise and "experiment=zoo_wide_cpu" in entry.command, name


def test_readme_zoo_table_is_the_generated_one(tmp_path, capsys):
    from hypermd.publish import TABLE_BEGIN, TABLE_END, zoo_table
    from hypermd.publish import main as publish_main

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    block = readme.split(TABLE_BEGIN, 1)[1].split(TABLE_END, 1)[0].strip()
    assert block == zoo_table(), "README's zoo table is stale: run python -m hypermd.publish --table README.md"
    assert zoo_table().count("\n") == len(zoo.entries()) + 1  # header, rule, one row per entry
    # --table FILE rewrites only the block; a file without the markers is refused
    page = tmp_path / "page.md"
    page.write_text(f"intro\n{TABLE_BEGIN}\nold\n{TABLE_END}\noutro\n")
    assert publish_main(["--table", str(page)]) == 0
    assert page.read_text() == f"intro\n{TABLE_BEGIN}\n{zoo_table()}\n{TABLE_END}\noutro\n"
    (tmp_path / "bare.md").write_text("no table here\n")
    with pytest.raises(SystemExit) as info:
        publish_main(["--table", str(tmp_path / "bare.md")])
    assert info.value.code == 2 and "no zoo table markers" in capsys.readouterr().err


def _add_many(root: str, prefix: str, count: int) -> None:
    for i in range(count):
        zoo.add_entry(
            zoo.ZooEntry(name=f"{prefix}.t{i}", arch="gcn_denoiser", kwargs={}, file="x.pt", sha256="0", data="", noise="", command=""),
            root,
        )


def test_two_writers_at_once_lose_no_entry(tmp_path, monkeypatch):
    # the zoo scripts publish and retune models in parallel processes. Writer A reads the index and
    # stalls; writer B writes meanwhile. Unlocked, A's stale write drops B's entry; locked, B waits
    # for A (flock excludes separate open files even inside one process, so threads show it).
    import threading

    read, stalled = zoo.entries, threading.Event()

    def slow_read(root):
        current = read(root)
        if threading.current_thread().name == "A":
            stalled.set()
            time.sleep(1.0)
        return current

    monkeypatch.setattr(zoo, "entries", slow_read)
    a = threading.Thread(target=_add_many, args=(str(tmp_path), "a", 1), name="A")
    a.start()
    assert stalled.wait(10)
    _add_many(str(tmp_path), "b", 1)
    a.join(10)
    assert set(read(tmp_path)) == {"a.t0", "b.t0"}
    assert not list(tmp_path.glob(".index.json.*.tmp"))


def test_update_entry_changes_the_index_as_it_is_now(tiny_zoo):
    root, _ = tiny_zoo
    _add_many(str(root), "other", 1)  # written after the retune-like update began, kept by it
    updated = zoo.update_entry("hyper_md.test", lambda e: zoo.ZooEntry(**{**e.__dict__, "notes": "changed"}), root)
    assert updated.notes == "changed" and set(zoo.entries(root)) == {"hyper_md.test", "other.t0"}
    with pytest.raises(zoo.ZooError, match="no longer in"):
        zoo.update_entry("gone.t", lambda e: e, root)
    zoo.add_entry(zoo.ZooEntry(**{**zoo.entries(root)["other.t0"].__dict__, "default": True}), root, only_default=True)
    assert zoo.default_name(root) == "other.t0" and not zoo.entries(root)["hyper_md.test"].default


def test_publish_set_default_moves_the_default(tiny_zoo, monkeypatch):
    root, _ = tiny_zoo
    _add_many(str(root), "other", 1)
    monkeypatch.setattr(zoo, "ZOO_DIR", root)
    assert publish_main(["--set-default", "other.t0"]) == 0
    assert zoo.default_name(root) == "other.t0" and not zoo.entries(root)["hyper_md.test"].default
    with pytest.raises(SystemExit):
        publish_main(["--set-default", "missing.t"])
    assert zoo.default_name(root) == "other.t0"


def test_zoo_table_schedule_names_the_flat_angle_the_cascade_the_views_the_gate_and_the_patch():
    from hypermd.publish import _schedule_text

    assert _schedule_text({"iterations": 4}) == "4 + 0"
    assert _schedule_text({"iterations": 2, "refine_iterations": 8, "refine_sigma_r": 0.1}) == "2 + 8 (σ_r 0.1)"
    stored = {"iterations": 2, "refine_iterations": 16, "refine_sigma_r": 0.1, "refine_flat_angle": 5.0, "cascade": True}
    assert _schedule_text(stored) == "2 + 16 (σ_r 0.1, flat 5°), cascade"
    gated = {**stored, "refine_light_ratio": 2.75}
    assert _schedule_text(gated) == "2 + 16 (σ_r 0.1, flat 5°, 2 below noise ratio 2.75), cascade"
    assert _schedule_text({**gated, "refine_light_iterations": 4, "refine_iterations": 3}) == "2 + 3 (σ_r 0.1, flat 5°, 3 below noise ratio 2.75), cascade"
    stops = {**gated, "network_light_ratio": 1.5}
    assert _schedule_text(stops) == "2 + 16 (σ_r 0.1, flat 5°, 2 below noise ratio 2.75), network 1 below noise ratio 1.5, cascade"
    assert _schedule_text({**stops, "iterations": 1}) == "1 + 16 (σ_r 0.1, flat 5°, 2 below noise ratio 2.75), cascade"
    assert _schedule_text({**stored, "views": 2}) == "2 + 16 (σ_r 0.1, flat 5°), cascade, 2 views"
    assert _schedule_text({**stored, "refine_trend_sigma": 0.3}) == "2 + 16 (σ_r 0.1, flat 5°, trend 0.3), cascade"
    assert _schedule_text({"iterations": 2, "refine_trend_sigma": 0.3}) == "2 + 0"  # no refinement to shape
    assert _schedule_text({"iterations": 4, "views": 1}) == "4 + 0"
    facet_gate = {**stored, "network_facet_angle": 8.0}
    assert _schedule_text(facet_gate) == "2 + 16 (σ_r 0.1, flat 5°), later passes on facets past 8°, cascade"
    assert _schedule_text({**facet_gate, "iterations": 1}) == "1 + 16 (σ_r 0.1, flat 5°), cascade"  # no later pass to gate
    assert _schedule_text({"iterations": 2, "nodes": 64, "ring": 3}) == "2 + 0, 64-facet patches of the 3-ring"
    assert _schedule_text({"iterations": 2, "nodes": 32, "ring": 2}) == "2 + 0"  # the default patch says nothing


def test_zoo_table_noise_names_more_than_one_copy_per_level():
    from hypermd.publish import _noise_text

    one = "Gaussian [0.1, 0.3, 0.7] x mean edge length, impulsive [0.1, 0.6] of vertices, 1 cop(y/ies) per level, along normal"
    assert _noise_text(one) == "Gaussian 0.1-0.7, impulsive 10-60 %"
    assert _noise_text(one.replace("1 cop(y/ies)", "2 cop(y/ies)")) == "Gaussian 0.1-0.7, impulsive 10-60 %, 2 copies per level"
    assert _noise_text("paired noisy meshes") == "paired noisy meshes"


def test_zoo_noise_of_a_fresh_noise_stage_1_says_so():
    from hypermd.publish import _noise_description, _noise_text

    noise = {"gaussian_levels": [0.1, 0.7], "impulsive_fractions": [0.1, 0.6], "copies": 3, "direction": "normal"}
    off = _noise_description(noise, {"patches_per_mesh": None, "first_copy": None, "workers": 1})
    assert off == _noise_description(noise, None) and "new noisy copy" not in off
    on = _noise_description(noise, {"patches_per_mesh": 1024, "first_copy": None, "workers": 1})
    assert on.startswith(off) and on.endswith("; stage 1 on a new noisy copy every epoch (1024 patches per noisy mesh, data.fresh)")
    assert _noise_text(on) == "Gaussian 0.1-0.7, impulsive 10-60 %, 3 copies per level, then new noise every epoch"
    assert _noise_text(off) == "Gaussian 0.1-0.7, impulsive 10-60 %, 3 copies per level"


def test_a_head_on_a_fresh_noise_stage_1_file_says_so(tmp_path):
    # a head trained by stage=[2,3] init_from=STAGE1 has data.fresh off in its own config; its stage 1 record, taken
    # from the checkpoint Lightning saved with the fresh data module's state, tells that stage 1 saw new noise
    import torch

    from hypermd.fit import _stage1_from
    from hypermd.publish import stage1_fresh

    fresh_record = {"first_copy": 18, "patches_per_mesh": 1024, "epochs": {"0": {"copy": 18, "patches": 10}}}
    on, off = tmp_path / "fresh.ckpt", tmp_path / "cached.ckpt"
    torch.save({"hypermd_stage": 1, "hypermd_cpu_seconds": 60.0, "FreshNoiseData": {"record": fresh_record}}, on)
    torch.save({"hypermd_stage": 1, "hypermd_cpu_seconds": 60.0}, off)
    assert _stage1_from(on)["fresh"] == fresh_record and "fresh" not in _stage1_from(off)
    disabled = {"patches_per_mesh": None, "first_copy": None, "workers": 1}
    assert stage1_fresh(disabled, {"stage1": _stage1_from(on)}) == fresh_record
    assert stage1_fresh(disabled, {"stage1": _stage1_from(off)}) == disabled
    enabled = {**disabled, "patches_per_mesh": 512}
    assert stage1_fresh(enabled, {"stage1": _stage1_from(on)}) == enabled  # a run's own data.fresh comes first
    assert stage1_fresh(None, {}) is None
