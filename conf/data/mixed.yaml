# The 14 shared training meshes and the 16 procedural ones together (30 meshes; the zoo's default data).
defaults:
  - common
  - source: mixed
  - _self_
