"""The first-order range kernel of the guided refinement (``refine_trend_sigma``): loop reference, invariants, behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from hypermd.baselines.bilateral_normal import TREND_RIDGE, first_order_joint_bilateral_normals, joint_bilateral_normals
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.baselines.neighbourhood import grow_within_radius, mean_adjacent_centroid_distance
from hypermd.geometry import add_gaussian_noise, face_areas, face_centroids, face_normals, normal_angles, vertex_adjacency_faces
from hypermd.inference import Schedule, refine


def neighbourhood_of(v: np.ndarray, f: np.ndarray, radius: float = 2.0):
    patches = vertex_adjacency_faces(f, len(v)).astype(np.float64)
    unit = mean_adjacent_centroid_distance(v, f)
    return grow_within_radius(face_centroids(v, f), patches.tocsr(), radius * unit), unit


def loop_first_order(normals, guidance, centroids, areas, neighbourhood, sigma_s, sigma_r, sigma_trend) -> np.ndarray:
    """The step written facet by facet: fit the guidance's linear trend, then weigh by the deviation from it."""
    out = []
    for i in range(len(normals)):
        row = neighbourhood.indices[neighbourhood.indptr[i] : neighbourhood.indptr[i + 1]]
        gram, cross, total = np.zeros((3, 3)), np.zeros((3, 3)), 0.0
        for j in row:
            d, t = centroids[j] - centroids[i], guidance[j] - guidance[i]
            w = areas[j] * math.exp(-0.5 * float(d @ d) / sigma_s**2) * math.exp(-0.5 * float(t @ t) / sigma_trend**2)
            gram += w * np.outer(d, d)
            cross += w * np.outer(t, d)
            total += w
        gram += TREND_RIDGE * sigma_s**2 * total * np.eye(3)
        trend = np.linalg.solve(gram.T, cross.T).T  # cross @ inv(gram)
        acc = np.zeros(3)
        for j in row:
            d = centroids[j] - centroids[i]
            r = guidance[j] - guidance[i] - trend @ d
            acc += areas[j] * math.exp(-0.5 * float(d @ d) / sigma_s**2) * math.exp(-0.5 * float(r @ r) / sigma_r**2) * normals[j]
        out.append(acc / np.linalg.norm(acc))
    return np.array(out)


@pytest.fixture(scope="module")
def noisy_sphere():
    """A 1280-face icosphere (neighbouring normals about 10 degrees apart) with Gaussian noise 0.2: (noisy, faces, clean)."""
    sphere = trimesh.creation.icosphere(subdivisions=3)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64)
    return add_gaussian_noise(v, f, level=0.2, seed=11), f, v


def step_inputs(v, f, guidance):
    neighbourhood, unit = neighbourhood_of(v, f)
    return face_normals(v, f), guidance, face_centroids(v, f), face_areas(v, f), neighbourhood, unit


def test_matches_loop_reference(noisy_sphere) -> None:
    v, f, clean = noisy_sphere
    rng = np.random.default_rng(0)
    guidance = face_normals(clean, f) + 0.05 * rng.standard_normal((len(f), 3))
    guidance /= np.linalg.norm(guidance, axis=1, keepdims=True)
    args = step_inputs(v, f, guidance)
    got = first_order_joint_bilateral_normals(*args, 0.15, 0.4)
    np.testing.assert_allclose(got, loop_first_order(*args, 0.15, 0.4), rtol=0, atol=1e-12)


def test_constant_guidance_is_the_plain_kernel(noisy_sphere) -> None:
    v, f, _ = noisy_sphere
    args = step_inputs(v, f, np.tile([0.0, 0.6, 0.8], (len(f), 1)))
    np.testing.assert_allclose(
        first_order_joint_bilateral_normals(*args, 0.1, 0.3), joint_bilateral_normals(*args, 0.1), rtol=0, atol=1e-14
    )


