#!/usr/bin/env bash
# After the default's retune with the facet gate (python -m hypermd.publish --retune hyper_md.wide_mid_fresh7_cascade
# --iterations 2 --grid refine_iterations=0,4,8,16 refine_sigma_r=0.1 refine_flat_angle=5.0 refine_light_ratio=0,2.75
# network_facet_angle=0,4,6,8,12,16 --test ../shared/meshes/test): the default's test-set rows with its new schedule,
# two lanes of one thread each (the published pairs and the high-noise table; the synthetic tables), then both pages
# rewritten by the commands in their headers (every other record reused).
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
R=runs/evaluate/wide C=hyper_md.wide_mid_fresh7_cascade
E="python -m hypermd.evaluate run_dir=$R pictures=false progress=false"
{
  $E methods=[noisy,$C] testsets=paper '~testsets.synthetic'
  $E methods=[noisy,$C] testsets=high_noise
} > $R.models11p.log 2>&1 &
$E methods=[noisy,$C] testsets=paper '~testsets.published' > $R.models11s.log 2>&1
wait
for page in docs/results.md docs/results_wide_high_noise.md; do
  command=$(sed -n '/^```bash$/{n;p;q}' "$page")
  case "$command" in "python -m hypermd.evaluate "*) ;; *) echo "$page: no evaluate command in its header" >&2; exit 1 ;; esac
  eval "$command" >> $R.report11.log 2>&1
done
date
