#!/usr/bin/env bash
# The arm `both` end to end (what ran, in order): its cache, stage 1, heads (zoo/train_zoo_wide_mid_irregular.sh).
set -euo pipefail
export OMP_NUM_THREADS=1
python -m hypermd.prepare data=mixed_both noise=wide data.noise.copies=3 data.build_workers=1 > runs/irregular/prepare_both.log 2>&1
bash zoo/train_zoo_wide_mid_irregular.sh stage1 both
bash zoo/train_zoo_wide_mid_irregular.sh heads both
