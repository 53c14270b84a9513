"""One-off: store the zoo's two cascade entries as their first network's file plus a second-network file.

Until this change a cascade entry had its own file holding both networks, a copy of the first network's
zoo file plus the second network: 26.6 MB for hyper_md.wide_mid_cascade, over the repository's file limit,
so that entry left the zoo. Both cascades were trained from a zoo entry (hyper_md.wide_cpu_adaptive,
hyper_md.wide_mid), and each cascade file's first network has that entry's weights exactly (checked
here by weights digest), so each entry now names the first entry's file and a `<name>.second.pt` with
the second network alone (hypermd.export.save_second). Nothing is retrained or retuned:

* hyper_md.wide_cpu_cascade: its zoo file (both networks) is split and removed;
* hyper_md.wide_mid_cascade: its entry comes back as it was in git (commit 9acca7f, its retune and its
  test metrics included) from its run's model.pt (runs/cascade/hyper_md.wide_mid/model.pt, the same
  sha256 as the removed zoo file), default again (the best held-out mean E_a of the zoo);
* the evaluation records of these two models in runs/evaluate/wide were computed with the both-network
  file; their identity's sha256 becomes the first file's plus `second_sha256` (the same weights).

New cascades are published by `python -m hypermd.publish CASCADE_RUN_DIR --tag TAG`.
Run from the repository root: python runs/cascade/split_zoo_entries.py
"""

import dataclasses
import json
import subprocess
from pathlib import Path

from hypermd import zoo
from hypermd.atomic import sha256_of
from hypermd.cascade import weights_digest
from hypermd.evaluation.results import canonical
from hypermd.export import load_model, save_second

ROOT = zoo.ZOO_DIR
OLD_INDEX = json.loads(subprocess.run(["git", "show", "9acca7f:zoo/index.json"], capture_output=True, text=True, check=True).stdout)
JOBS = {  # name: (file with both networks, first entry)
    "hyper_md.wide_cpu_cascade": (ROOT / "hyper_md.wide_cpu_cascade.pt", "hyper_md.wide_cpu_adaptive"),
    "hyper_md.wide_mid_cascade": (Path("runs/cascade/hyper_md.wide_mid/model.pt"), "hyper_md.wide_mid"),
}
moved = {}
for name, (both, first_name) in JOBS.items():
    known = zoo.entries()
    entry = known.get(name) or zoo.ZooEntry(**next(row for row in OLD_INDEX if row["name"] == name))
    first = known[first_name]
    net, _ = load_model(both, trusted=sha256_of(both) == entry.sha256)
    if weights_digest(net) != weights_digest(zoo.load(first_name)):
        raise SystemExit(f"{name}: its first network is not {first_name}'s; left as it is")
    second_file = f"{name}.second.pt"
    save_second(ROOT / second_file, net.cascade, first.arch, first.kwargs, first.sha256, meta={"first": first_name, "split_from": entry.sha256})
    moved[name] = (entry.sha256, first.sha256, sha256_of(ROOT / second_file))
    zoo.add_entry(
        dataclasses.replace(entry, file=first.file, sha256=first.sha256, second_file=second_file, second_sha256=moved[name][2]),
        only_default=entry.default,
    )
    if both.parent == ROOT:
        both.unlink()
    print(f"{name}: {first.file} + {second_file} ({(ROOT / second_file).stat().st_size / 1e6:.1f} MB), default {entry.default}")
done = 0
for path in Path("runs/evaluate/wide").glob("results/**/*.json"):
    record = json.loads(path.read_text())
    method = record["identity"]["method"]
    old = moved.get(method.get("model"))
    if old is None or method.get("sha256") != old[0]:
        continue
    method["sha256"], method["second_sha256"] = old[1], old[2]
    record["identity"] = canonical(record["identity"])
    path.write_text(json.dumps(record, indent=1) + "\n")
    done += 1
print(f"{done} evaluation records migrated")
