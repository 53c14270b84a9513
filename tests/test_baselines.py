"""Classical baselines: registry contract, denoising quality, plain-loop references, irregular meshes."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from conftest import shared_mesh

from hypermd.baselines import MAX_GRID, core_baselines, create_baseline, list_baselines, register_baseline
from hypermd.baselines import registry as registry_module
from hypermd.baselines.bilateral_mesh import vertex_adjacency
from hypermd.baselines.guided_normal import guidance_normals, inner_edge_indicator, interior_face_pairs
from hypermd.baselines.l0 import edge_operator, edge_quads, mean_dihedral_angle
from hypermd.baselines.neighbourhood import grow_within_radius
from hypermd.geometry import (
    MeshError,
    add_gaussian_noise,
    face_areas,
    face_normals,
    load_mesh,
    vertex_adjacency_faces,
)
from hypermd.metrics import angular_error

# The methods the paper compares with (plus the smoothers): they must be registered; others may be added.
PAPER = ["bmf", "bnf", "gnf", "l0", "laplacian", "taubin"]
MESHLAB = ["meshlab_hc", "meshlab_taubin", "meshlab_twostep", "meshlab_twostep_tuned"]


def subdivided_box(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.creation.box()
    for _ in range(subdivisions):
        mesh = mesh.subdivide()
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


@pytest.fixture(scope="module")
def noisy_box() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """3072 near-uniform faces with Gaussian noise 0.3: (noisy vertices, faces, clean vertices)."""
    v, f = subdivided_box(4)
    return add_gaussian_noise(v, f, level=0.3, seed=3), f, v


@pytest.fixture(scope="module")
def small_noisy_box() -> tuple[np.ndarray, np.ndarray]:
    v, f = subdivided_box(2)
    return add_gaussian_noise(v, f, level=0.3, seed=5), f


def irregular_mesh() -> tuple[np.ndarray, np.ndarray]:
    """An open box and a sphere, plus a zero-area face, a non-manifold fin, a duplicate face, an isolated vertex."""
    v, f = subdivided_box(2)
    f = f[v[f].mean(axis=1)[:, 2] < 0.49]  # drop the top: an open boundary
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    vs = np.asarray(sphere.vertices) + (2.0, 0.0, 0.0)
    fs = np.asarray(sphere.faces) + len(v)
    v, f = np.vstack([v, vs]), np.vstack([f, fs])
    v = add_gaussian_noise(v, f, level=0.2, seed=7)
    # A shared interior edge (a, b): a zero-area face on it and a fin make it non-manifold.
    a, b = f[0, 0], f[0, 1]
    extra = np.array([(v[a] + v[b]) / 2, (v[a] + v[b]) / 2 + (0.0, 0.0, 0.3), (9.0, 9.0, 9.0)])
    mid, apex = len(v), len(v) + 1
    v = np.vstack([v, extra])
    f = np.vstack([f, [[a, b, mid], [b, a, apex], f[5]]])
    assert face_areas(v, f[-3:-2])[0] < 1e-12
    return v, f.astype(np.int64)


# --- registry ---------------------------------------------------------------------------------


def test_core_names_registered() -> None:
    assert set(PAPER) <= set(core_baselines()) and set(core_baselines()) <= set(list_baselines())
    assert list_baselines("meshlab_*") == [n for n in list_baselines() if n.startswith("meshlab_")]


def test_meshlab_registered_when_installed() -> None:
    pytest.importorskip("pymeshlab")
    assert set(MESHLAB) <= set(list_baselines("meshlab_*"))


def test_meshlab_absent_without_pymeshlab() -> None:
    # A None entry in sys.modules makes pymeshlab unimportable in the child process.
    code = "import sys; sys.modules['pymeshlab'] = None; from hypermd.baselines import list_baselines; print(list_baselines())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == str(core_baselines())


def test_create_errors_name_the_problem() -> None:
    with pytest.raises(KeyError, match="unknown baseline 'nope'.*bnf"):
        create_baseline("nope")
    with pytest.raises(TypeError, match="no parameters \\['sigma_x'\\].*sigma_r"):
        create_baseline("bnf", sigma_x=1.0)


def test_register_rejects_duplicates_and_oversized_grids() -> None:
    def fn(vertices: np.ndarray, faces: np.ndarray, *, k: int = 1) -> np.ndarray:
        return vertices

    try:
        register_baseline("_test_identity", grid={"k": (1, 2)})(fn)
        with pytest.raises(ValueError, match="already registered"):
            register_baseline("_test_identity")(fn)
        with pytest.raises(ValueError, match="more than"):
            register_baseline("_test_big", grid={"k": tuple(range(MAX_GRID + 1))})(fn)
        with pytest.raises(TypeError, match="unknown parameters"):
            register_baseline("_test_bad", grid={"j": (1,)})(fn)
        assert create_baseline("_test_identity", k=5).grid() == [{"k": 1}, {"k": 2}]
    finally:
        registry_module._REGISTRY.pop("_test_identity", None)


@pytest.mark.parametrize("name", list_baselines())
def test_params_and_grid(name: str) -> None:
    b = create_baseline(name)
    assert b.name == name
    settings = b.grid()
    assert 1 <= len(settings) <= MAX_GRID
    for setting in settings:
        assert set(setting) == set(b.params)
        assert create_baseline(name, **setting).params == setting
    assert len({tuple(sorted(s.items())) for s in settings}) == len(settings)


def test_invalid_mesh_raises_mesh_error() -> None:
    v, f = subdivided_box(1)
    with pytest.raises(MeshError, match="NaN"):
        create_baseline("bnf")(np.where(np.arange(len(v))[:, None] == 0, np.nan, v), f)
    with pytest.raises(MeshError, match="face indices"):
        create_baseline("bnf")(v, f + len(v))


# --- behaviour of every baseline -------------------------------------------------------------


@pytest.mark.parametrize("name", list_baselines())
def test_lowers_angular_error(name: str, noisy_box: tuple) -> None:
    v, f, clean = noisy_box
    before = v.copy()
    out = create_baseline(name)(v, f)
    assert out.shape == v.shape and out.dtype == np.float64
    np.testing.assert_array_equal(v, before)
    noisy_error = angular_error(v, f, clean)
    assert angular_error(out, f, clean) < 0.8 * noisy_error


@pytest.mark.parametrize("name", list_baselines())
@pytest.mark.parametrize("mesh", ["open_box_and_sphere", "odd_mesh"])
def test_irregular_mesh_no_crash_no_nan(name: str, mesh: str, odd_mesh: tuple) -> None:
    v, f = irregular_mesh() if mesh == "open_box_and_sphere" else odd_mesh
    out = create_baseline(name)(v, f)
    assert out.shape == v.shape
    assert np.isfinite(out).all()
    isolated = len(v) - 1
    np.testing.assert_array_equal(out[isolated], v[isolated])
    assert np.abs(out - v).max() > 0


@pytest.mark.parametrize("name", ["bmf", "bnf", "gnf", "l0"])
def test_paper_methods_beat_everyday_smoothers(name: str, noisy_box: tuple) -> None:
    v, f, clean = noisy_box
    smoother = min(angular_error(create_baseline(s)(v, f), f, clean) for s in ("laplacian", "taubin"))
    if name == "bmf":  # filters positions along noisy vertex normals: about as strong as the smoothers here
        assert angular_error(create_baseline(name)(v, f), f, clean) < 1.5 * smoother
    else:
        assert angular_error(create_baseline(name)(v, f), f, clean) < 0.5 * smoother


def test_meshlab_tuned_two_step_beats_defaults(noisy_box: tuple) -> None:
    pytest.importorskip("pymeshlab")
    v, f, clean = noisy_box
    default = angular_error(create_baseline("meshlab_twostep")(v, f), f, clean)
    assert angular_error(create_baseline("meshlab_twostep_tuned")(v, f), f, clean) < default


# --- plain-loop references on small meshes ----------------------------------------------------


def loop_normals(v: np.ndarray, f: np.ndarray) -> list[np.ndarray]:
    out = []
    for a, b, c in f:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        out.append(n / np.linalg.norm(n))
    return out


def loop_topology(f: np.ndarray, n_vertices: int) -> tuple[list[list[int]], dict[tuple[int, int], list[int]]]:
    """Faces around each vertex, and the faces of each undirected edge."""
    vertex_faces: list[list[int]] = [[] for _ in range(n_vertices)]
    edges: dict[tuple[int, int], list[int]] = {}
    for i, face in enumerate(f):
        for k in range(3):
            vertex_faces[face[k]].append(i)
            key = (min(face[k], face[(k + 1) % 3]), max(face[k], face[(k + 1) % 3]))
            edges.setdefault(key, []).append(i)
    return vertex_faces, edges


def loop_one_ring(f: np.ndarray, vertex_faces: list[list[int]]) -> list[list[int]]:
    """Faces sharing a vertex with each face, itself included, ascending."""
    return [sorted({j for x in face for j in vertex_faces[x]}) for face in f]


def loop_mean_centroid_distance(centroids: list[np.ndarray], edges: dict) -> float:
    total, count = 0.0, 0
    for faces_on_edge in edges.values():
        for a in faces_on_edge:
            for b in faces_on_edge:
                if a != b:
                    total += float(np.linalg.norm(centroids[a] - centroids[b]))
                    count += 1
    return total / count


def loop_vertex_update(v: np.ndarray, f: np.ndarray, normals: list[np.ndarray], vertex_faces: list, steps: int) -> np.ndarray:
    v = v.copy()
    for _ in range(steps):
        centroids = [v[face].mean(axis=0) for face in f]
        new = v.copy()
        for i in range(len(v)):
            if vertex_faces[i]:
                step = sum(normals[j] * np.dot(normals[j], centroids[j] - v[i]) for j in vertex_faces[i])
                new[i] = v[i] + step / len(vertex_faces[i])
        v = new
    return v


def loop_bilateral(normals, guidance, centroids, areas, neighbours, sigma_s, sigma_r) -> list[np.ndarray]:
    out = []
    for i, row in enumerate(neighbours):
        acc = np.zeros(3)
        for j in row:
            ws = math.exp(-0.5 * float(np.sum((centroids[i] - centroids[j]) ** 2)) / sigma_s**2)
            wr = math.exp(-0.5 * float(np.sum((guidance[i] - guidance[j]) ** 2)) / sigma_r**2)
            acc += areas[j] * ws * wr * normals[j]
        out.append(acc / np.linalg.norm(acc))
    return out


def loop_bnf(v, f, sigma_s, sigma_r, outer, normal_its, vertex_its) -> np.ndarray:
    vertex_faces, edges = loop_topology(f, len(v))
    neighbours = [[j for j in row if j != i] for i, row in enumerate(loop_one_ring(f, vertex_faces))]
    for _ in range(outer):
        n = loop_normals(v, f)
        c = [v[face].mean(axis=0) for face in f]
        a = [0.5 * float(np.linalg.norm(np.cross(v[y] - v[x], v[z] - v[x]))) for x, y, z in f]
        spatial = sigma_s * loop_mean_centroid_distance(c, edges)
        for _ in range(normal_its):
            n = loop_bilateral(n, n, c, a, neighbours, spatial, sigma_r)
        v = loop_vertex_update(v, f, n, vertex_faces, vertex_its)
    return v


def loop_guidance(n, a, f, ring, edges) -> list[np.ndarray]:
    consistency, mean_normal = [], []
    for patch in ring:
        members = set(patch)
        d = max(float(np.linalg.norm(n[p] - n[q])) for p in patch for q in patch)
        jumps = [float(np.linalg.norm(n[e[0]] - n[e[1]])) for e in edges.values() if len(e) == 2 and set(e) <= members]
        r = max(jumps) / (1e-9 + sum(jumps)) if jumps else 0.0
        consistency.append(d * r)
        m = sum(a[p] * n[p] for p in patch)
        mean_normal.append(m / np.linalg.norm(m))
    out = []
    for patch in ring:
        best = patch[0]
        for j in patch:
            if consistency[j] < consistency[best]:
                best = j
        out.append(mean_normal[best])
    return out


def loop_radius_faces(centroids, ring, radius) -> list[list[int]]:
    """Breadth-first search through vertex-sharing faces, staying within radius of the start."""
    out = []
    for i in range(len(centroids)):
        seen, queue = {i}, [i]
        while queue:
            k = queue.pop()
            for j in ring[k]:
                if j not in seen and np.linalg.norm(centroids[j] - centroids[i]) <= radius:
                    seen.add(j)
                    queue.append(j)
        out.append(sorted(seen))
    return out


def loop_gnf(v, f, radius, sigma_s, sigma_r, iterations, vertex_its) -> np.ndarray:
    vertex_faces, edges = loop_topology(f, len(v))
    ring = loop_one_ring(f, vertex_faces)
    c0 = [v[face].mean(axis=0) for face in f]
    neighbours = loop_radius_faces(c0, ring, radius * loop_mean_centroid_distance(c0, edges))
    for _ in range(iterations):
        n = loop_normals(v, f)
        c = [v[face].mean(axis=0) for face in f]
        a = [0.5 * float(np.linalg.norm(np.cross(v[y] - v[x], v[z] - v[x]))) for x, y, z in f]
        g = loop_guidance(n, a, f, ring, edges)
        n = loop_bilateral(n, g, c, a, neighbours, sigma_s * loop_mean_centroid_distance(c, edges), sigma_r)
        v = loop_vertex_update(v, f, n, vertex_faces, vertex_its)
    return v


@pytest.mark.parametrize(
    "params",
    [
        dict(outer_iterations=3, normal_iterations=1, vertex_iterations=4),
        dict(outer_iterations=1, normal_iterations=5, vertex_iterations=3, sigma_r=0.5),
    ],
)
def test_bnf_matches_loop_reference(params: dict, small_noisy_box: tuple) -> None:
    v, f = small_noisy_box
    b = create_baseline("bnf", **params)
    p = b.params
    expected = loop_bnf(v, f, p["sigma_s"], p["sigma_r"], p["outer_iterations"], p["normal_iterations"], p["vertex_iterations"])
    np.testing.assert_allclose(b(v, f), expected, rtol=0, atol=1e-10)


def test_gnf_guidance_matches_loop_reference(small_noisy_box: tuple) -> None:
    v, f = small_noisy_box
    n, a = face_normals(v, f), face_areas(v, f)
    patches = vertex_adjacency_faces(f, len(v)).astype(np.float64)
    pairs = interior_face_pairs(f)
    vertex_faces, edges = loop_topology(f, len(v))
    expected = loop_guidance(list(n), list(a), f, loop_one_ring(f, vertex_faces), edges)
    got = guidance_normals(n, a, patches, inner_edge_indicator(patches, pairs), pairs)
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-12)


def test_gnf_matches_loop_reference(small_noisy_box: tuple) -> None:
    v, f = small_noisy_box
    b = create_baseline("gnf", iterations=3, vertex_iterations=4, sigma_r=0.4, radius=2.5)
    p = b.params
    expected = loop_gnf(v, f, p["radius"], p["sigma_s"], p["sigma_r"], p["iterations"], p["vertex_iterations"])
    np.testing.assert_allclose(b(v, f), expected, rtol=0, atol=1e-10)


def test_grow_within_radius_matches_breadth_first_search(small_noisy_box: tuple) -> None:
    v, f = small_noisy_box
    adjacency = vertex_adjacency(f, len(v))
    neighbours = [list(adjacency.indices[adjacency.indptr[i] : adjacency.indptr[i + 1]]) for i in range(len(v))]
    expected = loop_radius_faces(list(v), neighbours, 0.3)
    got = grow_within_radius(v, adjacency, 0.3)
    assert [list(got.indices[got.indptr[i] : got.indptr[i + 1]]) for i in range(len(v))] == expected
    assert max(len(r) for r in expected) > 7  # the radius reaches past the 1-ring


# --- L0 operator ------------------------------------------------------------------------------


def test_edge_operator_vanishes_exactly_on_coplanar_quads() -> None:
    rng = np.random.default_rng(0)
    grid = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="ij"), axis=-1).reshape(-1, 2)
    flat = np.column_stack([grid + rng.uniform(-0.3, 0.3, grid.shape), np.zeros(len(grid))])
    f = np.array([[i * 5 + j, i * 5 + j + 5, i * 5 + j + 1] for i in range(4) for j in range(4)]
                 + [[i * 5 + j + 1, i * 5 + j + 5, i * 5 + j + 6] for i in range(4) for j in range(4)])
    quads, quad_faces = edge_quads(f)
    assert len(quads) == 56 - 16  # all edges of a 4 x 4 grid of split squares less its boundary
    for v in (flat, flat @ trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3].T):
        d = edge_operator(v, quads, quad_faces, face_areas(v, f), 1e-20)
        np.testing.assert_allclose(d @ v, 0.0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(d.sum(axis=1)).ravel(), 0.0, atol=1e-12)  # translation invariant
    bent = flat.copy()
    bent[12, 2] = 0.5  # lift the centre vertex
    d = edge_operator(bent, quads, quad_faces, face_areas(bent, f), 1e-20)
    moved = np.linalg.norm(d @ bent, axis=1) > 1e-3
    touching = np.isin(quads, 12).any(axis=1)
    np.testing.assert_array_equal(moved, touching)


def test_mean_dihedral_angle_is_unsigned() -> None:
    v, f = subdivided_box(0)  # 12 cube edges at 90 degrees, 6 face diagonals at 0
    assert mean_dihedral_angle(v, f, edge_quads(f)[1]) == pytest.approx(12 / 18 * math.pi / 2)
    # A concave fold counts as much as a convex one.
    ridge = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.5], [0, -1, 0.5]], dtype=np.float64)
    valley = ridge * (1, 1, -1)
    f2 = np.array([[0, 1, 2], [1, 0, 3]])
    q = edge_quads(f2)[1]
    assert mean_dihedral_angle(ridge, f2, q) == pytest.approx(mean_dihedral_angle(valley, f2, q))
    assert mean_dihedral_angle(ridge, f2, q) > 0.5


# --- real meshes (slow) -----------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", core_baselines())
def test_block_halves_angular_error(name: str) -> None:
    clean_v, f = load_mesh(shared_mesh("test", "clean", "block.obj"))
    noisy_v, _ = load_mesh(shared_mesh("test", "noisy", "block.obj"))
    assert angular_error(create_baseline(name)(noisy_v, f), f, clean_v) < 0.5 * angular_error(noisy_v, f, clean_v)
