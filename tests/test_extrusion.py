"""Frames of controls that are all extrusions along one axis (:mod:`bipcad.exact.extrusion`):
the same solids as the general union of convex BIPs (``extrusions=False``) and as
manifold3d's Minkowski sum, with controls away from the origin, turned off the
coordinate axes, with holes, three at a time and through a B-spline; and the controls
that must not be read as extrusions are not.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

import pickle

from bipcad import Polyhedron, shapes
from bipcad.core.errors import InvalidParameter
from bipcad.exact.exact_bip import ExactBIP
from bipcad.exact.extrusion import Extrusion, convex_parts
from bipcad.verify.reference import minkowski_manifold
from _solids import assert_closed_solid, assert_same_solid


def star_prism(k, outer, inner, depth, center, radii=None):
    a = np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, outer, inner) if radii is None else np.asarray(radii)
    return shapes._prism(np.c_[r * np.cos(a), r * np.sin(a)], depth, "star", center)


def turned(poly, matrix, center):
    return poly.transformed(matrix).translated(center)


MESHES = Path(__file__).parent / "data" / "meshes"
TURN = trimesh.transformations.rotation_matrix(0.7, [1.0, 2.0, 0.5])


def assert_same_frames(controls, ts=(0.3, 0.5, 0.8), reference=True, **build):
    """Frames by the extrusion path against the general path and manifold3d."""
    fast = ExactBIP.build(controls, **build)
    assert fast.extrusion is not None
    general = ExactBIP.build(controls, extrusions=False, **build)
    assert general.extrusion is None
    for t in ts:
        ours = fast.solid(t)
        assert_closed_solid(ours)
        w = fast.weights(t)
        other = general.solid(t)
        assert_same_solid(ours, other, controls, w)
        if reference:
            assert_same_solid(ours, minkowski_manifold(controls, w), controls, w)
    return fast


def test_star_prisms_match_the_general_path_and_manifold3d():
    controls = [star_prism(7, 2.0, 1.0, 0.5, (40.0, -30.0, 12.0)), star_prism(5, 1.5, 0.7, 0.8, (45.0, -29.0, 14.0))]
    fast = assert_same_frames(controls)
    assert [len(p) for p in fast.extrusion.parts] == [8, 4]  # convex parts of each section
    assert fast.last_frame_operands == 32  # 2D sums unioned, one per pair of parts


def test_plate_with_hole_and_l_prism_keep_the_hole():
    controls = [shapes.plate_with_hole(3.0, 1.0, 0.5, center=(8.0, 8.0, 8.0)), shapes.l_prism(center=(15.0, 9.0, 9.0))]
    fast = assert_same_frames(controls)
    # the hole (1 - 2 * 0.5 * 0.8 ... at t = 0.3 the L's arms are too thin to close it) stays a hole: genus 1
    mesh = fast.solid(0.3)
    assert mesh.euler_number == 0


def test_turned_prisms_along_a_common_slanted_axis():
    controls = [turned(star_prism(6, 2.0, 1.1, 0.7, (0, 0, 0)), TURN, (20.0, 5.0, -7.0)),
                turned(shapes.l_prism(2.5, 0.8, 1.5), TURN, (26.0, 3.0, -4.0))]
    fast = assert_same_frames(controls)
    axis = TURN[:3, :3] @ np.array([0.0, 0.0, 1.0])
    assert abs(abs(fast.extrusion.frame[2] @ axis) - 1.0) < 1e-12


def test_three_controls_and_a_b_spline():
    controls = [star_prism(5, 1.5, 0.7, 0.8, (5, 1, 2)), shapes.l_prism(center=(9.0, 2.0, 1.0)),
                shapes.plate_with_hole(3.0, 1.4, 0.4, center=(2.0, 8.0, 3.0))]
    assert_same_frames(controls, ts=(0.25, 0.5), reference=False)  # a cubic's general path is the oracle
    more = controls + [star_prism(4, 1.2, 0.5, 1.0, (6.0, 6.0, 6.0))]
    fast = assert_same_frames(more, ts=(0.3, 0.7), reference=False, basis="bspline", degree=2)
    assert fast.extrusion is not None


@pytest.mark.parametrize("a, b, axis, ts", [
    ("prusaslicer/cube_with_hole.obj", "trimesh/round.stl", 2, (0.5,)),  # a holed block, a 34-part section
    ("prusaslicer/V.obj", "prusaslicer/cube_with_concave_hole.obj", 2, (0.3, 0.7)),
    ("prusaslicer/bridge.obj", "trimesh/tube.obj", 1, (0.3, 0.7)),  # both swept along y
], ids=["holed-block+round", "V+concave-hole", "bridge+tube"])
def test_real_extrusions_from_the_corpus(a, b, axis, ts):
    """Public meshes that are extrusions (tests/data/SOURCES), as read from their files."""
    controls = [Polyhedron.load(MESHES / a), Polyhedron.load(MESHES / b)]
    fast = assert_same_frames(controls, ts=ts)
    assert np.array_equal(np.abs(fast.extrusion.frame[2]), np.eye(3)[axis])


def test_walls_split_in_bands_are_still_walls():
    """A prism whose walls are cut in bands (a ring of vertices half way up, as some
    exporters write it) is an extrusion: the bands are one wall each side."""
    a = np.arange(10) * np.pi / 5
    ring = np.c_[np.where(np.arange(10) % 2 == 0, 1.5, 0.7) * np.cos(a), np.where(np.arange(10) % 2 == 0, 1.5, 0.7) * np.sin(a)]
    n = len(ring)
    # bottom, top, and a ring of vertices half way up each vertical edge
    verts = np.concatenate([np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, 1.2)], np.c_[ring, np.full(n, 0.6)]])
    faces = [list(range(n))[::-1], list(range(n, 2 * n))]
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, 2 * n + j, 2 * n + i], [2 * n + i, 2 * n + j, n + j, n + i]]
    banded = Polyhedron.from_mesh(verts + (7.0, -3.0, 2.0), faces, name="banded")
    controls = [banded, shapes.l_prism(center=(12.0, -2.0, 3.0))]
    assert_same_frames(controls, ts=(0.4,))


def test_box_and_prism_along_its_own_axis():
    """A box is an extrusion along each of its axes: the common one is the prism's."""
    controls = [shapes.box((1.0, 2.0, 3.0), center=(-5.0, 4.0, 2.0)),
                turned(star_prism(5, 1.5, 0.7, 0.8, (0, 0, 0)), trimesh.transformations.rotation_matrix(
                    np.pi / 2, [1.0, 0.0, 0.0]), (3.0, 3.0, 3.0))]
    fast = assert_same_frames(controls, ts=(0.5,))
    assert np.allclose(np.abs(fast.extrusion.frame[2]), [0.0, 1.0, 0.0])


