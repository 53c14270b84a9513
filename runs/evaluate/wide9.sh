#!/usr/bin/env bash
# After zoo/train_zoo_wide_mid_fresh.sh hyper_md (or its cascade step): the test-set rows of the N_D continued on new
# noise every epoch (runs/curve/mid_cont6_fresh): the cascade, hyper_md and N_D alone, each with its zoo schedule.
# N_D alone (hyper_md_no_hypernet.wide_mid_fresh_cont6, on the same stage 1) was measured with hyper_md.wide_mid_fresh's
# schedule; should that entry's schedule change, N_D alone is first remeasured with it (publish --retune --schedule-from),
# so that the rows compare networks, not schedules. Two lanes of one thread each (the cascade's rows; the other two
# models'); each evaluate call writes only its own records. Then runs/evaluate/wide9_report.sh rewrites the pages.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
T=${HYPERMD_MESHES:-../shared/meshes}/test
R=runs/evaluate/wide L=runs/zoo_wide_mid_fresh
C=hyper_md.wide_mid_fresh_cascade H=hyper_md.wide_mid_fresh N=hyper_md_no_hypernet.wide_mid_fresh_cont6
E="python -m hypermd.evaluate run_dir=$R pictures=false progress=false"
SAME=$(python -c "
from hypermd import zoo
from hypermd.inference import Schedule
e = zoo.entries()
print(int(Schedule.from_mapping(e['$H'].denoise) == Schedule.from_mapping(e['$N'].denoise)))")
echo "same schedule as N_D alone: $SAME"
{
  $E methods=[noisy,$C] testsets=paper '~testsets.synthetic'
  $E methods=[noisy,$C] testsets=high_noise
  $E methods=[noisy,$C] testsets=paper '~testsets.published'
} > $R.models9c.log 2>&1 &
{
  [ "$SAME" = 1 ] || python -m hypermd.publish --retune $N --schedule-from $H --test "$T" >> $L/retune_rows.log 2>&1
  $E methods=[noisy,$H,$N] testsets=paper '~testsets.synthetic'
  $E methods=[noisy,$H] testsets=paper '~testsets.published'
  $E methods=[noisy,$N] testsets=paper '~testsets.published'
} > $R.models9hn.log 2>&1
wait
date
