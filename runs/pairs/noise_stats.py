"""What noise the published pairs carry: per pair, the vertex displacement (noisy - clean) split into its part along
the clean vertex normal and its tangential part, in mean edge lengths; the normal part's spread, kurtosis (3 for a
Gaussian) and the correlation of neighbouring vertices' normal parts (0 for independent noise). Measured on
../shared/meshes/test only to describe the inputs; nothing is chosen by it.
    python runs/pairs/noise_stats.py [NAMES...]
"""
import sys
from pathlib import Path

import numpy as np
import trimesh

root = Path("../shared/meshes/test")
names = sys.argv[1:] or ["block", "sharp_sphere", "twelve", "bunny", "julius"]
for name in names:
    c = trimesh.load(root / "clean" / f"{name}.obj", process=False)
    n = trimesh.load(root / "noisy" / f"{name}.obj", process=False)
    assert (c.faces == n.faces).all()
    e = c.edges_unique_length.mean()
    d = (n.vertices - c.vertices) / e
    vn = trimesh.Trimesh(c.vertices, c.faces, process=False).vertex_normals  # not the file's vn lines
    vn = vn / np.linalg.norm(vn, axis=1, keepdims=True)
    dn = (d * vn).sum(1)
    dt = np.linalg.norm(d - dn[:, None] * vn, axis=1)
    moved = np.linalg.norm(d, axis=1) > 1e-9
    m = dn[moved]
    kurt = ((m - m.mean()) ** 4).mean() / m.var() ** 2
    ed = c.edges_unique
    both = moved[ed[:, 0]] & moved[ed[:, 1]]
    a, b = dn[ed[both, 0]], dn[ed[both, 1]]
    corr = np.corrcoef(a, b)[0, 1]
    # tangential share, and direction isotropy: |dn| vs |dt| ratio for isotropic 3D gaussian: E|dt|^2 = 2 E dn^2
    print(f"{name:13s} faces {len(c.faces):6d} moved {moved.mean():.2f}  normal sd {m.std():.3f} mean {m.mean():+.3f} "
          f"kurt {kurt:.2f}  tangential rms {np.sqrt((dt[moved]**2).mean()):.3f} "
          f"(iso would be {np.sqrt(2)*m.std():.3f})  nbr corr {corr:+.3f}")
