#!/usr/bin/env bash
# Table 3 on the default's N_D (zoo/train_zoo_wide_mid_p125_ablation.sh): the 300k-feature hyper_md, its four head
# ablations and the control on the paper's test sets (synthetic + published pairs), one lane of one thread, run as
# the models are published: bash runs/evaluate/wide14.sh NAME [NAME ...]. docs/results.md is rewritten afterwards
# by the command in its header (every other record reused).
set -u
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
M=$(IFS=,; echo "$*")
date
python -m hypermd.evaluate run_dir=runs/evaluate/wide pictures=false progress=false "methods=[noisy,$M]" testsets=paper
date
