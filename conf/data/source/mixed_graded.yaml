# conf/data/source/mixed_irregular.yaml with the 16 extra shapes graded before their flips
# (hypermd.data.synthetic.irregular.grade: refined towards three random centres to 0.35 of their edge length, face
# areas spanning about 0.3-3 of the median as in sharp_sphere and julius; then the same flips), training only.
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
    irregular: 0.5
    grading: 0.35
    train_only: true
