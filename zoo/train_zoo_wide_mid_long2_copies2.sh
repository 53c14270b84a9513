#!/usr/bin/env bash
# The next point of the hypernetwork's data curve (zoo/train_zoo_wide_mid_long2_head4x.sh: 300k, 600k, then every
# cached patch, 1.28M, all of one noisy copy per level): a second noisy copy of every training mesh and level
# (data.noise.copies=2; copy 0 is the noise of the rows before, since a copy's seed depends on its number only), so
# 2.56M distinct training patches. Stage 1 stays the default's (runs/curve/mid_cont2, trained on one copy): the
# head's stages start from it (stage=[2,3] init_from=..., one feature extraction for both). Validation holds the
# 6 held-out meshes' patches of both copies (a 32,768-patch subset, so not the rows before's patches: compare
# the held-out schedule E_a, which is the same 24 cases for every row).
#   hyper_md_copies2                     stages 2 + 3 at the zoo's 8 + 8 epochs   -> hyper_md.wide_mid_long2_copies2
#   gcn_denoiser_head_retrained_copies2  N_D's own head, 16 epochs (its control)  -> gcn_denoiser_head_retrained.wide_mid_long2_copies2
# Both take hyper_md.wide_mid_long2's schedule (publish --retune --schedule-from): the rows compare networks.
# Run from the repository root, one row per process (two at once on two cores; build the cache first with
#   python -m hypermd.prepare data=mixed noise=wide data.noise.copies=2
# so that they do not both build it):
#   bash zoo/train_zoo_wide_mid_long2_copies2.sh hyper_md_copies2 | gcn_denoiser_head_retrained_copies2
# Logs in runs/zoo_wide_mid_long2_copies2/. An interrupted fit resumes by running the same line again.
set -euo pipefail
set -f  # stage=[2,3] is not a glob
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_long2_copies2
S1=runs/curve/mid_cont2/stage1/final.ckpt
ROW=${1:?which row: hyper_md_copies2 or gcn_denoiser_head_retrained_copies2}
case $ROW in
  hyper_md_copies2) M=hyper_md; MORE="stage=[2,3]" ;;
  gcn_denoiser_head_retrained_copies2) M=gcn_denoiser_head_retrained; MORE="stage=2 stages.stage2.epochs=16" ;;
  *) echo "unknown row $ROW" >&2; exit 2 ;;
esac
TAG=wide_mid_long2_copies2
mkdir -p $L
python -m hypermd.fit experiment=zoo_wide_mid model=$M data.noise.copies=2 features.max_patches=null init_from=$S1 $MORE \
  threads=1 hydra.run.dir=$L/$ROW >> $L/$ROW.log 2>&1
python -m hypermd.publish $L/$ROW --tag $TAG --no-tune >> $L/publish_$ROW.log 2>&1
python -m hypermd.publish --retune $M.$TAG --schedule-from hyper_md.wide_mid_long2 --test "$T" >> $L/publish_$ROW.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py
