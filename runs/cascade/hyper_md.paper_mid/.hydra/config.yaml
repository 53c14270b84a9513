stage: cascade
init_from: hyper_md.paper_mid
init_widen: false
reuse_stage1: true
stage1_store: ${oc.env:HYPERMD_CACHE,${oc.env:HOME}/.cache/hypermd}/stage1
features:
  max_patches: 300000
seed: 0
threads: 1
compile: false
run_dir: runs/cascade/hyper_md.paper_mid
model:
  name: gcn_denoiser
  kwargs:
    preset: mid
  denoise:
    iterations: 3
    vertex_iterations: 10
    refine_iterations: 3
    refine_sigma_r: 0.2
    refine_radius: 2.0
    refine_vertex_iterations: 16
data:
  _target_: hypermd.data.datamodule.PatchDataModule
  cache_dir: ${oc.env:HYPERMD_CACHE,'~/.cache/hypermd'}
  faces_per_mesh: 4096
  nodes: 32
  ring: 2
  category: null
  batch_size: 256
  val_fraction: 0.2
  balance: category
  samples_per_epoch: 100000
  val_max_patches: 32768
  num_workers: 0
  build_workers: 1
  seed: 0
  progress: true
  fresh:
    patches_per_mesh: null
    first_copy: null
    workers: 1
  source:
    _target_: hypermd.data.sources.MixedSource
    sources:
    - _target_: hypermd.data.sources.FolderSource
      path: ${oc.env:HYPERMD_MESHES,'../shared/meshes'}/train
    - _target_: hypermd.data.sources.SyntheticSource
      n_shapes: 16
      seed: 0
  noise:
    _target_: hypermd.data.sources.NoiseProtocol
    gaussian_levels:
    - 0.1
    - 0.2
    - 0.3
    impulsive_fractions:
    - 0.1
    - 0.2
    - 0.3
    copies: 3
    direction: normal
    seed: 0
trainer:
  _target_: lightning.pytorch.Trainer
  accelerator: cpu
  devices: 1
  precision: 32-true
  max_epochs: null
  log_every_n_steps: 20
  num_sanity_val_steps: 0
  enable_progress_bar: true
  deterministic: false
logger:
  _target_: lightning.pytorch.loggers.TensorBoardLogger
  save_dir: ${run_dir}
  name: tensorboard
  default_hp_metric: false
callbacks:
  checkpoint:
    _target_: lightning.pytorch.callbacks.ModelCheckpoint
    monitor: val/angle
    mode: min
    save_top_k: 1
    filename: best-{epoch:02d}
    enable_version_counter: false
  last:
    _target_: lightning.pytorch.callbacks.ModelCheckpoint
    save_last: true
    save_top_k: 0
    every_n_train_steps: 200
  lr_monitor:
    _target_: lightning.pytorch.callbacks.LearningRateMonitor
    logging_interval: step
  summary:
    _target_: hypermd.lit.summary.StageSummary
  progress:
    _target_: hypermd.lit.progress.RunProgressBar
    refresh_rate: 20
stages:
  stage1:
    epochs: 40
    lr: 0.002
    weight_decay: 0.0
    loss: mse
    loss_power: 1.0
  stage2:
    epochs: 8
    lr: 0.0005
    batch_size: 1024
    weight_decay: 0.0
    loss: mse
    loss_power: 1.0
  stage3:
    epochs: 8
    lr: 0.001
    batch_size: 1024
    weight_decay: 0.0
    loss: mse
    loss_power: 1.0
  cascade:
    epochs: 5
    lr: 0.0002
    weight_decay: 0.0
    first_iterations: 1
    copies_per_mesh: 2
    samples_per_epoch: null
    use_by_default: true
    loss: distance
    loss_power: 1.25
