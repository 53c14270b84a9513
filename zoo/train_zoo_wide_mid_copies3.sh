#!/usr/bin/env bash
# The next point of the data curve (docs/learning_curve.md): the default's N_D (runs/curve/mid_cont3_copies2, two
# noisy copies per level) continued 30 more epochs of 100k patches, warm restart at 3e-4, on three noisy copies per
# level (data.noise.copies=3: 3.84M distinct training patches; copies 0 and 1 are the noise of before, so a third of
# the data is new). The patch cache (about 8 GB) is built from scratch, since its key covers all copies. Its
# validation patches are the copies=3 config's subset of the 6 held-out training meshes.
# Run from the repository root (logs in runs/zoo_wide_mid_copies3/):
#   bash zoo/train_zoo_wide_mid_copies3.sh stage1     the N_D (runs/curve/mid_cont4_copies3)
#   bash zoo/train_zoo_wide_mid_copies3.sh nd_alone   that N_D alone as a zoo row, hyper_md_no_hypernet.wide_mid_copies3
#                                                      (taken from the stage-1 store, nothing trained after stage 1),
#                                                      measured on the held-out cases with hyper_md.wide_mid_copies2's
#                                                      schedule, as hyper_md_no_hypernet.wide_mid_copies2 (5.907)
#   bash zoo/train_zoo_wide_mid_copies3.sh hyper_md   hyper_md's stages 2 + 3 over every cached training patch (3.84M
#                                                      features; about 190 CPU-minutes on one thread, so two threads),
#                                                      then its schedule search beside its cascade's fit, the cascade's
#                                                      publish and grid retune, as zoo/train_zoo_wide_mid_copies2.sh
#   bash zoo/train_zoo_wide_mid_copies3.sh cascade    the same from the search on, for a machine that has the entry
#                                                      hyper_md.wide_mid_copies3 but not its run folder
#   bash zoo/train_zoo_wide_mid_copies3.sh control    the control head beside it, gcn_denoiser_head_retrained.wide_mid_copies3:
#                                                      N_D's own head, 16 epochs over the same 3.84M features (hyper_md's
#                                                      8 + 8), measured with hyper_md.wide_mid_copies3's schedule, as
#                                                      zoo/train_zoo_wide_mid_copies2_rows.sh (the hypernetwork's table)
# The fit resumes its run folder when run again, so an interrupted run goes on by running the same line.
# (2026-12-21: N_D alone measured 5.795 held out against the two-copy N_D's 5.907, so the third copy paid. The
# hyper_md step's stages 2 + 3 ran the next session, which could not hold its search and cascade: it published
# hyper_md.wide_mid_copies3 with hyper_md.wide_mid_copies2's schedule (runs/zoo_wide_mid_copies3/after_fit_2026-12-21.sh);
# `cascade` is the next step.)
set -euo pipefail
export OMP_NUM_THREADS=1
L=runs/zoo_wide_mid_copies3
T=${HYPERMD_MESHES:-../shared/meshes}/test
CONT="data.noise.copies=3 init_from=runs/curve/mid_cont3_copies2/stage1/final.ckpt stages.stage1.epochs=30 stages.stage1.lr=3e-4"
mkdir -p $L
case "${1:-}" in
  stage1)
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $CONT threads=1 \
      hydra.run.dir=runs/curve/mid_cont4_copies3 >> $L/stage1.log 2>&1 ;;
  nd_alone)
    # shellcheck source=zoo/nd_alone.sh
    . zoo/nd_alone.sh
    nd_alone zoo_wide_mid $L hyper_md_no_hypernet wide_mid_copies3 "$CONT" hyper_md.wide_mid_copies2 ;;
  hyper_md|cascade)
    # shellcheck source=zoo/head_and_cascade.sh
    . zoo/head_and_cascade.sh
    head_and_cascade wide_mid_copies3 runs/curve/mid_cont4_copies3/stage1/final.ckpt 3 $L 2 "$1" ;;
  control)
    python -m hypermd.fit experiment=zoo_wide_mid model=gcn_denoiser_head_retrained data.noise.copies=3 stage=2 \
      stages.stage2.epochs=16 features.max_patches=null init_from=runs/curve/mid_cont4_copies3/stage1/final.ckpt threads=2 \
      hydra.run.dir=$L/gcn_denoiser_head_retrained >> $L/gcn_denoiser_head_retrained.log 2>&1
    python -m hypermd.publish $L/gcn_denoiser_head_retrained --tag wide_mid_copies3 --no-tune >> $L/publish_control.log 2>&1
    python -m hypermd.publish --retune gcn_denoiser_head_retrained.wide_mid_copies3 --schedule-from hyper_md.wide_mid_copies3 \
      --test "$T" >> $L/publish_control.log 2>&1
    python runs/zoo_wide_mid_long2/backfill_start_chain.py ;;
  *) echo "usage: bash zoo/train_zoo_wide_mid_copies3.sh stage1|nd_alone|hyper_md|cascade|control" >&2; exit 2 ;;
esac
