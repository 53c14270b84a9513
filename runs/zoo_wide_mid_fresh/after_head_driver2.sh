#!/usr/bin/env bash
# Session 2026-12-21 (stop 31), after hyper_md_driver.sh (whose head ran faster than planned: both cores free):
# the rest of `bash zoo/train_zoo_wide_mid_fresh.sh hyper_md`, i.e. its `cascade` step (zoo/head_and_cascade.sh:
# the schedule search beside the cascade's fit, the cascade's publish and grid retune, the backfill).
set -euo pipefail
. /work/venv/bin/activate
export HYPERMD_CACHE=/work/cache
while kill -0 "$1" 2>/dev/null; do sleep 30; done
date
python -c "from hypermd import zoo; zoo.entries()['hyper_md.wide_mid_fresh']"  # the head was published
bash zoo/train_zoo_wide_mid_fresh.sh cascade
date
