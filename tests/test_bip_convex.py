"""BIPs of convex controls against brute-force oracles.

For convex controls S(t) = sum w_i(t) P_i is the convex hull of all weighted
vertex sums; its support function is sum w_i h_{P_i}. Every test compares
the BIP with one of those, computed here from the controls' raw vertices.
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, cKDTree

from bipcad import BIP, BSpline, PiecewiseBIP, Polyhedron, bernstein, shapes
from _oracles import (bbox_diagonal, clamped_uniform_knots, cox_de_boor, edges_paired, expected_support,
                      faces_unique, hull_distinct_planes, max_facet_violation, minkowski_hull,
                      random_directions, signed_volume, support_of_points, surface_area)

DIRS = random_directions(200, seed=7)
REL = 1e-9


# ------------------------------------------------------------ strategies
def hull_polyhedron(points: np.ndarray) -> Polyhedron:
    """Our own convex polyhedron: qhull's triangles, oriented by its facet normals."""
    h = ConvexHull(points)
    tri = h.simplices.copy()
    a, b, c = (points[tri[:, k]] for k in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), h.equations[:, :3]) < 0
    tri[inward] = tri[inward][:, ::-1]
    return Polyhedron.from_mesh(points, tri)


centers = st.tuples(*[st.floats(5.0, 20.0)] * 3)


def exactly_planar(p: Polyhedron) -> bool:
    """True when every face's vertices lie on its plane to 1e-12 of the size: the
    library merged only truly coplanar triangles (its tolerance, 1e-6, also merges
    nearly coplanar ones, and then a face of the sum is only that flat)."""
    tol = 1e-12 * bbox_diagonal(p.vertices)
    return all(np.all(np.abs(p.vertices[lp] @ f.normal - f.normal @ p.vertices[f.outer[0]]) <= tol)
               for f in p.faces for lp in f.loops)


@st.composite
def convex_control(draw):
    kind = draw(st.sampled_from(["random_convex", "own_hull"]))
    seed = draw(st.integers(0, 10 ** 6))
    center = tuple(draw(centers))
    if kind == "random_convex":
        # 5 or more points: 4 random points can make a thin tetrahedron that
        # from_mesh refuses (see test_polyhedron.py::test_random_convex_thin_tetrahedron)
        n, scale = draw(st.integers(5, 14)), draw(st.floats(0.5, 3.0))
        p = shapes.random_convex(n, seed=seed, scale=scale, center=center)
        p.name = f"shapes.random_convex({n}, seed={seed}, scale={scale!r}, center={center!r})"
    else:
        n = draw(st.integers(5, 16))
        p = own_hull(n, seed, center)
        p.name = f"own_hull({n}, {seed}, {center!r})"
    assume(exactly_planar(p))
    return p


def own_hull(n: int, seed: int, center) -> Polyhedron:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, size=(n, 3)) * rng.uniform(0.3, 3.0, size=3)
    return hull_polyhedron(pts + np.asarray(center))


