#!/usr/bin/env bash
# Table 3 at the default's widths, on the default's own stage 1 and loss: hyper_md and the four head ablations
# (hyper_md_no_coarse, hyper_md_no_fine, hyper_md_no_alpha_n, hyper_md_no_alpha_g), plus the control
# gcn_denoiser_head_retrained (N_D's single head trained on for stages 2 + 3 over the same features; what the
# head's extra training alone buys), every one with stages 2 + 3 on runs/curve/mid_cont8_p125's N_D (the N_D of the
# default hyper_md.wide_mid_p125_cascade) and the distance^1.25 loss, over the same 300k cached patches (the zoo
# experiment's features.max_patches; the default itself used all 3.83M, about 13x the head-training time, which
# this session's two cores cannot spend six times). The 300k hyper_md is the rows' reference, so the table compares
# heads trained on identical features. "w/o N_M" is hyper_md_no_hypernet.wide_mid_cont8_p125 (N_D alone, nothing
# trained after stage 1; runs/loss_ab/driver.sh nd_alone p125).
# Ablations compare networks, so every row takes one schedule: hyper_md.wide_mid_p125's (two network passes and its
# refinement, chosen on the held-out training meshes), measured on the held-out training cases and the test pairs
# (publish --retune NAME --schedule-from hyper_md.wide_mid_p125 --test).
# From the repository root:  bash zoo/train_zoo_wide_mid_p125_ablation.sh [MODEL ...]   (default: all six, in order;
# logs in runs/zoo_wide_mid_p125/ablation/; a model already in the zoo is skipped, an interrupted fit resumes by
# running its line again).
# FULL=1 trains over every cached patch instead (3.83M, as hyper_md.wide_mid_p125 itself: tag wide_mid_p125, logs in
# runs/zoo_wide_mid_p125/ablation_full/), e.g. the control at full data:
#   FULL=1 bash zoo/train_zoo_wide_mid_p125_ablation.sh gcn_denoiser_head_retrained
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
if [ "${FULL:-0}" = 1 ]; then
  L=runs/zoo_wide_mid_p125/ablation_full TAG=wide_mid_p125 PATCHES=null
else
  L=runs/zoo_wide_mid_p125/ablation TAG=wide_mid_p125_300k PATCHES=300000
fi
LOSS="stages.stage2.loss=distance stages.stage2.loss_power=1.25 stages.stage3.loss=distance stages.stage3.loss_power=1.25"
MODELS=("$@")
[ ${#MODELS[@]} -gt 0 ] || MODELS=(hyper_md hyper_md_no_coarse hyper_md_no_fine hyper_md_no_alpha_n hyper_md_no_alpha_g
                                   gcn_denoiser_head_retrained)
mkdir -p $L
for m in "${MODELS[@]}"; do
  if python -c "import sys; from hypermd import zoo; sys.exit('$m.$TAG' not in zoo.entries())"; then
    echo "$m.$TAG is in the zoo already"; continue
  fi
  # The stages each variant has after stage 1 (hypermd/models/hyper_md.py): no N_M (w/o fine, the control) trains
  # the candidates only, no candidates (w/o coarse) N_M only; the control's single head trains as many epochs (16)
  # as hyper_md's two head stages together.
  case $m in
    hyper_md_no_coarse) STAGES="stage=[3]" ;;
    hyper_md_no_fine) STAGES="stage=[2]" ;;
    gcn_denoiser_head_retrained) STAGES="stage=[2] stages.stage2.epochs=16" ;;
    *) STAGES="stage=[2,3]" ;;
  esac
  date
  # shellcheck disable=SC2086  # the stage and loss settings are several override words
  python -m hypermd.fit experiment=zoo_wide_mid model=$m data.noise.copies=3 $STAGES \
    init_from=runs/curve/mid_cont8_p125/stage1/final.ckpt features.max_patches=$PATCHES threads=1 $LOSS \
    hydra.run.dir=$L/$m >> $L/$m.log 2>&1
  python -m hypermd.publish $L/$m --tag $TAG --no-tune >> $L/publish_$m.log 2>&1
  python -m hypermd.publish --retune $m.$TAG --schedule-from hyper_md.wide_mid_p125 --test "$T" >> $L/publish_$m.log 2>&1
done
python runs/zoo_wide_mid_long2/backfill_start_chain.py
date
