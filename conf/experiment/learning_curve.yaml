# @package _global_
# Learning-curve runs (issue: training to convergence, measured): stage 1 of N_D on the mixed source
# (14 shared + 16 procedural meshes) with the wide noise range, validation E_a logged every epoch of
# 100k patches on a fixed 32k-patch subset of the 6 held-out meshes; a cosine schedule over the whole budget.
#   OMP_NUM_THREADS=1 python -m hypermd.fit experiment=learning_curve model.kwargs.preset=cpu
#   OMP_NUM_THREADS=1 python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid
# Resume an interrupted one with run_dir=runs/curve/<preset>; draw the curves with benchmarks/learning_curve.py.
defaults:
  - override /data: mixed
  - override /noise: wide
  - override /trainer: cpu
  - override /model: gcn_denoiser

data:
  samples_per_epoch: 100000
  val_max_patches: 32768
stages:
  stage1: {epochs: 40, lr: 2.0e-3, weight_decay: 0.0}
hydra:
  run:
    dir: ${hypermd_run_dir:${hydra.overrides.task},'runs/curve/${model.kwargs.preset}'}