@st.composite
def degenerate_control(draw):
    """CAD-like convex controls: boxes, low-poly cylinders and cones, octahedra, possibly rotated."""
    kind = draw(st.sampled_from(["box", "cylinder", "cone", "octahedron", "random_convex"]))
    center = np.array(draw(centers))
    if kind == "box":
        p = shapes.box(tuple(draw(st.sampled_from([0.5, 1.0, 2.0, 3.0])) for _ in range(3)))
    elif kind == "cylinder":
        p = shapes.cylinder(draw(st.sampled_from([0.5, 1.0])), draw(st.sampled_from([1.0, 3.0])),
                            draw(st.integers(3, 8)), axis=draw(st.sampled_from("xyz")))
    elif kind == "cone":
        p = shapes.cone(1.0, 2.0, draw(st.integers(3, 8)))
    elif kind == "octahedron":
        p = shapes.octahedron(draw(st.sampled_from([0.5, 1.0, 2.0])))
    else:
        p = shapes.random_convex(8, seed=draw(st.integers(0, 1000)))
    turn = draw(st.sampled_from(["none", "none", "quarter", "z45", "random"]))
    if turn == "quarter":
        p = p.transformed(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    elif turn == "z45":
        p = p.transformed(trimesh.transformations.rotation_matrix(np.pi / 4, [0, 0, 1]))
    elif turn == "random":
        p = p.transformed(trimesh.transformations.random_rotation_matrix(
            np.random.default_rng(draw(st.integers(0, 1000))).random(3)))
    return p.translated(center)


convex_controls = st.lists(convex_control(), min_size=2, max_size=5)
degenerate_controls = st.lists(degenerate_control(), min_size=2, max_size=4)
open_t = st.floats(0.01, 0.99)


# --------------------------------------------------------------- checks
def check_support(bip, controls, w, t):
    pts = bip.evaluate(t)
    scale = bbox_diagonal(pts)
    expect = expected_support([c.vertices for c in controls], w, DIRS)
    got = support_of_points(pts, DIRS)
    assert np.max(np.abs(got - expect)) <= REL * scale
    # the public support() agrees with the vertex maximum
    assert np.allclose(bip.support(DIRS, t), got, rtol=0, atol=1e-12 * scale)


def check_against_hull(bip, controls, w, t):
    """Mesh closed, outward, without duplicates; same volume/area/vertices as the brute-force hull."""
    hull = minkowski_hull([c.vertices for c in controls], w)
    pts = bip.evaluate(t)
    scale = bbox_diagonal(hull.points[hull.vertices])
    # every BIP vertex satisfies every facet inequality of S(t)
    assert max_facet_violation(hull, pts) <= REL * scale
    # every vertex of S(t) is a BIP vertex
    dist, _ = cKDTree(pts).query(hull.points[hull.vertices])
    assert dist.max() <= REL * scale
    m = bip.mesh(t)
    assert m.is_watertight
    assert m.is_winding_consistent
    assert edges_paired(m.faces)
    assert faces_unique(m.faces)
    vol = signed_volume(m.vertices, m.faces)
    assert vol > 0
    assert vol == pytest.approx(hull.volume, rel=REL)
    assert surface_area(m.vertices, m.faces) == pytest.approx(hull.area, rel=REL)
    assert m.volume == pytest.approx(hull.volume, rel=1e-8)
    return hull


def check_structure(bip, controls, w, t):
    """Each face is a planar convex polygon on the supporting plane of its normal."""
    s = bip.structure
    pts = bip.evaluate(t)
    scale = bbox_diagonal(pts)
    assert s.closed
    assert s.normals.shape == (bip.n_faces, 3)
    assert np.allclose(np.linalg.norm(s.normals, axis=1), 1.0, atol=1e-12)
    h = expected_support([c.vertices for c in controls], w, s.normals)
    seen = set()
    for f in range(bip.n_faces):
        loop = s.face(f)
        assert len(loop) >= 3
        assert len(set(loop.tolist())) == len(loop)
        key = frozenset(loop.tolist())
        assert key not in seen  # no two faces with the same vertices
        seen.add(key)
        n = s.normals[f]
        p = pts[loop]
        assert np.all(np.abs(p @ n - h[f]) <= REL * scale)  # on the supporting plane
        d = np.roll(p, -1, axis=0) - p
        turn = np.cross(d, np.roll(d, -1, axis=0)) @ n
        assert np.all(turn > -REL * scale ** 2)  # convex, counter-clockwise about n
        q = p - p.mean(axis=0)
        assert np.cross(q, np.roll(q, -1, axis=0)).sum(axis=0) @ n > -REL * scale ** 2
    # no two faces share a normal
    pairs = cKDTree(s.normals).query_pairs(1e-9)
    assert not pairs
    assert s.tuples.shape == (bip.n_vertices, len(controls))


def weights_of(n, t):
    return bernstein(t, n - 1)


# ------------------------------------------------------ property tests
@settings(max_examples=30)
@given(controls=convex_controls, t=open_t)
def test_support_identity(controls, t):
    bip = BIP.build(controls)
    assert bip.exact
    w = weights_of(len(controls), t)
    assert np.allclose(bip.weights(t), w)
    check_support(bip, controls, w, t)


@settings(max_examples=30)
@given(controls=convex_controls, t=open_t)
def test_mesh_equals_bruteforce_hull(controls, t):
    bip = BIP.build(controls)
    w = weights_of(len(controls), t)
    check_against_hull(bip, controls, w, t)


@settings(max_examples=25)
@given(controls=convex_controls, t=open_t)
def test_faces_lie_on_support_planes(controls, t):
    bip = BIP.build(controls)
    check_structure(bip, controls, weights_of(len(controls), t), t)


@settings(max_examples=25)
@given(controls=convex_controls, ts=st.lists(open_t, min_size=3, max_size=3))
def test_face_count_constant_in_open_interval(controls, ts):
    bip = BIP.build(controls)
    counts = set()
    n_tri = set()
    for t in [0.5, *ts]:
        w = weights_of(len(controls), t)
        n_tri.add(len(bip.mesh(t).faces))
        # the brute-force oracle resolves a face only while it is wider than qhull's precision: a face
        # that scales with a weight of 2e-8 (degree 4 at t = 0.988) is merged away by qhull, not by us
        if w.min() >= 1e-6:
            counts.add(hull_distinct_planes(minkowski_hull([c.vertices for c in controls], w)))
    assert counts == {bip.n_faces}
    assert len(n_tri) == 1  # the BIP's own structure is the same at every t, the extreme ones too


@settings(max_examples=25)
@given(controls=convex_controls)
def test_ends_are_the_end_controls(controls):
    bip = BIP.build(controls)
    for t, c in ((0.0, controls[0]), (1.0, controls[-1])):
        m = bip.mesh(t)
        assert m.is_watertight and m.is_winding_consistent
        assert signed_volume(m.vertices, m.faces) == pytest.approx(c.volume, rel=REL)
        assert m.area == pytest.approx(c.area, rel=REL)
        assert len(m.vertices) == len(c.vertices)
        dist, _ = cKDTree(c.vertices).query(m.vertices)
        assert dist.max() <= 1e-12 * bbox_diagonal(c.vertices) + 1e-12
        assert np.allclose(bip.evaluate(t).min(axis=0), c.bounds[0]) and np.allclose(
            bip.evaluate(t).max(axis=0), c.bounds[1])


@settings(max_examples=30)
@given(controls=degenerate_controls, t=open_t)
def test_cad_like_controls(controls, t):
    bip = BIP.build(controls)
    w = weights_of(len(controls), t)
    check_support(bip, controls, w, t)
    hull = check_against_hull(bip, controls, w, t)
    check_structure(bip, controls, w, t)
    assert bip.n_faces == hull_distinct_planes(hull)


@settings(max_examples=25)
@given(controls=convex_controls, t=open_t, which=st.integers(0, 4),
       d=st.tuples(*[st.floats(-10.0, 10.0)] * 3))
def test_translating_a_control_translates_the_bip(controls, t, which, d):
    which %= len(controls)
    d = np.array(d)
    bip = BIP.build(controls)
    moved = list(controls)
    moved[which] = controls[which].translated(d)
    bip2 = BIP.build(moved)
    w = weights_of(len(controls), t)
    a = bip.evaluate(t) + w[which] * d
    b = bip2.evaluate(t)
    assert bip2.n_vertices == bip.n_vertices and bip2.n_faces == bip.n_faces
    tol = 1e-9 * bbox_diagonal(a)
    assert cKDTree(a).query(b)[0].max() <= tol
    assert cKDTree(b).query(a)[0].max() <= tol
    assert bip2.mesh(t).volume == pytest.approx(bip.mesh(t).volume, rel=1e-8)


@settings(max_examples=25)
@given(controls=convex_controls, ts=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=6))
def test_evaluate_array_matches_scalar(controls, ts):
    bip = BIP.build(controls)
    many = bip.evaluate(np.array(ts))
    assert many.shape == (len(ts), bip.n_vertices, 3)
    for i, t in enumerate(ts):
        assert np.allclose(many[i], bip.evaluate(t), rtol=0, atol=1e-12)
        assert bip.evaluate(t).shape == (bip.n_vertices, 3)
        # and the positions are the weighted sums of the tuples' control vertices
        w = weights_of(len(controls), t)
        direct = sum(w[k] * controls[k].vertices[bip.structure.tuples[:, k]] for k in range(len(controls)))
        assert np.allclose(bip.evaluate(t), direct, rtol=0, atol=1e-12)


