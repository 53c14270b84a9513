#!/usr/bin/env bash
# The held-out training cases against the filters searched past their grids (--tune search), smallest meshes first;
# resumable (the record is written after every filter of every case): run it again to go on.
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
for mesh in cad_flange_000012_s0 organic_blob_000007_s0 dragon mechanical2 cad nefertiti; do
  python benchmarks/heldout_filters.py --model hyper_md.wide_mid_p125_cascade --tune search --meshes $mesh
done
date
