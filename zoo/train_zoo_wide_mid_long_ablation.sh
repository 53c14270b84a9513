#!/usr/bin/env bash
# Table 3's "w/o N_M" row at the default's widths and stage 1: hyper_md_no_hypernet (N_D alone, as the paper's
# ablation without the hypernetwork: no candidates, no N_M; nothing is trained after stage 1) on the continued
# mid N_D of hyper_md.wide_mid_long, with that model's schedule measured on its held-out training cases
# (ablations compare networks, so they take their full model's schedule: publish --retune --schedule-from).
# The stage 1 is reused from the stage-1 store (key e7ca807421251ca9: the continuation of
# zoo/train_zoo_wide_mid_long.sh). On a machine whose store lost it, seed it with the committed file:
#   mkdir -p "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1"
#   cp runs/curve/mid_cont/stage1/final.ckpt "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1/e7ca807421251ca9.ckpt"
# Run from the repository root:  bash zoo/train_zoo_wide_mid_long_ablation.sh   (logs in runs/zoo_wide_mid_long/).
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
CONT="init_from=runs/curve/mid/stage1/final.ckpt stages.stage1.epochs=20 stages.stage1.lr=5e-4"
mkdir -p runs/zoo_wide_mid_long
python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md_no_hypernet $CONT \
  hydra.run.dir=runs/zoo_wide_mid_long/hyper_md_no_hypernet >> runs/zoo_wide_mid_long/hyper_md_no_hypernet.log 2>&1
python -m hypermd.publish runs/zoo_wide_mid_long/hyper_md_no_hypernet --tag wide_mid_long --no-tune \
  >> runs/zoo_wide_mid_long/publish_hyper_md_no_hypernet.log 2>&1
python -m hypermd.publish --retune hyper_md_no_hypernet.wide_mid_long --schedule-from hyper_md.wide_mid_long --test "$T" \
  >> runs/zoo_wide_mid_long/publish_hyper_md_no_hypernet.log 2>&1
# The stage-1 store entry carries only the resumed sessions' CPU time of the mid run; add its first session's
# (idempotent, for every *.wide_mid* entry):
python runs/zoo_wide_mid/backfill_stage1_cpu.py
