#!/usr/bin/env bash
# 2026-12-22: what ran after the head's fit (bash zoo/train_zoo_wide_mid_fresh.sh hyper_md_long, whose bash was
# stopped once the fit ran, so that the session's end fell after a finished measurement, not inside the search):
# the head published, then measured on the held-out training meshes and the published pairs with
# hyper_md.wide_mid_fresh's schedule (the schedule its N_D alone, hyper_md_no_hypernet.wide_mid_fresh7, was measured
# with), about 13 minutes on one thread. Its own search and the cascade are next:
#   python -m hypermd.publish --retune hyper_md.wide_mid_fresh7 --iterations 2 --test ../shared/meshes/test
#   bash zoo/train_zoo_wide_mid_fresh.sh cascade_long      (the search again, beside the cascade's fit, then its grid)
set -euo pipefail
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
L=runs/zoo_wide_mid_fresh7 T=${HYPERMD_MESHES:-../shared/meshes}/test
while pgrep -f "hydra.run.dir=$L/hyper_md" > /dev/null; do sleep 20; done
python -m hypermd.publish $L/hyper_md --tag wide_mid_fresh7 --no-tune >> $L/publish.log 2>&1
python -m hypermd.publish --retune hyper_md.wide_mid_fresh7 --schedule-from hyper_md.wide_mid_fresh --test "$T" >> $L/publish.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py >> $L/publish.log 2>&1
date >> $L/publish.log
