# The zoo's mixed source (the 14 shared training meshes, then the 16 procedural ones of seed 0) plus 16 procedural
# shapes of seed 2 with random edge flips (hypermd.data.synthetic.irregular: edge-length spread about 0.3 of the
# mean instead of 0.1, a quarter of the vertices at valence 6 instead of 97 %), training only: the validation split
# is the mixed source's own. A regular control of the same shapes: data.source.sources.2.irregular=0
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
    train_only: true
