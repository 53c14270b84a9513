"""One-off: the `*.wide_mid*` entries' stage-1 CPU time, 71.0 CPU-minutes, not the 56.8 fit read from the store.

For an entry whose stage 1 continued that one (`*.wide_mid_long*`: its record's `start_cpu_minutes`,
read from the same store entry), the start's CPU time gets the first session's minutes instead.

The mid learning-curve run trained over three sessions. Its first session predates the CPU record in
checkpoints (14.2 CPU-minutes to step 2800, placed by runs/curve/mid/cpu_time.json's
``cpu_seconds_at_resume``), so the stage-1 store entry carries only the resumed sessions' 56.8.
Run from the repository root: ``python runs/zoo_wide_mid/backfill_stage1_cpu.py``.
"""

import dataclasses
import json
from pathlib import Path

from hypermd import zoo

first_session = json.loads(Path("runs/curve/mid/cpu_time.json").read_text())["cpu_seconds_at_resume"] / 60.0


def fix(entry: zoo.ZooEntry) -> zoo.ZooEntry:
    training = dict(entry.metrics["training"])
    stage1 = dict(training["stage1"])
    if "first_session_cpu_minutes" in stage1:
        return entry  # already done
    stage1["first_session_cpu_minutes"] = round(first_session, 2)
    stage1["start_cpu_minutes" if "start_cpu_minutes" in stage1 else "cpu_minutes"] += first_session
    training["stage1"] = stage1
    if training.get("cpu_minutes_total") is not None:
        training["cpu_minutes_total"] += first_session
    return dataclasses.replace(entry, metrics={**entry.metrics, "training": training})


for name in zoo.list("*.wide_mid*"):
    entry = zoo.update_entry(name, fix)
    print(name, round(entry.metrics["training"]["cpu_minutes_total"], 2), "CPU-min")
