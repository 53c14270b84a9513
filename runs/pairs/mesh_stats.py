"""Facet shape of the published clean meshes against the training meshes: smallest corner angle (5th / 50th pct),
aspect (longest edge / shortest altitude, median and 95th pct), facet-area spread (5th-95th pct of area / median),
valence-6 share, and the 1-ring normal spread (median, degrees) that sets docs/error_classes.md's classes.
    python runs/pairs/mesh_stats.py
"""
from pathlib import Path

import numpy as np
import trimesh

root = Path("../shared/meshes")


def stats(path):
    m = trimesh.load(path, process=False)
    v, f = m.vertices, m.faces
    p = v[f]
    el = np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2)
    ang = np.degrees(m.face_angles).min(1)
    area = m.area_faces
    aspect = el.max(1) ** 2 / (2 * area + 1e-30)
    val = np.bincount(m.edges_unique.ravel(), minlength=len(v))
    a = area / np.median(area)
    # 1-ring spread: largest angle to a facet sharing a vertex
    fn = m.face_normals
    vf = m.vertex_faces
    spread = np.zeros(len(f))
    for k in range(3):
        nb = vf[f[:, k]]
        ok = nb >= 0
        dots = np.where(ok, np.einsum("fj,fkj->fk", fn, fn[np.where(ok, nb, 0)]), 1.0)
        spread = np.maximum(spread, np.degrees(np.arccos(np.clip(dots.min(1), -1, 1))))
    return (len(f), *np.percentile(ang, [5, 50]), np.median(aspect), np.percentile(aspect, 95),
            *np.percentile(a, [5, 95]), (val == 6).mean(), np.median(spread), (spread < 5).mean(),
            ((spread >= 5) & (spread < 20)).mean())


print(f"{'mesh':22s} {'faces':>7s} {'ang5':>5s} {'ang50':>5s} {'asp50':>5s} {'asp95':>5s} {'a5':>5s} {'a95':>5s} "
      f"{'val6':>5s} {'sprd':>5s} {'flat':>5s} {'curv':>5s}")
for path in sorted((root / "test" / "clean").iterdir()) + sorted((root / "train").iterdir()):
    s = stats(path)
    print(f"{path.parent.name[:5] + '/' + path.stem:22s} {s[0]:7d} " + " ".join(f"{x:5.2f}" for x in s[1:]))
