#!/usr/bin/env bash
# The learning curve's wider point (docs/learning_curve.md): the `mid` line has flattened on new noise every epoch
# (validation 7.24 -> 7.17 over its last 24 epochs, runs/curve/mid_cont7_fresh), so the next lever is capacity. The
# `large` preset (3.5x mid's parameters, 1.9x its stage-1 cost per patch; hypermd/models/presets.py) starts as
# mid_cont7_fresh's N_D, widened with new units near zero (init_widen=true, hypermd/models/widen.py), and trains as
# mid_cont7_fresh did: 24 epochs of 200k class-balanced samples of new noise (copies 54-77, none seen before) with
# a cosine schedule from 2e-4, validated on the same copies=3 subset, so its curve reads against mid's 7.17.
# About 10 training + 2 builder CPU-minutes per epoch on one thread: several sessions; a run resumes at the batch
# it stopped after when the step is run again. Run from the repository root (logs in runs/zoo_wide_large/); the
# copies=3 patch cache must exist (python -m hypermd.prepare data=mixed noise=wide data.noise.copies=3), and
# runs/curve/mid_cont7_fresh/stage1/final.ckpt is committed.
#   bash zoo/train_zoo_wide_large.sh stage1      the N_D (runs/curve/large_from_mid7)
#   bash zoo/train_zoo_wide_large.sh nd_alone    that N_D alone (from the stage-1 store), hyper_md_no_hypernet.wide_large,
#                                                with hyper_md.wide_mid_fresh7's schedule: against
#                                                hyper_md_no_hypernet.wide_mid_fresh7 (5.696 held out with
#                                                hyper_md.wide_mid_fresh's), the network's width is what differs
#   bash zoo/train_zoo_wide_large.sh hyper_md    hyper_md's stages 2 + 3 on it over every cached patch of the three copies
#                                                (M_FE features are 512 wide: about 8 GB), its schedule search beside its
#                                                cascade (zoo/head_and_cascade.sh): hyper_md.wide_large(_cascade)
#   bash zoo/train_zoo_wide_large.sh cascade     the same from the search on
# THREADS sets the torch threads of the stage-1 step (default 1) and of the head's stages 2 + 3 (default 2).
# The start-chain backfill (runs/zoo_wide_mid_long2/backfill_start_chain.py, run by those steps) must learn these
# entries first: their chain runs through mid_cont7_fresh, whose record lacks mid_cont2's own 104.1 CPU-minutes.
set -euo pipefail
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
L=runs/zoo_wide_large
LARGE="model.kwargs.preset=large init_widen=true init_from=runs/curve/mid_cont7_fresh/stage1/final.ckpt data.noise.copies=3 stages.stage1.epochs=24 stages.stage1.lr=2e-4 data.samples_per_epoch=200000 data.fresh.patches_per_mesh=1024 data.fresh.first_copy=54"
mkdir -p $L
case "${1:-}" in
  stage1)
    # shellcheck source=zoo/curve_stage1.sh
    . zoo/curve_stage1.sh
    curve_stage1 runs/curve/large_from_mid7 $L/stage1.log "$LARGE" ;;
  nd_alone)
    # shellcheck source=zoo/nd_alone.sh
    . zoo/nd_alone.sh
    nd_alone zoo_wide_large $L hyper_md_no_hypernet wide_large "$LARGE" hyper_md.wide_mid_fresh7 ;;
  hyper_md|cascade)
    # shellcheck source=zoo/head_and_cascade.sh
    . zoo/head_and_cascade.sh
    HEAD_EXPERIMENT=zoo_wide_large head_and_cascade wide_large runs/curve/large_from_mid7/stage1/final.ckpt 3 $L "${THREADS:-2}" "$1" ;;
  *) echo "usage: bash zoo/train_zoo_wide_large.sh stage1|nd_alone|hyper_md|cascade" >&2; exit 2 ;;
esac
