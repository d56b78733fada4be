"""The boundary of a union of convex operands built from their faces
(:mod:`bipcad.exact.faces.boundary`, :mod:`bipcad.exact.faces.regions`), checked against
manifold3d's union of the same operands (an independent engine) and, for frames,
against manifold3d's Minkowski sum of the controls.
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from bipcad import shapes
from bipcad.exact.exact_bip import ExactBIP
from bipcad.exact.faces.boundary import union_boundary
from bipcad.verify.reference import minkowski_manifold
from _solids import scaled_spiky
from bipcad.verify.checks import hausdorff
from _solids import assert_closed_solid, assert_same_solid, torus_8x6


def hull_mesh(points):
    h = trimesh.convex.convex_hull(np.asarray(points, dtype=float))
    return np.asarray(h.vertices), np.asarray(h.faces)


def box(lo, hi):
    m = trimesh.creation.box(bounds=[lo, hi])
    return np.asarray(m.vertices), np.asarray(m.faces)


def every_triangle(meshes):
    return [np.arange(len(t)) for _, t in meshes]


def manifold_union(meshes):
    import manifold3d as m3d

    from bipcad.core.manifold import from_manifold, to_manifold

    u = m3d.Manifold.batch_boolean([to_manifold(v, t) for v, t in meshes], m3d.OpType.Add)
    return trimesh.Trimesh(*from_manifold(u), process=False)


def assert_same_union(out, meshes, rel=1e-9):
    assert out is not None
    ours = trimesh.Trimesh(*out, process=False)
    assert_closed_solid(ours)
    ref = manifold_union(meshes)
    diag = float(np.linalg.norm(np.ptp(ref.vertices, axis=0)))
    assert abs(ours.volume - ref.volume) <= rel * ref.volume, (ours.volume, ref.volume)
    assert hausdorff(ours, ref, samples=2000, seed=3) <= 1e-9 * diag
    return ours


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(2, 7), scale=st.floats(0.2, 20.0),
       offset=st.floats(-50.0, 50.0))
def test_random_hulls_about_one_point_match_manifold3d(seed, n, scale, offset):
    """Convex hulls that share a ball about one point: their union is star-shaped from
    it (one shell, no cavity), so its faces must close; placed away from the origin."""
    rng = np.random.default_rng(seed)
    centre = np.array([offset, -0.5 * offset, 0.3 * offset])
    meshes = []
    for _ in range(n):
        pts = rng.normal(size=(10, 3)) * rng.uniform(0.3, 1.0, 3) + rng.normal(size=3) * 0.6
        core = 0.2 * np.vstack([np.eye(3), -np.eye(3)])  # an octahedron every hull holds
        meshes.append(hull_mesh(np.vstack([pts, core]) * scale + centre))
    assert_same_union(union_boundary(meshes, every_triangle(meshes)), meshes)


def test_boxes_meeting_face_to_face_merge_their_faces():
    """A face that another operand touches from outside is not boundary, and coplanar
    faces of two operands become one region: two unit cubes side by side are one box."""
    meshes = [box((2, 3, 4), (3, 4, 5)), box((3, 3, 4), (4, 4, 5))]
    ours = assert_same_union(union_boundary(meshes, every_triangle(meshes)), meshes)
    assert abs(ours.volume - 2.0) <= 1e-12
    corners_x = ours.vertices[ours.faces][:, :, 0]
    assert not np.any(np.all(corners_x == 3.0, axis=1))  # no triangle left of the common face


def test_a_box_on_half_of_another():
    """An L: the lower top face is cut where the upper box stands on it, the side faces
    in one plane are joined (a T-junction where the seam meets the L's corner)."""
    meshes = [box((10, 0, 0), (12, 1, 1)), box((10, 0, 1), (11, 1, 2))]
    ours = assert_same_union(union_boundary(meshes, every_triangle(meshes)), meshes)
    assert abs(ours.volume - 3.0) <= 1e-12


def test_a_union_with_a_cavity_is_left_to_the_caller():
    """Six slabs round a hollow: the inner walls are a second shell, so None."""
    slabs = [box((0, 0, 0), (3, 3, 1)), box((0, 0, 2), (3, 3, 3)), box((0, 0, 0), (1, 3, 3)),
             box((2, 0, 0), (3, 3, 3)), box((0, 0, 0), (3, 1, 3)), box((0, 2, 0), (3, 3, 3))]
    assert union_boundary(slabs, every_triangle(slabs)) is None
    both = union_boundary(slabs, every_triangle(slabs), several=True)  # asked for: the outside and the hollow
    assert both is not None and abs(trimesh.Trimesh(*both, process=False).volume - 26.0) <= 1e-12
    assert len(trimesh.Trimesh(*both, process=False).split(only_watertight=False)) == 2
    # its outside alone closes: the outer faces, each slab's outer face only
    outer = [np.flatnonzero(_outer_faces(v, t, 0.0, 3.0)) for v, t in slabs]
    out = union_boundary(slabs, outer)
    assert out is not None and abs(trimesh.Trimesh(*out, process=False).volume - 27.0) <= 1e-12


def _outer_faces(v, t, lo, hi):
    c = v[t].mean(axis=1)
    n = trimesh.Trimesh(v, t, process=False).face_normals
    x = np.einsum("ij,ij->i", c, n)
    return np.isclose(np.abs(x), np.where(np.einsum("ij,j->i", n, np.ones(3)) > 0, hi, lo))


def test_disjoint_operands_are_left_to_the_caller():
    meshes = [box((0, 0, 0), (1, 1, 1)), box((3, 0, 0), (4, 1, 1))]
    assert union_boundary(meshes, every_triangle(meshes)) is None
    both = union_boundary(meshes, every_triangle(meshes), several=True)
    assert both is not None and abs(trimesh.Trimesh(*both, process=False).volume - 2.0) <= 1e-12


@pytest.fixture(scope="module")
def stars():
    controls = [scaled_spiky(0, 1.0, (10.0, -7.0, 4.0)), scaled_spiky(1, 1.0, (14.0, -6.0, 5.5))]
    return controls, ExactBIP.build(controls)


@pytest.mark.parametrize("t", (0.25, 0.5, 0.8))
def test_star_frames_from_faces_match_the_union_and_manifold3d(stars, t):
    controls, exact = stars
    exact.face_union = True
    ours = exact.solid(t)
    assert exact.last_frame_method == "faces"
    w = exact.weights(t)
    assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)
    exact.face_union = False
    try:
        union = exact.solid(t)
        assert exact.last_frame_method == "union"
    finally:
        exact.face_union = True
    assert abs(ours.volume - union.volume) <= 1e-9 * union.volume
    assert hausdorff(ours, union, samples=3000, seed=2) <= 1e-9 * float(np.linalg.norm(np.ptp(union.vertices, axis=0)))


