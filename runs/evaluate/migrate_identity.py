"""One-off: add the stored schedule to the identity of the zoo-model records in runs/evaluate/wide.

Records made before evaluate's model identity held the schedule (commit after a6ec52a). Every *.wide_cpu
schedule is unchanged since its records were computed (the retunes ran before this run dir was made), so
the current entry's schedule is the one each record was computed with.
Run: python runs/evaluate/migrate_identity.py runs/evaluate/wide
"""

import json
import sys
from pathlib import Path

from hypermd import zoo
from hypermd.evaluation.methods import _stored_schedule
from hypermd.evaluation.results import canonical

done = 0
for path in Path(sys.argv[1]).glob("results/**/*.json"):
    record = json.loads(path.read_text())
    method = record["identity"]["method"]
    if "model" not in method or "schedule" in method or method["model"] not in zoo.entries():
        continue
    method["schedule"] = _stored_schedule(zoo.load(method["model"]))
    record["identity"] = canonical(record["identity"])
    path.write_text(json.dumps(record, indent=1) + "\n")
    done += 1
print(f"{done} records migrated")