def test_convex_bips_wait_for_first_use():
    """Frames of extrusions need no convex BIPs: the build leaves them for first use,
    and a refusal past max_combinations comes then, not before the frames."""
    controls = [star_prism(7, 2.0, 1.0, 0.5, (40.0, -30.0, 12.0)), shapes.l_prism(center=(45.0, -29.0, 14.0))]
    exact = ExactBIP.build(controls, max_combinations=3)
    assert exact._pending is not None and exact.estimate["extrusion"] is True
    assert exact.estimate["pieces"] == [len(p) for p in exact.extrusion.parts]
    copy = pickle.loads(pickle.dumps(exact))  # a worker's copy frames without building either
    assert abs(copy.solid(0.4).volume - exact.solid(0.4).volume) <= 1e-12 * exact.solid(0.4).volume
    assert exact._pending is not None and "not built" in repr(exact)
    with pytest.raises(InvalidParameter, match="max_combinations"):
        exact.bips
    lazy = ExactBIP.build(controls)
    general = ExactBIP.build(controls, extrusions=False)
    assert len(lazy.bips) == len(general.bips) and lazy.combinations == general.combinations
    assert lazy._pending is None and lazy.estimate["kept"] == general.estimate["kept"]
    assert lazy.estimate["extrusion"]["extrusion"] is True  # the 2D estimate kept under the 3D one
    assert lazy.complete == general.complete
    assert lazy.extrusion is not None  # frames still take the 2D sum


