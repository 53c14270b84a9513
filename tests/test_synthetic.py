"""Synthetic training meshes: validity, determinism, face counts, sharp vs smooth, and the meshing pieces."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from hypermd.data.synthetic import (
    CAD_FAMILIES,
    CREASED_FAMILIES,
    ORGANIC_FAMILIES,
    generate_creased_shape,
    generate_shape,
    generate_shapes,
)
from hypermd.data.synthetic import creased
from hypermd.data.synthetic.checks import defect
from hypermd.data.synthetic.irregular import flip_edges, grade
from hypermd.data.synthetic.planar import circle, cross2, inside, plane_region, polygon, rect, resample
from hypermd.data.synthetic.surfaces import extrude, zipper
from hypermd.data.facets import FacetContext, PatchSettings
from hypermd.geometry import face_normals, mesh_report
from hypermd.inference.network import ring_spread

LO, HI = 2000, 6000
#: Even indices 0..14 visit every CAD family once, odd ones every organic family.
INDICES = range(2 * max(len(CAD_FAMILIES), len(ORGANIC_FAMILIES)))


@pytest.fixture(scope="module")
def shapes() -> dict[int, tuple[str, np.ndarray, np.ndarray]]:
    return {i: generate_shape(i, seed=0, min_faces=LO, max_faces=HI) for i in INDICES}


def dihedral_degrees(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.degrees(trimesh.Trimesh(v, f, process=False).face_adjacency_angles)


def test_every_mesh_is_clean_and_in_range(shapes):
    for name, v, f in shapes.values():
        assert v.dtype == np.float64 and f.dtype == np.int64 and v.shape[1] == 3 and f.shape[1] == 3
        assert LO <= len(f) <= HI, name
        report = mesh_report(v, f)
        assert (report.zero_area_faces, report.duplicate_faces, report.non_manifold_edges) == (0, 0, 0), name
        assert (report.boundary_edges, report.isolated_vertices, report.components) == (0, 0, 1), name
        mesh = trimesh.Trimesh(v, f, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, name
        assert 0.5 - 1e-9 <= np.linalg.norm(v.max(0) - v.min(0)) <= 2.0 + 1e-9, name


def test_both_kinds_and_all_families_appear(shapes):
    names = {n.split("_")[0] + "_" + n.split("_")[1] for n, _, _ in shapes.values()}
    assert names == {f"cad_{k}" for k in CAD_FAMILIES} | {f"organic_{k}" for k in ORGANIC_FAMILIES}
    assert all(n.startswith("cad_" if i % 2 == 0 else "organic_") for i, (n, _, _) in shapes.items())


def test_cad_shapes_keep_right_angle_edges_and_organic_shapes_are_smooth(shapes):
    for i, (name, v, f) in shapes.items():
        angles = dihedral_degrees(v, f)
        if i % 2 == 0:
            assert (np.abs(angles - 90.0) < 3.0).sum() >= 30, name
        else:
            assert angles.max() < 60.0, name


def test_triangles_are_near_uniform(shapes):
    for name, v, f in shapes.values():
        length = trimesh.Trimesh(v, f, process=False).edges_unique_length
        assert length.max() / length.min() < 6.0, name
        assert length.std() / length.mean() < 0.3, name


def test_same_index_and_seed_give_identical_arrays(shapes):
    for i in (0, 3):
        name, v, f = generate_shape(i, seed=0, min_faces=LO, max_faces=HI)
        assert name == shapes[i][0]
        np.testing.assert_array_equal(v, shapes[i][1])
        np.testing.assert_array_equal(f, shapes[i][2])


def test_different_seeds_give_different_shapes(shapes):
    for i in (0, 1):
        name, v, f = generate_shape(i, seed=1, min_faces=LO, max_faces=HI)
        assert name.endswith("_s1") and name != shapes[i][0]
        assert v.shape != shapes[i][1].shape or not np.allclose(v, shapes[i][1])


def test_generate_shapes_yields_generate_shape_in_order():
    listed = list(generate_shapes(2, seed=4, min_faces=LO, max_faces=HI))
    assert [n for n, _, _ in listed] == [generate_shape(i, 4, LO, HI)[0] for i in range(2)]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"index": -1}, "non-negative"),
        ({"index": 0, "seed": -2}, "non-negative"),
        ({"index": 0, "min_faces": 1500, "max_faces": 5000}, "2000 <= min_faces"),
        ({"index": 0, "min_faces": 5000, "max_faces": 5500}, "1.25 \\* min_faces"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        generate_shape(**kwargs)


# ---------------------------------------------------------------- curved-and-creased held-out shapes
@pytest.fixture(scope="module")
def creased_shapes() -> list[tuple[str, np.ndarray, np.ndarray]]:
    return [generate_creased_shape(i, seed=s, min_faces=LO, max_faces=HI) for s in (0, 1) for i in range(6)]


def test_creased_meshes_are_clean_in_range_and_cover_every_family(creased_shapes):
    for name, v, f in creased_shapes:
        assert LO <= len(f) <= HI, name
        assert defect(v, f) is None, name
        mesh = trimesh.Trimesh(v, f, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, name
        # sized to a box diagonal in [0.5, 2] before the random turn: the diameter (turn-invariant) is at most the
        # diagonal and at least its 1/sqrt(3)
        hull = mesh.convex_hull.vertices
        diameter = np.linalg.norm(hull[:, None] - hull[None], axis=-1).max()
        assert 0.5 / np.sqrt(3) - 1e-9 <= diameter <= 2.0 + 1e-9, name
    families = {name.split("_")[1] for name, _, _ in creased_shapes}
    assert families == set(CREASED_FAMILIES)
    assert all(name.startswith("creased_") for name, _, _ in creased_shapes)


def test_creased_meshes_are_curved_between_sharp_creases(creased_shapes):
    """What the family is for: at these face counts most facets bend 5-20 degrees within their 1-ring (the curved
    class of benchmarks/error_classes.py; CAD shapes are mostly flat there, under 5) and every shape has sharp
    creases. Shapes vary (a shallow lens is nearly flat at its resolution), so the shares are over the family."""
    flat, curved = [], []
    for name, v, f in creased_shapes:
        spread = ring_spread(face_normals(v, f), FacetContext(f, len(v), PatchSettings()).vertex_rings)
        flat.append((spread < 5.0).mean())
        curved.append(((spread >= 5.0) & (spread < 20.0)).mean())
        assert dihedral_degrees(v, f).max() > 20.0, name
    assert np.mean(curved) > 0.5 and np.mean(flat) < 0.3
    cad = [generate_shape(i, seed=0, min_faces=LO, max_faces=HI) for i in (0, 2, 4)]
    cad_flat = [(ring_spread(face_normals(v, f), FacetContext(f, len(v), PatchSettings()).vertex_rings) < 5.0).mean()
                for _, v, f in cad]
    assert np.mean(cad_flat) > np.mean(flat) + 0.2


def test_grooved_ball_lies_on_its_sphere_and_creases_are_vertex_rings():
    """The base mesh before placement: every vertex of the ball's side is on the 0.5 sphere (arcs sampled on it),
    the groove corners are whole rings of vertices at their heights (revolve puts a ring on each profile corner)."""
    recipe = creased._grooved(np.random.default_rng(3))
    v, f = recipe.mesh(0.04)
    radius = np.linalg.norm(v, axis=1)
    on_sphere = np.abs(radius - 0.5) < 1e-5
    assert on_sphere.mean() > 0.5
    assert defect(v, f) is None
    # off the sphere: cut discs (|z| = the cut) and groove walls, never outside the ball
    assert radius.max() < 0.5 + 1e-9


def test_creased_shapes_are_deterministic_and_not_training_shapes():
    name, v, f = generate_creased_shape(1, seed=2, min_faces=LO, max_faces=HI)
    again = generate_creased_shape(1, seed=2, min_faces=LO, max_faces=HI)
    assert name == again[0] == "creased_lens_000001_s2"
    np.testing.assert_array_equal(v, again[1])
    np.testing.assert_array_equal(f, again[2])
    other = generate_creased_shape(1, seed=3, min_faces=LO, max_faces=HI)
    assert other[1].shape != v.shape or not np.allclose(other[1], v)
    with pytest.raises(ValueError, match="non-negative"):
        generate_creased_shape(-1)
    with pytest.raises(ValueError, match="2000 <= min_faces"):
        generate_creased_shape(0, min_faces=100)



# ---------------------------------------------------------------- irregular connectivity
def _spread_and_regular_share(v: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    mesh = trimesh.Trimesh(v, f, process=False)
    lengths = mesh.edges_unique_length
    valence = np.bincount(mesh.edges_unique.ravel(), minlength=len(v))
    return float(lengths.std() / lengths.mean()), float((valence == 6).mean())


@pytest.mark.parametrize("index", [0, 1, 8])
def test_flip_edges_keeps_the_surface_and_its_creases_and_makes_it_irregular(shapes, index):
    name, v, f = shapes[index]
    g = flip_edges(v, f, np.random.default_rng(3))
    assert g.dtype == np.int64 and g.shape == f.shape and defect(v, g) is None, name
    before, after = _spread_and_regular_share(v, f), _spread_and_regular_share(v, g)
    assert before[0] < 0.2 and after[0] > 0.25 and before[1] > 0.8 and after[1] < 0.5, (name, before, after)
    old, new = trimesh.Trimesh(v, f, process=False), trimesh.Trimesh(v, g, process=False)
    assert new.is_winding_consistent and abs(new.volume - old.volume) < 0.01 * old.volume, name
    # every crease (dihedral over 8 degrees) is still an edge, and no flipped edge bent more than 8 degrees
    creases = {tuple(e) for e in np.sort(old.face_adjacency_edges[np.degrees(old.face_adjacency_angles) > 8.0], axis=1)}
    edges = {tuple(e) for e in np.sort(new.edges_unique, axis=1)}
    assert creases <= edges, name
    # the new triangles against the rules, corner by corner in a plain loop
    added = set(map(tuple, np.sort(g, axis=1))) - set(map(tuple, np.sort(f, axis=1)))
    assert len(added) > 0.3 * len(f), name
    for tri in g[[tuple(t) in added for t in np.sort(g, axis=1)]][:500]:
        p = v[tri]
        for c in range(3):
            u, w = p[(c + 1) % 3] - p[c], p[(c + 2) % 3] - p[c]
            corner = np.degrees(np.arccos(np.dot(u, w) / (np.linalg.norm(u) * np.linalg.norm(w))))
            assert corner >= 12.0 - 1e-9, (name, tri, corner)


def test_flip_edges_is_deterministic_leaves_its_input_and_checks_its_arguments(shapes):
    _, v, f = shapes[3]
    kept = f.copy()
    a = flip_edges(v, f, np.random.default_rng(5))
    np.testing.assert_array_equal(a, flip_edges(v, f, np.random.default_rng(5)))
    np.testing.assert_array_equal(f, kept)
    assert not np.array_equal(a, flip_edges(v, f, np.random.default_rng(6)))
    one = flip_edges(v, f, np.random.default_rng(5), share=0.2, rounds=1)
    assert 0 < (np.sort(one, axis=1) != np.sort(f, axis=1)).any(axis=1).sum() < (np.sort(a, axis=1) != np.sort(f, axis=1)).any(axis=1).sum()
    with pytest.raises(ValueError, match="share must lie in"):
        flip_edges(v, f, np.random.default_rng(0), share=0.0)
    with pytest.raises(ValueError, match="rounds must be >= 1"):
        flip_edges(v, f, np.random.default_rng(0), rounds=0)
    with pytest.raises(ValueError, match="closed oriented manifold mesh: an edge has no opposite"):
        flip_edges(v, f[1:], np.random.default_rng(0))



@pytest.mark.parametrize("index", [1, 4])
def test_grade_refines_towards_its_centres_without_moving_the_surface(shapes, index):
    name, v, f = shapes[index]
    w, g = grade(v, f, np.random.default_rng(2))
    assert defect(w, g) is None and np.array_equal(w[: len(v)], v) and len(g) > 1.3 * len(f), name
    old, new = trimesh.Trimesh(v, f, process=False), trimesh.Trimesh(w, g, process=False)
    # midpoint splits keep the piecewise-linear surface: same area, same volume, every new vertex on an old edge
    assert new.area == pytest.approx(old.area, rel=1e-9) and new.volume == pytest.approx(old.volume, rel=1e-9), name
    area = new.area_faces / np.median(new.area_faces)
    assert np.percentile(area, 95) / np.percentile(area, 5) > 4.0, name  # generated: about 1.2
    # a plain loop over new vertices: each lies in (the plane and the triangle of) an old facet
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normal = np.cross(b - a, c - a)
    for point in w[len(v):: max(1, (len(w) - len(v)) // 100)]:
        height = np.abs(np.einsum("ij,ij->i", point - a, normal)) / np.linalg.norm(normal, axis=1)
        inside = np.ones(len(f), dtype=bool)
        for p, q in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("ij,ij->i", np.cross(q - p, point - p), normal) >= -1e-12
        assert (inside & (height < 1e-9)).any(), (name, point)


def test_grade_is_deterministic_and_checks_its_arguments(shapes):
    _, v, f = shapes[1]
    a, b = grade(v, f, np.random.default_rng(7)), grade(v, f, np.random.default_rng(7))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    coarse = grade(v, f, np.random.default_rng(7), finest=0.7)
    assert len(f) < len(coarse[1]) < len(a[1])
    with pytest.raises(ValueError, match="finest must lie in"):
        grade(v, f, np.random.default_rng(0), finest=0.0)
    with pytest.raises(ValueError, match="centres and max_rounds must be >= 1"):
        grade(v, f, np.random.default_rng(0), centres=0)
    with pytest.raises(ValueError, match="closed oriented manifold mesh"):
        grade(v, f[1:], np.random.default_rng(0))


# ---------------------------------------------------------------- meshing pieces
def test_box_extrusion_is_exact():
    w, d, height, h = 0.8, 0.5, 0.3, 0.05
    loop = polygon(rect(w, d))
    v, f = extrude([loop], [(0.0, height, frozenset({0}))], h)
    assert defect(v, f) is None
    on_side = np.isclose(np.abs(v[:, 0]), w / 2) | np.isclose(np.abs(v[:, 1]), d / 2)
    assert (on_side | np.isclose(v[:, 2], 0) | np.isclose(v[:, 2], height)).all()
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.volume == pytest.approx(w * d * height, rel=1e-12)
    sharp = np.degrees(mesh.face_adjacency_angles) > 45
    edge_len = np.linalg.norm(v[mesh.face_adjacency_edges[:, 0]] - v[mesh.face_adjacency_edges[:, 1]], axis=1)
    assert edge_len[sharp].sum() == pytest.approx(4 * (w + d + height), rel=1e-12)
    assert np.allclose(np.degrees(mesh.face_adjacency_angles[sharp]), 90.0)


def shoelace(p: np.ndarray) -> float:
    return 0.5 * abs(float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])))


def test_plane_region_tiles_a_square_with_a_hole():
    h = 0.1
    outer = resample(polygon(rect(2.0, 1.0)), h)
    hole = resample(circle((0.3, 0.0), 0.3), h)
    pts, tris, _, missing = plane_region([outer, hole], h)
    assert missing == []
    np.testing.assert_array_equal(pts[: len(outer) + len(hole)], np.vstack([outer, hole]))
    a, b, c = (pts[tris[:, k]] for k in range(3))
    cross = cross2(b - a, c - a)
    assert (cross > 0).all()
    assert 0.5 * cross.sum() == pytest.approx(shoelace(outer) - shoelace(hole), rel=1e-12)
    edges = {tuple(sorted(e)) for t in tris.tolist() for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    assert all((i, i + 1) in edges for i in range(len(outer) - 1)) and (0, len(outer) - 1) in edges
    smallest = 180.0
    for p, q, r in zip(a, b, c):
        for x, y, z in ((p, q, r), (q, r, p), (r, p, q)):
            cos = np.dot(y - x, z - x) / np.linalg.norm(y - x) / np.linalg.norm(z - x)
            smallest = min(smallest, float(np.degrees(np.arccos(cos))))
    assert smallest > 20.0


def test_resample_keeps_corners_and_spacing():
    square = polygon(rect(1.0, 0.3))
    pts = resample(square, 0.07)
    for corner in square[0]:
        assert (np.linalg.norm(pts - corner, axis=1) == 0).any()
    step = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    assert step.max() <= 0.07 + 1e-12 and step.min() >= 0.035 - 1e-12


def zipper_loop(ma: int, off_a: float, mb: int, off_b: float) -> set[tuple[int, int, int]]:
    """Walk both rings by the mid angles of their edges, A first on ties (plain loop reference)."""
    a, b = list(range(ma)), list(range(100, 100 + mb))
    events = [(((i + off_a + 0.5) / ma) % 1.0, 0, i) for i in range(ma)]
    events = sorted(events + [(((j + off_b + 0.5) / mb) % 1.0, 1, j) for j in range(mb)])
    cur = {0: next(k for _, s, k in events if s == 0), 1: next(k for _, s, k in events if s == 1)}
    tris = set()
    for _, side, k in events:
        if side == 0:
            tris.add((a[k], a[(k + 1) % ma], b[cur[1]]))
        else:
            tris.add((b[(k + 1) % mb], b[k], a[cur[0]]))
        cur[side] = (k + 1) % (ma if side == 0 else mb)
    return tris


@pytest.mark.parametrize(
    ("ma", "off_a", "mb", "off_b"), [(12, 0.0, 12, 0.5), (7, 0.5, 13, 0.0), (20, 0.0, 9, 0.0), (5, 0.5, 6, 0.5)]
)
def test_zipper_matches_loop_reference_and_closes(ma, off_a, mb, off_b):
    tris = zipper(np.arange(ma), off_a, np.arange(100, 100 + mb), off_b)
    assert {tuple(int(x) for x in t) for t in tris} == zipper_loop(ma, off_a, mb, off_b)
    directed = {(int(t[i]), int(t[(i + 1) % 3])) for t in tris for i in range(3)}
    assert len(directed) == 3 * (ma + mb)
    rungs = {e for e in directed if (e[0] < 100) != (e[1] < 100)}
    assert all((e[1], e[0]) in rungs for e in rungs)  # interior edges are shared with opposite orientation


def test_defect_names_each_problem():
    cube = trimesh.creation.box()
    v, f = np.asarray(cube.vertices, dtype=np.float64), np.asarray(cube.faces, dtype=np.int64)
    assert defect(v, f) is None
    assert "opposite half-edge" in defect(v, f[1:])
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]
    assert "used twice" in defect(v, flipped)
    assert "negative volume" in defect(v, f[:, ::-1])
    assert defect(np.vstack([v, v + 5.0]), np.vstack([f, f + len(v)])) == "2 components"
    squashed = v.copy()
    squashed[squashed[:, 2] > 0, 2] = -0.5 + 1e-6
    assert "degenerate face" in defect(squashed, f)
    assert defect(v, f, max_dihedral=95.0) is None
    assert "dihedral angle of 90.0" in defect(v, f, max_dihedral=60.0)


def test_defect_finds_cubes_touching_at_a_corner():
    cube = trimesh.creation.box()
    v, f = np.asarray(cube.vertices, dtype=np.float64), np.asarray(cube.faces, dtype=np.int64)
    other = v + 1.0  # its corner (-0.5, -0.5, -0.5) + 1 is this cube's corner (0.5, 0.5, 0.5)
    mine, theirs = int(np.argmin(np.linalg.norm(v - 0.5, axis=1))), int(np.argmin(np.linalg.norm(other - 0.5, axis=1)))
    keep = np.delete(np.arange(len(v)), theirs)
    remap = np.empty(len(v), dtype=np.int64)
    remap[keep] = len(v) + np.arange(len(keep))
    remap[theirs] = mine
    joined = np.vstack([v, other[keep]]), np.vstack([f, remap[f]])
    assert mesh_report(*joined).non_manifold_edges == 0 and mesh_report(*joined).components == 1
    assert defect(*joined) == "a vertex is non-manifold or unused"


def test_inside_follows_the_even_odd_rule():
    outer = rect(2.0, 2.0)
    hole = rect(1.0, 1.0)[::-1]  # either orientation: only crossings count
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1.2, 1.2, (500, 2))
    expected = (np.abs(pts) < 1.0).all(axis=1) & ~(np.abs(pts) < 0.5).all(axis=1)
    np.testing.assert_array_equal(inside(pts, [outer, hole]), expected)