# ------------------------------------------------------ named degenerate cases
def axis_boxes():
    sizes = [np.array([1.0, 2.0, 3.0]), np.array([4.0, 0.5, 1.5]), np.array([2.0, 2.0, 0.25])]
    cents = [np.array([5.0, 6.0, 7.0]), np.array([12.0, 9.0, 15.0]), np.array([18.0, 5.0, 6.0])]
    return sizes, cents


@pytest.mark.parametrize("k", [2, 3])
@pytest.mark.parametrize("t", [0.2, 0.5, 0.77])
def test_axis_aligned_boxes_sum_to_a_box(k, t):
    sizes, cents = axis_boxes()
    ctrl = [shapes.box(sizes[i], cents[i]) for i in range(k)]
    bip = BIP.build(ctrl)
    w = weights_of(k, t)
    size = sum(w[i] * sizes[i] for i in range(k))
    c = sum(w[i] * cents[i] for i in range(k))
    assert bip.n_faces == 6
    assert bip.n_vertices == 8
    pts = bip.evaluate(t)
    assert np.allclose(pts.min(axis=0), c - size / 2, rtol=0, atol=1e-12)
    assert np.allclose(pts.max(axis=0), c + size / 2, rtol=0, atol=1e-12)
    m = bip.mesh(t)
    assert m.is_watertight and m.is_winding_consistent
    assert signed_volume(m.vertices, m.faces) == pytest.approx(np.prod(size), rel=1e-12)
    assert m.area == pytest.approx(2 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2]), rel=1e-12)
    check_structure(bip, ctrl, w, t)


