# GCN-Denoiser as the paper's baseline: N_D alone, trained on all patches (stage 1 only).
defaults:
  - hyper_md
  - _self_

name: gcn_denoiser
# hyper_md's schedule (conf/model/hyper_md.yaml); gcn_denoiser's own schedule search has not been run.
denoise:
  iterations: 3
  vertex_iterations: 10
  refine_iterations: 3
  refine_sigma_r: 0.2
  refine_radius: 2.0
  refine_vertex_iterations: 16
