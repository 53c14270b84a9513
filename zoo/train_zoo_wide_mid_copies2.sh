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
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_copies2
CONT="data.noise.copies=2 init_from=runs/curve/mid_cont2/stage1/final.ckpt stages.stage1.epochs=30 stages.stage1.lr=3e-4"
mkdir -p $L
[ "${1:-}" = cascade ] || python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $CONT threads=1 \
  hydra.run.dir=runs/curve/mid_cont3_copies2 >> $L/stage1.log 2>&1
[ "${1:-}" = stage1 ] && exit 0
if [ "${1:-}" != cascade ]; then
python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md data.noise.copies=2 'stage=[2,3]' \
  init_from=runs/curve/mid_cont3_copies2/stage1/final.ckpt features.max_patches=null threads=1 \
  hydra.run.dir=$L/hyper_md >> $L/hyper_md.log 2>&1
python -m hypermd.publish $L/hyper_md --tag wide_mid_copies2 --no-tune >> $L/publish.log 2>&1
fi
# the first network's schedule search on one core (about 38 minutes), beside its cascade's training on the other: the
# cascade's first pass (one network iteration, no refinement) depends on neither
python -m hypermd.publish --retune hyper_md.wide_mid_copies2 --iterations 2 --test "$T" >> $L/retune.log 2>&1 &
RETUNE=$!
python -m hypermd.fit experiment=zoo_wide_mid stage=cascade init_from=hyper_md.wide_mid_copies2 data.build_workers=1 \
  stages.cascade.epochs=5 threads=1 run_dir=runs/cascade/hyper_md.wide_mid_copies2 >> $L/cascade.log 2>&1
python -m hypermd.publish runs/cascade/hyper_md.wide_mid_copies2 --tag wide_mid_copies2_cascade >> $L/publish.log 2>&1
wait $RETUNE
GRID=$(python -c "
from hypermd import zoo
d = zoo.entries()['hyper_md.wide_mid_copies2'].denoise
print(f\"refine_iterations=0,4,8,16 refine_sigma_r={d['refine_sigma_r']} refine_flat_angle={d['refine_flat_angle']} refine_light_ratio=0,2.75\")")
python -m hypermd.publish --retune hyper_md.wide_mid_copies2_cascade --iterations 2 --grid $GRID --test "$T" >> $L/publish.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py
