#!/usr/bin/env bash
# This session's additions to runs/evaluate/wide: the oracle-tuned baselines on the paper test sets (published
# pairs first), then every *.wide_cpu model on the paper test sets. The report command is in docs/results.md.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1
R=runs/evaluate/wide
B="methods=[noisy,bnf,gnf,taubin,laplacian] tune=grid tuned_methods=[bnf,gnf,taubin,laplacian] run_dir=$R pictures=false progress=false"
date; nice -n 10 python -m hypermd.evaluate $B testsets=paper '~testsets.synthetic' > $R.baselines2.log 2>&1 || echo baselines published failed
date; nice -n 10 python -m hypermd.evaluate $B testsets=paper >> $R.baselines2.log 2>&1 || echo baselines synthetic failed
date
