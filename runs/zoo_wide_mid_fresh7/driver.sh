#!/usr/bin/env bash
# Waits for the running stage1_long fit (PID $1) to end, then runs the head + cascade on its N_D.
set -euo pipefail
while kill -0 "$1" 2>/dev/null; do sleep 30; done
test -f runs/curve/mid_cont7_fresh/stage1/final.ckpt
export HYPERMD_CACHE=/work/cache
bash zoo/train_zoo_wide_mid_fresh.sh hyper_md_long