def test_boxes_with_the_same_rotation_stay_a_box():
    rot = trimesh.transformations.rotation_matrix(0.6, [1.0, 2.0, 0.5])
    sizes, cents = axis_boxes()
    ctrl = [shapes.box(sizes[i]).transformed(rot).translated(cents[i]) for i in range(3)]
    bip = BIP.build(ctrl)
    assert bip.n_faces == 6 and bip.n_vertices == 8
    for t in (0.3, 0.6):
        w = weights_of(3, t)
        size = sum(w[i] * sizes[i] for i in range(3))
        m = bip.mesh(t)
        assert m.is_watertight
        assert signed_volume(m.vertices, m.faces) == pytest.approx(np.prod(size), rel=1e-10)
        normals = np.concatenate([np.eye(3), -np.eye(3)]) @ rot[:3, :3].T
        assert cKDTree(normals).query(bip.structure.normals)[0].max() < 1e-9
        check_against_hull(bip, ctrl, w, t)


def test_boxes_with_different_rotations():
    r1 = trimesh.transformations.rotation_matrix(0.6, [1.0, 2.0, 0.5])
    r2 = trimesh.transformations.rotation_matrix(1.1, [0.0, 1.0, -1.0])
    ctrl = [shapes.box((1, 2, 3)).transformed(r1).translated((6, 6, 6)),
            shapes.box((2, 1, 1)).transformed(r2).translated((14, 8, 10))]
    bip = BIP.build(ctrl)
    for t in (0.25, 0.5, 0.9):
        w = weights_of(2, t)
        hull = check_against_hull(bip, ctrl, w, t)
        assert bip.n_faces == hull_distinct_planes(hull)
        check_structure(bip, ctrl, w, t)


def test_box_and_box_turned_45_degrees_is_an_octagonal_prism():
    a = shapes.box((2, 2, 1), center=(8, 8, 8))
    b = shapes.box((2, 2, 3)).transformed(trimesh.transformations.rotation_matrix(np.pi / 4, [0, 0, 1]))
    b = b.translated((15, 9, 6))
    bip = BIP.build([a, b])
    assert bip.n_faces == 10  # 8 sides, top, bottom
    for t in (0.3, 0.5):
        w = weights_of(2, t)
        hull = check_against_hull(bip, [a, b], w, t)
        assert hull_distinct_planes(hull) == 10
        check_structure(bip, [a, b], w, t)


def test_cube_and_octahedron():
    ctrl = [shapes.box((2, 2, 2), center=(6, 7, 8)), shapes.octahedron(1.5, center=(15, 12, 9))]
    bip = BIP.build(ctrl)
    # 6 cube faces, 8 octahedron faces, 12 parallelograms from crossing edges
    assert bip.n_faces == 26
    for t in (0.2, 0.5, 0.8):
        w = weights_of(2, t)
        check_support(bip, ctrl, w, t)
        hull = check_against_hull(bip, ctrl, w, t)
        assert hull_distinct_planes(hull) == 26
        check_structure(bip, ctrl, w, t)


@pytest.mark.parametrize("make", [
    lambda: shapes.box((1.0, 2.0, 3.0), center=(9, 9, 9)),
    lambda: shapes.uv_sphere(2.0, 12, 6, center=(7, 8, 9)),
    lambda: shapes.random_convex(15, seed=4, scale=2.0, center=(10, 12, 14)),
    lambda: shapes.cylinder(1.0, 3.0, 7, axis="y", center=(6, 6, 6)),
], ids=["box", "sphere", "random", "cylinder"])
def test_four_identical_controls(make):
    p = make()
    bip = BIP.build([p, p, p, p])
    assert bip.n_faces == len(p.faces)
    assert bip.n_vertices == len(p.vertices)
    for t in (0.0, 0.3, 0.5, 1.0):
        m = bip.mesh(t)
        assert m.is_watertight
        assert signed_volume(m.vertices, m.faces) == pytest.approx(p.volume, rel=1e-10)
        assert m.area == pytest.approx(p.area, rel=1e-10)
        dist, _ = cKDTree(p.vertices).query(m.vertices)
        assert dist.max() < 1e-9


def test_prisms_with_coplanar_faces():
    hexa = shapes.cylinder(1.0, 1.0, 6, axis="z", center=(6, 6, 6))
    tri = shapes.cylinder(1.5, 2.0, 3, axis="z").transformed(
        trimesh.transformations.rotation_matrix(0.3, [0, 0, 1])).translated((12, 7, 9))
    box = shapes.box((1, 2, 0.5), center=(16, 15, 7))
    ctrl = [hexa, tri, box]
    bip = BIP.build(ctrl)
    for t in (0.3, 0.6):
        w = weights_of(3, t)
        check_support(bip, ctrl, w, t)
        hull = check_against_hull(bip, ctrl, w, t)
        assert bip.n_faces == hull_distinct_planes(hull)
        check_structure(bip, ctrl, w, t)
    # all the controls are prisms over z: so is the sum (top, bottom, sides)
    tops = np.abs(np.abs(bip.structure.normals[:, 2]) - 1) < 1e-12
    assert tops.sum() == 2
    assert np.all(np.abs(bip.structure.normals[~tops, 2]) < 1e-12)


