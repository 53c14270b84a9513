#!/usr/bin/env bash
# How many steps should the refinement's light gate give? The default refines 16 steps, or 2 (refine_light_iterations)
# where the noise ratio is under 2.75; the creased held-out shapes want the full 16 at Gaussian 0.1 (1.53 against
# 1.76, docs/error_classes.md), the smooth procedural blob 2-4. Searched: light steps 2, 4, 8 and the light ratio
# 0 (off), 2, 2.75, 3.5 at the default's network schedule (3 passes, the third from ratio 4 or 6, facet gate 12), on
# its six held-out *training* meshes, 8 procedural shapes and 6 curved-and-creased shapes of generator seed 1 (never
# the test set), one lane of one thread. Analysis: the .txt next to the record.
cd "$(dirname "$0")/../.." && . /work/venv/bin/activate
export OMP_NUM_THREADS=1 HYPERMD_CACHE=${HYPERMD_CACHE:-/work/cache}
date
python benchmarks/selection_criterion.py hyper_md.wide_mid_p125_cascade --iterations 3 --fresh 8 --creased 6 \
  --grid refine_iterations=16 refine_sigma_r=0.1 refine_flat_angle=5 refine_light_ratio=0,2,2.75,3.5 \
  refine_light_iterations=2,4,8 network_facet_angle=12 network_light_ratio=4,6 network_light_iterations=2 \
  --out runs/light_steps/p125_cascade20.json
date
