# Real and procedural meshes as one source: the shared training meshes, then the synthetic ones.
_target_: hypermd.data.sources.MixedSource
sources:
  - _target_: hypermd.data.sources.FolderSource
    path: ${oc.env:HYPERMD_MESHES,'../shared/meshes'}/train
  - _target_: hypermd.data.sources.SyntheticSource
    n_shapes: 16
    seed: 0
