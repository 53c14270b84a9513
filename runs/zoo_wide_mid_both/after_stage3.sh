#!/usr/bin/env bash
# What ran after stage 3 of the both N_D's full head (2026-12-24, second session): the retune and the cascade side
# by side (one thread each). What came next is runs/paper_noise/chain_full.sh.
set -euo pipefail
export OMP_NUM_THREADS=1
while pgrep -f "train_zoo_wide_mid_both.sh hyper_md" > /dev/null; do sleep 20; done
bash zoo/train_zoo_wide_mid_both.sh retune &
bash zoo/train_zoo_wide_mid_both.sh cascade &
wait
