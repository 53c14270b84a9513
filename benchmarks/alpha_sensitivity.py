"""How much do a trained Hyper-MD's predictions depend on its angles? Validation E_a with alpha and category scrambled.

Run: ``python benchmarks/alpha_sensitivity.py MODEL [MODEL ...] [--patches N] [--out runs/alpha_sensitivity/NAME.json]``
(zoo names; each model's own validation patches, read from the patch cache its recorded data config names, which is
built when missing).

The issue's hypernetwork criterion compares ``hyper_md`` with ``hyper_md_no_hypernet``, whose gap mixes three things:
the category candidates, N_M's offsets, and simply the extra training the head gets. This measures what the trained
network does with its two inputs, at the patch level (one network pass, the number ``fit`` monitors as
``val/angle``), on the validation patches ``fit`` used (its ``data.val_max_patches`` subset of the held-out meshes'
patches; ``--patches N``: a seeded random N of them), each condition on the same M_FE features, so "as trained"
reproduces the run's last ``val/angle``:

* ``as trained``: alpha^n, alpha^g and the Table 1 category of every patch;
* ``alpha shuffled``: the angles of another patch of the subset (a random permutation), category kept: what N_M's
  fine-grained offsets contribute beyond the candidate;
* ``alpha at its median``: every patch gets the subset's median angles, category kept;
* ``alpha^n shuffled`` / ``alpha^g shuffled``: one column permuted;
* ``category shuffled``: the candidate of another patch, the angles kept (models with candidates);
* ``no offsets``: the candidates alone, N_M switched off (the stage-2 network of the same model).

Also per noise level of the cache (Gaussian 0.1 ... impulsive 0.6), as trained against alpha shuffled, since
alpha^n is there to adapt the network to the noise intensity. A model whose offsets the angles steer should lose
clearly more than the run-to-run spread when they are scrambled.

Result (``python benchmarks/alpha_sensitivity.py hyper_md.wide_mid_long2 hyper_md.wide_mid_long2_data2x
hyper_md.wide_mid_long2_dataall --out runs/alpha_sensitivity/wide_mid_long2_feature_budget.json``, about 2 minutes on
one thread; the printout beside it as ``.txt``): three hyper_md on the same stage 1 whose stages 2-3 trained 8 + 8
epochs over 300k, 600k and all 1.28M cached training features, on the 32,768 validation patches:

=====================  ======  ======  ======
condition              300k    600k    1.28M
=====================  ======  ======  ======
as trained             7.573   7.500   7.437
alpha shuffled         7.653   7.651   7.657
alpha at its median    7.597   7.550   7.536
alpha^n shuffled       7.645   7.623   7.613
alpha^g shuffled       7.593   7.543   7.510
category shuffled      8.029   8.016   8.012
no offsets             7.579   7.543   7.506
=====================  ======  ======  ======

N_M's offsets are steered by the angles (scrambling them is worse than no offsets at all) and what they add grows
with the features they train on: 0.006 degrees over the candidates at 300k, 0.043 at 600k, 0.069 at 1.28M, while
the cost of scrambled angles grows from 0.08 to 0.22 and alpha^g, nearly unused at 300k, starts to count. The
category candidates matter more (0.45-0.58 when scrambled). The offsets help at every noise level of the 1.28M
model (0.03-0.12 degrees), with no trend in the level (Gaussian mean 0.064, impulsive 0.073).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from hypermd import zoo
from hypermd.lit.features import extract_features, patch_batches
from hypermd.metrics import normal_angle_degrees
from hypermd.models.denoiser import decode_normal


def held_out_patches(entry: zoo.ZooEntry, patches: int | None, seed: int):
    """Batches of the model's validation patches (its recorded data config; at most ``patches`` of them, a seeded
    subset), the noise level of each patch in batch order, and the levels' names."""
    import hydra
    from omegaconf import OmegaConf

    config = OmegaConf.create(entry.config)["data"]
    data = hydra.utils.instantiate(config)
    data.setup("fit")
    val = data.val_dataset
    batches = patch_batches(val, 256, patches, seed)
    noise = hydra.utils.instantiate(config["noise"]).describe()
    # the cache's copy index runs over levels, then over the noisy copies of a level
    copies = np.asarray(val._arrays()["copy"][val.index[batches.index]], dtype=np.int64) // int(noise["copies"])
    levels = [f"{kind} {level:g}" for kind, level in noise["levels"]]
    return val, batches, copies, levels


