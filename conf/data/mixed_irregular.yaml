# data=mixed plus 16 procedural shapes with irregular connectivity, training only (conf/data/source/mixed_irregular.yaml).
defaults:
  - common
  - source: mixed_irregular
  - _self_
