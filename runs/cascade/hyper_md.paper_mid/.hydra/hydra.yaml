hydra:
  run:
    dir: ${hypermd_run_dir:${hydra.overrides.task},'runs/zoo_wide_mid/${model.name}'}
  sweep:
    dir: multirun/fit/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${model.name}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: hypermd.fit
    header: "python -m hypermd.fit [OVERRIDES]: train a registered model through its\
      \ stages and export model.pt.\n\nHyper-MD runs stage 1 (N_D on patches), stage\
      \ 2 (the 12 category heads on cached features) and\nstage 3 (the hypernetwork);\
      \ gcn_denoiser runs stage 1 only. Everything of a run lands in\noutputs/fit/<model>/<time>/\
      \ (checkpoints, TensorBoard logs, summary.json, model.pt).\n\nCommon overrides:\n\
      \  model=hyper_md | gcn_denoiser | hyper_md_no_*     which model (conf/model)\n\
      \  data=synthetic | shared | folder data.source.path=DIR   training meshes (default:\
      \ procedural)\n  trainer=cpu | gpu | ddp | smoke                    smoke: about\
      \ a minute, a few batches per stage\n  stages.stage1.epochs=N  data.samples_per_epoch=N\
      \   shorter or longer runs\n  run_dir=outputs/fit/hyper_md/<time>          \
      \      resume an interrupted run\n  compile=true                           \
      \            stage 1 through torch.compile (about 1.4x on CPU)\n  stage=2 init_from=PATH.ckpt\
      \                        one stage from a checkpoint\n  stage=[2,3] init_from=STAGE1.ckpt\
      \                  the head's stages on a given N_D (one feature extraction)\n\
      \  model.kwargs.preset=large init_from=STAGE1.ckpt init_widen=true   a wider\
      \ N_D grown from a narrower one\n  stage=cascade init_from=ZOO_NAME|MODEL.pt\
      \          a second network on the first's output (model.pt with both)\n  experiment=zoo_shared_cpu\
      \                          the zoo's recipe\n  hydra/launcher=slurm -m ... \
      \                       submit to SLURM (pip install \"hypermd[cluster]\")\n\
      Errors are one line; add --debug for the traceback.\n"
    footer: 'Every key above can be overridden as key=value; see conf/ (README: "The
      main job").

      '
    template: '${hydra.help.header}

      == Config groups (group=option) ==

      $APP_CONFIG_GROUPS


      == Config ==

      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: RUN
  searchpath: []
  callbacks: {}
  output_subdir: ${hypermd_hydra_subdir:${hydra.overrides.task},'${now:%Y-%m-%d_%H-%M-%S}'}
  overrides:
    hydra:
    - hydra.mode=RUN
    task:
    - experiment=zoo_wide_mid
    - data=mixed
    - noise=paper
    - data.noise.copies=3
    - stage=cascade
    - init_from=hyper_md.paper_mid
    - data.build_workers=1
    - stages.cascade.epochs=5
    - threads=1
    - stages.cascade.loss=distance
    - stages.cascade.loss_power=1.25
    - run_dir=runs/cascade/hyper_md.paper_mid
  job:
    name: fit
    chdir: false
    override_dirname: data.build_workers=1,data.noise.copies=3,data=mixed,experiment=zoo_wide_mid,init_from=hyper_md.paper_mid,noise=paper,run_dir=runs/cascade/hyper_md.paper_mid,stage=cascade,stages.cascade.epochs=5,stages.cascade.loss=distance,stages.cascade.loss_power=1.25,threads=1
    id: ???
    num: ???
    config_name: fit
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /work/main/runs/cascade/hyper_md.paper_mid
    choices:
      experiment: zoo_wide_mid
      stages: default
      callbacks: default
      logger: tensorboard
      trainer: cpu
      noise: paper
      data: mixed
      data/source: mixed
      model: gcn_denoiser
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