def test_a_decomposition_of_ones_own_takes_the_general_path():
    l_shape = shapes.l_prism(center=(3.0, 3.0, 3.0))
    parts = [q for q in ExactBIP.build([l_shape, shapes.box(center=(9.0, 0.0, 0.0))], extrusions=False).pieces[0]]
    exact = ExactBIP.build([parts, star_prism(5, 1.5, 0.7, 0.8, (9.0, 0.0, 0.0))])
    assert exact.extrusion is None and exact._pending is None


@pytest.mark.parametrize("make", [
    # prisms along different axes
    lambda: [star_prism(5, 1.5, 0.7, 0.8, (0, 0, 0)),
             turned(shapes.l_prism(), trimesh.transformations.rotation_matrix(0.3, [1, 0, 0]), (5, 0, 0))],
    # a prism and a torus
    lambda: [star_prism(5, 1.5, 0.7, 0.8, (0, 0, 0)), shapes.torus(2.0, 0.75, 8, 6, center=(6, 0, 0))],
], ids=["different-axes", "prism-torus"])
def test_controls_that_are_not_common_extrusions_take_the_general_path(make):
    controls = make()
    exact = ExactBIP.build(controls)
    assert exact.extrusion is None
    assert Extrusion.of(controls) is None


def test_a_top_vertex_raised_past_the_tolerance_is_not_an_extrusion():
    """The shape in the file: a prism whose one top corner stands 1e-6 high is a
    different solid, never snapped to the level."""
    p = star_prism(5, 1.5, 0.7, 0.8, (3.0, 2.0, 1.0))
    v = p.vertices.copy()
    top = np.flatnonzero(np.isclose(v[:, 2], v[:, 2].max()))[0]
    v[top, 2] += 1e-6
    raised = Polyhedron.from_mesh(v, p.triangles, name="raised")
    assert Extrusion.of([raised, shapes.l_prism(center=(9.0, 2.0, 1.0))]) is None
    v[top, 2] -= 1e-6 - 1e-13  # within the linear tolerance (1e-9 of the diagonal): a level
    level = Polyhedron.from_mesh(v, p.triangles, name="level")
    assert Extrusion.of([level, shapes.l_prism(center=(9.0, 2.0, 1.0))]) is not None


def test_a_slanted_wall_is_not_an_extrusion():
    """Vertices on two levels, but the top cap smaller than the bottom: a frustum."""
    a = np.arange(10) * np.pi / 5
    r = np.where(np.arange(10) % 2 == 0, 1.5, 0.7)
    ring = np.c_[r * np.cos(a), r * np.sin(a)]
    v = np.concatenate([np.c_[ring, np.zeros(10)], np.c_[0.9 * ring, np.full(10, 0.8)]])
    faces = [list(range(10))[::-1], list(range(10, 20))] + [[i, (i + 1) % 10, 10 + (i + 1) % 10, 10 + i]
                                                              for i in range(10)]
    frustum = Polyhedron.from_mesh(v, faces, name="frustum")
    assert Extrusion.of([frustum, shapes.l_prism()]) is None


