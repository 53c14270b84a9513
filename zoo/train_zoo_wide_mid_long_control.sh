#!/usr/bin/env bash
# Table 3's head-budget control at the default's widths and stage 1: gcn_denoiser_head_retrained (N_D's own
# M_NI trained on for 16 epochs in stage 2, hyper_md's stage-2 + stage-3 epochs, no candidates, no N_M) on the
# continued mid N_D of hyper_md.wide_mid_long, measured with that model's schedule (publish --schedule-from,
# as the ablations: the rows compare networks). The stage 1 comes from the stage-1 store (key
# e7ca807421251ca9; zoo/train_zoo_wide_mid_long_ablation.sh says how to seed it from the committed file).
# Run from the repository root:  bash zoo/train_zoo_wide_mid_long_control.sh   (logs in runs/zoo_wide_mid_long/).
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
CONT="init_from=runs/curve/mid/stage1/final.ckpt stages.stage1.epochs=20 stages.stage1.lr=5e-4"
M=gcn_denoiser_head_retrained
mkdir -p runs/zoo_wide_mid_long
python -m hypermd.fit experiment=zoo_wide_mid model=$M $CONT stages.stage2.epochs=16 \
  hydra.run.dir=runs/zoo_wide_mid_long/$M >> runs/zoo_wide_mid_long/$M.log 2>&1
python -m hypermd.publish runs/zoo_wide_mid_long/$M --tag wide_mid_long --no-tune >> runs/zoo_wide_mid_long/publish_$M.log 2>&1
python -m hypermd.publish --retune $M.wide_mid_long --schedule-from hyper_md.wide_mid_long --test "$T" \
  >> runs/zoo_wide_mid_long/publish_$M.log 2>&1
# The stage-1 store entry carries only the resumed sessions' CPU time of the mid run; add its first session's
# (idempotent, for every *.wide_mid* entry):
python runs/zoo_wide_mid/backfill_stage1_cpu.py
