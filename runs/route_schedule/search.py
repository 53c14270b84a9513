"""Route-aware schedules: each side of the default route searched on the noise the route sends it.

The default route (`hyper_md.route_rms_mid_cascade`) runs each side at a schedule chosen (or copied) on the held-out
training cases of the whole range, Gaussian 0.1 / 0.3 / 0.5 and impulsive 0.3 (hypermd.tune.TUNING_NOISE), while
a side only ever sees one part of it: the low side the inputs whose rms noise estimate is below 0.26 (on the 42
held-out cases of runs/noise_route/impulsive.py: Gaussian 0.1 and 0.2, impulsive 0.3, two of impulsive 0.4), the
high side the rest. Here each side's schedule is searched (hypermd.tune.schedule_search, one thread) on the six
held-out training meshes of data=mixed at the levels of its own part of the range; the test sets are not read.

    python runs/route_schedule/search.py low     (runs/route_schedule/low.json)
    python runs/route_schedule/search.py high    (runs/route_schedule/high.json)
    python runs/route_schedule/search.py table   (runs/route_schedule/table.txt; the rule in RULE.md)
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from hypermd import zoo
from hypermd.publish import validation_meshes
from hypermd.tune import choose_schedule, schedule_search

OUT = Path("runs/route_schedule")
ROUTE = "hyper_md.route_rms_mid_cascade"
SIDES = {
    "low": {
        "model": "hyper_md.paper_mid_cascade",
        "noise": (("gaussian", 0.1), ("gaussian", 0.2), ("impulsive", 0.3), ("impulsive", 0.4)),
        "iterations": (1, 2, 3),
        "grid": {
            "refine_iterations": (0, 4, 8, 16),
            "refine_sigma_r": (0.05, 0.1, 0.15),
            "refine_flat_angle": (5.0,),
            "refine_light_ratio": (0.0, 2.75),
            "network_light_ratio": (0.0, 2.0, 4.0),
        },
    },
    "high": {
        "model": "hyper_md.wide_mid_p125_cascade",
        "noise": (("gaussian", 0.3), ("gaussian", 0.5), ("gaussian", 0.7), ("impulsive", 0.4), ("impulsive", 0.5)),
        "iterations": (2, 3, 4),
        "grid": {
            "refine_iterations": (0, 8, 16, 24),
            "refine_sigma_r": (0.1, 0.15, 0.2),
            "refine_flat_angle": (5.0,),
            "refine_light_ratio": (0.0, 2.75),
            "network_light_ratio": (0.0, 4.0),
        },
    },
}


def search(side: str) -> None:
    torch.set_num_threads(1)
    spec = SIDES[side]
    entry = zoo.entries()[spec["model"]]
    meshes = validation_meshes(entry.config)
    start = time.process_time()
    result = schedule_search(spec["model"], meshes, iterations=spec["iterations"], grid=spec["grid"], noise=spec["noise"], progress=True)
    result["cpu_seconds"] = round(time.process_time() - start, 1)
    result["model"], result["sha256"], result["stored"] = spec["model"], entry.sha256, entry.denoise
    (OUT / f"{side}.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] and sys.argv[1] in SIDES:
        search(sys.argv[1])
    else:
        raise SystemExit(__doc__)
