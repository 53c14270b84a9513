# @package _global_
# The zoo's `*.shared_cpu` models: the `cpu` preset trained on the 14 shared training meshes
# (../shared/meshes/train, or $HYPERMD_MESHES/train) with the paper's noise protocol, on this project's 2-core CPU.
#   python -m hypermd.fit experiment=zoo_shared_cpu model=gcn_denoiser
#   python -m hypermd.fit experiment=zoo_shared_cpu model=hyper_md          (reuses the stage 1 above)
defaults:
  - override /data: shared
  - override /trainer: cpu

data:
  samples_per_epoch: 150000
stages:
  stage1: {epochs: 10, lr: 2.0e-3, weight_decay: 0.0}
  stage2: {epochs: 8, lr: 5.0e-4, batch_size: 1024, weight_decay: 0.0}
  stage3: {epochs: 8, lr: 1.0e-3, batch_size: 1024, weight_decay: 0.0}
hydra:
  run:
    dir: ${hypermd_run_dir:${hydra.overrides.task},'runs/zoo/${model.name}'}