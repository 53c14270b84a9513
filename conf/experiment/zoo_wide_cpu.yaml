# @package _global_
# The zoo's `*.wide_cpu` models: the `cpu` preset on the mixed source (14 shared + 16 procedural meshes)
# with the field's noise range (noise=wide: Gaussian 0.1-0.7, impulsive 10-60 %), 12-category balancing.
# Stage 1 is the learning-curve run's (same data, N_D and stage-1 settings, so the stage-1 store
# entry it left is reused; see docs/learning_curve.md for the budget); stages 2 and 3 train on
# 300k cached M_FE features.
#   python -m hypermd.fit experiment=zoo_wide_cpu model=hyper_md       (and every Table 3 ablation)
#   python -m hypermd.fit experiment=zoo_wide_cpu model=gcn_denoiser   (stage 1 only)
defaults:
  - learning_curve
  - _self_

features:
  max_patches: 300000
stages:
  stage2: {epochs: 8, lr: 5.0e-4, batch_size: 1024, weight_decay: 0.0}
  stage3: {epochs: 8, lr: 1.0e-3, batch_size: 1024, weight_decay: 0.0}
hydra:
  run:
    dir: ${hypermd_run_dir:${hydra.overrides.task},'runs/zoo_wide/${model.name}'}