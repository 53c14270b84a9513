# GCN-Denoiser's optimisation (Adam, lr 1e-4, 24 epochs, batch 256; the project's notes on GCN-Denoiser's code), for the `paper` preset on a GPU:
#   python -m hypermd.fit model=hyper_md model.kwargs.preset=paper stages=paper trainer=gpu data.batch_size=256
stage1: {epochs: 24, lr: 1.0e-4, weight_decay: 0.0, loss: mse, loss_power: 1.0}
stage2: {epochs: 8, lr: 1.0e-4, batch_size: 256, weight_decay: 0.0, loss: mse, loss_power: 1.0}
stage3: {epochs: 8, lr: 1.0e-4, batch_size: 256, weight_decay: 0.0, loss: mse, loss_power: 1.0}
# loss: mse (the paper's) or distance (mean per-patch distance, E_a-aligned, to the power loss_power in [1, 2];
# hypermd/lit/base.py, docs/loss.md).
# The optional cascade (stage=cascade): a copy of the trained net, every parameter, fine-tuned on patches of the
# first network's output after `first_iterations` iterations, on `copies_per_mesh` of each mesh's noisy copies
# (null: all; spread over the noise levels); samples_per_epoch null keeps data.samples_per_epoch. `use_by_default`
# is the exported model's stored `cascade` (denoise runs the second network unless --no-cascade).
cascade: {epochs: 3, lr: 1.0e-4, weight_decay: 0.0, first_iterations: 1, copies_per_mesh: 2, samples_per_epoch: null, use_by_default: true, loss: mse, loss_power: 1.0}
