# A directory of clean meshes (obj/off/ply/stl), trained on with the noise protocol (noise=paper | wide).
# With source.noisy_path set, each mesh is paired with noisy meshes in the CNR layout
# (original/NAME.obj with noisy/NAME_n1.obj ... or noisy/NAME_noisy.obj) and trained on those
# instead of synthetic noise, e.g.
#   data=folder data.source.path=CNR/Synthetic/train/original data.source.noisy_path=CNR/Synthetic/train/noisy
defaults:
  - common
  - source: folder
  - _self_
