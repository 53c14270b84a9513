#!/usr/bin/env bash
# The default zoo model (hyper_md.wide_cpu_adaptive) on every test set (paper + high noise), into runs/evaluate/wide.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1
date; python -m hypermd.evaluate methods=[noisy,hyper_md.wide_cpu_adaptive] testsets=all run_dir=runs/evaluate/wide pictures=false progress=false > runs/evaluate/wide.adaptive.log 2>&1 || echo failed
date
