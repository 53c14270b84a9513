#!/usr/bin/env bash
# What ran (2026-12-24, second session): after the both N_D's retune and cascade, the irregular-connectivity
# held-out benchmark of its cascade (flipped and graded side by side, one thread each), then the paper-range N_D at
# the default's recipe (zoo/train_zoo_paper_mid.sh full, two threads alone on the machine).
set -euo pipefail
export OMP_NUM_THREADS=1
while pgrep -f "train_zoo_wide_mid_both.sh" > /dev/null; do sleep 20; done
L=runs/irregular
for c in flipped graded; do
  python benchmarks/irregular_heldout.py models $L/models_${c}_e.json --connectivity $c --models hyper_md.wide_mid_both_cascade \
    > $L/models_${c}_e.log 2>&1 &
done
wait
bash zoo/train_zoo_paper_mid.sh full
echo chain_full done
