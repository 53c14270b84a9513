#!/usr/bin/env bash
# The held-out training cases against the filters of the exact oracle search (commit 63f467e: BNF / GNF iteration
# counts scored at every count up to 2000, midpoint rounds), into a record of its own (the ladder search's record,
# hyper_md.wide_mid_p125_cascade_search.json, has no method identities and is not resumed); smallest meshes first;
# resumable (the record is written after every filter of every case): run it again to go on.
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
for mesh in cad_flange_000012_s0 organic_blob_000007_s0 dragon mechanical2 cad nefertiti; do
  python benchmarks/heldout_filters.py --model hyper_md.wide_mid_p125_cascade --tune search --meshes $mesh \
    --out runs/heldout_filters/hyper_md.wide_mid_p125_cascade_exact.json
done
date
