# Hyper-MD (section 3): N_D, 12 category candidates of M_NI, and the hypernetwork N_M.
# `kwargs` go to hypermd.models.create_model(name, **kwargs); width overrides of the preset go there too.
name: hyper_md
kwargs:
  preset: cpu
# Denoising defaults stored with the exported model (outer iterations x vertex updates each).
# The denoising schedule stored in the exported model.pt: hyper_md.shared_cpu's (paper noise), chosen by
# `python -m hypermd.publish --retune` on held-out training meshes: 3 network iterations, then 3 guided
# refinement steps at sigma_r 0.2. For noise=wide the zoo's choice is 2 + 8 at sigma_r 0.1
# (model.denoise.iterations=2 model.denoise.refine_iterations=8 model.denoise.refine_sigma_r=0.1).
denoise:
  iterations: 3
  vertex_iterations: 10
  refine_iterations: 3
  refine_sigma_r: 0.2
  refine_radius: 2.0
  refine_vertex_iterations: 16
