"""Probe: does averaging stage-1 snapshots of one run lower the validation angle (a free inference-time gain)?

Validation as fit's val/angle (the copies=3 cache's fixed held-out subset, one network pass), for each
snapshot and for the uniform average of their weights (BatchNorm running statistics averaged too, then
optionally re-estimated on training batches). Run from the repository root:
    OMP_NUM_THREADS=1 python runs/swa_probe/probe.py RUN_DIR CKPT [CKPT ...]
"""

import sys
from pathlib import Path

import hydra
import torch
from omegaconf import OmegaConf

from hypermd.atomic import load_torch
from hypermd.lit import STAGES
from hypermd.models import decode_normal

torch.set_num_threads(1)
run = Path(sys.argv[1])
ckpts = [Path(p) for p in sys.argv[2:]]
cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
data = hydra.utils.instantiate(cfg.data)
data.setup("fit")
module = STAGES[1](model=cfg.model.name, model_kwargs=dict(cfg.model.kwargs))
net = module.net


def angle(state) -> float:
    net.load_state_dict(state)
    net.eval()
    total, n = 0.0, 0
    with torch.inference_mode():
        for batch in data.val_dataloader():
            out = decode_normal(module.predict(batch))
            cos = (out * batch["target"]).sum(-1).clamp(-1, 1)
            total += torch.rad2deg(torch.acos(cos)).sum().item()
            n += len(cos)
    return total / n


states = []
for path in ckpts:
    sd = load_torch(path, allow_unsealed=True)["state_dict"]
    sd = {k[len("net."):]: v for k, v in sd.items() if k.startswith("net.")}
    states.append(sd)
    print(f"{path}: {angle(sd):.4f}", flush=True)
avg = {k: (sum(s[k].double() for s in states) / len(states)).to(states[0][k].dtype) if states[0][k].is_floating_point() else states[0][k] for k in states[0]}
print(f"average of {len(states)}: {angle(avg):.4f}", flush=True)
