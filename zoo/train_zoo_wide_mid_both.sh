#!/usr/bin/env bash
# The default's recipe on the `both` arm's N_D (docs/irregular.md): runs/curve/mid_cont9_both is the default's N_D
# (runs/curve/mid_cont8_p125) continued 10 epochs x 200k cached patches at lr 1e-4 on data=mixed_both (the zoo's 30
# meshes plus the 16 procedural shapes of seed 2 as generated and with random edge flips, training only), the arm of
# the irregular-connectivity A/B that kept the flipped shapes' gain (-0.44 on 48 flipped held-out cases) without the
# near-uniform shapes' loss (-0.05 on 48, held-out training meshes -0.01). The head gets the default's budget: stages
# 2 + 3 over 3,833,856 cached patches (hyper_md.wide_mid_p125's count: the both cache holds 9.9M), two threads.
# From the repository root, in this order (logs in runs/zoo_wide_mid_both/; an interrupted fit resumes by running its
# line again, with the same run folder):
#   bash zoo/train_zoo_wide_mid_both.sh hyper_md   stages 2 + 3 (about 70 minutes here), published without a schedule
#                                                  as hyper_md.wide_mid_both
#   bash zoo/train_zoo_wide_mid_both.sh retune     hyper_md.wide_mid_p125's schedule measured on the held-out training
#                                                  meshes (data=mixed's, unchanged by the extra shapes), test pairs measured
#   bash zoo/train_zoo_wide_mid_both.sh cascade    the cascaded second network, as zoo/train_zoo_wide_mid_p125.sh's,
#                                                  published as hyper_md.wide_mid_both_cascade and measured at the
#                                                  default's (hyper_md.wide_mid_p125_cascade's) whole schedule
# The patch cache first, if this machine has none: python -m hypermd.prepare data=mixed_both noise=wide data.noise.copies=3
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_both
DATA="data=mixed_both data.noise.copies=3"
LOSS="stages.stage2.loss=distance stages.stage2.loss_power=1.25 stages.stage3.loss=distance stages.stage3.loss_power=1.25"
CASCADE_LOSS="stages.cascade.loss=distance stages.cascade.loss_power=1.25"
mkdir -p $L
case "${1:-}" in
  hyper_md)
    # shellcheck disable=SC2086  # the data and loss settings are several override words
    python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md $DATA 'stage=[2,3]' \
      init_from=runs/curve/mid_cont9_both/stage1/final.ckpt features.max_patches=3833856 threads=2 $LOSS \
      hydra.run.dir=$L/hyper_md >> $L/hyper_md.log 2>&1
    python -m hypermd.publish $L/hyper_md --tag wide_mid_both --no-tune >> $L/publish.log 2>&1 ;;
  retune)
    python -m hypermd.publish --retune hyper_md.wide_mid_both --schedule-from hyper_md.wide_mid_p125 --test "$T" \
      >> $L/retune.log 2>&1 ;;
  cascade)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid $DATA stage=cascade init_from=hyper_md.wide_mid_both data.build_workers=1 \
      stages.cascade.epochs=5 threads=1 $CASCADE_LOSS run_dir=runs/cascade/hyper_md.wide_mid_both >> $L/cascade.log 2>&1
    python -m hypermd.publish runs/cascade/hyper_md.wide_mid_both --tag wide_mid_both_cascade --no-tune >> $L/publish.log 2>&1
    python -m hypermd.publish --retune hyper_md.wide_mid_both_cascade --schedule-from hyper_md.wide_mid_p125_cascade \
      --test "$T" >> $L/publish.log 2>&1 ;;
  *) echo "usage: bash zoo/train_zoo_wide_mid_both.sh hyper_md|retune|cascade" >&2; exit 2 ;;
esac
python runs/zoo_wide_mid_long2/backfill_start_chain.py
