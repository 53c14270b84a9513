# data=mixed plus 16 procedural shapes graded in size and flipped, training only (conf/data/source/mixed_graded.yaml).
defaults:
  - common
  - source: mixed_graded
  - _self_
