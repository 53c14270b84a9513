# python -m hypermd.prepare data=shared   (or data=synthetic, data=folder data.source.path=...)
# Builds the patch cache of the data configuration, or reports that it is reused.
defaults:
  - data: synthetic
  - noise: paper
  - override hydra/job_logging: stdout
  - _self_

hydra:
  output_subdir: null   # nothing to keep: the cache is the product
  run:
    dir: .
