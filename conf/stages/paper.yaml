# GCN-Denoiser's optimisation (Adam, lr 1e-4, 24 epochs, batch 256; the project's notes on GCN-Denoiser's code), for the `paper` preset on a GPU:
#   python -m hypermd.fit model=hyper_md model.kwargs.preset=paper stages=paper trainer=gpu data.batch_size=256
stage1: {epochs: 24, lr: 1.0e-4, weight_decay: 0.0}
stage2: {epochs: 8, lr: 1.0e-4, batch_size: 256, weight_decay: 0.0}
stage3: {epochs: 8, lr: 1.0e-4, batch_size: 256, weight_decay: 0.0}
