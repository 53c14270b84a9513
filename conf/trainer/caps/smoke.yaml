# Limits outside the trainer that trainer=smoke sets (merged at the top level): a smoke run takes about a
# minute from a clean cache, most of it building the (smaller) patch cache.
features:
  max_patches: 2048     # stage-2/3 features of at most 2048 training patches (validation: 512)
data:
  faces_per_mesh: 1024  # patches kept per noisy mesh in the cache (the default is 4096)
