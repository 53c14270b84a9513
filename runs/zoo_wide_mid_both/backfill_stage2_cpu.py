"""One-off: the both N_D's full head lost stage 2's CPU record (its first session was killed after stage 2's
final.ckpt and before summary.json, so the resumed run recorded stage 2 as skipped, without a time; hypermd.fit now
reads it from the checkpoint, `_checkpoint_record`). Written here, once, from that checkpoint, into the run's
summary.json and the two zoo entries trained on it (hyper_md.wide_mid_both, hyper_md.wide_mid_both_cascade).
Run from the repository root: python runs/zoo_wide_mid_both/backfill_stage2_cpu.py
"""
import json
from dataclasses import replace
from pathlib import Path

from hypermd import zoo
from hypermd.fit import _checkpoint_record
from hypermd.publish import _cpu_total

RUN = Path("runs/zoo_wide_mid_both/hyper_md")
record = _checkpoint_record(RUN / "stage2" / "final.ckpt")
summary = json.loads((RUN / "summary.json").read_text())
if "cpu_minutes" not in summary["stages"]["stage2"]:
    summary["stages"]["stage2"] = record
    (RUN / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
for name in ("hyper_md.wide_mid_both", "hyper_md.wide_mid_both_cascade"):
    def change(entry):
        training = dict(entry.metrics["training"])
        if training.get("stage2", {}).get("cpu_minutes") is None:
            training["stage2"] = record
        total = _cpu_total({k: v for k, v in training.items() if k.startswith("stage")})
        if "cascade" in training and total is not None:  # as publish_cascade counts it: the second network and its first pass
            total += training["cascade"]["cpu_minutes"] + training["cascade"]["first_pass_cpu_minutes"]
        training["cpu_minutes_total"] = None if total is None else round(total, 2)
        return replace(entry, metrics={**entry.metrics, "training": training})

    entry = zoo.update_entry(name, change)
    print(name, entry.metrics["training"]["cpu_minutes_total"])
