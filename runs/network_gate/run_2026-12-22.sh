#!/usr/bin/env bash
# The network's early stop (Schedule.network_light_ratio) searched with the refinement on the held-out *training*
# meshes of hyper_md.wide_mid_fresh_cascade (never the test set; refinement steps up to 32, past the 16 at the edge
# of the model's own search), in two single-thread lanes: the five smaller
# held-out meshes; nefertiti (100k faces), then 8 procedural shapes of generator seed 1 (no zoo run trained on it).
# Analysis: python benchmarks/selection_criterion.py --merge runs/network_gate/*.json
cd /work/main; . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
M=hyper_md.wide_mid_fresh_cascade O=runs/network_gate
G="refine_iterations=0,4,8,16,24,32 refine_sigma_r=0.1 refine_flat_angle=5 refine_light_ratio=0,2.75 network_light_ratio=0,0.5,0.75,1,1.25,1.5,2,2.5,3"
S="nice -n 5 python benchmarks/selection_criterion.py $M --iterations 2 --grid $G"
$S --meshes cad dragon mechanical2 organic_blob_000007_s0 cad_flange_000012_s0 --out $O/$M.five.json > $O/five.log 2>&1 &
{ $S --meshes nefertiti --out $O/$M.nefertiti.json > $O/nefertiti.log 2>&1
  $S --meshes none --fresh 8 --out $O/$M.fresh8.json > $O/fresh8.log 2>&1; } &
wait
date
