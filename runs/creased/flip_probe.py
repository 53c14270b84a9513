"""Probe: the curved-and-creased held-out shapes with irregular connectivity, the default against BNF+/GNF+.

Each shape of benchmarks/creased_heldout.py (seed 1, 0..5) gets random flips of its smooth edges (dihedral under 8
degrees, new triangles keeping every angle over 12 degrees and their normal within 18 degrees of the old one; three
rounds, about half the candidates each): edge-length spread 0.29-0.31 of the mean instead of 0.11-0.14. The flipped
mesh is its own clean reference. Then Gaussian 0.1 and 0.3 (hypermd.tune.noisy_cases, seed 1234), the default at
its stored schedule and the two filters at their oracle settings. Not library code (a probe for docs/error_classes.md).

Run from the repository root, two lanes of one thread:
  OMP_NUM_THREADS=1 python runs/creased/flip_probe.py model
  OMP_NUM_THREADS=1 python runs/creased/flip_probe.py filters
"""
import json, sys
import numpy as np
sys.path.insert(0, "benchmarks"); sys.path.insert(0, ".")
import trimesh
from creased_heldout import MODEL, SEED
from hypermd.publish import creased_shapes
from heldout_filters import run_filters
from hypermd import zoo
from hypermd.inference import LearnedDenoiser
from hypermd.tune import schedule_search

def flip(v, f, rng, share=0.5, max_dihedral=8.0, min_angle=12.0):
    f = f.copy()
    for _ in range(3):
        m = trimesh.Trimesh(v, f, process=False)
        adj, edges = m.face_adjacency, m.face_adjacency_edges
        ang = np.degrees(m.face_adjacency_angles)
        order = rng.permutation(len(adj))
        used = np.zeros(len(f), bool)
        have = set(map(tuple, np.sort(m.edges_unique, axis=1).tolist()))
        normals = m.face_normals
        for k in order:
            if ang[k] > max_dihedral or rng.random() > share: continue
            a, b = adj[k]
            if used[a] or used[b]: continue
            i, j = edges[k]
            p = [x for x in f[a] if x not in (i, j)][0]; q = [x for x in f[b] if x not in (i, j)][0]
            # keep orientation: in face a, the order ... i -> j ... ; new faces (p, q, j)? build from a's cyclic order
            fa = list(f[a]); s = fa.index(p); fa = fa[s:] + fa[:s]  # p, x, y with x->y the shared edge in a's order
            x, y = fa[1], fa[2]
            if (min(p, q), max(p, q)) in have: continue
            new_a, new_b = [p, x, q], [p, q, y]
            ok = True
            for t in (new_a, new_b):
                P = v[t]; e = [P[1]-P[0], P[2]-P[1], P[0]-P[2]]
                n = np.cross(e[0], -e[2])
                if np.linalg.norm(n) < 1e-12: ok = False; break
                if np.dot(n / np.linalg.norm(n), normals[a]) < 0.95: ok = False
                for u in range(3):
                    c = np.dot(-e[u-1], e[u]) / (np.linalg.norm(e[u-1]) * np.linalg.norm(e[u]))
                    if np.degrees(np.arccos(np.clip(c, -1, 1))) < min_angle: ok = False
            if not ok: continue
            f[a], f[b] = new_a, new_b; used[a] = used[b] = True
            have.discard((min(x, y), max(x, y))); have.add((min(p, q), max(p, q)))
        m2 = trimesh.Trimesh(v, f, process=False)
        if not (m2.is_watertight and m2.is_winding_consistent) or len(np.unique(np.sort(f, 1), axis=0)) != len(f):
            raise SystemExit("flip broke the mesh")
    return f

rng = np.random.default_rng(7)
meshes = []
for name, v, f in creased_shapes(SEED, 6):
    g = flip(v, f, rng)
    meshes.append((name + "_flipped", v, g))
    e = trimesh.Trimesh(v, g, process=False).edges_unique_length
    print(name, "edge length cv", round(float(e.std() / e.mean()), 3), "before", round(float(trimesh.Trimesh(v, f, process=False).edges_unique_length.std() / trimesh.Trimesh(v, f, process=False).edges_unique_length.mean()), 3), flush=True)
noise = (("gaussian", 0.1), ("gaussian", 0.3))
if sys.argv[1] == "model":
    stored = zoo.resolve(MODEL)
    sched = zoo.entries()[MODEL].metrics["schedule_validation"]["chosen"]
    runner = LearnedDenoiser(stored.net, {**stored.defaults, "network_light_iterations": 2}, stored.label, stored.cascade)
    grid = {k: (sched[k],) for k in ("refine_iterations", "refine_sigma_r", "refine_flat_angle", "refine_light_ratio", "network_facet_angle", "network_light_ratio")}
    rec = schedule_search(runner, meshes, iterations=(3,), grid=grid, noise=noise)
    json.dump(rec, open("runs/creased/flip_model.json", "w"))
    print(rec["settings"][0]["per_case"])
else:
    run_filters(meshes, noise, ("bnf", "gnf"), __import__("pathlib").Path("runs/creased/flip_filters.json"))
