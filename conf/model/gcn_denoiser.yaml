# GCN-Denoiser as the paper's baseline: N_D alone, trained on all patches (stage 1 only).
defaults:
  - hyper_md
  - _self_

name: gcn_denoiser
denoise:
  iterations: 3     # the zoo's validated value for gcn_denoiser (zoo/index.json)
  vertex_iterations: 10
