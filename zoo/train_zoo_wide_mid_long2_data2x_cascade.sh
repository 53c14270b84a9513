#!/usr/bin/env bash
# The cascaded second network of hyper_md.wide_mid_long2_data2x (zoo/train_zoo_wide_mid_long2_head4x.sh
# hyper_md_data2x: stages 2 + 3 over 600k cached features), as zoo/train_zoo_wide_mid_long2.sh trains
# hyper_md.wide_mid_long2_cascade, and its schedule searched on the held-out training meshes over the first
# network's refinement settings, the step counts and the noise-adaptive gate (the test set only measures).
# Run from the repository root:  bash zoo/train_zoo_wide_mid_long2_data2x_cascade.sh  (logs in runs/zoo_wide_mid_long2_head4x/).
# The same for the first network trained over every cached training patch (train_zoo_wide_mid_long2_head4x.sh
# hyper_md_dataall):  bash zoo/train_zoo_wide_mid_long2_data2x_cascade.sh dataall  -> hyper_md.wide_mid_long2_dataall_cascade
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_long2_head4x
DATA=${1:-data2x}
case $DATA in data2x | dataall) ;; *) echo "unknown first network wide_mid_long2_$DATA (data2x or dataall)" >&2; exit 2 ;; esac
FIRST=hyper_md.wide_mid_long2_$DATA
python -m hypermd.fit experiment=zoo_wide_mid stage=cascade init_from=$FIRST data.build_workers=1 \
  stages.cascade.epochs=5 threads=1 run_dir=runs/cascade/$FIRST >> $L/cascade_$DATA.log 2>&1
python -m hypermd.publish runs/cascade/$FIRST --tag wide_mid_long2_${DATA}_cascade >> $L/publish_cascade_$DATA.log 2>&1
GRID=$(python -c "
from hypermd import zoo
d = zoo.entries()['$FIRST'].denoise
print(f\"refine_iterations=0,4,8,16 refine_sigma_r={d['refine_sigma_r']} refine_flat_angle={d['refine_flat_angle']} refine_light_ratio=0,2.75\")")
python -m hypermd.publish --retune $FIRST"_cascade" --iterations 2 --grid $GRID --test "$T" >> $L/publish_cascade_$DATA.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py
