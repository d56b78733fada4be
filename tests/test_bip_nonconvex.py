"""BIPs of non-convex controls: the paper's AGREL surfaces.

For non-convex controls the BIP is a display surface, not a solid: it lies in
S(t) = sum w_i P_i and contains the boundary of S(t). The reference S(t) is
manifold3d's Minkowski sum, with two workarounds for manifold3d 3.5.5:

* its minkowski_sum is wrong when an operand does not contain the origin, so
  every operand is moved to put an interior point at the origin, and the
  result moved back;
* it can miss the interior of an operand, so the operands themselves are
  unioned in (each is a subset of the sum, as the other contains the origin).
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from bipcad import BIP, Polyhedron, bernstein, shapes
from _oracles import (bbox_diagonal, expected_support, point_triangle_distance, random_directions,
                      sample_on_triangles, signed_volume, support_of_points, winding_number)

import manifold3d as m3d  # noqa: E402  (a pinned dependency: never skipped)

DIRS = random_directions(200, seed=13)


# ---------------------------------------------------------------- reference
def to_manifold(vertices, triangles):
    mesh = m3d.Mesh64(vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
                      tri_verts=np.ascontiguousarray(triangles, dtype=np.uint64))
    m = m3d.Manifold(mesh)
    assert not m.is_empty()
    return m


def interior_point(poly: Polyhedron) -> np.ndarray:
    """A point well inside a (possibly non-convex) solid: a face centroid pushed
    inwards, the candidate farthest from the surface among those inside."""
    tris = poly.vertices[poly.triangles]
    normals = poly.face_normals[poly.triangle_faces]
    diag = bbox_diagonal(poly.vertices)
    cands = np.concatenate([tris.mean(axis=1) - s * diag * normals for s in (0.02, 0.05, 0.1)])
    inside = winding_number(cands, tris) > 0.99
    cands = cands[inside]
    assert len(cands)
    return cands[np.argmax(point_triangle_distance(cands, tris))]


def reference_sum(controls, weights):
    """(vertices, triangles) of sum w_i P_i computed by manifold3d."""
    parts, shift = [], np.zeros(3)
    for c, w in zip(controls, weights):
        if w == 0:
            continue
        p = interior_point(c)
        parts.append(to_manifold(w * (c.vertices - p), c.triangles))
        shift += w * p
    acc = parts[0]
    for q in parts[1:]:
        acc = acc.minkowski_sum(q) + acc + q
    out = acc.to_mesh64()
    v = np.asarray(out.vert_properties, dtype=float)[:, :3] + shift
    return v, np.asarray(out.tri_verts, dtype=np.int64)


def check_reference(controls, w, rv, rt):
    """The reference itself has the right support function and is closed."""
    expect = expected_support([c.vertices for c in controls], w, DIRS)
    assert np.max(np.abs(support_of_points(rv, DIRS) - expect)) <= 1e-9 * bbox_diagonal(rv)
    assert trimesh.Trimesh(rv, rt, process=False).is_watertight


def check_agrel(bip, controls, t, n_samples=300, seed=0):
    """AGREL points lie in S(t); the boundary of S(t) lies on the AGREL surface."""
    w = bip.weights(t)
    rv, rt = reference_sum(controls, w)
    check_reference(controls, w, rv, rt)
    diag = bbox_diagonal(rv)
    tol = 1e-6 * diag
    rng = np.random.default_rng(seed)
    m = bip.mesh(t)
    assert len(m.faces) > 0
    ref_tris = rv[rt]
    pts = sample_on_triangles(m.vertices, m.faces, n_samples, rng)
    dist = point_triangle_distance(pts, ref_tris)
    wn = winding_number(pts, ref_tris)
    outside = (wn < 0.5) & (dist > tol)
    assert not outside.any(), f"{outside.sum()} AGREL points outside S(t), worst {dist[outside].max() / diag:.3g} diag"
    back = sample_on_triangles(rv, rt, n_samples, rng)
    gap = point_triangle_distance(back, np.asarray(m.vertices)[m.faces])
    assert gap.max() <= tol, f"boundary of S(t) {gap.max() / diag:.3g} diag away from the AGREL surface"
    return rv, rt


def check_support(bip, controls, t):
    w = bip.weights(t)
    pts = bip.evaluate(t)
    expect = expected_support([c.vertices for c in controls], w, DIRS)
    assert np.max(np.abs(support_of_points(pts, DIRS) - expect)) <= 1e-9 * bbox_diagonal(pts)
    assert np.allclose(bip.support(DIRS, t), support_of_points(pts, DIRS), rtol=0, atol=1e-12 * bbox_diagonal(pts))


# ---------------------------------------------------------------- controls
def L(size=2.0, thickness=1.0, depth=1.0, center=(5.0, 6.0, 7.0)):
    return shapes.l_prism(size, thickness, depth, center=center)


def rot(angle, axis, poly, center):
    return poly.transformed(trimesh.transformations.rotation_matrix(angle, axis)).translated(center)


def small_torus(center=(6.0, 6.0, 6.0)):
    return shapes.torus(2.0, 0.75, 8, 6, center=center)


# ---------------------------------------------------------------- exactness flag
@pytest.mark.parametrize("make", [
    lambda: [L(), L(2.5, 0.8, 1.5, center=(12, 8, 9))],
    lambda: [small_torus(), shapes.box((1, 2, 1), center=(14, 10, 9))],
    lambda: [shapes.box((1, 2, 1), center=(14, 10, 9)), L()],
    lambda: [shapes.plate_with_hole(center=(8, 8, 8)), shapes.octahedron(1.0, center=(15, 9, 9))],
    lambda: [shapes.random_convex(10, seed=1, center=(5, 5, 5)), small_torus(), L()],
], ids=["L+L", "torus+box", "box+L", "plate+octa", "convex+torus+L"])
def test_non_convex_controls_are_not_exact(make):
    ctrl = make()
    bip = BIP.build(ctrl)
    assert bip.exact is False
    assert bip.n_faces > 0
    for t in (0.3, 0.7):
        check_support(bip, ctrl, t)


# ---------------------------------------------------------------- support identity
@st.composite
def nonconvex_control(draw):
    kind = draw(st.sampled_from(["L", "L", "torus", "plate", "convex"]))
    center = tuple(draw(st.tuples(*[st.floats(5.0, 20.0)] * 3)))
    if kind == "L":
        size = draw(st.floats(1.5, 3.0))
        p = shapes.l_prism(size, draw(st.floats(0.3, 0.9)) * size / 2, draw(st.floats(0.5, 2.0)))
    elif kind == "torus":
        p = shapes.torus(draw(st.floats(1.5, 3.0)), 0.5, draw(st.integers(5, 8)), draw(st.integers(4, 6)))
    elif kind == "plate":
        p = shapes.plate_with_hole(3.0, draw(st.floats(0.5, 2.0)), 0.5)
    else:
        p = shapes.random_convex(draw(st.integers(5, 10)), seed=draw(st.integers(0, 10 ** 5)))
    if draw(st.booleans()):
        p = p.transformed(trimesh.transformations.random_rotation_matrix(
            np.random.default_rng(draw(st.integers(0, 1000))).random(3)))
    return p.translated(center)


@settings(max_examples=25)
@given(controls=st.lists(nonconvex_control(), min_size=2, max_size=3), t=st.floats(0.01, 0.99))
def test_support_identity_non_convex(controls, t):
    bip = BIP.build(controls)
    assert bip.exact == all(c.is_convex for c in controls)
    check_support(bip, controls, t)
    # vertex positions are the weighted sums of their tuples' control vertices
    w = bernstein(t, len(controls) - 1)
    direct = sum(w[k] * controls[k].vertices[bip.structure.tuples[:, k]] for k in range(len(controls)))
    assert np.allclose(bip.evaluate(t), direct, rtol=0, atol=1e-12)


@settings(max_examples=20)
@given(controls=st.lists(nonconvex_control(), min_size=2, max_size=2), t=st.floats(0.01, 0.99),
       d=st.tuples(*[st.floats(-5.0, 5.0)] * 3))
def test_translating_a_non_convex_control(controls, t, d):
    from scipy.spatial import cKDTree

    d = np.array(d)
    bip = BIP.build(controls)
    bip2 = BIP.build([controls[0].translated(d), controls[1]])
    w = bip.weights(t)
    a = bip.evaluate(t) + w[0] * d
    b = bip2.evaluate(t)
    tol = 1e-9 * bbox_diagonal(a)
    assert cKDTree(a).query(b)[0].max() <= tol
    assert cKDTree(b).query(a)[0].max() <= tol


# ---------------------------------------------------------------- containment against manifold3d
def test_reference_is_right_for_l_plus_l():
    # the oracle itself: s L + (1 - s) L for one L-prism has cross-section area
    # 3 + 2 s (1 - s) - min(s, 1 - s)^2 (the L plus two overlapping corner rectangles)
    p = L(center=(5.0, 5.0, 5.0))
    for s in (0.3, 0.5):
        rv, rt = reference_sum([p, p], [1 - s, s])
        assert signed_volume(rv, rt) == pytest.approx(3 + 2 * s * (1 - s) - min(s, 1 - s) ** 2, rel=1e-9)


@pytest.mark.parametrize("t", [0.3, 0.5])
def test_same_l_twice(t):
    p = L(center=(5.0, 5.0, 5.0))
    bip = BIP.build([p, p])
    assert not bip.exact
    check_support(bip, [p, p], t)
    check_agrel(bip, [p, p], t)


@pytest.mark.parametrize("t", [0.3, 0.6])
def test_l_plus_l(t):
    ctrl = [L(), L(2.5, 0.8, 1.5, center=(12.0, 8.0, 9.0))]
    bip = BIP.build(ctrl)
    check_agrel(bip, ctrl, t)


def test_l_plus_rotated_l():
    ctrl = [L(), rot(np.pi / 2, [1, 0, 0], shapes.l_prism(2.5, 0.8, 1.5), (12.0, 8.0, 9.0))]
    bip = BIP.build(ctrl)
    for t in (0.4, 0.7):
        check_support(bip, ctrl, t)
        check_agrel(bip, ctrl, t, seed=int(10 * t))


def test_l_plus_obliquely_rotated_l():
    ctrl = [L(), rot(0.5, [1, 1, 0], shapes.l_prism(2.0, 0.9, 1.2), (12.0, 8.0, 9.0))]
    bip = BIP.build(ctrl)
    check_agrel(bip, ctrl, 0.5)


def test_l_plus_box():
    ctrl = [L(), shapes.box((1.0, 0.5, 2.0), center=(13.0, 9.0, 8.0))]
    bip = BIP.build(ctrl)
    assert not bip.exact
    for t in (0.25, 0.75):
        check_agrel(bip, ctrl, t, seed=int(100 * t))


def test_l_plus_random_convex():
    ctrl = [shapes.random_convex(10, seed=3, scale=0.8, center=(13.0, 9.0, 8.0)), L()]
    bip = BIP.build(ctrl)
    check_agrel(bip, ctrl, 0.5)


def test_torus_plus_octahedron():
    ctrl = [small_torus(), shapes.octahedron(1.0, center=(14.0, 9.0, 8.0))]
    bip = BIP.build(ctrl)
    assert not bip.exact
    for t in (0.3, 0.6):
        check_support(bip, ctrl, t)
        check_agrel(bip, ctrl, t, n_samples=200, seed=int(10 * t))


def test_torus_plus_box():
    ctrl = [small_torus(), shapes.box((1.0, 2.0, 1.0), center=(14.0, 9.0, 8.0))]
    bip = BIP.build(ctrl)
    check_agrel(bip, ctrl, 0.5, n_samples=200)


def test_torus_plus_l():
    ctrl = [small_torus(), L(center=(13.0, 9.0, 8.0))]
    bip = BIP.build(ctrl)
    check_agrel(bip, ctrl, 0.5, n_samples=200)


def test_plate_with_hole_plus_box():
    ctrl = [shapes.plate_with_hole(3.0, 1.0, 0.5, center=(8.0, 8.0, 8.0)),
            shapes.box((0.5, 0.5, 0.5), center=(14.0, 9.0, 8.0))]
    bip = BIP.build(ctrl)
    check_agrel(bip, ctrl, 0.4)


def test_three_controls_l_l_box():
    ctrl = [L(), shapes.box((0.5, 1.0, 0.5), center=(10.0, 12.0, 8.0)), L(1.5, 0.5, 1.0, center=(15.0, 7.0, 9.0))]
    bip = BIP.build(ctrl)
    check_agrel(bip, ctrl, 0.5)


# ---------------------------------------------------------------- ends
@pytest.mark.parametrize("t,which", [(0.0, 0), (1.0, 1)])
def test_agrel_ends_are_the_end_controls(t, which):
    ctrl = [L(), rot(np.pi / 2, [0, 0, 1], shapes.l_prism(2.5, 0.8, 1.5), (12.0, 8.0, 9.0))]
    bip = BIP.build(ctrl)
    end = ctrl[which]
    m = bip.mesh(t)
    tris = end.vertices[end.triangles]
    diag = bbox_diagonal(end.vertices)
    rng = np.random.default_rng(4)
    pts = sample_on_triangles(m.vertices, m.faces, 300, rng)
    inside = (winding_number(pts, tris) > 0.5) | (point_triangle_distance(pts, tris) <= 1e-9 * diag)
    assert inside.all()
    back = sample_on_triangles(end.vertices, end.triangles, 300, rng)
    assert point_triangle_distance(back, np.asarray(m.vertices)[m.faces]).max() <= 1e-9 * diag
    assert np.allclose(np.asarray(m.vertices).min(axis=0), end.bounds[0])
    assert np.allclose(np.asarray(m.vertices).max(axis=0), end.bounds[1])


def test_save_load_agrel(tmp_path):
    ctrl = [L(), small_torus(center=(13.0, 9.0, 8.0))]
    bip = BIP.build(ctrl)
    path = tmp_path / "agrel.bip"
    bip.save(path)
    back = BIP.load(path)
    assert back.exact is False
    assert back.structure.closed == bip.structure.closed
    ts = np.linspace(0, 1, 5)
    assert np.array_equal(back.evaluate(ts), bip.evaluate(ts))