def test_torus_frames_from_faces():
    controls = [torus_8x6(), shapes.torus(1.5, 0.5, 6, 4, center=(4.5, 3.2, 5.1))]
    exact = ExactBIP.build(controls)
    ours = exact.solid(0.4)
    assert exact.last_frame_method == "faces"
    w = exact.weights(0.4)
    assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)


def test_bspline_span_frames_from_faces(stars):
    controls = stars[0] + [scaled_spiky(2, 0.8, (12.0, -9.0, 3.0))]
    exact = ExactBIP.build(controls, "bspline", degree=2)
    lo, hi = exact.domain
    for t in (lo + 0.2 * (hi - lo), lo + 0.7 * (hi - lo)):
        ours = exact.solid(t)
        assert exact.last_frame_method == "faces"
        w = exact.weights(t)
        live = np.flatnonzero(w > 0)
        assert_same_solid(ours, minkowski_manifold([controls[i] for i in live], w[live]), controls, w)


def test_frames_at_a_control_and_with_plateaus_take_the_other_ways(stars):
    controls, exact = stars
    exact.solid(0.0)
    assert exact.last_frame_method == "control"
    cubes = [shapes.l_prism(2.0, 1.0, 1.0, center=(4, 3, 5)), shapes.box((1.0, 1.0, 1.0), center=(6, 3, 5))]
    plates = ExactBIP.build(cubes, extrusions=False, convolution=False)  # the convex pieces' route
    ours = plates.solid(0.5)
    assert plates.last_frame_method in ("faces", "union")
    w = plates.weights(0.5)
    assert_same_solid(ours, minkowski_manifold(cubes, w), cubes, w)


