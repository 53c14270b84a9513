#!/usr/bin/env bash
# The next point of the data curve (docs/learning_curve.md) after three cached copies: the default line's N_D
# (runs/curve/mid_cont4_copies3) continued on new noise every epoch (data.fresh, hypermd/data/fresh.py). That is 15
# epochs of 200k class-balanced samples (as many samples as 30 epochs of 100k). Each epoch is a new noisy copy of every training mesh at
# every level (copy numbers 3-17, none of them in any cache), 1024 patches per noisy mesh, built one epoch ahead on
# the second core (about 140 CPU-s per epoch, counted in the run's CPU record). Warm restart at 3e-4 as before.
# Validation stays on the copies=3 cache's subset, so it reads against mid_cont4_copies3's 7.35.
# Run from the repository root (logs in runs/zoo_wide_mid_fresh/); the copies=3 patch cache must exist
# (python -m hypermd.prepare data=mixed noise=wide data.noise.copies=3, about 9 minutes on two workers):
#   bash zoo/train_zoo_wide_mid_fresh.sh stage1     the N_D (runs/curve/mid_cont5_fresh), about 75 training and 35
#                                                   builder CPU-minutes, on one thread beside the builder
#   bash zoo/train_zoo_wide_mid_fresh.sh nd_alone   that N_D alone as a zoo row, hyper_md_no_hypernet.wide_mid_fresh
#                                                   (from the stage-1 store), measured with hyper_md.wide_mid_copies3's
#                                                   schedule against hyper_md_no_hypernet.wide_mid_copies3 (5.795)
#   bash zoo/train_zoo_wide_mid_fresh.sh stage1_more  the next point: runs/curve/mid_cont5_fresh's N_D 12 epochs more of
#                                                   200k on copies 18-29 (none seen before), the same warm restart at
#                                                   3e-4 (runs/curve/mid_cont6_fresh)
#   bash zoo/train_zoo_wide_mid_fresh.sh hyper_md   hyper_md's stages 2 + 3 on runs/curve/mid_cont6_fresh's N_D over
#                                                   every cached patch of the three copies (3.83M features, about 190
#                                                   CPU-minutes on two threads), its schedule search beside its cascade,
#                                                   as zoo/train_zoo_wide_mid_copies3.sh hyper_md (zoo/head_and_cascade.sh):
#                                                   hyper_md.wide_mid_fresh and hyper_md.wide_mid_fresh_cascade
#   bash zoo/train_zoo_wide_mid_fresh.sh cascade    the same from the search on (the entry hyper_md.wide_mid_fresh exists)
#   bash zoo/train_zoo_wide_mid_fresh.sh nd_alone_more  N_D alone on that same stage 1 (runs/curve/mid_cont6_fresh, from
#                                                   the stage-1 store), hyper_md_no_hypernet.wide_mid_fresh_cont6, with
#                                                   hyper_md.wide_mid_fresh's schedule (the hypernetwork table's group)
#   bash zoo/train_zoo_wide_mid_fresh.sh stage1_long  the next point after that: runs/curve/mid_cont6_fresh's N_D 24
#                                                   epochs more of 200k on copies 30-53 (none seen before), one longer
#                                                   schedule with a lower warm restart (2e-4: each 3e-4 restart gave back
#                                                   its first 4-9 epochs), runs/curve/mid_cont7_fresh; about 70 training
#                                                   and 40 builder CPU-minutes
#   bash zoo/train_zoo_wide_mid_fresh.sh hyper_md_long  hyper_md's stages 2 + 3 and the cascade on that N_D, as the
#                                                   hyper_md step: hyper_md.wide_mid_fresh7 and hyper_md.wide_mid_fresh7_cascade
#   bash zoo/train_zoo_wide_mid_fresh.sh cascade_long   the same from the search on
#   bash zoo/train_zoo_wide_mid_fresh.sh nd_alone_long  N_D alone on that stage 1 (runs/curve/mid_cont7_fresh, from the
#                                                   stage-1 store), hyper_md_no_hypernet.wide_mid_fresh7, with
#                                                   hyper_md.wide_mid_fresh's schedule (against 5.717 for mid_cont6_fresh's)
# (2026-12-21: the N_D ended at validation 7.27 against 7.35; alone it scores 5.729 held out against the three-copy
# N_D's 5.795, pairs 4.336 against 4.368; 424.7 CPU-minutes with the chain. Stop 31, on mid_cont6_fresh: hyper_md
# validation 7.118 / 7.034 after stages 2 / 3 (copies3: 7.215 / 7.125), held out 5.593; its cascade 5.488 against the
# default's 5.526; N_D alone 5.717.)
# A fit resumes its run folder when run again (the chunk of the epoch it resumes in is rebuilt the same).
set -euo pipefail
export OMP_NUM_THREADS=1
L=runs/zoo_wide_mid_fresh
T=${HYPERMD_MESHES:-../shared/meshes}/test
CONT="data.noise.copies=3 init_from=runs/curve/mid_cont4_copies3/stage1/final.ckpt stages.stage1.epochs=15 stages.stage1.lr=3e-4 data.samples_per_epoch=200000 data.fresh.patches_per_mesh=1024"
# Each later point's stage-1 settings, shared by its stage-1 step and its N_D-alone step (which finds that stage 1 in
# the stage-1 store only if they are the same)
MORE="data.noise.copies=3 init_from=runs/curve/mid_cont5_fresh/stage1/final.ckpt stages.stage1.epochs=12 stages.stage1.lr=3e-4 data.samples_per_epoch=200000 data.fresh.patches_per_mesh=1024 data.fresh.first_copy=18"
LONG="data.noise.copies=3 init_from=runs/curve/mid_cont6_fresh/stage1/final.ckpt stages.stage1.epochs=24 stages.stage1.lr=2e-4 data.samples_per_epoch=200000 data.fresh.patches_per_mesh=1024 data.fresh.first_copy=30"
# N_D alone of a stage 1 (from the stage-1 store), published as hyper_md_no_hypernet.TAG with another entry's schedule
# shellcheck source=zoo/nd_alone.sh
. zoo/nd_alone.sh
mkdir -p $L
case "${1:-}" in
  stage1)
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $CONT threads=1 \
      hydra.run.dir=runs/curve/mid_cont5_fresh >> $L/stage1.log 2>&1 ;;
  nd_alone)
    nd_alone zoo_wide_mid $L hyper_md_no_hypernet wide_mid_fresh "$CONT" hyper_md.wide_mid_copies3 ;;
  stage1_more)
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $MORE threads=1 \
      hydra.run.dir=runs/curve/mid_cont6_fresh >> $L/stage1_more.log 2>&1 ;;
  stage1_long)
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $LONG threads=1 \
      hydra.run.dir=runs/curve/mid_cont7_fresh >> $L/stage1_long.log 2>&1 ;;
  hyper_md|cascade)
    # shellcheck source=zoo/head_and_cascade.sh
    . zoo/head_and_cascade.sh
    head_and_cascade wide_mid_fresh runs/curve/mid_cont6_fresh/stage1/final.ckpt 3 $L 2 "$1" ;;
  hyper_md_long|cascade_long)
    # shellcheck source=zoo/head_and_cascade.sh
    . zoo/head_and_cascade.sh
    head_and_cascade wide_mid_fresh7 runs/curve/mid_cont7_fresh/stage1/final.ckpt 3 runs/zoo_wide_mid_fresh7 2 "${1%_long}" ;;
  nd_alone_more)
    nd_alone zoo_wide_mid $L hyper_md_no_hypernet_cont6 wide_mid_fresh_cont6 "$MORE" hyper_md.wide_mid_fresh ;;
  nd_alone_long)
    nd_alone zoo_wide_mid $L hyper_md_no_hypernet_cont7 wide_mid_fresh7 "$LONG" hyper_md.wide_mid_fresh ;;
  *) echo "usage: bash zoo/train_zoo_wide_mid_fresh.sh stage1|nd_alone|stage1_more|stage1_long|hyper_md|cascade|hyper_md_long|cascade_long|nd_alone_more|nd_alone_long" >&2; exit 2 ;;
esac
