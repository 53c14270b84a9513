# conf/data/source/mixed_irregular.yaml with the 16 extra shapes twice, as generated and flipped (the same geometry
# in both connectivities), training only: whether the flipped shapes' gain on irregular meshes costs regular ones
# when the regular shapes stay in the data.
_target_: hypermd.data.sources.MixedSource
sources:
  - _target_: hypermd.data.sources.FolderSource
    path: ${oc.env:HYPERMD_MESHES,'../shared/meshes'}/train
  - _target_: hypermd.data.sources.SyntheticSource
    n_shapes: 16
    seed: 0
  - _target_: hypermd.data.sources.SyntheticSource
    n_shapes: 16
    seed: 2
    train_only: true
  - _target_: hypermd.data.sources.SyntheticSource
    n_shapes: 16
    seed: 2
    irregular: 0.5
    train_only: true
