#!/usr/bin/env bash
# Session 2026-12-21 (stop 31): the first half of `bash zoo/train_zoo_wide_mid_fresh.sh hyper_md`
# (zoo/head_and_cascade.sh's fit and --no-tune publish); the search + cascade run next as the script's `cascade` step.
set -euo pipefail
export OMP_NUM_THREADS=1
. /work/venv/bin/activate
export HYPERMD_CACHE=/work/cache
L=runs/zoo_wide_mid_fresh
date
python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md data.noise.copies=3 'stage=[2,3]' \
  init_from=runs/curve/mid_cont6_fresh/stage1/final.ckpt features.max_patches=null threads=2 \
  hydra.run.dir=$L/hyper_md >> $L/hyper_md.log 2>&1
python -m hypermd.publish $L/hyper_md --tag wide_mid_fresh --no-tune >> $L/publish.log 2>&1
date
