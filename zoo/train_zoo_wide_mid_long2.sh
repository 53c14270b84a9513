#!/usr/bin/env bash
# hyper_md on the twice-continued mid N_D (learning curve runs/curve/mid_cont2: 30 more epochs, warm restart at
# 3e-4; validation E_a 7.76 -> 7.65), then its cascaded second network, each with its schedule searched on the
# held-out training meshes (publish --retune; the test set only measures).
# The stage 1 is reused from the stage-1 store (key 2be6e0f2dc6b1e18, the learning curve's own continuation).
# On a machine whose store lost it, seed it with the committed file:
#   mkdir -p "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1"
#   cp runs/curve/mid_cont2/stage1/final.ckpt "${HYPERMD_CACHE:-$HOME/.cache/hypermd}/stage1/2be6e0f2dc6b1e18.ckpt"
# Run from the repository root:  bash zoo/train_zoo_wide_mid_long2.sh   (logs in runs/zoo_wide_mid_long2/).
# An interrupted run resumes by running this again (each fit resumes its run folder's last.ckpt).
set -euo pipefail
export OMP_NUM_THREADS=1
T=${HYPERMD_MESHES:-../shared/meshes}/test
L=runs/zoo_wide_mid_long2
CONT="init_from=runs/curve/mid_cont/stage1/final.ckpt stages.stage1.epochs=30 stages.stage1.lr=3e-4"
mkdir -p $L
python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md $CONT hydra.run.dir=$L/hyper_md >> $L/hyper_md.log 2>&1
python -m hypermd.publish $L/hyper_md --tag wide_mid_long2 --no-tune >> $L/publish.log 2>&1
python -m hypermd.publish --retune hyper_md.wide_mid_long2 --iterations 2 --test "$T" >> $L/publish.log 2>&1
python -m hypermd.fit experiment=zoo_wide_mid stage=cascade init_from=hyper_md.wide_mid_long2 data.build_workers=1 \
  stages.cascade.epochs=5 threads=1 run_dir=runs/cascade/hyper_md.wide_mid_long2 >> $L/cascade.log 2>&1
python -m hypermd.publish runs/cascade/hyper_md.wide_mid_long2 --tag wide_mid_long2_cascade >> $L/publish.log 2>&1
# The cascade's schedule: the first network's refinement settings (its full search above), its step counts and the
# noise-adaptive gate (refine_light_ratio) on and off: the full grid with the gate would cost about 50 CPU-minutes.
GRID=$(python -c "
from hypermd import zoo
d = zoo.entries()['hyper_md.wide_mid_long2'].denoise
print(f\"refine_iterations=0,4,8,16 refine_sigma_r={d['refine_sigma_r']} refine_flat_angle={d['refine_flat_angle']} refine_light_ratio=0,2.75\")")
python -m hypermd.publish --retune hyper_md.wide_mid_long2_cascade --iterations 2 --grid $GRID --test "$T" >> $L/publish.log 2>&1
python runs/zoo_wide_mid_long2/backfill_start_chain.py
