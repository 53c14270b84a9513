"""``python -m hypermd.prepare data=...``: build the patch cache of a data configuration.

Prints the patches per Table 1 category, the bytes on disk and the time taken;
a second run with the same configuration finds the cache and only reports it.
"""

from __future__ import annotations

import time

import hydra
import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig

from ._resources import conf_dir
from .data.cache import FIELDS, PatchArrays, bytes_per_patch
from .data.datamodule import PatchDataModule
from .geometry.agent import N_CATEGORIES


def prepare(cfg: DictConfig) -> dict:
    """Build (or find) the cache of ``cfg.data`` and print a summary.

    Returns
    -------
    dict
        ``path``, ``reused``, ``patches``, ``per_category`` ((12,) counts of
        categories 1..12), ``bytes``, ``bytes_per_patch``, ``seconds``.
    """
    started = time.perf_counter()
    datamodule: PatchDataModule = instantiate(cfg.data)
    path, reused = datamodule.prepare_data()
    arrays = PatchArrays.open(path)
    seconds = time.perf_counter() - started
    per_category = np.bincount(np.asarray(arrays.fields["category"]), minlength=N_CATEGORIES + 1)[1:]
    summary = {
        "path": path,
        "reused": reused,
        "patches": len(arrays),
        "per_category": per_category,
        "bytes": arrays.nbytes,
        "bytes_per_patch": bytes_per_patch(datamodule.settings.nodes),
        "seconds": seconds,
    }
    _report(summary, arrays)
    return summary


def _report(summary: dict, arrays: PatchArrays) -> None:
    state = "reused the existing cache" if summary["reused"] else "built a new cache"
    print(f"{state} {summary['path']} in {summary['seconds']:.1f} s")
    if summary["reused"]:
        print(f"(built in {arrays.meta['build_seconds']:.1f} s)")
    elif arrays.meta.get("resumed_meshes"):
        print(f"({arrays.meta['resumed_meshes']} of its meshes were built by an earlier, interrupted build)")
    for problem in arrays.meta["skipped"]:
        print(f"skipped: {problem}")
    meshes = arrays.meta["meshes"]
    print(f"{len(meshes)} meshes, {summary['patches']:,} patches")
    # The cap keeps patches spread over the categories; the facets of the
    # noisy meshes show the natural (flat-dominated) distribution.
    facets = np.sum([m["facet_categories"] for m in meshes], axis=0)
    print("category   stored patches        all noisy facets")
    for c, (n, m) in enumerate(zip(summary["per_category"], facets), start=1):
        share_n = 100.0 * n / max(summary["patches"], 1)
        share_m = 100.0 * m / max(facets.sum(), 1)
        print(f"  {c:2d}      {n:9,d} ({share_n:5.1f} %)  {m:10,d} ({share_m:5.1f} %)")
    dtypes = ", ".join(f"{name} {np.dtype(d).name}" for name, (d, _) in FIELDS.items())
    print(f"{summary['bytes'] / 2**20:,.1f} MiB on disk, {summary['bytes_per_patch']} bytes per patch ({dtypes})")


@hydra.main(config_path=str(conf_dir()), config_name="prepare", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from ._cli import guard

    guard(lambda: prepare(cfg))


if __name__ == "__main__":
    from ._cli import hydra_entry

    hydra_entry(main)
