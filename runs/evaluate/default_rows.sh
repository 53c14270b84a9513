#!/usr/bin/env bash
# The test-set rows of one zoo model after its schedule changed: bash runs/evaluate/default_rows.sh MODEL TAG.
# Two lanes of one thread each (the published pairs and the high-noise table; the synthetic tables), then
# docs/results.md and docs/results_wide_high_noise.md rewritten by the commands in their headers (every other record
# reused). Logs: runs/evaluate/wide.modelsTAGp.log, wide.modelsTAGs.log, wide.reportTAG.log.
set -u
C=${1:?usage: default_rows.sh MODEL TAG} T=${2:?usage: default_rows.sh MODEL TAG}
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
R=runs/evaluate/wide
E="python -m hypermd.evaluate run_dir=$R pictures=false progress=false"
{
  $E methods=[noisy,$C] testsets=paper '~testsets.synthetic'
  $E methods=[noisy,$C] testsets=high_noise
} > $R.models${T}p.log 2>&1 &
$E methods=[noisy,$C] testsets=paper '~testsets.published' > $R.models${T}s.log 2>&1
wait
for page in docs/results.md docs/results_wide_high_noise.md; do
  command=$(sed -n '/^```bash$/{n;p;q}' "$page")
  case "$command" in "python -m hypermd.evaluate "*) ;; *) echo "$page: no evaluate command in its header" >&2; exit 1 ;; esac
  eval "$command" >> $R.report${T}.log 2>&1
done
date
