"""Irregular connectivity for the procedural shapes: random flips of their nearly flat edges.

The generator samples every surface at one spacing, so its meshes are near-uniform: edge lengths vary by 0.08-0.22
of their mean and 96-100 % of the vertices have valence 6. The field's published inputs are not (sharp_sphere: 0.54
and 67 %, julius 0.41 and 85 %; most scanned and decimated meshes lower still), and on a near-uniform training set
the network never sees a long thin facet next to a small one. Flipping edges changes the connectivity and the facet
shapes without moving a vertex, so the surface and its creases stay where the generator put them.

A flip replaces the edge ``(x, y)`` shared by the triangles ``(p, x, y)`` and ``(q, y, x)`` with the edge ``(p, q)``:
triangles ``(p, x, q)`` and ``(p, q, y)``, orientation kept. An edge is a candidate when its two facets bend by at
most ``max_dihedral`` degrees (creases are never flipped, and on a curved patch the new facets stay close to the
surface); a flip is taken when both new triangles have every angle of at least ``min_angle`` degrees and a normal
within ``max_turn`` degrees of both old ones, the edge ``(p, q)`` does not exist yet, and ``x`` and ``y`` keep a
valence of at least 3. Each round draws ``share`` of the candidates in random order and takes them greedily, at
most one flip per facet per round (flips of one round then never interact). Three rounds at ``share`` 0.5 give the
edge-length spread of about 0.3 of the mean that made the default lose broad curved-and-creased shapes as it loses
sharp_sphere (runs/creased/flip_probe.py, docs/error_classes.md); valence-6 vertices fall to about a quarter
(sharp_sphere 67 %, the shared organic training meshes 32-37 %).

Flips leave the facets' sizes as they were (face areas within 0.6-1.1 of the median from the 5th to the 95th
percentile), and the published inputs the default loses vary in size too: sharp_sphere's areas span 0.26-5.1 of the
median, julius's 0.24-2.6, the shared mechanical2's 0.22-10. :func:`grade` makes that kind: edges split at their
midpoints, longest first, until each is at most ``1.5 h(x)`` for a sizing field ``h`` that falls from the mesh's
median edge length far from a few random centres to ``finest`` times it at them. A midpoint split keeps the surface
exactly (the new triangles lie in the old ones), so a graded mesh is its own clean reference like a flipped one, and
flipping it afterwards (:func:`flip_edges`) makes the refined rings irregular too.
"""

from __future__ import annotations

import numpy as np

from .checks import defect

#: Bump whenever :func:`flip_edges` gives other faces for the same arguments (it keys the patch cache).
IRREGULAR_VERSION = "1"


def _edges(f: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
    """Every edge of the closed mesh ``f`` on ``n`` vertices once: ``(x, y, a, b, p, q)``, ``x < y`` its ends, ``a``
    the facet with the half-edge ``x -> y`` (cyclic order ``p, x, y``) and ``b`` the one with ``y -> x`` (``q, y, x``)."""
    # half-edges: slot 3k + c of face k runs f[k, c] -> f[k, c + 1]; its twin runs the other way
    tail, head = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
    key = tail * n + head
    order = np.argsort(key)
    first = np.flatnonzero(tail < head)
    twin = order[np.searchsorted(key[order], head[first] * n + tail[first])]
    a, b = first // 3, twin // 3
    p = f[a, (first % 3 + 2) % 3]
    q = f[b, (twin % 3 + 2) % 3]
    return tail[first], head[first], a, b, p, q


def _angles_ok(v: np.ndarray, tri: np.ndarray, min_angle: float) -> np.ndarray:
    """Whether every corner angle of each triangle ``(K, 3)`` is at least ``min_angle`` degrees."""
    p = v[tri]
    ok = np.ones(len(tri), dtype=bool)
    for c in range(3):
        u, w = p[:, (c + 1) % 3] - p[:, c], p[:, (c + 2) % 3] - p[:, c]
        norm = np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1)
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(norm, 1e-300)
        ok &= (norm > 0) & (cos <= np.cos(np.radians(min_angle)))
    return ok


