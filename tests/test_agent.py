import itertools
import math

import numpy as np
import pytest

from conftest import random_rotation
from hypermd.geometry import (
    add_gaussian_noise,
    alpha_g,
    alpha_n,
    categories,
    face_edge_adjacency,
    face_normals,
    facet_angles,
    facet_rings,
    filtered_agent,
    mean_filter_normals,
    update_vertices,
)


def angle(a, b):
    return math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(a, b))))))


def test_mean_filter_matches_eq2_loop(odd_mesh):
    v, f = odd_mesh
    n = face_normals(v, f)
    out = mean_filter_normals(n, face_edge_adjacency(f))
    edges = [{frozenset((t[k], t[(k + 1) % 3])) for k in range(3)} for t in f.tolist()]
    for i in range(len(f)):
        nb = [j for j in range(len(f)) if j != i and edges[i] & edges[j]]
        expected = n[i] if not nb else sum(n[j] for j in nb) / len(nb)
        np.testing.assert_allclose(out[i], expected / np.linalg.norm(expected), atol=1e-12)


def test_agent_matches_loop_of_filter_and_update(sphere):
    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=0)
    adj = face_edge_adjacency(f)
    ref = noisy
    for _ in range(3):
        ref = update_vertices(ref, f, mean_filter_normals(face_normals(ref, f), adj), 4)
    agent_v, agent_n = filtered_agent(noisy, f, rounds=3, vertex_iterations=4)
    np.testing.assert_allclose(agent_v, ref, atol=1e-12)
    np.testing.assert_allclose(agent_n, face_normals(ref, f), atol=1e-12)


def test_alpha_g_matches_pairwise_loop(box):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.2, seed=1)
    n = face_normals(noisy, f)
    rings = facet_rings(f, len(v), 2)
    fast = alpha_g(n, rings, chunk=50)
    for i in range(0, len(f), 7):
        members = rings.indices[rings.indptr[i] : rings.indptr[i + 1]]
        expected = max(angle(n[a], n[b]) for a, b in itertools.combinations(members, 2))
        assert abs(fast[i] - expected) < 0.01


def test_alpha_n_and_box_geometry(box):
    v, f = box
    n = face_normals(v, f)
    np.testing.assert_allclose(alpha_n(n, n), 0.0, atol=1e-6)
    a_g = alpha_g(n, facet_rings(f, len(v), 2))
    # faces touching a box edge see two perpendicular sides; faces in the middle of a side see one plane
    assert np.isclose(a_g.max(), 90.0) and np.isclose(a_g.min(), 0.0, atol=1e-3)


@pytest.mark.parametrize(
    "a_n, a_g, category",
    [
        (0.0, 0.0, 1), (15.0, 20.0, 1), (15.0, 20.1, 2), (10.0, 50.0, 2), (10.0, 51.0, 3), (10.0, 80.0, 3),
        (10.0, 80.5, 4), (15.5, 0.0, 5), (30.0, 30.0, 6), (20.0, 70.0, 7), (20.0, 179.0, 8),
        (31.0, 5.0, 9), (45.0, 25.0, 10), (60.0, 60.0, 11), (90.0, 120.0, 12),
    ],
)
def test_categories_follow_table1(a_n, a_g, category):
    assert categories(np.array([a_n]), np.array([a_g]))[0] == category


def test_angles_invariant_under_similarity(box):
    v, f = box
    noisy = add_gaussian_noise(v, f, 0.3, seed=7)
    r = random_rotation(np.random.default_rng(11))
    ref = facet_angles(noisy, f)
    moved = facet_angles(0.37 * noisy @ r.T + np.array([4.0, 5.0, -6.0]), f)
    np.testing.assert_allclose(moved.alpha_n, ref.alpha_n, atol=1e-6)
    np.testing.assert_allclose(moved.alpha_g, ref.alpha_g, atol=0.02)
    np.testing.assert_allclose(moved.agent_normals, ref.agent_normals @ r.T, atol=1e-9)
    assert (moved.category == ref.category).mean() > 0.99  # only float ties at a threshold may differ


def test_noise_raises_alpha_n(sphere):
    v, f = sphere
    weak = facet_angles(add_gaussian_noise(v, f, 0.05, seed=1), f).alpha_n.mean()
    strong = facet_angles(add_gaussian_noise(v, f, 0.4, seed=1), f).alpha_n.mean()
    assert strong > 2 * weak


def test_facet_context_reuses_its_patch_rings_for_the_agent_angles(sphere):
    # The patch topology's 2-ring rows serve alpha^g too: the angles equal those of facet_angles built from scratch.
    from hypermd.data.facets import FacetContext, PatchSettings
    from hypermd.geometry import add_gaussian_noise, facet_angles

    v, f = sphere
    noisy = add_gaussian_noise(v, f, 0.3, seed=2)
    expected = facet_angles(noisy, f)
    for patch in (PatchSettings(32, 2), PatchSettings(20, 3)):
        got = FacetContext(f, len(v), patch).angles(noisy)
        np.testing.assert_array_equal(got.alpha_g, expected.alpha_g)
        np.testing.assert_array_equal(got.alpha_n, expected.alpha_n)
        np.testing.assert_array_equal(got.category, expected.category)
