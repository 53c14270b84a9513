#!/usr/bin/env bash
# Trains and publishes gcn_denoiser_head_retrained.wide_mid, the head-budget control of Table 3, on the stage 1 of
# the *.wide_mid models (the mid learning-curve run's N_D, from the stage-1 store: HYPERMD_CACHE must hold it).
# Its one M_NI trains 16 epochs in stage 2, hyper_md's stage-2 + stage-3 epochs; its schedule is searched as
# hyper_md.wide_mid's was (refinement at 2 network iterations, on its held-out training meshes).
# Run from the repository root:  bash zoo/train_zoo_wide_mid_control.sh  (logs in runs/zoo_wide_mid/).
set -euo pipefail
mkdir -p runs/zoo_wide_mid
T=${HYPERMD_MESHES:-../shared/meshes}/test
export OMP_NUM_THREADS=1
M=gcn_denoiser_head_retrained
python -m hypermd.fit experiment=zoo_wide_mid model=$M stages.stage2.epochs=16 > "runs/zoo_wide_mid/$M.log" 2>&1
python -m hypermd.publish "runs/zoo_wide_mid/$M" --tag wide_mid --no-tune >> "runs/zoo_wide_mid/publish_$M.log" 2>&1
python -m hypermd.publish --retune "$M.wide_mid" --iterations 2 --test "$T" >> "runs/zoo_wide_mid/publish_$M.log" 2>&1
