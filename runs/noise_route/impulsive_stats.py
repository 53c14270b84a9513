"""Can the input tell strong impulsive noise from Gaussian noise? Candidate statistics for the route (a probe).

`hypermd.geometry.estimate_noise` is a robust spread (MAD) of each vertex's umbrella height: impulsive noise, which
moves a share of the vertices, reads low (twelve 0.23; the held-out impulsive 30 % cases 0.08-0.17). Here, on the 14
shared *training* meshes (never the test set) at Gaussian 0.1-0.5 and impulsive 30-60 %, with the estimator's own
heights: the robust estimate, the same with the root mean square instead of the MAD (`rms`: `estimate_noise(...,
spread="rms")`, its edge-length correction from its own spread), and the share of vertices whose height is past 3
robust spreads (`tail`; about 0.3 % for Gaussian noise on a flat surface).
    python runs/noise_route/impulsive_stats.py      (runs/noise_route/impulsive_stats.txt)
"""
import numpy as np
import scipy.sparse as sp

from pathlib import Path

from hypermd.data.sources import noise_seed, noisy_copy
from hypermd.geometry import estimate_noise, load_mesh, normalize_scale, vertex_normals
from hypermd.geometry.measures import unique_edges

NOISE = [("gaussian", 0.1), ("gaussian", 0.2), ("gaussian", 0.3), ("gaussian", 0.5),
         ("impulsive", 0.3), ("impulsive", 0.4), ("impulsive", 0.5), ("impulsive", 0.6)]


def stats(v, f):
    """The robust estimate, its root-mean-square twin (`estimate_noise(..., spread="rms")`) and the share of
    vertices whose umbrella height is past 3 robust spreads of the median."""
    edges = unique_edges(f)
    n = len(v)
    both = np.concatenate([edges, edges[:, ::-1]])
    a = sp.csr_matrix((np.ones(len(both)), (both[:, 0], both[:, 1])), shape=(n, n))
    k = np.asarray(a.sum(axis=1)).ravel()
    nrm = vertex_normals(v, f)
    for _ in range(2):
        nrm = a @ nrm + nrm
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    h = np.einsum("ij,ij->i", v - (a @ v) / np.maximum(k, 1.0)[:, None], nrm)[k >= 3]
    d = np.abs(h - np.median(h))
    return estimate_noise(v, f), estimate_noise(v, f, spread="rms"), float((d > 3 * 1.4826 * np.median(d)).mean())


def main():
    print(f"{'mesh':14s} " + " ".join(f"{kind[:3]} {level:g}".rjust(20) for kind, level in NOISE))
    print(f"{'':14s} " + " ".join("est / rms / tail".rjust(20) for _ in NOISE))
    for path in sorted(Path("../shared/meshes/train").iterdir()):
        name = path.stem
        vertices, faces = load_mesh(path)
        clean, _ = normalize_scale(vertices)
        faces = np.asarray(faces, dtype=np.int64)
        cells = []
        for kind, level in NOISE:
            noisy = noisy_copy(clean, faces, kind, level, noise_seed(1234, name, kind, level))
            e, r, t = stats(noisy, faces)
            cells.append(f"{e:.3f}/{r:.3f}/{100 * t:4.1f}%".rjust(20))
        print(f"{name:14s} " + " ".join(cells), flush=True)


if __name__ == "__main__":
    main()
