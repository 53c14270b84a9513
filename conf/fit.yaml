# python -m hypermd.fit model=hyper_md [data=shared] [trainer=gpu] [stage=2 init_from=PATH]
defaults:
  - _self_                  # first, so that an experiment's values override these
  - model: hyper_md
  - data: synthetic
  - noise: paper
  - trainer: cpu
  - logger: tensorboard
  - callbacks: default
  - stages: default
  - experiment: null

# null runs every stage the model needs; 1, 2 or 3 runs that stage only (with init_from for 2 and 3).
stage: null
# Checkpoint of the previous stage, for `stage=2` / `stage=3`.
init_from: null
# Reuse a finished stage 1 with the same N_D, data and stage-1 settings from the shared store
# (all Hyper-MD ablations and gcn_denoiser train the same N_D in stage 1).
reuse_stage1: true
stage1_store: ${oc.env:HYPERMD_CACHE,${oc.env:HOME}/.cache/hypermd}/stage1
# Stages 2 and 3 train on frozen M_FE features of at most this many training patches (validation: a quarter).
features:
  max_patches: 150000
seed: 0
# Every artefact of a run goes here; rerunning with the same run_dir resumes it.
run_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: outputs/fit/${model.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/fit/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${model.name}
  job:
    chdir: false
