"""A cascade's model file on a zoo side's held-out training cases, at that side's stored schedule (runs/cascade_data/RULE.md).

Run: OMP_NUM_THREADS=1 python runs/cascade_data/measure.py SIDE MODEL [--iterations N] --out FILE

SIDE is the zoo entry whose held-out meshes (publish.validation_meshes of its config) and stored schedule are used
(e.g. hyper_md.wide_mid_p125_cascade); MODEL is a zoo name or a cascade run's model.pt (both networks). The record
is tune.measure_schedule's (the schedule row and its network alone, E_a per case), as `publish --retune NAME
--schedule-from SIDE` writes it, without adding MODEL to the zoo. ``--iterations`` overrides the network passes
(the default route runs its high side at 4). The test set is never read.
"""

import argparse
import json
import sys
import time

from hypermd import zoo
from hypermd.inference.schedule import Schedule
from hypermd.publish import validation_meshes
from hypermd.tune import measure_schedule

parser = argparse.ArgumentParser()
parser.add_argument("side")
parser.add_argument("model")
parser.add_argument("--iterations", type=int)
parser.add_argument("--out", required=True)
args = parser.parse_args()

entry = zoo.entries()[args.side]
schedule = Schedule.from_mapping(entry.denoise, iterations=args.iterations).asdict()
net = zoo.load(args.model)
if getattr(net, "cascade", None) is None or not schedule["cascade"]:
    sys.exit(f"{args.model}: no second network, or {args.side}'s schedule does not run one")
meshes = validation_meshes(entry.config)
start = time.process_time()
record = measure_schedule(net, meshes, schedule)
record.update(side=args.side, model=args.model, cpu_seconds=round(time.process_time() - start, 1))
with open(args.out, "w") as fh:
    json.dump(record, fh, indent=1)
for row in record["settings"]:
    print(row["schedule"]["iterations"], row["schedule"]["refine_iterations"], row["mean_E_a"])
