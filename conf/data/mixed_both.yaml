# data=mixed plus 16 procedural shapes both as generated and flipped, training only (conf/data/source/mixed_both.yaml).
defaults:
  - common
  - source: mixed_both
  - _self_
