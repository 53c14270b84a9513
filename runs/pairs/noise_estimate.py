"""hypermd.geometry.estimate_noise on the shared meshes (docs/noise_range.md): the training meshes with this project's
Gaussian noise (seed 1) at 0 / 0.1 / 0.3 / 0.5 / 0.7 mean edge lengths, then the published test pairs and the scans
as they are (measured only: the estimator has no constant to choose).
    python runs/pairs/noise_estimate.py > runs/pairs/noise_estimate_2026-12-24.txt
"""
import os
from pathlib import Path

from hypermd.geometry import add_gaussian_noise, estimate_noise, load_mesh

root = Path(os.environ.get("HYPERMD_MESHES", "../shared/meshes"))
levels = [0.0, 0.1, 0.3, 0.5, 0.7]
print("training mesh  " + " ".join(f"{x:5.1f}" for x in levels))
for p in sorted((root / "train").iterdir()):
    v, f = load_mesh(p)
    print(f"{p.stem:14s} " + " ".join(f"{estimate_noise(add_gaussian_noise(v, f, x, 'normal', 1) if x else v, f):.3f}" for x in levels))
for p in sorted((root / "test" / "noisy").iterdir()):
    v, f = load_mesh(p)
    clean, _ = load_mesh(root / "test" / "clean" / p.name)
    print(f"test/noisy/{p.stem:14s} {estimate_noise(v, f):.3f}   its clean mesh {estimate_noise(clean, f):.3f}")
for p in sorted((root / "scans").iterdir()):
    if p.suffix in (".obj", ".off", ".ply", ".stl"):
        v, f = load_mesh(p)
        print(f"scans/{p.stem:20s} {len(f):8d} faces {estimate_noise(v, f):.3f}")
