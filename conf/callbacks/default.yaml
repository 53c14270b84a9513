# Built for every stage; the fit code points every ModelCheckpoint's `dirpath` at <run dir>/stage<k>.
checkpoint:           # the best epoch by validation angle
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  monitor: val/angle
  mode: min
  save_top_k: 1
  filename: "best-{epoch:02d}"
  enable_version_counter: false   # a resumed run replaces its best file instead of adding best-*-v1.ckpt
last:                 # last.ckpt every 200 steps too, so a killed run resumes losing little
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  save_last: true
  save_top_k: 0
  every_n_train_steps: 200
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
summary:              # one line per stage module: trained here, or frozen and trained in which stage
  _target_: hypermd.lit.summary.StageSummary
progress:
  _target_: hypermd.lit.progress.RunProgressBar   # stage k of n, epoch e of E, stage and run ETA
  refresh_rate: 20
