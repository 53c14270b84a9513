#!/usr/bin/env bash
# Irregular connectivity in training (docs/irregular.md): the default's N_D (runs/curve/mid_cont8_p125, the stage 1 of
# hyper_md.wide_mid_p125_cascade) continued 10 epochs of 200k cached patches at lr 1e-4 on the distance^1.25 loss,
# as it was trained, on data=mixed_irregular: the zoo's 30 meshes plus 16 procedural shapes of seed 2 with random
# edge flips, training only (the validation split, the held-out training meshes every schedule is chosen on, is
# data=mixed's). The control arm `regular` trains the same 16 shapes unflipped, so more shapes and more stage-1
# epochs are separated from the connectivity. Then the hyper_md head (stages 2 + 3 over 300k cached patches, the
# Table 3 rows' recipe, zoo/train_zoo_wide_mid_p125_ablation.sh) on each, measured with hyper_md.wide_mid_p125's
# schedule against hyper_md.wide_mid_p125_300k (same head recipe, the default's N_D and data). The arm `graded`
# (data=mixed_graded) refines the same 16 shapes towards random centres before the flips, so that their facets vary
# in size as sharp_sphere's and julius's do (flips alone leave the sizes as generated). The arm `both`
# (data=mixed_both) trains the 16 shapes as generated and flipped together.
# From the repository root (one thread each; the two arms side by side fit this machine's two cores):
#   bash zoo/train_zoo_wide_mid_irregular.sh stage1 irregular|regular|graded|both    (about 22 CPU-minutes)
#   bash zoo/train_zoo_wide_mid_irregular.sh heads irregular|regular|graded|both     (feature pass, stages 2 + 3, publish, retune)
# The patch caches first (about 9 minutes each on one thread):
#   python -m hypermd.prepare data=mixed_irregular noise=wide data.noise.copies=3 [data.source.sources.2.irregular=0]
#   python -m hypermd.prepare data=mixed_graded noise=wide data.noise.copies=3   (and data=mixed_both)
# An interrupted fit resumes by running its line again.
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
ARM=${2:-}
case "$ARM" in
  irregular) DATA="data=mixed_irregular" ;;
  regular) DATA="data=mixed_irregular data.source.sources.2.irregular=0" ;;
  graded) DATA="data=mixed_graded" ;;
  both) DATA="data=mixed_both" ;;
  *) echo "usage: bash zoo/train_zoo_wide_mid_irregular.sh stage1|heads irregular|regular|graded|both" >&2; exit 2 ;;
esac
L=runs/irregular
mkdir -p $L
N1=runs/curve/mid_cont9_$ARM
LOSS="stages.stage2.loss=distance stages.stage2.loss_power=1.25 stages.stage3.loss=distance stages.stage3.loss_power=1.25"
case "$1" in
  stage1)
    # shellcheck disable=SC2086  # the data settings are several override words
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $DATA data.noise.copies=3 \
      init_from=runs/curve/mid_cont8_p125/stage1/final.ckpt stages.stage1.epochs=10 stages.stage1.lr=1e-4 \
      data.samples_per_epoch=200000 stages.stage1.loss=distance stages.stage1.loss_power=1.25 threads=1 \
      hydra.run.dir=$N1 >> $L/stage1_$ARM.log 2>&1 ;;
  heads)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md $DATA data.noise.copies=3 'stage=[2,3]' \
      init_from=$N1/stage1/final.ckpt features.max_patches=300000 threads=1 $LOSS \
      hydra.run.dir=$L/hyper_md_$ARM >> $L/heads_$ARM.log 2>&1
    python -m hypermd.publish $L/hyper_md_$ARM --tag wide_mid_${ARM}_300k --no-tune >> $L/publish_$ARM.log 2>&1
    python -m hypermd.publish --retune hyper_md.wide_mid_${ARM}_300k --schedule-from hyper_md.wide_mid_p125 --test "$T" \
      >> $L/publish_$ARM.log 2>&1
    python runs/zoo_wide_mid_long2/backfill_start_chain.py ;;
  *) echo "usage: bash zoo/train_zoo_wide_mid_irregular.sh stage1|heads irregular|regular|graded|both" >&2; exit 2 ;;
esac