def test_rotated_mesh_gives_rotated_normals(noisy_sphere) -> None:
    v, f, clean = noisy_sphere
    rotation = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    guidance = face_normals(clean, f)
    n, g, c, a, nb, unit = step_inputs(v, f, guidance)
    turned = first_order_joint_bilateral_normals(n @ rotation.T, g @ rotation.T, c @ rotation.T, a, nb, unit, 0.1, 0.3)
    np.testing.assert_allclose(turned, first_order_joint_bilateral_normals(n, g, c, a, nb, unit, 0.1, 0.3) @ rotation.T, atol=1e-12)


def test_curved_surface_filtered_as_a_flat_one(noisy_sphere) -> None:
    """With the exact normals as guidance and sigma_r 0.1, the plain kernel keeps most of each facet's neighbours on the
    sphere (10 degrees apart) out of the mean; against the trend they weigh as on a plane: the result matches the filter
    with no range weight at all (sigma_r 2), which on a smooth sphere is the best this neighbourhood can do."""
    v, f, clean = noisy_sphere
    truth = face_normals(clean, f)
    args = step_inputs(v, f, truth)
    plain = normal_angles(joint_bilateral_normals(*args, 0.1), truth).mean()
    spatial_only = normal_angles(joint_bilateral_normals(*args, 2.0), truth).mean()
    trend = normal_angles(first_order_joint_bilateral_normals(*args, 0.1, 0.3), truth).mean()
    assert trend < 0.8 * plain, (plain, trend)
    assert trend < 1.03 * spatial_only, (spatial_only, trend)


def test_crease_kept() -> None:
    """A box with exact guidance: the guidance is constant on each side of a crease, so the trend fit sees no trend
    and the kernel filters as the plain one does, and as sharply (far from a filter without the range weight)."""
    box = trimesh.creation.box()
    for _ in range(3):
        box = box.subdivide()
    v, f = np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int64)
    truth = face_normals(v, f)
    args = step_inputs(add_gaussian_noise(v, f, level=0.2, seed=2), f, truth)
    plain = normal_angles(joint_bilateral_normals(*args, 0.2), truth)
    trend = normal_angles(first_order_joint_bilateral_normals(*args, 0.2, 0.5), truth)
    blurred = normal_angles(joint_bilateral_normals(*args, 2.0), truth)
    assert abs(trend.mean() - plain.mean()) < 0.01 * plain.mean()
    assert trend.max() < 0.6 * blurred.max() and trend.mean() < 0.7 * blurred.mean()


def test_refinement_runs_the_trend_kernel_from_the_schedule(noisy_sphere) -> None:
    v, f, clean = noisy_sphere
    guidance = face_normals(clean, f)
    schedule = Schedule(refine_iterations=3, refine_sigma_r=0.1, refine_vertex_iterations=5, refine_trend_sigma=0.3)
    got = refine(v, f, guidance, schedule)
    expected = GuidedFiltering(f, len(v)).__call__(v, lambda n, x: guidance, 0.1, 3, 5, trend_sigma=0.3)
    np.testing.assert_array_equal(got, expected)
    plain = refine(v, f, guidance, Schedule(refine_iterations=3, refine_sigma_r=0.1, refine_vertex_iterations=5))
    truth = face_normals(clean, f)
    assert normal_angles(face_normals(got, f), truth).mean() < normal_angles(face_normals(plain, f), truth).mean()


def test_out_of_range_trend_sigma_is_refused() -> None:
    with pytest.raises(ValueError, match=r"refine_trend_sigma must lie in \[0, 2\].*got -0.1"):
        Schedule(refine_trend_sigma=-0.1)
    v, f = np.asarray(trimesh.creation.box().vertices), np.asarray(trimesh.creation.box().faces)
    with pytest.raises(ValueError, match="trend_sigma must be >= 0"):
        GuidedFiltering(f, len(v))(v, lambda n, x: n, 0.1, 1, 1, trend_sigma=-1.0)


def test_blocks_of_rows_change_nothing(noisy_sphere) -> None:
    v, f, clean = noisy_sphere
    args = step_inputs(v, f, face_normals(clean, f))
    whole = first_order_joint_bilateral_normals(*args, 0.1, 0.3, block=len(f))
    np.testing.assert_array_equal(first_order_joint_bilateral_normals(*args, 0.1, 0.3, block=97), whole)
