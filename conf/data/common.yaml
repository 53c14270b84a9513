# Settings every data configuration shares (not a choice on its own: data=synthetic, shared, folder or mixed
# pick a source and include this). The noise protocol comes from the `noise` group (noise=paper | wide).
_target_: hypermd.data.datamodule.PatchDataModule
cache_dir: ${oc.env:HYPERMD_CACHE,'~/.cache/hypermd'}
faces_per_mesh: 4096   # patches kept per noisy mesh, spread over the 12 categories; null keeps all
nodes: 32             # N, facets per patch (GCN-Denoiser: 64; 32 runs 2.5x faster on a CPU)
ring: 2              # r of the vertex-sharing ring the nodes are chosen from (median 37-41 facets)
category: null         # 1..12 keeps one Table 1 category
batch_size: 256
val_fraction: 0.2      # share of meshes held out
balance: category      # none | category
samples_per_epoch: 150000  # patches drawn (class-balanced) per stage-1 epoch; null: every training patch once
val_max_patches: null # a fixed random subset of the validation patches; null keeps all
num_workers: 0
build_workers: 2
seed: 0
progress: true
# Stage 1 on new noise every epoch (hypermd/data/fresh.py): patches_per_mesh N category-stratified patches of
# every training mesh at every noise level, noisy copy number first_copy + epoch (null: noise.copies, the first
# the cache lacks), built one epoch ahead by `workers` processes; validation and the later stages' features
# stay on the cache. null: stage 1 draws from the cache.
fresh:
  patches_per_mesh: null
  first_copy: null
  workers: 1
