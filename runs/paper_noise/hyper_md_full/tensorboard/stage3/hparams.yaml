model: hyper_md
model_kwargs:
  preset: mid
lr: 0.001
weight_decay: 0.0
betas:
- 0.9
- 0.999
patch:
  nodes: 32
  ring: 2
denoise:
  iterations: 3
  vertex_iterations: 10
  refine_iterations: 3
  refine_sigma_r: 0.2
  refine_radius: 2.0
  refine_vertex_iterations: 16
compiled: false
loss: distance
loss_power: 1.25
