"""Add a cascade run's model (both networks) to the zoo as ``NEW_NAME``, next to its first network's entry ``FIRST``.

The cascade run (README.md here) wrote ``model.pt`` with both networks; ``publish RUN_DIR`` reads a
fit run's Hydra folder, which a ``stage=cascade`` run on a zoo name does not have, so the entry is
the first network's entry with the file, the schedule (cascade on) and the training record changed.
Run from the repository root::

    python runs/cascade/add_zoo_entry.py runs/cascade/hyper_md.wide_cpu/model.pt hyper_md.wide_cpu_adaptive hyper_md.wide_cpu_cascade \
        "experiment=zoo_wide_cpu stage=cascade init_from=hyper_md.wide_cpu_adaptive data.build_workers=1 stages.cascade.epochs=5 threads=1 run_dir=runs/cascade/hyper_md.wide_cpu" 5.8
    python runs/cascade/add_zoo_entry.py runs/cascade/hyper_md.wide_mid/model.pt hyper_md.wide_mid hyper_md.wide_mid_cascade \
        "experiment=zoo_wide_mid stage=cascade init_from=runs/zoo_wide_mid/hyper_md/model.pt data.build_workers=1 stages.cascade.epochs=5 threads=1 run_dir=runs/cascade/hyper_md.wide_mid"

then ``python -m hypermd.publish --retune NEW_NAME --iterations 2 --test ../shared/meshes/test``. The
optional last argument is the first-pass cache's CPU minutes when the run found the cache built (the
``hyper_md.wide_cpu`` run: 5.8, measured when it was built).
"""

import dataclasses
import json
import shutil
import sys
from pathlib import Path

from hypermd import zoo
from hypermd.atomic import sha256_of

source, first_name, name, fit_args = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4]
run = json.loads((source.parent / "summary.json").read_text())["stages"]["cascade"]
first = zoo.entries()[first_name]
target = zoo.ZOO_DIR / f"{name}.pt"
shutil.copyfile(source, target)
zoo.load(str(target))  # refuses a file without a usable second network before the index changes
FIRST_PASS_CACHE_CPU_MINUTES = float(sys.argv[5]) if len(sys.argv) > 5 else run["first_pass_cpu_minutes"]
training = {
    **first.metrics["training"],
    "cascade": {**run, "first_pass_cpu_minutes": FIRST_PASS_CACHE_CPU_MINUTES},
}
training["cpu_minutes_total"] = round(first.metrics["training"]["cpu_minutes_total"] + run["cpu_minutes"] + FIRST_PASS_CACHE_CPU_MINUTES, 2)
entry = dataclasses.replace(
    first,
    name=name,
    file=target.name,
    sha256=sha256_of(target),
    command=f"{first.command} && python -m hypermd.fit {fit_args}",
    denoise={**first.denoise, "cascade": True},
    metrics={"training": training},
    default=False,
    notes=f"{first_name} with GCN-Denoiser's cascaded second network (runs/cascade/README.md)",
)
zoo.add_entry(entry)
print(f"{name}: {target} sha256 {entry.sha256[:16]}..., training {training['cpu_minutes_total']} CPU-min")