def _unit_normals(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _flip_round(
    v: np.ndarray, f: np.ndarray, rng: np.random.Generator, share: float, max_dihedral: float,
    min_angle: float, max_turn: float,
) -> int:
    """One round of flips on ``f`` in place; returns how many were taken."""
    n = len(v)
    x, y, a, b, p, q = _edges(f, n)
    existing = x * n + y
    normals = _unit_normals(v, f)
    flat = np.einsum("ij,ij->i", normals[a], normals[b]) >= np.cos(np.radians(max_dihedral))
    pick = flat & (rng.random(len(x)) < share)
    x, y, a, b, p, q = x[pick], y[pick], a[pick], b[pick], p[pick], q[pick]
    new_a, new_b = np.column_stack([p, x, q]), np.column_stack([p, q, y])
    ok = (p != q) & _angles_ok(v, new_a, min_angle) & _angles_ok(v, new_b, min_angle)
    cos_turn = np.cos(np.radians(max_turn))
    for new in (new_a, new_b):
        m = _unit_normals(v, new)
        ok &= (np.einsum("ij,ij->i", m, normals[a]) >= cos_turn) & (np.einsum("ij,ij->i", m, normals[b]) >= cos_turn)
    lo, hi = np.minimum(p, q), np.maximum(p, q)
    ok &= ~np.isin(lo * n + hi, existing)
    valence = np.bincount(f.reshape(-1), minlength=n)
    used = np.zeros(len(f), dtype=bool)
    new_edges: set[int] = set()
    taken = 0
    for k in rng.permutation(np.flatnonzero(ok)).tolist():
        fa, fb, xk, yk, e = a[k], b[k], x[k], y[k], int(lo[k] * n + hi[k])
        if used[fa] or used[fb] or valence[xk] <= 3 or valence[yk] <= 3 or e in new_edges:
            continue
        # a vertex's valence drops by one per flip of an edge at it; after this round x and y keep at least 3
        f[fa], f[fb] = new_a[k], new_b[k]
        used[fa] = used[fb] = True
        valence[xk] -= 1
        valence[yk] -= 1
        valence[p[k]] += 1
        valence[q[k]] += 1
        new_edges.add(e)
        taken += 1
    return taken


def _split_round(v: np.ndarray, f: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Split, at their midpoints, the longest face-disjoint edges whose length exceeds ``limit`` (per vertex, taken
    at the edge's midpoint as the mean of its ends'); returns the new vertices, faces and how many were split."""
    n = len(v)
    x, y, a, b, p, q = _edges(f, n)
    length = np.linalg.norm(v[x] - v[y], axis=1)
    over = np.flatnonzero(length > 0.5 * (limit[x] + limit[y]))
    used = np.zeros(len(f), dtype=bool)
    chosen = []
    for k in over[np.argsort(-length[over], kind="stable")].tolist():
        if used[a[k]] or used[b[k]]:
            continue
        used[a[k]] = used[b[k]] = True
        chosen.append(k)
    if not chosen:
        return v, f, 0
    k = np.asarray(chosen)
    xs, ys, a, b, p, q = x[k], y[k], a[k], b[k], p[k], q[k]
    m = n + np.arange(len(k))
    v = np.concatenate([v, 0.5 * (v[xs] + v[ys])])
    f = f.copy()
    f[a] = np.column_stack([p, xs, m])
    f[b] = np.column_stack([q, ys, m])
    f = np.concatenate([f, np.column_stack([p, m, ys]), np.column_stack([q, m, xs])])
    return v, f, len(k)


def grade(
    vertices: np.ndarray,
    faces: np.ndarray,
    rng: np.random.Generator,
    centres: int = 3,
    finest: float = 0.35,
    reach: float = 0.3,
    max_rounds: int = 12,
) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, faces)`` refined towards ``centres`` random vertices (module docstring).

    The sizing field at a point at distance ``d`` from the nearest centre is ``h0 (finest + (1 - finest) min(1,
    d / (reach D)))``, ``h0`` the median edge length and ``D`` the bounding-box diagonal; edges longer than 1.5 times
    it (at their midpoint) are split, longest first, at most one per facet per round, for at most ``max_rounds``
    rounds. Existing vertices keep their indices and positions; new ones are appended.

    Raises
    ------
    ValueError
        An argument outside its range, or ``faces`` not a closed oriented manifold mesh.
    """
    if centres < 1 or max_rounds < 1:
        raise ValueError(f"grade: centres and max_rounds must be >= 1, got {centres} and {max_rounds}")
    if not 0.0 < finest <= 1.0 or reach <= 0.0:
        raise ValueError(f"grade: finest must lie in (0, 1] and reach be > 0, got {finest} and {reach}")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.array(faces, dtype=np.int64)
    problem = defect(v, f)
    if problem is not None:
        raise ValueError(f"grade needs a closed oriented manifold mesh: {problem}")
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    h0 = float(np.median(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)))
    span = reach * float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    at = v[rng.choice(len(v), size=centres, replace=False)]
    for _ in range(max_rounds):
        d = np.min(np.linalg.norm(v[:, None, :] - at[None, :, :], axis=2), axis=1)
        limit = 1.5 * h0 * (finest + (1.0 - finest) * np.minimum(1.0, d / span))
        v, f, split = _split_round(v, f, limit)
        if split == 0:
            break
    problem = defect(v, f)
    if problem is not None:  # splits keep the mesh valid; this guards them
        raise RuntimeError(f"grade broke the mesh: {problem}")
    return v, f


def flip_edges(
    vertices: np.ndarray,
    faces: np.ndarray,
    rng: np.random.Generator,
    share: float = 0.5,
    rounds: int = 3,
    max_dihedral: float = 8.0,
    min_angle: float = 12.0,
    max_turn: float = 18.0,
) -> np.ndarray:
    """The faces of ``(vertices, faces)`` after ``rounds`` rounds of random edge flips (module docstring).

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (F, 3) int
        A closed, consistently oriented, manifold triangle mesh (every generated shape is one).
    rng
        Draws which candidates each round tries and their order.
    share
        In (0, 1]: the probability that a candidate edge is tried in a round.
    rounds
        >= 1.
    max_dihedral, min_angle, max_turn
        Degrees: the candidate bend bound, the smallest corner angle of a new triangle and the largest turn of
        its normal from either old one.

    Returns
    -------
    (F, 3) int64
        New faces on the same vertices; ``faces`` is not modified.

    Raises
    ------
    ValueError
        An argument outside its range, or ``faces`` not a closed oriented manifold mesh.
    """
    if not 0.0 < share <= 1.0:
        raise ValueError(f"flip_edges: share must lie in (0, 1], got {share}")
    if rounds < 1:
        raise ValueError(f"flip_edges: rounds must be >= 1, got {rounds}")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.array(faces, dtype=np.int64)
    problem = defect(v, f)
    if problem is not None:
        raise ValueError(f"flip_edges needs a closed oriented manifold mesh: {problem}")
    for _ in range(rounds):
        _flip_round(v, f, rng, share, max_dihedral, min_angle, max_turn)
    problem = defect(v, f)
    if problem is not None:  # the rules above keep the mesh valid; this guards them
        raise RuntimeError(f"flip_edges broke the mesh: {problem}")
    return f


def flipped(
    meshes: list[tuple[str, np.ndarray, np.ndarray]], seed: int, share: float = 0.5, grading: float = 0.0
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Each mesh ``k`` of ``meshes`` graded (when ``grading`` > 0: :func:`grade` at ``finest=grading``, rng
    ``[seed, k, 5]``, name + ``"_graded"``), then flipped (:func:`flip_edges`, rng ``[seed, k, 3]``, name +
    ``"_irregular"``): streams of their own (a :class:`~hypermd.data.sources.SyntheticSource` uses ``[seed, index,
    4]`` and ``[seed, index, 2]``). Each result is its own clean reference."""
    out = []
    for k, (name, v, f) in enumerate(meshes):
        if grading:
            v, f = grade(v, f, np.random.default_rng([seed, k, 5]), finest=grading)
            name += "_graded"
        out.append((f"{name}_irregular", v, flip_edges(v, f, np.random.default_rng([seed, k, 3]), share=share)))
    return out
