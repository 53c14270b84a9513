"""Record the training loss of zoo entries whose runs predate fit's per-stage ``loss`` record (2026-12-24).

    python runs/loss_ab/backfill_loss.py NAME...

For each stage record of each named entry's ``metrics.training`` without a ``loss``: a stage 1 taken from a checkpoint
(``reused`` store entry or ``from``) gets the loss saved in that checkpoint's hyperparameters; a stage the run trained
gets the loss of the run's own config (``config.stages.stageK``), which is what fit built its module with; the first
network's stages of a cascade entry (its config is the cascade fit's) get the first entry's records' losses. A stage 1
whose checkpoint is not on this machine is left without one and reported. Rewrites zoo/index.json in place.
"""

import json
import sys
from pathlib import Path

from hypermd.atomic import load_torch
from hypermd.lit.base import checkpoint_loss, loss_record, stage_loss

index = Path("zoo/index.json")
entries = json.loads(index.read_text())
names = set(sys.argv[1:])
by_name = {entry["name"]: entry for entry in entries}
for entry in sorted((e for e in entries if e["name"] in names), key=lambda e: "cascade" in e["metrics"].get("training", {})):
    training = entry["metrics"].get("training", {})
    stages = (entry.get("config") or {}).get("stages", {})
    first = by_name.get((training.get("cascade") or {}).get("first", ""))
    for stage, record in training.items():
        if not isinstance(record, dict) or "loss" in record:
            continue
        if first is not None and stage != "cascade":  # the first network's stage, recorded by the first's own entry
            loss = first["metrics"]["training"].get(stage, {}).get("loss")
            if loss is not None:
                record["loss"] = loss
                print(f"{entry['name']}: {stage} loss {loss} (from {first['name']})")
            continue
        path = record.get("reused") or record.get("from")
        if stage == "stage1" and path:
            if not Path(path).exists():
                print(f"{entry['name']}: {stage} checkpoint {path} is not here; left without a loss")
                continue
            record["loss"] = checkpoint_loss(load_torch(Path(path), allow_unsealed=True))
        elif stage in stages:
            record["loss"] = loss_record(*stage_loss(stages[stage]))
        else:
            continue
        print(f"{entry['name']}: {stage} loss {record['loss']}")
index.write_text(json.dumps(entries, indent=2) + "\n")
