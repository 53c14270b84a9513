#!/usr/bin/env bash
# Every *.wide_cpu model on the paper test sets (synthetic 6 meshes x 3 levels + the 5 published pairs), into runs/evaluate/wide.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1
R=runs/evaluate/wide
M="methods=[noisy,hyper_md.wide_cpu,gcn_denoiser.wide_cpu,hyper_md_no_hypernet.wide_cpu,hyper_md_no_coarse.wide_cpu,hyper_md_no_fine.wide_cpu,hyper_md_no_alpha_n.wide_cpu,hyper_md_no_alpha_g.wide_cpu]"
date; nice -n 10 python -m hypermd.evaluate $M testsets=paper run_dir=$R pictures=false progress=false > $R.models3.log 2>&1 || echo models failed
date
