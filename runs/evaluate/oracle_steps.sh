#!/usr/bin/env bash
# The oracle search with exact iteration counts and midpoint rounds (hypermd/evaluation/oracle.py, commit 63f467e:
# BNF / GNF iterations scored at every count up to 2000 from one run per setting; two midpoint rounds on sigma_r,
# lamb and the smoothers' steps) on the five published pairs, beside the default model, in a run folder of its own
# (runs/evaluate/wide keeps the ladder search of docs/results.md until its synthetic and high-noise cases are rerun:
# the CAD parts run thousands of filter iterations per setting). A measurement of the baselines: nothing is chosen on it.
set -euo pipefail
python -m hypermd.evaluate methods=[noisy,bnf,gnf,taubin,laplacian,hyper_md.route_rms_high4_cascade] tune=search tuned_methods=[bnf,gnf,taubin,laplacian] '~testsets.synthetic' run_dir=runs/evaluate/steps jobs=2 pictures=false progress=false report=docs/results_pairs_oracle_steps.md
