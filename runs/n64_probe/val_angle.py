"""One-off probe: stage-1 validation E_a of an N_D checkpoint on the learning curve's validation facets, at any patch size.

    python runs/n64_probe/val_angle.py CKPT [OVERRIDE ...]
    python runs/n64_probe/val_angle.py runs/curve/mid_cont7_fresh/stage1/final.ckpt model.kwargs.preset=mid data.noise.copies=3
    python runs/n64_probe/val_angle.py runs/curve/mid_cont7_fresh/stage1/final.ckpt model.kwargs.preset=mid data.noise.copies=3 data.nodes=64 data.ring=3

Composes ``fit`` with ``experiment=learning_curve`` and the overrides, opens (or builds) its patch cache, loads the
checkpoint's N_D into the stage-1 module and runs Lightning's ``validate``; the number ``fit`` logs as ``val/angle``.
EdgeConv, pooling and the head do not depend on the node count, so an N_D trained on 32-node patches runs on 64-node
ones unchanged.

Two subsets. ``own``: the run's ``data.val_max_patches`` subset of this cache, what its ``fit`` validates on. A cache
of another patch size holds the same centre facets (mesh, noisy copy, facet) but in another row order, so that subset
is another random sample of the population, not the same facets (the sampling spread of a 32k mean is about 0.05
degree here, as large as the effects measured). ``matched``: the rows of this cache whose (mesh, copy, facet) are the
32-node learning curve's subset (the same overrides without data.nodes / data.ring): the same targets as every
learning-curve number, so the two read against each other exactly.
"""

import sys
from pathlib import Path

import hydra
import lightning as L
import numpy as np
from hydra import compose, initialize_config_dir

from hypermd import fit
from hypermd.data.datamodule import PatchDataset
from hypermd.export import load_net_weights

checkpoint, overrides = Path(sys.argv[1]), sys.argv[2:]


def datamodule_of(words: list[str]):
    with initialize_config_dir(str(Path("conf").resolve()), version_base=None):
        cfg = compose("fit", overrides=["experiment=learning_curve", *words])
    data = hydra.utils.instantiate(cfg.data)
    data.setup("fit")
    return cfg, data


def keys(data, rows: np.ndarray | None = None) -> np.ndarray:
    """(mesh, noisy copy, facet) of the cache's rows (all of them by default) packed into one int64 each."""
    fields = data.arrays.fields
    mesh, copy, facet = (np.asarray(fields[name] if rows is None else fields[name][rows]).astype(np.int64) for name in ("mesh", "copy", "facet"))
    return (mesh << 40) | (copy << 24) | facet


cfg, datamodule = datamodule_of(overrides)
module = fit._module(cfg, 1)
load_net_weights(module.net, checkpoint)
trainer = L.Trainer(accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False)
own = trainer.validate(module, datamodule=datamodule, verbose=False)[0]["val/angle"]
print(f"{checkpoint} {' '.join(overrides)}: val/angle {own:.4f} on its own {len(datamodule.val_dataset)} val patches", flush=True)

plain = [w for w in overrides if not w.startswith(("data.nodes=", "data.ring="))]
if plain != overrides:
    _, reference = datamodule_of(plain)
    wanted = keys(reference, reference.val_dataset.index)
    rows = np.flatnonzero(np.isin(keys(datamodule), wanted))  # ascending, as the datamodule keeps its rows
    assert len(rows) == len(wanted), f"{len(rows)} of the {len(wanted)} reference facets found"
    datamodule.val_dataset = PatchDataset(datamodule.arrays, rows, datamodule.val_dataset.meshes)
    matched = trainer.validate(module, datamodule=datamodule, verbose=False)[0]["val/angle"]
    print(f"{checkpoint} {' '.join(overrides)}: val/angle {matched:.4f} on the {len(rows)} facets of the 32-node subset", flush=True)
