#!/usr/bin/env bash
# 2026-12-21: the session could not hold zoo/head_and_cascade.sh's whole hyper_md step (the stages 2 + 3 ended about
# 35 minutes before the session did). So the driver was stopped, leaving the fit running, and this waits for it,
# publishes hyper_md.wide_mid_copies3 and measures it on the held-out training cases with hyper_md.wide_mid_copies2's
# schedule (as the N_D alone row was), a one-schedule measurement that fits. The next session runs
# `bash zoo/train_zoo_wide_mid_copies3.sh cascade`: the full 120-setting search (it replaces this schedule), beside
# the cascade's fit, then the cascade's publish and grid retune.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
L=runs/zoo_wide_mid_copies3 T=${HYPERMD_MESHES:-../shared/meshes}/test
while kill -0 "$1" 2>/dev/null; do sleep 15; done
date
[ -f $L/hyper_md/model.pt ] || { echo "no $L/hyper_md/model.pt: the fit did not finish" >&2; exit 1; }
python -m hypermd.publish $L/hyper_md --tag wide_mid_copies3 --no-tune >> $L/publish.log 2>&1
python -m hypermd.publish --retune hyper_md.wide_mid_copies3 --schedule-from hyper_md.wide_mid_copies2 --test "$T" >> $L/publish.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py
date