def test_crossed_cylinders():
    ctrl = [shapes.cylinder(1.0, 4.0, 8, axis=a, center=c)
            for a, c in (("x", (6, 6, 6)), ("y", (12, 8, 10)), ("z", (9, 16, 7)))]
    bip = BIP.build(ctrl)
    for t in (0.25, 0.5, 0.8):
        w = weights_of(3, t)
        check_support(bip, ctrl, w, t)
        hull = check_against_hull(bip, ctrl, w, t)
        assert bip.n_faces == hull_distinct_planes(hull)
        check_structure(bip, ctrl, w, t)


def test_demo_controls():
    ctrl = [c.translated((5, 5, 5)) for c in shapes.demo_controls()]
    bip = BIP.build(ctrl)
    assert bip.exact
    for t in (0.2, 0.5):
        w = weights_of(4, t)
        check_support(bip, ctrl, w, t)
        check_against_hull(bip, ctrl, w, t)


def test_single_control():
    p = shapes.random_convex(10, seed=5, center=(8, 8, 8))
    bip = BIP.build([p])
    for t in (0.0, 0.5, 1.0):
        m = bip.mesh(t)
        assert m.is_watertight
        assert signed_volume(m.vertices, m.faces) == pytest.approx(p.volume, rel=1e-12)


# ------------------------------------------------------------ B-splines
def six_controls():
    return [shapes.random_convex(10, seed=20 + i, scale=1.5, center=(5 + 3 * i, 10 + (i % 2) * 4, 8 + i))
            for i in range(6)]


def test_bspline_six_controls_piecewise():
    ctrl = six_controls()
    bip = BIP.build(ctrl, basis="bspline")
    assert isinstance(bip, PiecewiseBIP)
    assert bip.exact
    assert len(bip.pieces) == 3
    assert bip.domain == (0.0, 1.0)
    knots = clamped_uniform_knots(6, 3)
    rng = np.random.default_rng(11)
    for j, piece in enumerate(bip.pieces):
        lo, hi = j / 3, (j + 1) / 3
        assert piece.span.start == pytest.approx(lo) and piece.span.stop == pytest.approx(hi)
        assert piece.span.controls == (j, j + 1, j + 2, j + 3)
        for t in rng.uniform(lo, hi, size=2):
            assert bip.piece(t) is piece
            w = cox_de_boor(t, 3, knots)
            assert np.allclose(bip.weights(t), w, atol=1e-14)
            assert np.count_nonzero(w) == 4
            pts = bip.evaluate(t)
            scale = bbox_diagonal(pts)
            got = support_of_points(pts, DIRS)
            assert np.max(np.abs(got - expected_support([c.vertices for c in ctrl], w, DIRS))) <= REL * scale
            active = [ctrl[i] for i in piece.span.controls]
            check_against_hull(piece, active, w[list(piece.span.controls)], t)
            m = bip.mesh(t)
            assert m.is_watertight and m.is_winding_consistent
    # a knot belongs to the span on its right
    assert bip.piece(1 / 3) is bip.pieces[1]
    assert bip.piece(1.0) is bip.pieces[-1]


@pytest.mark.parametrize("t", [0.0, 1 / 3, 2 / 3, 1.0])
def test_bspline_mesh_at_knots(t):
    # at a knot one active weight is zero: the collapsed mesh is still S(t)
    ctrl = six_controls()
    bip = BIP.build(ctrl, basis="bspline")
    w = cox_de_boor(t, 3, clamped_uniform_knots(6, 3))
    hull = minkowski_hull([c.vertices for c in ctrl], w)
    m = bip.mesh(t)
    assert m.is_watertight and m.is_winding_consistent
    assert faces_unique(m.faces)
    assert signed_volume(m.vertices, m.faces) == pytest.approx(hull.volume, rel=REL)
    assert m.area == pytest.approx(hull.area, rel=REL)


def test_bspline_nonuniform_knots_bip():
    ctrl = six_controls()[:5]
    knots = [0, 0, 0, 0.15, 0.7, 1, 1, 1]
    bip = BIP.build(ctrl, basis=BSpline(2, knots))
    assert len(bip.pieces) == 3
    for t in (0.05, 0.4, 0.69, 0.9):
        w = cox_de_boor(t, 2, knots)
        hull = minkowski_hull([c.vertices for c in ctrl], w)
        m = bip.mesh(t)
        assert m.is_watertight
        assert signed_volume(m.vertices, m.faces) == pytest.approx(hull.volume, rel=REL)


def test_bspline_evaluate_array_within_one_span():
    bip = BIP.build(six_controls(), basis="bspline")
    ts = np.array([0.4, 0.5, 0.6])
    many = bip.evaluate(ts)
    for i, t in enumerate(ts):
        assert np.allclose(many[i], bip.evaluate(t), atol=1e-12)
    with pytest.raises(ValueError, match="different knot spans"):
        bip.evaluate(np.array([0.1, 0.9]))


