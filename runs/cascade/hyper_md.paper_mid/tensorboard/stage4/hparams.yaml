model: hyper_md
model_kwargs:
  preset: mid
lr: 0.0002
weight_decay: 0.0
betas:
- 0.9
- 0.999
patch:
  nodes: 32
  ring: 2
denoise:
  iterations: 2
  vertex_iterations: 10
  refine_iterations: 16
  refine_sigma_r: 0.1
  refine_radius: 2.0
  refine_vertex_iterations: 16
  nodes: 32
  ring: 2
  refine_flat_angle: 5.0
  refine_light_ratio: 2.75
compiled: false
loss: distance
loss_power: 1.25
