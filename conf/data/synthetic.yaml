# Procedural training meshes (hypermd.data.synthetic): no download needed.
defaults:
  - common
  - source: synthetic
  - _self_