def test_convex_parts_cover_the_region_once():
    import manifold3d as m3d

    outer = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [4, 3], [4, 4], [0, 4]], dtype=float)
    hole = np.array([[0.3, 3.2], [0.3, 3.7], [0.7, 3.7], [0.7, 3.2]])  # clockwise
    xy = np.concatenate([outer, hole])
    tri = np.asarray(m3d.triangulate([outer, hole]), dtype=np.int64)
    parts = convex_parts(xy, tri)
    area = 0.0
    for q in parts:
        e = np.roll(q, -1, axis=0) - q
        f = np.roll(e, -1, axis=0)
        turn = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
        assert np.all(turn >= -1e-12)  # counter-clockwise and convex
        area += 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])
    expected = 16.0 - 3.0 * 2.0 - 0.4 * 0.5
    assert abs(area - expected) < 1e-12  # no overlap, nothing missing
    union = m3d.CrossSection.batch_boolean([m3d.CrossSection([q]) for q in parts], m3d.OpType.Add)
    assert abs(union.area() - expected) < 1e-7
    assert len(parts) < len(tri)


@st.composite
def random_star_prism(draw):
    k = draw(st.integers(3, 7))
    radii = [draw(st.floats(0.4, 2.0)) for _ in range(2 * k)]
    depth = draw(st.floats(0.2, 2.0))
    scale = draw(st.floats(0.2, 20.0))
    center = tuple(draw(st.floats(-50.0, 50.0)) for _ in range(3))
    p = star_prism(k, 1.0, 1.0, depth, (0.0, 0.0, 0.0), radii=radii)
    return Polyhedron.from_mesh(p.vertices * scale + np.asarray(center), p.triangles, name="star")


@settings(max_examples=12, deadline=None)
@given(controls=st.lists(random_star_prism(), min_size=2, max_size=2), t=st.floats(0.05, 0.95))
def test_random_star_prisms_match_the_general_path(controls, t):
    fast = ExactBIP.build(controls)
    general = ExactBIP.build(controls, extrusions=False)
    w = fast.weights(t)
    ours = fast.solid(t)
    assert_closed_solid(ours)
    assert_same_solid(ours, general.solid(t), controls, w)


def test_cad_parts_with_round_holes_through_morph_and_step(tmp_path):
    """build123d and CadQuery extrusions (a plate with a drilled hole, an extruded star),
    tessellated: the plugins' frames are the 2D sum's, valid B-reps, and STEP round-trips."""
    import cadquery as cq
    from build123d import Box, Cylinder, Mode, Pos, BuildPart, export_step, import_step

    import bipcad.plugins.cadquery  # noqa: F401  (registers Workplane.morph)
    from bipcad.plugins.build123d import Morph
    from bipcad.plugins.cad_common import controls_of

    with BuildPart() as plate:
        Box(4.0, 3.0, 0.6)
        Cylinder(0.6, 2.0, mode=Mode.SUBTRACT)
    points = [(1.5 * np.cos(a) * (1 if i % 2 == 0 else 0.5), 1.5 * np.sin(a) * (1 if i % 2 == 0 else 0.5))
              for i, a in enumerate(np.arange(10) * np.pi / 5)]
    star = cq.Workplane().polyline(points).close().extrude(0.8).translate((9.0, 1.0, 2.0))
    shapes_ = [Pos(20.0, -4.0, 3.0) * plate.part, star.val()]
    controls = controls_of(shapes_, 0.01, 0.3)
    exact = ExactBIP.build(controls)
    assert exact.extrusion is not None  # the drilled hole's facets are walls
    general = ExactBIP.build(controls, extrusions=False)
    for t in (0.3, 0.6):
        assert_same_solid(exact.solid(t), general.solid(t), controls, exact.weights(t))
    m = Morph(*shapes_, t=0.6, tolerance=0.01, angular_tolerance=0.3)
    assert m.is_valid and m.volume == pytest.approx(general.solid(0.6).volume, rel=1e-9)
    w = cq.Workplane().add(shapes_[1]).morph(cq.Workplane().add(shapes_[0]), t=0.4, tolerance=0.01,
                                              angular_tolerance=0.3)
    assert w.val().isValid() and w.val().Volume() == pytest.approx(general.solid(0.6).volume, rel=1e-9)
    path = tmp_path / "frame.step"
    export_step(m, str(path))
    assert import_step(str(path)).volume == pytest.approx(m.volume, rel=1e-9)
