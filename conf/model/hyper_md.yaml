# Hyper-MD (section 3): N_D, 12 category candidates of M_NI, and the hypernetwork N_M.
# `kwargs` go to hypermd.models.create_model(name, **kwargs); width overrides of the preset go there too.
name: hyper_md
kwargs:
  preset: cpu
# Denoising defaults stored with the exported model (outer iterations x vertex updates each).
denoise:
  iterations: 4     # the zoo's validated value for Hyper-MD (zoo/index.json, chosen by publish --retune)
  vertex_iterations: 10
