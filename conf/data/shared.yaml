# The 14 shared training meshes (../shared/meshes/train, or $HYPERMD_MESHES/train).
defaults:
  - common
  - source: shared
  - _self_
