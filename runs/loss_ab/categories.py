"""Per-epoch validation E_a, overall and per Table 1 category, of the stage-1 runs named on the command line.

    python runs/loss_ab/categories.py runs/curve/mid_cont8_mse runs/curve/mid_cont8_distance
"""

import sys
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def scalars(run: Path) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for path in sorted((run / "tensorboard" / "stage1").rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            if tag.startswith("val/angle"):
                out.setdefault(tag, []).extend(e.value for e in acc.Scalars(tag))
    return out


runs = [Path(p) for p in sys.argv[1:]]
data = {run.name: scalars(run) for run in runs}
tags = sorted({t for d in data.values() for t in d}, key=lambda t: (t != "val/angle", t))
print("| tag | " + " | ".join(f"{name} (last / best)" for name in data) + " |")
print("|---|" + "---|" * len(data))
for tag in tags:
    cells = []
    for d in data.values():
        v = d.get(tag, [])
        cells.append(f"{v[-1]:.3f} / {min(v):.3f}" if v else "-")
    print(f"| {tag} | " + " | ".join(cells) + " |")
print("epochs:", {name: len(d.get("val/angle", [])) for name, d in data.items()})