def test_linear_basis_two_controls():
    ctrl = [shapes.random_convex(12, seed=1, center=(6, 6, 6)), shapes.box((1, 2, 1), center=(14, 9, 10))]
    lin = BIP.build(ctrl, basis="linear")
    bez = BIP.build(ctrl)
    assert isinstance(lin, BIP)  # one span
    for t in (0.0, 0.25, 0.5, 0.9, 1.0):
        assert np.allclose(lin.weights(t), [1 - t, t], atol=1e-15)
        a = lin.mesh(t)
        b = bez.mesh(t)
        assert a.volume == pytest.approx(b.volume, rel=1e-10)
        hull = minkowski_hull([c.vertices for c in ctrl], [1 - t, t])
        assert signed_volume(a.vertices, a.faces) == pytest.approx(hull.volume, rel=REL)


def test_linear_basis_interpolates_middle_control():
    ctrl = six_controls()[:3]
    lin = BIP.build(ctrl, basis="linear")
    assert isinstance(lin, PiecewiseBIP) and len(lin.pieces) == 2
    m = lin.mesh(0.5)  # weights (0, 1, 0): exactly the middle control
    assert signed_volume(m.vertices, m.faces) == pytest.approx(ctrl[1].volume, rel=1e-12)
    assert cKDTree(ctrl[1].vertices).query(m.vertices)[0].max() < 1e-12
    assert len(m.vertices) == len(ctrl[1].vertices)


# ------------------------------------------------------------ storage and inputs
def test_save_load_round_trip(tmp_path):
    ctrl = [shapes.random_convex(12, seed=2, center=(6, 6, 6)), shapes.box((1, 2, 1), center=(14, 9, 10)),
            shapes.octahedron(1.0, center=(10, 15, 8))]
    bip = BIP.build(ctrl)
    path = tmp_path / "morph.bip"
    bip.save(path)
    assert path.exists() and not (tmp_path / "morph.bip.npz").exists()
    back = BIP.load(path)
    assert isinstance(back, BIP)
    assert back.exact == bip.exact
    assert back.basis == bip.basis
    assert back.n_faces == bip.n_faces and back.n_vertices == bip.n_vertices
    ts = np.linspace(0, 1, 7)
    assert np.array_equal(back.evaluate(ts), bip.evaluate(ts))
    for t in (0.0, 0.4, 1.0):
        assert np.array_equal(back.mesh(t).faces, bip.mesh(t).faces)
        assert np.array_equal(back.mesh(t).vertices, bip.mesh(t).vertices)
    for a, b in zip(back.controls, ctrl):
        assert np.array_equal(a.vertices, b.vertices)
        assert a.volume == pytest.approx(b.volume, rel=1e-14)


def test_save_load_piecewise(tmp_path):
    bip = BIP.build(six_controls(), basis="bspline", degree=2)
    path = tmp_path / "spline.npz"
    bip.save(path)
    back = BIP.load(path)
    assert isinstance(back, PiecewiseBIP)
    assert back.basis == bip.basis
    assert len(back.pieces) == len(bip.pieces)
    for t in (0.0, 0.1, 0.3, 0.55, 0.8, 1.0):
        assert np.array_equal(back.evaluate(t), bip.evaluate(t))
        assert back.mesh(t).volume == pytest.approx(bip.mesh(t).volume, rel=1e-14)


