# python -m hypermd.prepare data=shared   (or data=synthetic, data=folder data.source.path=...)
# Builds the patch cache of the data configuration, or reports that it is reused.
defaults:
  - data: synthetic
  - noise: paper
  - override hydra/job_logging: stdout
  - _self_

hydra:
  help:
    app_name: hypermd.prepare
    template: |
      python -m hypermd.prepare [OVERRIDES]: build the patch cache of a data configuration (fit builds it on demand).

      Prints the patches per Table 1 category, the bytes on disk and the time taken; a rerun reports the cache.

      Common overrides:
        data=synthetic | shared | mixed | folder data.source.path=DIR   which meshes
        noise=paper | wide            the noise protocol
        data.faces_per_mesh=N         patches kept per noisy mesh
        data.cache_dir=DIR            where the cache goes (or HYPERMD_CACHE)
      Errors are one line; add --debug for the traceback.

      == Config (override any key as key=value) ==
      $CONFIG
  output_subdir: null   # nothing to keep: the cache is the product
  run:
    dir: .
