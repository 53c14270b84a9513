#!/usr/bin/env bash
# A noise-range specialist (docs/noise_range.md): does training on the paper's narrow noise range (noise=paper:
# Gaussian 0.1-0.3, impulsive 10-30 %) lower the network's error floor at the noise the lost pairs carry (sharp_sphere
# Gaussian 0.3, bunny and julius 0.2; runs/pairs/noise_stats.py), where the wide-range default loses to BNF†?
# The default's N_D (runs/curve/mid_cont8_p125) continued 10 epochs x 200k cached patches at lr 1e-4 on the
# distance^1.25 loss, as the irregular arms were (zoo/train_zoo_wide_mid_irregular.sh; its `regular` arm is the
# control for the 10 more epochs), on data=mixed noise=paper; then the hyper_md head over 300k cached patches,
# published as hyper_md.paper_mid_300k at hyper_md.wide_mid_p125's schedule and measured against
# hyper_md.wide_mid_p125_300k.
# From the repository root (one thread):
#   python -m hypermd.prepare data=mixed noise=paper data.noise.copies=3     (the patch cache first)
#   bash zoo/train_zoo_paper_mid.sh stage1     (about 22 CPU-minutes)
#   bash zoo/train_zoo_paper_mid.sh heads      (feature pass, stages 2 + 3, publish, retune)
# The low-noise side of a route (hypermd.inference.NoiseRoute, docs/noise_range.md) at the default's recipe:
#   bash zoo/train_zoo_paper_mid.sh full       stages 2 + 3 over every cached patch of the paper-range cache (1.77M
#                                              training patches, two threads), published as hyper_md.paper_mid at
#                                              hyper_md.wide_mid_p125's schedule, test pairs measured
#   bash zoo/train_zoo_paper_mid.sh cascade    its cascaded second network, hyper_md.paper_mid_cascade at the
#                                              default's (hyper_md.wide_mid_p125_cascade's) schedule
# An interrupted fit resumes by running its line again.
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
DATA="data=mixed noise=paper data.noise.copies=3"
L=runs/paper_noise
mkdir -p $L
N1=runs/curve/mid_cont9_paper
LOSS="stages.stage2.loss=distance stages.stage2.loss_power=1.25 stages.stage3.loss=distance stages.stage3.loss_power=1.25"
case "${1:-}" in
  stage1)
    # shellcheck disable=SC2086  # the data settings are several override words
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $DATA \
      init_from=runs/curve/mid_cont8_p125/stage1/final.ckpt stages.stage1.epochs=10 stages.stage1.lr=1e-4 \
      data.samples_per_epoch=200000 stages.stage1.loss=distance stages.stage1.loss_power=1.25 threads=1 \
      hydra.run.dir=$N1 >> $L/stage1.log 2>&1 ;;
  heads)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md $DATA 'stage=[2,3]' \
      init_from=$N1/stage1/final.ckpt features.max_patches=300000 threads=1 $LOSS \
      hydra.run.dir=$L/hyper_md >> $L/heads.log 2>&1
    python -m hypermd.publish $L/hyper_md --tag paper_mid_300k --no-tune >> $L/publish.log 2>&1
    python -m hypermd.publish --retune hyper_md.paper_mid_300k --schedule-from hyper_md.wide_mid_p125 --test "$T" \
      >> $L/publish.log 2>&1
    python runs/zoo_wide_mid_long2/backfill_start_chain.py ;;
  full)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md $DATA 'stage=[2,3]' \
      init_from=$N1/stage1/final.ckpt features.max_patches=null threads=2 $LOSS \
      hydra.run.dir=$L/hyper_md_full >> $L/full.log 2>&1
    python -m hypermd.publish $L/hyper_md_full --tag paper_mid --no-tune >> $L/publish.log 2>&1
    python -m hypermd.publish --retune hyper_md.paper_mid --schedule-from hyper_md.wide_mid_p125 --test "$T" \
      >> $L/publish.log 2>&1
    python runs/zoo_wide_mid_long2/backfill_start_chain.py ;;
  cascade)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid $DATA stage=cascade init_from=hyper_md.paper_mid data.build_workers=1 \
      stages.cascade.epochs=5 threads=1 stages.cascade.loss=distance stages.cascade.loss_power=1.25 \
      run_dir=runs/cascade/hyper_md.paper_mid >> $L/cascade.log 2>&1
    python -m hypermd.publish runs/cascade/hyper_md.paper_mid --tag paper_mid_cascade --no-tune >> $L/publish.log 2>&1
    python -m hypermd.publish --retune hyper_md.paper_mid_cascade --schedule-from hyper_md.wide_mid_p125_cascade \
      --test "$T" >> $L/publish.log 2>&1
    python runs/zoo_wide_mid_long2/backfill_start_chain.py ;;
  *) echo "usage: bash zoo/train_zoo_paper_mid.sh stage1|heads|full|cascade" >&2; exit 2 ;;
esac
