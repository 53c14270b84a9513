#!/usr/bin/env bash
# What ran after stage 3 of the both N_D's full head (2026-12-24, second session), in order: the retune and the
# cascade side by side (one thread each), then the irregular-connectivity held-out benchmark of both new entries and
# the noise-route measurements (the Gaussian 0.2 held-out cases of the two cascades; runs/noise_route/route.py).
set -euo pipefail
export OMP_NUM_THREADS=1
while pgrep -f "train_zoo_wide_mid_both.sh hyper_md" > /dev/null; do sleep 20; done
bash zoo/train_zoo_wide_mid_both.sh retune &
bash zoo/train_zoo_wide_mid_both.sh cascade &
wait
M="hyper_md.wide_mid_both hyper_md.wide_mid_both_cascade"
L=runs/irregular
# shellcheck disable=SC2086
python benchmarks/irregular_heldout.py models $L/models_flipped_e.json --connectivity flipped --models $M > $L/models_flipped_e.log 2>&1 &
# shellcheck disable=SC2086
python benchmarks/irregular_heldout.py models $L/models_graded_e.json --connectivity graded --models $M > $L/models_graded_e.log 2>&1 &
wait
# shellcheck disable=SC2086
python benchmarks/irregular_heldout.py models $L/models_regular_e.json --connectivity regular --models $M > $L/models_regular_e.log 2>&1 &
python runs/noise_route/route.py measure hyper_md.wide_mid_p125_cascade hyper_md.paper_mid_300k > runs/noise_route/measure_cascade.log 2>&1
python runs/noise_route/route.py measure hyper_md.wide_mid_both_cascade hyper_md.paper_mid_300k > runs/noise_route/measure_both_cascade.log 2>&1
wait
echo after_stage3 done