@pytest.mark.parametrize("seed", range(12))
def test_an_operand_never_cuts_a_plane_it_has_a_face_in(seed):
    """Three overlapping boxes whose top corners round apart by 3e-10 (one plane to the
    grouping's 1e-9, but above the 1e-10 within which a corner lies in a plane): a box
    with a face in the top plane lies under it and covers none of it, so it cuts none of
    it (taken as straddling it, each cut slivers of its neighbours' tops: 11 of 20 seeds
    did not close)."""
    from scipy.spatial import ConvexHull

    from bipcad.core.triangles import hull_triangles

    rng = np.random.default_rng(seed)

    def rounded_box(lo, hi):
        pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], dtype=float)
        top = pts[:, 2] == hi[2]
        pts[top, 2] += rng.uniform(-3e-10, 3e-10, int(top.sum()))
        return pts, hull_triangles(pts, ConvexHull(pts))

    meshes = [rounded_box((0, 0, 0), (1, 1, 1)), rounded_box((0.5, 0.2, 0), (1.7, 0.9, 1)),
              rounded_box((1.2, 0, 0), (2, 1, 1))]
    ours = assert_same_union(union_boundary(meshes, every_triangle(meshes)), meshes)
    assert abs(ours.volume - (1.0 + 0.8 + 0.2 * 0.7)) <= 1e-8


def test_planes_a_rounding_apart_are_one_group():
    """Two faces of one plane whose offsets straddle a rounding step (they differ by
    1e-13) are one plane; a plane 1e-6 away is another."""
    from bipcad.exact.faces.boundary import _plane_groups

    x = 0.5e-12 - 0.5e-13
    planes = np.array([[0, 0, 1, x], [0, 0, 1, x + 1e-13], [0, 0, 1, x + 1e-6], [0, 0, -1, -x]])
    group, first = _plane_groups(planes)
    assert group[0] == group[1] and len({group[0], group[2], group[3]}) == 3 and len(first) == 3


def test_a_wall_of_two_touching_faces_is_taken_out():
    from bipcad.exact.faces.regions import _without_walls

    tet = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    wall = np.array([[4, 5, 6], [5, 4, 6]])  # one triangle and its reverse (rotated)
    out = _without_walls(np.concatenate([tet, wall]))
    assert np.array_equal(out, tet)
    assert np.array_equal(_without_walls(tet), tet)


def test_a_pickled_exact_bip_builds_the_same_frames_from_faces(stars):
    """The faces' arrays gathered for a span are left out of a pickle and gathered again:
    the same frame, bit for bit."""
    import pickle

    _, exact = stars
    ours = exact.solid(0.5)
    assert exact.last_frame_method == "faces" and "_topologies" in exact.__dict__
    copy = pickle.loads(pickle.dumps(exact))
    assert "_topologies" not in copy.__dict__
    again = copy.solid(0.5)
    assert copy.last_frame_method == "faces"
    assert np.array_equal(ours.vertices, again.vertices) and np.array_equal(ours.faces, again.faces)


def test_whether_faces_pay_is_decided_by_one_or_two_tries():
    """A cheap try that closes decides alone; a costlier one needs a second that closes;
    a failed one pays only where both are cheap; past the limit, the union."""
    from bipcad.exact.faces.boundary import CHEAP_PAIRS, PAIRS_PER_OPERAND, faces_pay

    def decide(*tries):
        asked = []

        def attempt(fraction):
            asked.append(fraction)
            return tries[len(asked) - 1]

        return faces_pay(attempt, (0.55, 0.38)), len(asked)

    cheap, dear, past = CHEAP_PAIRS / 2, (CHEAP_PAIRS + PAIRS_PER_OPERAND) / 2, PAIRS_PER_OPERAND * 1.5
    assert decide((True, cheap)) == (True, 1)
    assert decide((True, past)) == (False, 1)
    assert decide((False, dear)) == (False, 1)
    assert decide((True, dear), (True, dear)) == (True, 2)
    assert decide((True, dear), (False, cheap)) == (False, 2)
    assert decide((True, dear), (True, past)) == (False, 2)
    assert decide((False, cheap), (True, cheap)) == (True, 2)
    assert decide((False, cheap), (True, dear)) == (False, 2)


