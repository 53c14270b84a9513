# hypermd.data.synthetic's procedural shapes, 8 CAD-like and 8 organic.
_target_: hypermd.data.sources.SyntheticSource
n_shapes: 16
seed: 0
min_faces: 5000
max_faces: 30000
