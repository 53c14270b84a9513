#!/usr/bin/env bash
# Stop 31: N_D alone on hyper_md.wide_mid_fresh's stage 1 (runs/curve/mid_cont6_fresh, from the stage-1 store, key
# 899af4ba04131dcb; hyper_md_no_hypernet.wide_mid_fresh is on mid_cont5_fresh, one step before), measured with
# hyper_md.wide_mid_fresh's schedule: the hypernetwork table's fresh-noise group compares heads on one N_D.
set -euo pipefail
export OMP_NUM_THREADS=1
. /work/venv/bin/activate
export HYPERMD_CACHE=/work/cache
L=runs/zoo_wide_mid_fresh
T=${HYPERMD_MESHES:-../shared/meshes}/test
python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md_no_hypernet data.noise.copies=3 \
  init_from=runs/curve/mid_cont5_fresh/stage1/final.ckpt stages.stage1.epochs=12 stages.stage1.lr=3e-4 \
  data.samples_per_epoch=200000 data.fresh.patches_per_mesh=1024 data.fresh.first_copy=18 threads=1 \
  hydra.run.dir=$L/hyper_md_no_hypernet_cont6 >> $L/hyper_md_no_hypernet_cont6.log 2>&1
python -m hypermd.publish $L/hyper_md_no_hypernet_cont6 --tag wide_mid_fresh_cont6 --no-tune >> $L/publish_hyper_md_no_hypernet_cont6.log 2>&1
python -m hypermd.publish --retune hyper_md_no_hypernet.wide_mid_fresh_cont6 --schedule-from hyper_md.wide_mid_fresh \
  --test "$T" >> $L/publish_hyper_md_no_hypernet_cont6.log 2>&1
date
