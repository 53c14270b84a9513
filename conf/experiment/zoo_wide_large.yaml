# @package _global_
# The zoo's `*.wide_large` models: zoo_wide_cpu's data, noise and head stages with the `large` preset (between mid
# and paper; hypermd/models/presets.py). Their stage 1 is grown from the mid line's last N_D with init_widen=true
# (runs/curve/large_from_mid7, zoo/train_zoo_wide_large.sh stage1), so it is found in the stage-1 store only with
# that run's settings; the head's stages take it with init_from=.
#   python -m hypermd.fit experiment=zoo_wide_large model=hyper_md 'stage=[2,3]' init_from=runs/curve/large_from_mid7/stage1/final.ckpt
defaults:
  - zoo_wide_cpu
  - _self_

model:
  kwargs:
    preset: large
hydra:
  run:
    dir: ${hypermd_run_dir:${hydra.overrides.task},'runs/zoo_wide_large/${model.name}'}
