#!/usr/bin/env bash
# Does the hypernetwork earn more with more training? hyper_md's stages 2 and 3 at 4x the zoo's epochs (32 + 32
# instead of 8 + 8) on the N_D of hyper_md.wide_mid_long2 (the twice-continued mid stage 1), beside the two rows it
# must be compared with on the same stage 1 and the same schedule (publish --retune --schedule-from
# hyper_md.wide_mid_long2: the rows compare networks, the schedule stays that of the published model):
#   hyper_md                      stages 2 + 3 at 32 + 32 epochs           -> hyper_md.wide_mid_long2_head4x
#                                 (stopped in stage 3: stage 2's validation E_a ended at 7.615 after 32 epochs, worse
#                                 than the zoo's 8 (7.579): the candidates overfit the 300k cached features; the
#                                 TensorBoard logs stay in runs/zoo_wide_mid_long2_head4x/hyper_md/)
#   hyper_md_data2x               stages 2 + 3 at the zoo's 8 + 8 epochs   -> hyper_md.wide_mid_long2_data2x
#                                 over 600k cached features instead of 300k
#   gcn_denoiser_head_retrained   N_D's own head trained 64 epochs (the    -> gcn_denoiser_head_retrained.wide_mid_long2_head4x
#                                 same head budget, no candidates, no N_M)
#   hyper_md_no_hypernet          N_D alone (nothing trained after stage 1) -> hyper_md_no_hypernet.wide_mid_long2
#   hyper_md_dataall              stages 2 + 3 at 8 + 8 epochs over the     -> hyper_md.wide_mid_long2_dataall
#                                 features of every training patch of the cache (about 1.28M: 24 meshes x 13 noise
#                                 levels x 4096 faces, one noisy copy each; validation on all held-out patches)
#   gcn_denoiser_head_retrained_dataall  N_D's own head, 16 epochs over   -> gcn_denoiser_head_retrained.wide_mid_long2_dataall
#                                 the same features (hyper_md's 8 + 8 head epochs; the control of the row above)
# The stage 1 is reused from the stage-1 store (key 2be6e0f2dc6b1e18); on a machine whose store lost it, seed it:
#   mkdir -p "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1"
#   cp runs/curve/mid_cont2/stage1/final.ckpt "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1/2be6e0f2dc6b1e18.ckpt"
# Run from the repository root, one row per process (two fit at once on two cores):
#   bash zoo/train_zoo_wide_mid_long2_head4x.sh hyper_md_data2x | gcn_denoiser_head_retrained | hyper_md_no_hypernet
# Logs in runs/zoo_wide_mid_long2_head4x/. An interrupted fit resumes by running the same line again.
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_long2_head4x
CONT="init_from=runs/curve/mid_cont/stage1/final.ckpt stages.stage1.epochs=30 stages.stage1.lr=3e-4"
ROW=${1:?which row: hyper_md_data2x, hyper_md, gcn_denoiser_head_retrained, hyper_md_no_hypernet, hyper_md_dataall or gcn_denoiser_head_retrained_dataall}
M=$ROW
case $ROW in
  hyper_md) MORE="stages.stage2.epochs=32 stages.stage3.epochs=32"; TAG=wide_mid_long2_head4x ;;
  hyper_md_data2x) M=hyper_md; MORE="features.max_patches=600000"; TAG=wide_mid_long2_data2x ;;
  gcn_denoiser_head_retrained) MORE="stages.stage2.epochs=64"; TAG=wide_mid_long2_head4x ;;
  hyper_md_no_hypernet) MORE=""; TAG=wide_mid_long2 ;;
  hyper_md_dataall) M=hyper_md; MORE="features.max_patches=null"; TAG=wide_mid_long2_dataall ;;
  gcn_denoiser_head_retrained_dataall) M=gcn_denoiser_head_retrained; MORE="features.max_patches=null stages.stage2.epochs=16"; TAG=wide_mid_long2_dataall ;;
  *) echo "unknown row $ROW" >&2; exit 2 ;;
esac
mkdir -p $L
python -m hypermd.fit experiment=zoo_wide_mid model=$M $CONT $MORE hydra.run.dir=$L/$ROW >> $L/$ROW.log 2>&1
python -m hypermd.publish $L/$ROW --tag $TAG --no-tune >> $L/publish_$ROW.log 2>&1
python -m hypermd.publish --retune $M.$TAG --schedule-from hyper_md.wide_mid_long2 --test "$T" >> $L/publish_$ROW.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py