def union_frame(exact, t):
    """The frame at ``t`` as the union of the operands makes it (the faces route left on)."""
    exact.face_union = False
    try:
        out = exact.solid(t)
        assert exact.last_frame_method == "union"
        return out
    finally:
        exact.face_union = True


def test_a_part_whose_faces_need_many_sections_takes_them():
    """The 20 mm calibration cube (embossed letters) with a sphere: 271 sections an
    operand at the span's generic t (the stars 8-13). With the compiled kernels that is
    still faster than the union, and its faces close at both tries: the span takes faces,
    the same solid as the union's."""
    from _solids import MORPHS

    exact = ExactBIP.build(MORPHS["xyz-cube+sphere"][0](), convolution=False)  # the convex pieces' route
    for t in (0.4, 0.5):
        ours = exact.solid(t)
        assert exact.last_frame_method == "faces"
        union = union_frame(exact, t)
        assert abs(ours.volume - union.volume) <= 1e-9 * union.volume
        assert hausdorff(ours, union, samples=3000, seed=4) <= 1e-9 * float(np.linalg.norm(np.ptp(union.vertices, axis=0)))
    (entry,) = exact.__dict__["_topologies"].values()
    assert entry[3] is True


def test_a_real_cavity_is_kept_and_a_false_one_filled():
    """A hollow box with an octahedron: the frames from faces are two shells (the
    cavity is real: S(t) leaves it empty), kept as they are, the same solid as the union
    of the operands. The same outer shell with a cavity made up inside S(t) has that
    cavity filled by one membership test."""
    from bipcad.exact.union.frame import with_cells
    from _solids import MORPHS

    exact = ExactBIP.build(MORPHS["cray-hollow-box+octahedron"][0](), convolution=False)  # the pieces' route
    for t in (0.3, 0.5):
        ours = exact.solid(t)
        assert exact.last_frame_method == "faces" and exact.last_frame_cells == 0
        assert len(ours.split(only_watertight=False)) == 2
        assert_closed_solid(ours)
        union = union_frame(exact, t)
        assert abs(ours.volume - union.volume) <= 1e-9 * union.volume
    controls = [shapes.box((2, 2, 2), center=(10, -4, 3)), shapes.octahedron(0.5, center=(-3, 2, 7))]
    convex = ExactBIP.build(controls)
    w = convex.weights(0.5)
    outer = convex.solid(0.5)
    centre = outer.vertices.mean(axis=0)
    inner = trimesh.creation.box(extents=(0.3, 0.3, 0.3))
    v = np.vstack([outer.vertices, inner.vertices + centre])
    tri = np.vstack([outer.faces, inner.faces[:, ::-1] + len(outer.vertices)])
    assert trimesh.Trimesh(v, tri, process=False).volume < outer.volume - 0.02
    filled_v, filled_t, filled, unsure = with_cells(v, tri, convex.pieces, convex.wholes, w)
    assert (filled, unsure) == (1, 0)
    back = trimesh.Trimesh(filled_v, filled_t, process=False)
    assert back.is_watertight and abs(back.volume - outer.volume) <= 1e-9 * outer.volume

def test_many_planes_stay_inside_clippers_range():
    """Clipper2 refuses canvas coordinates past 2.3e10 of its units ("Values exceed permitted
    range": a printed part with a 16 x 8 sphere had 8,173 planes, its canvas 2.14e10 high
    under the old cap of 3e10): the canvas of 9,000 disjoint tetrahedra's faces stays inside."""
    from bipcad.exact.faces.operands import Operands, Topology
    from bipcad.exact.faces.boundary import Planes, boundary_of

    rng = np.random.default_rng(5)
    tet = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    base = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    meshes = []
    for k in range(9000):
        c = np.array([k % 30, (k // 30) % 30, k // 900], dtype=float) * 3.0
        m = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        m *= np.sign(np.linalg.det(m))  # a rotation: the faces stay outward
        meshes.append((base @ m.T + c, tet))
    topology = Topology.of_meshes(meshes)
    ops = Operands(topology, np.concatenate([v for v, _ in meshes]))
    planes = Planes(ops, np.arange(len(topology.triangles)))
    assert planes.count >= 30000
    assert np.abs(planes.canvas).max() < 2.3e10
    v, tri = boundary_of(ops, np.arange(len(topology.triangles)), several=True)
    assert len(tri) == 4 * 9000