def test_load_errors(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        BIP.load(tmp_path / "missing.bip")
    junk = tmp_path / "junk.bip"
    junk.write_bytes(b"not a bip")
    with pytest.raises(ValueError, match="not a saved BIP"):
        BIP.load(junk)


def test_controls_as_files_and_trimesh(tmp_path):
    a = shapes.box((1, 2, 3), center=(5.5, 6.5, 7.5))
    b = shapes.octahedron(1.0, center=(12.0, 8.0, 9.0))
    path = tmp_path / "a.stl"
    a.to_trimesh().export(path)
    ref = BIP.build([a, b])
    for ctrl in ([str(path), b], [path, b.to_trimesh()], [a.to_trimesh(), b]):
        bip = BIP.build(ctrl)
        assert bip.n_faces == ref.n_faces
        assert bip.mesh(0.4).volume == pytest.approx(ref.mesh(0.4).volume, rel=1e-9)


def test_bad_controls():
    with pytest.raises(ValueError, match="at least one control"):
        BIP.build([])
    with pytest.raises(ValueError, match="control 1 is a int"):
        BIP.build([shapes.box(), 3])


# ------------------------------------------------------------ tolerance-sized cases
def test_nearly_coplanar_control_faces():
    # own_hull(9, 1116) has two adjacent hull triangles 2.7e-6 (of its size) off
    # coplanar: merged into one slightly bent face under a loose tolerance, kept
    # apart under a tight one. Either way the sum must be closed, with the right
    # support and (to the bend) the right volume.
    ctrl = [own_hull(5, 0, (5.0, 5.0, 5.0)), own_hull(9, 1116, (5.0, 5.0, 5.0))]
    bip = BIP.build(ctrl)
    for t in (0.2, 0.5, 0.8):
        w = weights_of(2, t)
        check_support(bip, ctrl, w, t)
        hull = minkowski_hull([c.vertices for c in ctrl], w)
        m = bip.mesh(t)
        assert m.is_watertight and m.is_winding_consistent and faces_unique(m.faces)
        assert signed_volume(m.vertices, m.faces) == pytest.approx(hull.volume, rel=1e-5)
        assert max_facet_violation(hull, bip.evaluate(t)) <= 1e-9 * bbox_diagonal(bip.evaluate(t))


def test_face_bent_within_tolerance():
    # a box whose top is bent by a third of the linear tolerance: one face for the
    # library; the BIP must still be closed and match the hull to that bend
    from bipcad import TOL

    m = trimesh.creation.box(extents=(2.0, 1.0, 1.5))
    v = m.vertices.copy()
    diag = bbox_diagonal(v)
    top = np.flatnonzero(np.isclose(v[:, 2], 0.75))
    v[top[0], 2] += TOL.relative * diag / 3
    bent = Polyhedron.from_mesh(v + 6.0, m.faces)
    assert len(bent.faces) == 6
    ctrl = [bent, shapes.octahedron(1.0, center=(14.0, 9.0, 8.0))]
    bip = BIP.build(ctrl)
    for t in (0.3, 0.7):
        w = weights_of(2, t)
        check_support(bip, ctrl, w, t)
        hull = minkowski_hull([c.vertices for c in ctrl], w)
        mesh = bip.mesh(t)
        assert mesh.is_watertight and mesh.is_winding_consistent and faces_unique(mesh.faces)
        assert signed_volume(mesh.vertices, mesh.faces) == pytest.approx(hull.volume, rel=10 * TOL.relative + 1e-12)


@pytest.mark.parametrize("make", [
    lambda: [shapes.cone(1.0, 2.0, 40, center=(6, 6, 6)), shapes.cone(0.5, 1.0, 36, center=(14, 9, 8))],
    lambda: [shapes.cone(1.0, 2.0, 40, center=(6, 6, 6)),
             shapes.cone(0.7, 1.5, 33).transformed(
                 trimesh.transformations.rotation_matrix(2.0, [1, 0, 1])).translated((14, 9, 8))],
    lambda: [shapes.cone(1.0, 2.0, 40, center=(6, 6, 6)), shapes.cylinder(0.6, 2.0, 40, axis="z", center=(12, 8, 9))],
    lambda: [shapes.uv_sphere(1.0, 36, 6, center=(6, 6, 6)), shapes.box((1, 2, 1), center=(12, 8, 9)),
             shapes.cone(0.8, 1.0, 34, center=(9, 15, 10))],
], ids=["coaxial-cones", "tilted-cones", "cone-cylinder", "sphere-box-cone"])
def test_high_degree_vertices(make):
    # apexes and poles with more than 32 edges, coaxial fans sharing a hub normal
    ctrl = make()
    bip = BIP.build(ctrl)
    for t in (0.3, 0.6):
        w = weights_of(len(ctrl), t)
        check_support(bip, ctrl, w, t)
        hull = check_against_hull(bip, ctrl, w, t)
        assert bip.n_faces == hull_distinct_planes(hull)
        check_structure(bip, ctrl, w, t)


def test_hull_fallback_structure_is_the_exact_sum():
    """The qhull route used when noisy input opens the normal-grouping construction:
    closed, and the same solid as the brute-force hull at every t."""
    from bipcad.minkowski.hull import hull_structure
    from bipcad.minkowski.gauss import GaussMap

    controls = [shapes.box((1, 2, 3), center=(5, 4, 3)), shapes.octahedron(center=(-3, 2, 7)),
                shapes.uv_sphere(1, 8, 4, center=(2, -6, 1))]
    maps = [GaussMap.of(c) for c in controls]
    s = hull_structure(maps, np.array([0.3, 0.3, 0.4]))
    assert s.closed
    normal = BIP.build(controls)
    fallback = BIP(controls, normal.basis, normal.span, s, True)
    u = random_directions(100, seed=3)
    for t in (0.2, 0.5, 0.9):
        m = fallback.mesh(t)
        assert m.is_watertight and m.is_winding_consistent
        hull = minkowski_hull([c.vertices for c in controls], fallback.weights(t))
        assert m.volume == pytest.approx(hull.volume, rel=1e-9)
        assert np.allclose(fallback.support(u, t),
                           expected_support([c.vertices for c in controls], fallback.weights(t), u), atol=1e-9)


def _hull_built(controls):
    """The BIP of ``controls`` by the hull route, in one batch of :meth:`BIP.build_many`
    with two other sets (the controls reversed, and moved): the structures of a batch
    share one array, so the set tested must not see the others'."""
    built = BIP.build_many([controls, controls[::-1], [c.translated((1.5, -2.0, 0.5)) for c in controls]])
    assert all(b.exact for b in built)
    return built[0]


@settings(max_examples=30)
@given(controls=convex_controls, t=open_t)
def test_hull_route_is_the_exact_sum(controls, t):
    """BIP.build_many (qhull's hull, checked at a second weight): closed, the brute-force
    hull's solid, its faces the support planes, as many faces as the paper's construction."""
    bip = _hull_built(controls)
    w = weights_of(len(controls), t)
    check_support(bip, controls, w, t)
    check_against_hull(bip, controls, w, t)
    check_structure(bip, controls, w, t)
    assert bip.n_faces == BIP.build(controls).n_faces


@settings(max_examples=30)
@given(controls=degenerate_controls, t=open_t)
def test_hull_route_on_cad_like_controls(controls, t):
    """Parallel and coplanar faces (boxes, prisms, octahedra, turned or not): one face per
    plane, as the paper's construction makes them."""
    bip = _hull_built(controls)
    w = weights_of(len(controls), t)
    check_support(bip, controls, w, t)
    hull = check_against_hull(bip, controls, w, t)
    check_structure(bip, controls, w, t)
    assert bip.n_faces == hull_distinct_planes(hull)


def test_hull_route_falls_back_to_the_paper_where_the_check_fails(monkeypatch):
    """A sum whose hull structure fails its check is built by the normal grouping."""
    import bipcad.minkowski.bip as bip_module

    controls = [shapes.box((1, 2, 3), center=(5, 4, 3)), shapes.octahedron(center=(-3, 2, 7))]
    monkeypatch.setattr(bip_module, "checked_hull_structures", lambda sums, *a, **k: [None] * len(sums))
    (bip,) = BIP.build_many([controls])
    paper = BIP.build(controls)
    assert np.array_equal(bip.structure.tuples, paper.structure.tuples)
    assert np.array_equal(bip.structure.loops, paper.structure.loops)


def test_hull_route_with_several_spans_builds_each_span():
    """A B-spline of several spans is not batched: each set gets its PiecewiseBIP, each span
    by the hull route; at the knots and the ends (weights of zero: corners of the strips
    collapse) still closed and the brute-force hull's volume."""
    controls = six_controls()
    (bip,) = BIP.build_many([controls], basis="bspline", degree=2)
    assert isinstance(bip, PiecewiseBIP)
    for t in (0.0, 0.1, 0.25, 0.5, 0.6, 0.75, 0.9, 1.0):
        hull = minkowski_hull([c.vertices for c in controls], bip.weights(t))
        m = bip.mesh(t)
        assert m.is_watertight and m.is_winding_consistent
        assert m.volume == pytest.approx(hull.volume, rel=1e-9)


def test_hull_route_with_a_fine_control():
    """A control of more corners than the batch pads (a 24 x 12 sphere, 578 corners): its
    supports are checked sum by sum; the sums are still the brute-force hull's solids."""
    from bipcad.minkowski.hull import _PAD_WIDTH

    sphere = shapes.uv_sphere(1.0, 24, 12, center=(7, -3, 12))
    assert len(sphere.vertices) > _PAD_WIDTH
    sets = [[sphere, shapes.box((1, 2, 3), center=(5, 4, 3))], [shapes.octahedron(center=(-3, 2, 7)), sphere]]
    from bipcad.minkowski.gauss import GaussMap
    from bipcad.minkowski.hull import checked_hull_structures

    maps = [[GaussMap.of(c, known_convex=True) for c in controls] for controls in sets]
    assert all(s is not None for s in checked_hull_structures(maps, weights_of(2, 0.55), weights_of(2, 0.38)))
    for bip, controls in zip(BIP.build_many(sets), sets):
        for t in (0.2, 0.5, 0.9):
            w = weights_of(2, t)
            check_against_hull(bip, controls, w, t)
            check_structure(bip, controls, w, t)


def test_hull_route_gives_none_where_qhull_makes_no_hull(monkeypatch):
    """Where qhull refuses a sum (flat input) the batch says None for it, also when it
    refuses every sum of the batch, and build_many builds those by the paper's way."""
    from scipy.spatial import QhullError

    import bipcad.minkowski.hull as hull_module
    from bipcad.minkowski.gauss import GaussMap

    def refuse(maps, w):
        raise QhullError("flat")

    controls = [shapes.box((1, 2, 3), center=(5, 4, 3)), shapes.octahedron(center=(-3, 2, 7))]
    maps = [GaussMap.of(c, known_convex=True) for c in controls]
    monkeypatch.setattr(hull_module, "_hull", refuse)
    assert hull_module.checked_hull_structures([maps, maps], weights_of(2, 0.55), weights_of(2, 0.38)) == [None, None]
    (bip,) = BIP.build_many([controls])
    assert np.array_equal(bip.structure.loops, BIP.build(controls).structure.loops)
