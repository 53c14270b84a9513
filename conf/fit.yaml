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

# null runs every stage the model needs; 1, 2 or 3 runs that stage only (with init_from for 2 and 3); a list,
# e.g. [2,3] with init_from=STAGE1.ckpt, runs those consecutive stages on one feature extraction;
# cascade trains GCN-Denoiser's second network on the first one's output (hypermd/cascade.py, stages.cascade).
stage: null
# Checkpoint of the previous stage, for `stage=2` / `stage=3`; for `stage=cascade` the first network
# (a zoo name or model file; default: run_dir/model.pt).
init_from: null
# With init_from a stage-1 checkpoint of a narrower N_D (e.g. the mid preset's) and a wider model.kwargs.preset:
# start the wider N_D as the narrower one, new units near zero (hypermd/models/widen.py), instead of from scratch.
init_widen: false
# Reuse a finished stage 1 with the same N_D, data and stage-1 settings from the shared store
# (all Hyper-MD ablations and gcn_denoiser train the same N_D in stage 1).
reuse_stage1: true
stage1_store: ${oc.env:HYPERMD_CACHE,${oc.env:HOME}/.cache/hypermd}/stage1
# Stages 2 and 3 train on frozen M_FE features of at most this many training patches (validation: a quarter).
features:
  max_patches: 150000
seed: 0
# Torch threads for training; null: the cores not busy when the run starts (cores minus the 1-minute
# load average, at least 1, capped by OMP_NUM_THREADS): a thread sharing its core with another busy
# process stalls every operator (issue #13), so a busy 2-core machine trains faster on one thread.
threads: null
# Stage 1 through torch.compile (the EdgeConv training path; eager with a warning if compiling fails):
# 1.4x the eager patches/s on one CPU thread after 30-40 s of compiling (docs/speed.md). Off by default:
# the compile time is most of a smoke run, and a run resumed with another setting would change its float32
# rounding and its CPU-minutes per epoch (the x axis of the learning curves) midway.
compile: false
# Every artefact of a run goes here; rerunning with the same run_dir resumes it.
run_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    # a new folder per run; `run_dir=PATH` (resume) logs into that run instead of leaving a stray folder
    dir: ${hypermd_run_dir:${hydra.overrides.task},'outputs/fit/${model.name}/${now:%Y-%m-%d_%H-%M-%S}'}
  # a resumed run keeps the original .hydra/config.yaml (publish reads it) and records its own below it
  output_subdir: ${hypermd_hydra_subdir:${hydra.overrides.task},'${now:%Y-%m-%d_%H-%M-%S}'}
  help:
    app_name: hypermd.fit
    header: |
      python -m hypermd.fit [OVERRIDES]: train a registered model through its stages and export model.pt.

      Hyper-MD runs stage 1 (N_D on patches), stage 2 (the 12 category heads on cached features) and
      stage 3 (the hypernetwork); gcn_denoiser runs stage 1 only. Everything of a run lands in
      outputs/fit/<model>/<time>/ (checkpoints, TensorBoard logs, summary.json, model.pt).

      Common overrides:
        model=hyper_md | gcn_denoiser | hyper_md_no_*     which model (conf/model)
        data=synthetic | shared | folder data.source.path=DIR   training meshes (default: procedural)
        trainer=cpu | gpu | ddp | smoke                    smoke: about a minute, a few batches per stage
        stages.stage1.epochs=N  data.samples_per_epoch=N   shorter or longer runs
        run_dir=outputs/fit/hyper_md/<time>                resume an interrupted run
        compile=true                                       stage 1 through torch.compile (about 1.4x on CPU)
        stage=2 init_from=PATH.ckpt                        one stage from a checkpoint
        stage=[2,3] init_from=STAGE1.ckpt                  the head's stages on a given N_D (one feature extraction)
        model.kwargs.preset=large init_from=STAGE1.ckpt init_widen=true   a wider N_D grown from a narrower one
        stage=cascade init_from=ZOO_NAME|MODEL.pt          a second network on the first's output (model.pt with both)
        experiment=zoo_shared_cpu                          the zoo's recipe
        hydra/launcher=slurm -m ...                        submit to SLURM (pip install "hypermd[cluster]")
      Errors are one line; add --debug for the traceback.
    footer: |
      Every key above can be overridden as key=value; see conf/ (README: "The main job").
    template: |
      ${hydra.help.header}
      == Config groups (group=option) ==
      $APP_CONFIG_GROUPS

      == Config ==
      $CONFIG

      ${hydra.help.footer}
  sweep:
    dir: multirun/fit/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${model.name}
  job:
    chdir: false
