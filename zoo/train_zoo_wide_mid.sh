#!/usr/bin/env bash
# Trains and publishes the zoo's `*.wide_mid` models with the project's own fit, on a 2-core CPU.
# Run from the repository root:  bash zoo/train_zoo_wide_mid.sh  (logs in runs/zoo_wide_mid/*.log).
# Stage 1 (N_D, mid preset) is the learning-curve run's (experiment=learning_curve model.kwargs.preset=mid,
# which stores it in the stage-1 store: HYPERMD_CACHE must hold that store). gcn_denoiser is that N_D
# alone; hyper_md adds stages 2 and 3. Each model's schedule (refinement at 2 network iterations, the
# count both wide_cpu models chose) is searched on its own held-out training meshes.
set -euo pipefail
mkdir -p runs/zoo_wide_mid
T=${HYPERMD_MESHES:-../shared/meshes}/test
export OMP_NUM_THREADS=1
fit() { python -m hypermd.fit experiment=zoo_wide_mid model="$1" > "runs/zoo_wide_mid/$1.log" 2>&1; }
publish() {
  python -m hypermd.publish "runs/zoo_wide_mid/$1" --tag wide_mid --no-tune >> "runs/zoo_wide_mid/publish_$1.log" 2>&1
  python -m hypermd.publish --retune "$1.wide_mid" --iterations 2 --test "$T" >> "runs/zoo_wide_mid/publish_$1.log" 2>&1
}
( fit gcn_denoiser && publish gcn_denoiser ) &
( fit hyper_md && publish hyper_md ) &
wait
