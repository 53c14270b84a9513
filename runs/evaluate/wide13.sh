#!/usr/bin/env bash
# The test-set rows of the new default line (docs/loss.md, zoo/train_zoo_wide_mid_p125.sh): the default
# hyper_md.wide_mid_p125_cascade, its first network hyper_md.wide_mid_p125 and its N_D alone
# hyper_md_no_hypernet.wide_mid_cont8_p125 on the paper's test sets (synthetic + published pairs), the first two on
# the high-noise table; one lane of one thread (the other core trains zoo/train_zoo_wide_mid_p125_ablation.sh).
# The pages are rewritten afterwards by the commands in their headers (every other record reused).
set -u
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
R=runs/evaluate/wide
E="python -m hypermd.evaluate run_dir=$R pictures=false progress=false"
date
$E methods=[noisy,hyper_md.wide_mid_p125_cascade,hyper_md.wide_mid_p125,hyper_md_no_hypernet.wide_mid_cont8_p125] testsets=paper
date
$E methods=[noisy,hyper_md.wide_mid_p125_cascade,hyper_md.wide_mid_p125] testsets=high_noise
date
