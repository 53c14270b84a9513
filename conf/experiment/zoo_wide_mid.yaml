# @package _global_
# The zoo's `*.wide_mid` models: zoo_wide_cpu's data, noise and head stages with the `mid` preset
# (about 3x the cpu preset's FLOP per patch). Stage 1 is the `mid` learning-curve run's (same data,
# N_D and stage-1 settings, so the stage-1 store entry it leaves is reused; docs/learning_curve.md).
#   python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md       (and hyper_md_no_hypernet)
defaults:
  - zoo_wide_cpu
  - _self_

model:
  kwargs:
    preset: mid
hydra:
  run:
    dir: ${hypermd_run_dir:${hydra.overrides.task},'runs/zoo_wide_mid/${model.name}'}