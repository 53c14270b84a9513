#!/usr/bin/env bash
# Stop 31: the default's held-out cases against the oracle-tuned filters, every held-out mesh but nefertiti (100k
# faces, 46 % of the held-out faces; next session), on one thread beside the zoo training.
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
python benchmarks/heldout_filters.py --model hyper_md.wide_mid_copies3_cascade \
  --meshes cad dragon mechanical2 organic_blob_000007_s0 cad_flange_000012_s0
date
