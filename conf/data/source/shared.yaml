# The 14 clean training meshes of ../shared/meshes/train (or $HYPERMD_MESHES/train).
defaults:
  - folder
  - _self_
path: ${oc.env:HYPERMD_MESHES,'../shared/meshes'}/train
