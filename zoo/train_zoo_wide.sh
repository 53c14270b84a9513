#!/usr/bin/env bash
# Trains and publishes the zoo's `*.wide_cpu` models with the project's own fit, on a 2-core CPU.
# Run from the repository root:  bash zoo/train_zoo_wide.sh  (logs in runs/zoo_wide/*.log).
# Stage 1 (N_D) is the learning-curve run's (experiment=learning_curve model.kwargs.preset=cpu, which
# stores it in the stage-1 store); every variant reuses it. Schedules (network iterations + guided
# refinement) are chosen on the held-out training meshes; the ablations take hyper_md's.
set -euo pipefail
mkdir -p runs/zoo_wide
T=${HYPERMD_MESHES:-../shared/meshes}/test
fit() { OMP_NUM_THREADS=1 python -m hypermd.fit experiment=zoo_wide_cpu model="$1" > "runs/zoo_wide/$1.log" 2>&1; }
publish() { OMP_NUM_THREADS=1 python -m hypermd.publish "runs/zoo_wide/$1" --tag wide_cpu --no-tune "${@:2}" >> runs/zoo_wide/publish.log 2>&1; }

fit gcn_denoiser
( fit hyper_md; fit hyper_md_no_coarse; fit hyper_md_no_fine ) &
( fit hyper_md_no_alpha_n; fit hyper_md_no_alpha_g; fit hyper_md_no_hypernet ) &
wait
for m in gcn_denoiser hyper_md hyper_md_no_coarse hyper_md_no_fine hyper_md_no_alpha_n hyper_md_no_alpha_g hyper_md_no_hypernet; do
  publish "$m"
done
export OMP_NUM_THREADS=1
python -m hypermd.publish --retune hyper_md.wide_cpu --test "$T" >> runs/zoo_wide/publish.log 2>&1 &
python -m hypermd.publish --retune gcn_denoiser.wide_cpu --test "$T" >> runs/zoo_wide/publish_gcn.log 2>&1 &
wait
python -m hypermd.publish --retune hyper_md_no_hypernet.wide_cpu hyper_md_no_coarse.wide_cpu hyper_md_no_fine.wide_cpu \
  hyper_md_no_alpha_n.wide_cpu hyper_md_no_alpha_g.wide_cpu --schedule-from hyper_md.wide_cpu --test "$T" >> runs/zoo_wide/publish.log 2>&1
python -c "from hypermd import zoo; [print(n, zoo.entries()[n].metrics.get('mean_E_a')) for n in zoo.list('*.wide_cpu')]"
