# About a minute from a clean cache, for tests and CI: a few batches per stage, every real code path.
# Also caps the stage-2/3 features and the patch cache (trainer/caps/smoke.yaml).
defaults:
  - cpu
  - caps/smoke@_global_
  - _self_

max_epochs: 1
limit_train_batches: 3
limit_val_batches: 2
log_every_n_steps: 1
enable_progress_bar: false
