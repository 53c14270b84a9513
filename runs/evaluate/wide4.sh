#!/usr/bin/env bash
# The oracle-tuned baselines on the synthetic test set, cheapest first (GNF's grid costs minutes per case).
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1
R=runs/evaluate/wide
while pgrep -f "methods=\[noisy,bnf,gnf,taubin,laplacian\] tune=grid" > /dev/null; do sleep 20; done
for m in taubin,laplacian bnf gnf; do
  date; python -m hypermd.evaluate methods=[noisy,$m] tune=grid tuned_methods=[$m] testsets=paper '~testsets.published' run_dir=$R pictures=false progress=false >> $R.baselines4.log 2>&1 || echo "$m failed"
done
date
