#!/usr/bin/env bash
# wide3.sh restarted after the identity change (records migrated), as two processes: synthetic and published.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1
R=runs/evaluate/wide
M="methods=[noisy,hyper_md.wide_cpu,gcn_denoiser.wide_cpu,hyper_md_no_hypernet.wide_cpu,hyper_md_no_coarse.wide_cpu,hyper_md_no_fine.wide_cpu,hyper_md_no_alpha_n.wide_cpu,hyper_md_no_alpha_g.wide_cpu]"
python -m hypermd.evaluate $M testsets=paper '~testsets.published' run_dir=$R pictures=false progress=false > $R.models6s.log 2>&1 &
python -m hypermd.evaluate $M testsets=paper '~testsets.synthetic' run_dir=$R pictures=false progress=false > $R.models6p.log 2>&1 &
wait
date
