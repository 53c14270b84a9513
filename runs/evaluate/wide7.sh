#!/usr/bin/env bash
# After zoo/train_zoo_wide_mid_copies2.sh cascade: the test-set rows of the N_D continued on two copies
# (runs/curve/mid_cont3_copies2): the cascade, hyper_md, its control head and N_D alone, each with its zoo schedule.
# The rows (control head, its seed-1 rerun, N_D alone) were measured with hyper_md.wide_mid_long2's schedule; where
# hyper_md.wide_mid_copies2's own search chose another, they are first remeasured with its schedule
# (publish --retune --schedule-from, on the held-out training meshes), so that the rows compare networks, not schedules.
# Two lanes of one thread each; each evaluate call writes only its own test set's records.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
T=${HYPERMD_MESHES:-../shared/meshes}/test
R=runs/evaluate/wide L=runs/zoo_wide_mid_copies2
C=hyper_md.wide_mid_copies2_cascade H=hyper_md.wide_mid_copies2
G=gcn_denoiser_head_retrained.wide_mid_copies2 N=hyper_md_no_hypernet.wide_mid_copies2 S=${G}_seed1
E="python -m hypermd.evaluate run_dir=$R pictures=false progress=false"
SAME=$(python -c "
from hypermd import zoo
from hypermd.inference import Schedule
e = zoo.entries()
print(int(Schedule.from_mapping(e['$H'].denoise) == Schedule.from_mapping(e['$N'].denoise)))")
retune() { python -m hypermd.publish --retune $1 --schedule-from $H --test "$T" >> $L/retune_rows.log 2>&1; }
echo "same schedule as the rows: $SAME"
(
  $E methods=[noisy,$C] testsets=paper '~testsets.published'
  $E methods=[noisy,$H] testsets=paper '~testsets.published'
  [ "$SAME" = 1 ] || retune $S
  while [ -e $L/.retune_n_running ]; do sleep 20; done
  $E methods=[noisy,$N] testsets=paper '~testsets.published'
) > $R.models7s.log 2>&1 &
(
  if [ "$SAME" != 1 ]; then touch $L/.retune_n_running; retune $N; rm -f $L/.retune_n_running; retune $G; fi
  $E methods=[noisy,$C] testsets=paper '~testsets.synthetic'
  $E methods=[noisy,$C] testsets=high_noise
  $E methods=[noisy,$G] testsets=paper '~testsets.published'
  $E methods=[noisy,$H,$N,$G] testsets=paper '~testsets.synthetic'
) > $R.models7p.log 2>&1 &
wait
date
