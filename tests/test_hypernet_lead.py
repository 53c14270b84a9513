"""benchmarks/hypernet_lead.py: the paired per-case statistics and the reading of evaluate records."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from conftest import load_benchmark

from hypermd import zoo


@pytest.fixture(scope="module")
def lead():
    return load_benchmark("hypernet_lead")


def test_paired_counts_and_standard_error(lead):
    a = {("m", "gaussian", 0.1): 1.0, ("m", "gaussian", 0.3): 2.0, ("n", "impulsive", 0.3): 3.5}
    b = {("m", "gaussian", 0.1): 1.5, ("m", "gaussian", 0.3): 2.1, ("n", "impulsive", 0.3): 3.0}
    won, n, se, relative = lead.paired(a, b)
    d = [-0.5, -0.1, 0.5]
    mean = sum(d) / 3
    expected = math.sqrt(sum((x - mean) ** 2 for x in d) / 2) / math.sqrt(3)
    assert (won, n) == (2, 3)
    assert se == pytest.approx(expected)
    assert relative == pytest.approx((1.5 / 1.0 * 2.1 / 2.0 * 3.0 / 3.5) ** (1 / 3) - 1)
    # different case lists are not paired
    assert lead.paired(a, {**b, ("o", "gaussian", 0.5): 1.0}) is None
    assert lead.paired({}, {}) is None


def _entry(sha: str, denoise: dict) -> zoo.ZooEntry:
    return zoo.ZooEntry(name="hyper_md.x", arch="hyper_md", kwargs={}, file="hyper_md.x.pt", sha256=sha, data="d",
                        noise="n", command="c", denoise=denoise)


def _record(folder: Path, case: str, kind: str, e_a: float, sha: str, schedule: dict) -> None:
    (folder / case).mkdir(parents=True)
    record = {"kind": kind, "E_a": e_a, "identity": {"method": {"model": "hyper_md.x", "sha256": sha, "schedule": schedule}}}
    (folder / case / "hyper_md.x.json").write_text(json.dumps(record))


def test_synthetic_means_only_for_the_entry_as_it_is(lead, tmp_path):
    schedule = {"iterations": 2, "refine_iterations": 16}
    folder = tmp_path / "results" / "synthetic"
    _record(folder, "block_0.1", "simple", 2.0, "aa", schedule)
    _record(folder, "block_0.2", "simple", 3.0, "aa", schedule)
    _record(folder, "bunny_0.1", "complex", 6.0, "aa", schedule)
    assert lead.synthetic(_entry("aa", schedule), tmp_path) == {"simple": 2.5, "complex": 6.0}
    # another file, or another schedule than the entry has now: not this entry's table
    assert lead.synthetic(_entry("bb", schedule), tmp_path) is None
    assert lead.synthetic(_entry("aa", {**schedule, "refine_iterations": 8}), tmp_path) is None
    # a case without this model's record: no table
    (folder / "lucy_0.1").mkdir()
    assert lead.synthetic(_entry("aa", schedule), tmp_path) is None
    assert lead.synthetic(_entry("aa", schedule), tmp_path / "missing") is None


def test_out_needs_its_markers(lead, tmp_path, capsys):
    page = tmp_path / "page.md"
    page.write_text("# title\n\nno markers\n")
    assert lead.main(["--evaluate", str(tmp_path), "--out", str(page)]) == 2
    assert "markers" in capsys.readouterr().err
    page.write_text("# title\n<!-- hypernet_lead table -->\nold\n<!-- end hypernet_lead table -->\ntail\n")
    assert lead.main(["--evaluate", str(tmp_path), "--out", str(page)]) == 0
    text = page.read_text()
    assert text.startswith("# title\n<!-- hypernet_lead table -->\n| stage 1 |") and text.endswith("<!-- end hypernet_lead table -->\ntail\n")
    assert "old" not in text