@torch.inference_mode()
def angle_errors(net, h: torch.Tensor, target: torch.Tensor, alpha: torch.Tensor, category: torch.Tensor, offsets: bool = True) -> np.ndarray:
    """Per-patch angle (degrees) between the head's prediction on features ``h`` and ``target``."""
    out = torch.cat([net.head_forward(h[s : s + 8192], alpha[s : s + 8192], category[s : s + 8192], offsets) for s in range(0, len(h), 8192)])
    return normal_angle_degrees(decode_normal(out), target).numpy()


def measure(name: str, patches: int | None, seed: int, patches_of: str | None = None) -> dict:
    """Every condition of the module docstring for zoo model ``name`` (on ``patches_of``'s validation patches if given).

    A model without N_M (e.g. ``gcn_denoiser_head_retrained``, the control of a hyper_md row) gets "as trained" alone.
    """
    entry = zoo.entries()[patches_of or name]
    net = zoo.load(name).eval()
    if not hasattr(net, "head_forward"):
        raise SystemExit(f"error: {name} has no head on pooled features (a {type(net).__name__}); give a hyper_md-family model")
    start = time.perf_counter()
    val, batches, copies, levels = held_out_patches(entry, patches, seed)
    feats = extract_features(net, batches, f"M_FE features ({name})")
    h, target, alpha, category = (feats.tensors[k] for k in ("h", "target", "alpha", "category"))
    rng = np.random.default_rng(seed + 1)
    perm = torch.from_numpy(rng.permutation(len(h)))
    shuffled = alpha[perm]
    conditions = {"as trained": (alpha, category, True)}
    if net.hypernet is not None:
        conditions["alpha shuffled"] = (shuffled, category, True)
        conditions["alpha at its median"] = (alpha.median(dim=0).values.expand_as(alpha).contiguous(), category, True)
        conditions["alpha^n shuffled"] = (torch.stack([shuffled[:, 0], alpha[:, 1]], 1), category, True)
        conditions["alpha^g shuffled"] = (torch.stack([alpha[:, 0], shuffled[:, 1]], 1), category, True)
    if net.uses_candidates:
        conditions["category shuffled"] = (alpha, category[torch.from_numpy(rng.permutation(len(h)))], True)
        conditions["no offsets"] = (alpha, category, False)
    errors = {k: angle_errors(net, h, target, a, c, o) for k, (a, c, o) in conditions.items()}
    by_level = {
        levels[lv]: {
            "patches": int((copies == lv).sum()),
            **{k: float(errors[k][copies == lv].mean()) for k in ("as trained", "alpha shuffled") if k in errors},
            **({"no offsets": float(errors["no offsets"][copies == lv].mean())} if "no offsets" in errors else {}),
        }
        for lv in np.unique(copies)
    }
    return {
        "model": name,
        "patches_of": patches_of or name,
        "patches": len(h),
        "held_out_meshes": list(val.meshes),
        "seed": seed,
        "seconds": round(time.perf_counter() - start, 1),
        "mean_E_a": {k: float(v.mean()) for k, v in errors.items()},
        "by_noise_level": by_level,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", help="zoo names of hyper_md models (or of a head-only control: as trained alone)")
    parser.add_argument(
        "--patches-of", default=None, metavar="MODEL",
        help="measure every model on this zoo model's validation patches (its recorded data config), e.g. to compare runs trained on other data",
    )
    parser.add_argument("--patches", type=int, default=None, help="measure a seeded random subset of this many validation patches (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="JSON record (default runs/alpha_sensitivity/<first model>.json)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    records = [measure(m, args.patches, args.seed, args.patches_of) for m in args.models]
    names = list(dict.fromkeys(k for r in records for k in r["mean_E_a"]))
    of = f" ({args.patches_of}'s)" if args.patches_of else ""
    print(f"mean angle (degrees) on {records[0]['patches']} validation patches{of} of the held-out meshes, one network pass")
    width = max(len(r["model"]) for r in records) + 2
    print(f"{'condition':<22}" + "".join(f"{r['model']:>{width}}" for r in records))
    for k in names:
        print(f"{k:<22}" + "".join(f"{r['mean_E_a'].get(k, float('nan')):>{width}.3f}" for r in records))
    for r in records:
        print(f"\n{r['model']}: by noise level (as trained / alpha shuffled / no offsets)")
        for level, v in r["by_noise_level"].items():
            print(f"  {level:<14} {v['patches']:>6}  {v['as trained']:7.3f}  {v.get('alpha shuffled', float('nan')):7.3f}  {v.get('no offsets', float('nan')):7.3f}")
    out = args.out or Path("runs/alpha_sensitivity") / f"{args.models[0]}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"command": "python benchmarks/alpha_sensitivity.py " + " ".join(sys.argv[1:]), "records": records}, indent=2))
    print(f"\nrecord: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
