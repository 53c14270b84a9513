# Per-stage optimisation, sized for a laptop CPU with the `cpu` model preset.
# Stage 1 trains N_D on patch batches (batch size: data.batch_size); stages 2 and 3 train heads on cached M_FE features.
stage1: {epochs: 6, lr: 2.0e-3, weight_decay: 0.0, loss: mse, loss_power: 1.0}
stage2: {epochs: 6, lr: 5.0e-4, batch_size: 1024, weight_decay: 0.0, loss: mse, loss_power: 1.0}
stage3: {epochs: 6, lr: 1.0e-3, batch_size: 1024, weight_decay: 0.0, loss: mse, loss_power: 1.0}
# loss: mse (the paper's) or distance (mean per-patch distance, E_a-aligned, to the power loss_power in [1, 2];
# hypermd/lit/base.py, docs/loss.md).
# The optional cascade (stage=cascade): a copy of the trained net, every parameter, fine-tuned on patches of the
# first network's output after `first_iterations` iterations, on `copies_per_mesh` of each mesh's noisy copies
# (null: all; spread over the noise levels); samples_per_epoch null keeps data.samples_per_epoch. `use_by_default`
# is the exported model's stored `cascade` (denoise runs the second network unless --no-cascade).
cascade: {epochs: 3, lr: 2.0e-4, weight_decay: 0.0, first_iterations: 1, copies_per_mesh: 2, samples_per_epoch: null, use_by_default: true, loss: mse, loss_power: 1.0}
