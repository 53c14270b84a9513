#!/usr/bin/env bash
# The default's N_D trained on more distinct data: stage 1 continued from runs/curve/mid_cont2 (the default's stage 1,
# trained on one noisy copy per level) for 30 more epochs of 100k patches, warm restart at 3e-4, on two noisy copies
# per level (data.noise.copies=2: 2.56M distinct training patches instead of 1.28M; copy 0 is the noise of before).
# Its validation patches are the copies=2 config's subset, so its curve starts from what mid_cont2's N_D scores there
# (python benchmarks/alpha_sensitivity.py hyper_md_no_hypernet.wide_mid_long2 --patches-of hyper_md.wide_mid_long2_copies2).
# Then, as for the default (zoo/train_zoo_wide_mid_long2.sh, zoo/train_zoo_wide_mid_long2_head4x.sh hyper_md_dataall):
# hyper_md's stages 2 + 3 over every cached training patch, its schedule searched on the held-out training meshes,
# the cascade and its schedule (the test set only measures).
# Run from the repository root:  bash zoo/train_zoo_wide_mid_copies2.sh [stage1|cascade]   (logs in
# runs/zoo_wide_mid_copies2/; `stage1` stops after the N_D, `cascade` starts after hyper_md's fit and publish, at the
# schedule search and the cascade, from the zoo entry hyper_md.wide_mid_copies2, for a machine that has the entry but
# not the run folder). Each fit resumes its run folder when run again, so an interrupted run goes on by running the
# same line. (2026-12-20: the fit and the publish ran, then the search was stopped for lack of session time and the
# entry measured with hyper_md.wide_mid_long2's schedule, publish --retune --schedule-from, as the table rows of
# zoo/train_zoo_wide_mid_copies2_rows.sh are; `bash zoo/train_zoo_wide_mid_copies2.sh cascade` goes on from there.)
# hyper_md's stages start from the committed N_D itself (stage=[2,3] init_from=...), so a new machine needs no
# stage-1 store entry. (That N_D's checkpoint carries the CPU time of mid_cont2, its start, but not of mid_cont2's
# own chain, mid_cont and mid: runs/zoo_wide_mid_long2/backfill_start_chain.py must add those 104.1 CPU-minutes to
# the entries, as it does for the *.wide_mid_long2 ones.)
set -euo pipefail
export OMP_NUM_THREADS=1
L=runs/zoo_wide_mid_copies2
CONT="data.noise.copies=2 init_from=runs/curve/mid_cont2/stage1/final.ckpt stages.stage1.epochs=30 stages.stage1.lr=3e-4"
mkdir -p $L
[ "${1:-}" = cascade ] || python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $CONT threads=1 \
  hydra.run.dir=runs/curve/mid_cont3_copies2 >> $L/stage1.log 2>&1
[ "${1:-}" = stage1 ] && exit 0
# shellcheck source=zoo/head_and_cascade.sh
. zoo/head_and_cascade.sh
head_and_cascade wide_mid_copies2 runs/curve/mid_cont3_copies2/stage1/final.ckpt 2 $L 1 "${1:-}"
