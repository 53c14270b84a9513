#!/usr/bin/env bash
# Table rows beside hyper_md.wide_mid_copies2 (zoo/train_zoo_wide_mid_copies2.sh), on the same stage 1: the default's
# N_D continued 30 epochs on two noisy copies per level (runs/curve/mid_cont3_copies2). Each row takes
# hyper_md.wide_mid_long2's schedule (publish --retune --schedule-from), as the rows of
# zoo/train_zoo_wide_mid_long2_copies2.sh and zoo/train_zoo_wide_mid_long2_head4x.sh do, so the rows compare networks:
#   gcn_denoiser_head_retrained  N_D's own head, 16 epochs over every cached   -> gcn_denoiser_head_retrained.wide_mid_copies2
#                                training patch of both copies (2.56M; hyper_md's 8 + 8 head epochs: its control)
#   hyper_md_no_hypernet         N_D alone (nothing trained after stage 1;     -> hyper_md_no_hypernet.wide_mid_copies2
#                                its stage 1 is taken from the stage-1 store, key 13bbcb977a66d92e)
#   gcn_denoiser_head_retrained_seed1  the control again with seed=1 (head    -> gcn_denoiser_head_retrained.wide_mid_copies2_seed1
#                                initialisation and batch order; same N_D, features and validation patches): the
#                                run-to-run spread of a head, against which the rows' differences are read
# On a machine whose store lost that N_D, seed it from the committed checkpoint:
#   mkdir -p "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1"
#   cp runs/curve/mid_cont3_copies2/stage1/final.ckpt "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1/13bbcb977a66d92e.ckpt"
# The patch cache of two copies must exist (python -m hypermd.prepare data=mixed noise=wide data.noise.copies=2).
# Run from the repository root, one row per process:
#   bash zoo/train_zoo_wide_mid_copies2_rows.sh gcn_denoiser_head_retrained | hyper_md_no_hypernet | gcn_denoiser_head_retrained_seed1
# Logs in runs/zoo_wide_mid_copies2/. An interrupted fit resumes by running the same line again.
set -euo pipefail
set -f  # stage=[...] is not a glob
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_copies2
TAG=wide_mid_copies2
ROW=${1:?which row: gcn_denoiser_head_retrained, hyper_md_no_hypernet or gcn_denoiser_head_retrained_seed1}
HEAD="stage=2 stages.stage2.epochs=16 features.max_patches=null init_from=runs/curve/mid_cont3_copies2/stage1/final.ckpt"
M=$ROW
case $ROW in
  gcn_denoiser_head_retrained) MORE=$HEAD ;;
  gcn_denoiser_head_retrained_seed1) M=gcn_denoiser_head_retrained; MORE="$HEAD seed=1"; TAG=${TAG}_seed1 ;;
  hyper_md_no_hypernet)
    MORE="init_from=runs/curve/mid_cont2/stage1/final.ckpt stages.stage1.epochs=30 stages.stage1.lr=3e-4" ;;
  *) echo "unknown row $ROW" >&2; exit 2 ;;
esac
mkdir -p $L
python -m hypermd.fit experiment=zoo_wide_mid model=$M data.noise.copies=2 $MORE threads=1 \
  hydra.run.dir=$L/$ROW >> $L/$ROW.log 2>&1
python -m hypermd.publish $L/$ROW --tag $TAG --no-tune >> $L/publish_$ROW.log 2>&1
python -m hypermd.publish --retune $M.$TAG --schedule-from hyper_md.wide_mid_long2 --test "$T" >> $L/publish_$ROW.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py
