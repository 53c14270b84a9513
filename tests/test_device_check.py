"""benchmarks/device_check.sh, issue #13's prepared GPU check, run here in its SMOKE mode (CPU, toy sizes).

A device call is 15 minutes in all, so the script must not be debugged there: this runs every one of its steps on
the CPU and checks each finished with a result in its log.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_device_check_smoke_runs_every_step(tmp_path: Path) -> None:
    env = {**os.environ, "SMOKE": "1", "OUT": str(tmp_path), "OMP_NUM_THREADS": "1", "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    done = subprocess.run(["bash", "benchmarks/device_check.sh"], cwd=REPO, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    steps = dict(line.split(" ", 1) for line in (tmp_path / "steps.txt").read_text().splitlines())
    assert list(steps) == ["env.txt", "bench_network_mid.txt", "bench_network_paper.txt", "bench_denoise.txt", "fit_paper.log"]
    assert all(value.startswith("rc=0 ") for value in steps.values()), steps
    network = (tmp_path / "bench_network_mid.txt").read_text()
    for row in ("hyper_md       inference b64", "hyper_md       inference b128", "gcn_denoiser   train stage 1 b64"):
        assert row in network
    assert "== top operators" in network
    assert "batch 256" in (tmp_path / "bench_denoise.txt").read_text()
    with tarfile.open(tmp_path / "fit_paper.tar.gz") as archive:
        names = archive.getnames()
    assert "./model.pt" in names and "./summary.json" in names
    assert any("tfevents" in name for name in names)
    assert not any(name.endswith(".ckpt") for name in names)  # the training checkpoints stay behind (16 MiB a file)


def test_device_check_refuses_an_unknown_step() -> None:
    done = subprocess.run(["bash", "benchmarks/device_check.sh", "bogus"], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip() == "usage: bash benchmarks/device_check.sh [pack|check|restore]"
