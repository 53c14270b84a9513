"""benchmarks/learning_curve.py's placing and naming of continued and grown runs (no TensorBoard files needed)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "learning_curve.py"


@pytest.fixture(scope="module")
def lc():
    spec = importlib.util.spec_from_file_location("learning_curve_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _curve(label: str, steps: list[int], cpu: list[float]) -> dict:
    return {"label": label, "steps": steps, "angle": [8.0 - 0.1 * i for i in range(len(steps))], "cpu_minutes": cpu, "batch": 256}


def test_continuation_of_the_same_preset_is_offset_and_named_after_the_parent(lc, monkeypatch):
    parent = _curve("mid", [100, 200], [10.0, 20.0])
    monkeypatch.setattr(lc, "read_curve", lambda run: _curve("mid", [50, 100], [4.0, 8.0]))
    first = lc.continued(Path("a"), parent)
    assert first["steps"] == [250, 300] and first["cpu_minutes"] == [24.0, 28.0]
    assert first["generation"] == 1 and lc.plot_label(first) == "mid preset, continued"
    second = lc.continued(Path("b"), first)
    assert second["generation"] == 2 and lc.plot_label(second) == "mid preset, continued x2"
    assert second["steps"] == [350, 400]


def test_a_run_of_another_preset_is_a_line_of_its_own(lc, monkeypatch):
    mid = _curve("mid", [100], [10.0])
    monkeypatch.setattr(lc, "read_curve", lambda run: _curve("mid", [50], [5.0]))
    mid_cont = lc.continued(Path("a"), mid)
    monkeypatch.setattr(lc, "read_curve", lambda run: _curve("large", [30, 60], [6.0, 12.0]))
    large = lc.continued(Path("b"), mid_cont)
    assert large["label"] == "large" and large["grown_from"] == "mid"
    assert "parent" not in large and "generation" not in large  # drawn solid in a colour of its own
    assert large["steps"] == [180, 210] and large["cpu_minutes"] == [21.0, 27.0]
    large["note"] = "same schedule"
    assert lc.plot_label(large) == "large preset, grown from mid's last (same schedule)"
    monkeypatch.setattr(lc, "read_curve", lambda run: _curve("large", [10], [2.0]))
    again = lc.continued(Path("c"), large)  # a continuation of the grown line follows it
    assert again["parent"] == "large" and lc.plot_label(again) == "large preset, continued"
