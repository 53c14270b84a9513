#!/usr/bin/env bash
# The zoo line of the training-loss A/B (docs/loss.md): everything trained on the per-patch distance to the power
# 1.25 (stages.*.loss=distance, loss_power=1.25) instead of the paper's MSE. Its stage 1 is the A/B's arm
# runs/curve/mid_cont8_p125 (mid_cont7_fresh's N_D, the default's, continued 10 epochs of 200k cached patches at
# lr 1e-4: bash runs/loss_ab/driver.sh stage1 p125), chosen on the held-out training meshes (tied with MSE on the
# mean E_a, 5.667 against 5.666; best on the geometric mean, 3.534 against 3.569; the test pairs only measured).
# From the repository root, in this order (logs in runs/zoo_wide_mid_p125/; an interrupted fit resumes by running
# its line again, with the same run folder):
#   bash zoo/train_zoo_wide_mid_p125.sh hyper_md   stages 2 + 3 over every cached patch of the copies=3 cache on that
#                                                  N_D, two threads (about 90 minutes here), published without a
#                                                  schedule as hyper_md.wide_mid_p125
#   bash zoo/train_zoo_wide_mid_p125.sh retune     its schedule search on the held-out training meshes (two network
#                                                  passes, as the default's), test pairs measured
#   bash zoo/train_zoo_wide_mid_p125.sh cascade    the cascaded second network on the same loss, published as
#                                                  hyper_md.wide_mid_p125_cascade with its grid retune
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_p125
LOSS="stages.stage2.loss=distance stages.stage2.loss_power=1.25 stages.stage3.loss=distance stages.stage3.loss_power=1.25"
CASCADE_LOSS="stages.cascade.loss=distance stages.cascade.loss_power=1.25"
mkdir -p $L
case "${1:-}" in
  hyper_md)
    # shellcheck disable=SC2086  # the loss settings are several override words
    python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md data.noise.copies=3 'stage=[2,3]' \
      init_from=runs/curve/mid_cont8_p125/stage1/final.ckpt features.max_patches=null threads=2 $LOSS \
      hydra.run.dir=$L/hyper_md >> $L/hyper_md.log 2>&1
    python -m hypermd.publish $L/hyper_md --tag wide_mid_p125 --no-tune >> $L/publish.log 2>&1 ;;
  retune)
    python -m hypermd.publish --retune hyper_md.wide_mid_p125 --iterations 2 --test "$T" >> $L/retune.log 2>&1 ;;
  cascade)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid stage=cascade init_from=hyper_md.wide_mid_p125 data.build_workers=1 \
      stages.cascade.epochs=5 threads=1 $CASCADE_LOSS run_dir=runs/cascade/hyper_md.wide_mid_p125 >> $L/cascade.log 2>&1
    python -m hypermd.publish runs/cascade/hyper_md.wide_mid_p125 --tag wide_mid_p125_cascade >> $L/publish.log 2>&1
    grid=$(python -c "
from hypermd import zoo
d = zoo.entries()['hyper_md.wide_mid_p125'].denoise
print(f\"refine_iterations=0,4,8,16 refine_sigma_r={d['refine_sigma_r']} refine_flat_angle={d['refine_flat_angle']} refine_light_ratio=0,2.75\")")
    # shellcheck disable=SC2086  # the grid is several FIELD=V1,V2 words
    python -m hypermd.publish --retune hyper_md.wide_mid_p125_cascade --iterations 2 --grid $grid --test "$T" >> $L/publish.log 2>&1 ;;
  *) echo "usage: bash zoo/train_zoo_wide_mid_p125.sh hyper_md|retune|cascade" >&2; exit 2 ;;
esac
python runs/zoo_wide_mid_long2/backfill_start_chain.py
