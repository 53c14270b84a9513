#!/usr/bin/env bash
# Where should the default's network stop: after 1 pass or after 2 of 3? The early stop's light count searched
# (network_light_iterations=1,2) with its ratio, at 2 and 3 passes, the default's facet gate (12) and refinement, on
# its six held-out *training* meshes and 8 procedural shapes of generator seed 1 (never the test set), two lanes of
# one thread. Analysis: python benchmarks/selection_criterion.py --merge runs/light_count/*.json
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
M=hyper_md.wide_mid_fresh7_cascade O=runs/light_count
G="refine_iterations=0,16 refine_sigma_r=0.1 refine_flat_angle=5 refine_light_ratio=2.75 network_facet_angle=12 network_light_ratio=0,0.5,1,1.5,2,2.5,3,4,6 network_light_iterations=1,2"
S="python benchmarks/selection_criterion.py $M --iterations 2 3 --grid $G"
$S --meshes cad dragon mechanical2 organic_blob_000007_s0 cad_flange_000012_s0 --out $O/five.json > $O/five.log 2>&1 &
{ $S --meshes nefertiti --out $O/nefertiti.json > $O/nefertiti.log 2>&1
  $S --meshes none --fresh 8 --out $O/fresh8.json > $O/fresh8.log 2>&1; } &
wait
date
