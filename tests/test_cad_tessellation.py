"""CAD tessellation (issue 16): every build123d / CadQuery solid becomes a closed polyhedron,
the default deflection follows the part's size (a part in mm and the same part in m
tessellate alike), a very fine tessellation warns, and the parameters keep their old names."""
from __future__ import annotations

import math
import re
import warnings

import numpy as np
import pytest

from _hosts import b3d, bd, cq
from bipcad import Polyhedron
from bipcad.exact.assembly import Assembly, Component
from bipcad.cad.brep import (ANGULAR_DEFLECTION, RELATIVE_DEFLECTION, TRIANGLE_WARNING, TessellationWarning,
                         absolute_deflection, as_topods, shape_to_meshes)
from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.cad.compat import box_corners
from bipcad.cli.modelfile import load_model
from bipcad.plugins.cad_common import controls_of

MM, M = 1.0, 1e-3  # a 20 x 10 x 10 mm part, and the same part in metres

# the part's topology: the Euler characteristic V - E + F of its closed surface (2 per
# sphere-like shell, 0 for a torus-like one: a through hole)
CHI = {"fillet": 2, "chamfer": 2, "through hole": 0, "blind hole": 2, "open shell": 2, "hollow": 4, "loft": 2,
       "sweep": 2}


def b3d_part(kind: str, s: float):
    """A build123d part of ``kind``, 20 x 10 x 10 units of ``s`` (s = 1: mm, s = 1e-3: m)."""
    def box():
        return bd.Box(20 * s, 10 * s, 10 * s)

    if kind == "fillet":
        b = box()
        return bd.fillet(b.edges().filter_by(bd.Axis.Z), 2 * s)
    if kind == "chamfer":
        b = box()
        return bd.chamfer(b.edges().group_by(bd.Axis.Z)[-1], 1 * s)
    if kind == "through hole":
        return box() - bd.Cylinder(2 * s, 20 * s)
    if kind == "blind hole":  # 5 deep from the top face
        return box() - bd.Pos(0, 0, 3 * s) * bd.Cylinder(2 * s, 6 * s)
    if kind == "open shell":  # a cup: walls 1 thick, no lid
        b = box()
        return bd.offset(b, amount=-1 * s, openings=b.faces().sort_by(bd.Axis.Z)[-1])
    if kind == "hollow":  # a closed box with a box-shaped cavity
        return box() - bd.offset(box(), amount=-1 * s)
    if kind == "loft":
        return bd.loft([bd.Plane.XY * bd.Rectangle(20 * s, 10 * s), bd.Plane.XY.offset(10 * s) * bd.Circle(4 * s)])
    if kind == "sweep":
        arc = bd.ThreePointArc((0, 0, 0), (10 * s, 0, 5 * s), (20 * s, 0, 0))
        return bd.sweep(bd.Plane(origin=(0, 0, 0), z_dir=arc.tangent_at(0)) * bd.Circle(2 * s), path=arc)
    raise KeyError(kind)


def cq_part(kind: str, s: float):
    """The CadQuery version of :func:`b3d_part`."""
    def box():
        return cq.Workplane().box(20 * s, 10 * s, 10 * s)

    if kind == "fillet":
        return box().edges("|Z").fillet(2 * s)
    if kind == "chamfer":
        return box().edges(">Z").chamfer(1 * s)
    if kind == "through hole":
        return box().faces(">Z").workplane().hole(4 * s)
    if kind == "blind hole":
        return box().faces(">Z").workplane().hole(4 * s, depth=5 * s)
    if kind == "open shell":
        return box().faces(">Z").shell(-1 * s)
    if kind == "hollow":  # shell() with no face taken away: a cavity
        return box().shell(-1 * s)
    if kind == "loft":
        return cq.Workplane().rect(20 * s, 10 * s).workplane(offset=10 * s).circle(4 * s).loft()
    if kind == "sweep":
        return cq.Workplane("YZ").circle(2 * s).sweep(cq.Workplane("XZ").threePointArc((10 * s, 5 * s), (20 * s, 0)))
    raise KeyError(kind)


MAKERS = {"build123d": b3d_part, "cadquery": cq_part}
# each case marked with its host (tests/_hosts.py): .ci/hosts runs each host's in an environment of its own
CASES = [pytest.param(lib, kind, marks=getattr(pytest.mark, lib), id=f"{lib}-{kind}") for lib in MAKERS for kind in CHI]
LIBS = [pytest.param(lib, marks=getattr(pytest.mark, lib), id=lib) for lib in MAKERS]


def occt_volume_area(shape):
    """OCCT's own volume and area of a shape (its exact B-rep, not a mesh)."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    s = as_topods(shape)
    vol, area = GProp_GProps(), GProp_GProps()
    BRepGProp.VolumeProperties_s(s, vol)
    BRepGProp.SurfaceProperties_s(s, area)
    return vol.Mass(), area.Mass()


def occt_diagonal(shape) -> float:
    """The bounding-box diagonal as OCCT's exact box gives it."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(as_topods(shape), box, False, False)
    lo_hi = box_corners(box)
    return float(np.linalg.norm(lo_hi[3:] - lo_hi[:3]))


def closed_by_index(triangles: np.ndarray) -> bool:
    """Every directed edge of the triangles is used once and its reverse once: a closed,
    consistently oriented surface, judged from vertex indices alone (no welding)."""
    t = np.asarray(triangles)
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    uniq, count = np.unique(directed, axis=0, return_counts=True)
    if np.any(count != 1):
        return False
    forward = {tuple(e) for e in uniq.tolist()}
    return all((b, a) in forward for a, b in forward)


def euler(triangles: np.ndarray) -> int:
    t = np.asarray(triangles)
    return len(np.unique(t)) - len(t) * 3 // 2 + len(t)


@pytest.mark.parametrize("scale", [MM, M], ids=["mm", "m"])
@pytest.mark.parametrize("lib, kind", CASES)
def test_cad_parts_load_closed_with_occts_volume(lib, kind, scale):
    part = MAKERS[lib](kind, scale)
    poly = Polyhedron.from_shape(part)
    assert closed_by_index(poly.triangles)
    assert euler(poly.triangles) == CHI[kind]  # the holes, cavities and openings are all there
    volume, area = occt_volume_area(part)
    # every facet lies within the deflection of the surface: the volumes differ by at most deflection x area
    deflection = absolute_deflection(part)
    assert deflection <= 1.1 * RELATIVE_DEFLECTION * occt_diagonal(part)
    assert abs(poly.volume - volume) <= deflection * area
    assert abs(poly.area - area) <= 0.05 * area
    # sane at the defaults: a few hundred faces for these parts (their time: bench/bench_cad.py)
    assert 6 <= len(poly.faces) <= 2000


@pytest.mark.parametrize("lib, kind", CASES)
def test_mm_and_m_parts_tessellate_alike(lib, kind):
    mm = Polyhedron.from_shape(MAKERS[lib](kind, MM))
    m = Polyhedron.from_shape(MAKERS[lib](kind, M))
    assert len(m.faces) == len(mm.faces)
    assert (len(m.vertices), len(m.triangles)) == (len(mm.vertices), len(mm.triangles))


@pytest.mark.parametrize("lib", LIBS)
def test_the_mesh_closes_without_a_weld(lib):
    # build123d's fillet faces carry other locations than the faces they meet, so copies of a
    # node differ by ~1e-16; the tessellation itself must share them (one vertex per node)
    for kind in ("fillet", "chamfer", "through hole", "sweep"):
        (v, t), = shape_to_meshes(MAKERS[lib](kind, MM))
        assert closed_by_index(t), kind
        assert len(np.unique(v, axis=0)) == len(v), kind  # no two vertices at one point


@pytest.mark.parametrize("lib, kind", CASES)
def test_default_deflection_is_relative_to_the_part(lib, kind):
    mm, m = MAKERS[lib](kind, MM), MAKERS[lib](kind, M)
    # a fraction of the bounding-box diagonal: of a box that holds the part (so at least the box of
    # points on its surface), a little larger than OCCT's optimal box at most (OCCT takes the box of
    # a B-spline face from its poles)
    default = Polyhedron.from_shape(mm)
    on_surface = float(np.linalg.norm(np.ptp(default.vertices, axis=0)))
    assert RELATIVE_DEFLECTION * on_surface <= absolute_deflection(mm) <= 1.1 * RELATIVE_DEFLECTION * occt_diagonal(mm)
    # a part 1000 times smaller gets a deflection 1000 times smaller
    assert absolute_deflection(m) == pytest.approx(absolute_deflection(mm) * M, rel=1e-12)
    # and that is what the default tessellates to
    explicit = Polyhedron.from_shape(mm, absolute_deflection(mm), ANGULAR_DEFLECTION)
    assert np.array_equal(default.vertices, explicit.vertices)


@pytest.mark.build123d
def test_default_deflection_of_a_sphere():
    for ball, radius in ((bd.Sphere(8), 8.0), (bd.Pos(1000, 0, 0) * bd.Sphere(0.008), 0.008)):
        assert absolute_deflection(ball) == pytest.approx(RELATIVE_DEFLECTION * 2 * radius * math.sqrt(3), rel=1e-12)


@pytest.mark.build123d
def test_box_to_sphere_in_millimetres_is_a_few_thousand_faces():
    box, ball = bd.Box(20, 10, 10), bd.Pos(30, 0, 0) * bd.Sphere(8)
    sphere = Polyhedron.from_shape(ball)
    assert 1000 <= len(sphere.faces) <= 3000  # the size that kept it fast (its time: bench/bench_cad.py)
    volume, area = occt_volume_area(ball)
    assert abs(sphere.volume - volume) <= RELATIVE_DEFLECTION * 16 * math.sqrt(3) * area
    frame = b3d.Morph(box, ball, t=0.5)
    assert 1000 <= len(frame.faces()) <= 5000 and frame.is_valid


def _count(message: str) -> int:
    found = re.search(r"([\d,]+) triangles", message)
    assert found, message
    return int(found.group(1).replace(",", ""))


@pytest.mark.build123d
def test_a_very_fine_tessellation_warns():
    ball = bd.Sphere(8)
    with warnings.catch_warnings():  # the defaults stay well below the threshold: no warning
        warnings.simplefilter("error", TessellationWarning)
        Polyhedron.from_shape(ball)
    with warnings.catch_warnings():  # as an error, the warning stops the load right after the tessellation
        warnings.simplefilter("error", TessellationWarning)
        with pytest.raises(TessellationWarning) as caught:
            Polyhedron.from_shape(ball, linear_deflection=1e-3, name="the ball")
    message = str(caught.value)
    assert "\n" not in message and message.startswith("the ball:") and "linear_deflection" in message
    assert _count(message) > TRIANGLE_WARNING
    with warnings.catch_warnings():
        warnings.simplefilter("error", TessellationWarning)
        with pytest.raises(TessellationWarning, match=r"^control 1: tessellated to [\d,]+ triangles"):
            b3d.Morph(bd.Box(20, 10, 10), bd.Pos(30, 0, 0) * bd.Sphere(8), t=0.5, tolerance=1e-3)
    with pytest.warns(TessellationWarning) as record:  # an ordinary warning: once, pointing at this file
        (v, t), = shape_to_meshes(ball, 1e-3, name="ball")
    assert len(record) == 1 and record[0].filename == __file__
    assert _count(str(record[0].message)) == len(t) > TRIANGLE_WARNING


@pytest.mark.build123d
def test_old_and_new_names_agree():
    ball = bd.Pos(3, 0, 0) * bd.Sphere(1)
    new = Polyhedron.from_shape(ball, linear_deflection=0.02, angular_deflection=0.4)
    for other in (Polyhedron.from_shape(ball, tolerance=0.02, angular_tolerance=0.4),
                  Polyhedron.from_shape(ball, 0.02, 0.4),
                  Polyhedron.from_shape(ball, tolerance=0.02, angular_deflection=0.4)):
        assert np.array_equal(other.vertices, new.vertices) and np.array_equal(other.triangles, new.triangles)
    # the old names are not ignored: on this unit ball 0.02 and 0.4 rad both ask for facets about 0.4 rad
    # apart, so each name alone makes a difference
    assert len(Polyhedron.from_shape(ball, tolerance=0.005, angular_deflection=0.4).faces) > len(new.faces)
    assert len(Polyhedron.from_shape(ball, 0.02, angular_tolerance=0.2).faces) > len(new.faces)
    a, b = bd.Box(2, 1, 1), bd.Pos(3, 0, 0) * bd.Sphere(1)
    old_m = b3d.Morph(a, b, t=0.5, tolerance=0.02, angular_tolerance=0.4)
    new_m = b3d.Morph(a, b, t=0.5, linear_deflection=0.02, angular_deflection=0.4)
    assert len(old_m.faces()) == len(new_m.faces()) and old_m.volume == pytest.approx(new_m.volume, rel=1e-12)
    old_c = controls_of([a, b], tolerance=0.02, angular_tolerance=0.4)
    assert np.array_equal(old_c[1].vertices, controls_of([a, b], 0.02, 0.4)[1].vertices)
    parts = [Component([a, b], 0.0, 1.0, "ab")]
    old_a = Assembly.build(parts, tolerance=0.02, angular_tolerance=0.4)
    new_a = Assembly.build(parts, linear_deflection=0.02, angular_deflection=0.4)
    assert np.array_equal(old_a.bips[0].controls[1].vertices, new_a.bips[0].controls[1].vertices)
    assert np.array_equal(new_a.bips[0].controls[1].vertices, new.vertices)


MODEL = """from build123d import Box, Pos, Sphere
{constants}
def controls():
    return [Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1)]
"""


def _model(tmp_path, name, constants):
    path = tmp_path / f"{name}.py"
    path.write_text(MODEL.format(constants=constants))
    return str(path)


@pytest.mark.build123d
def test_model_files_take_either_name(tmp_path):
    old = load_model(_model(tmp_path, "old", "TOLERANCE = 0.02\nANGULAR_TOLERANCE = 0.4"))
    new = load_model(_model(tmp_path, "new", "LINEAR_DEFLECTION = 0.02\nANGULAR_DEFLECTION = 0.4"))
    same = load_model(_model(tmp_path, "same", "LINEAR_DEFLECTION = TOLERANCE = 0.02\nANGULAR_DEFLECTION = 0.4"))
    assert np.array_equal(old[1].vertices, new[1].vertices) and np.array_equal(same[1].vertices, new[1].vertices)
    plain = load_model(_model(tmp_path, "plain", ""))  # nothing set: relative to each control
    assert np.array_equal(plain[1].vertices, Polyhedron.from_shape(bd.Pos(3, 0, 0) * bd.Sphere(1)).vertices)
    with pytest.raises(BipcadError, match=r"LINEAR_DEFLECTION.*TOLERANCE"):
        load_model(_model(tmp_path, "both", "LINEAR_DEFLECTION = 0.02\nTOLERANCE = 0.05"))
    with pytest.raises(BipcadError, match="ANGULAR_DEFLECTION"):
        load_model(_model(tmp_path, "bad", "ANGULAR_TOLERANCE = -1"))


@pytest.mark.build123d
def test_both_names_at_once_is_an_error():
    a, b = bd.Box(2, 1, 1), bd.Pos(3, 0, 0) * bd.Sphere(1)
    calls = [lambda **k: Polyhedron.from_shape(b, **k), lambda **k: b3d.Morph(a, b, t=0.5, **k),
             lambda **k: Assembly.build([Component([a, b], 0.0, 1.0, "ab")], **k),
             lambda **k: shape_to_meshes(b, **k)]
    for call in calls:
        with pytest.raises(InvalidParameter, match=r"linear_deflection and tolerance"):
            call(linear_deflection=0.02, tolerance=0.02)
        with pytest.raises(InvalidParameter, match=r"angular_deflection and angular_tolerance"):
            call(angular_deflection=0.3, angular_tolerance=0.3)


@pytest.mark.parametrize("name", ["linear_deflection", "angular_deflection", "tolerance", "angular_tolerance"])
@pytest.mark.parametrize("value", [0.0, -0.01, math.nan, math.inf, "fine"])
@pytest.mark.build123d
def test_bad_deflections_name_the_parameter(name, value):
    b = bd.Sphere(1)
    with pytest.raises(InvalidParameter, match=rf"^{name} must be a positive"):
        Polyhedron.from_shape(b, **{name: value})
    with pytest.raises(InvalidParameter, match=rf"^{name} must be a positive"):
        b3d.Morph(bd.Box(1, 1, 1), b, t=0.5, **{name: value})


@pytest.mark.cadquery
def test_old_and_new_names_agree_in_cadquery():
    wa, wb = cq.Workplane().box(2, 1, 1), cq.Workplane().sphere(1).translate((3, 0, 0))
    new = Polyhedron.from_shape(wb, linear_deflection=0.02, angular_deflection=0.4)
    old = Polyhedron.from_shape(wb, tolerance=0.02, angular_tolerance=0.4)
    assert np.array_equal(old.vertices, new.vertices) and np.array_equal(old.triangles, new.triangles)
    old_w = wa.morph(wb, t=0.5, tolerance=0.02, angular_tolerance=0.4)
    new_w = wa.morph(wb, t=0.5, linear_deflection=0.02, angular_deflection=0.4)
    assert old_w.val().Volume() == pytest.approx(new_w.val().Volume(), rel=1e-12)
    exact = Assembly.build([Component([wa, wb], 0.0, 1.0, "ab")], linear_deflection=0.02, angular_deflection=0.4)
    assert old_w.val().Volume() == pytest.approx(exact.solid(0.5).volume, rel=1e-9)


@pytest.mark.cadquery
@pytest.mark.parametrize("value", [0.0, -0.01, math.nan, math.inf, "fine"])
def test_bad_deflections_name_the_parameter_in_cadquery(value):
    for name in ("linear_deflection", "angular_deflection", "tolerance", "angular_tolerance"):
        with pytest.raises(InvalidParameter, match=rf"^{name} must be a positive"):
            cq.Workplane().box(1, 1, 1).morph(cq.Workplane().sphere(1), t=0.5, **{name: value})
    for both in ({"linear_deflection": 0.02, "tolerance": 0.02}, {"angular_deflection": 0.3, "angular_tolerance": 0.3}):
        with pytest.raises(InvalidParameter, match=" and .* are the same parameter"):
            cq.Workplane().box(1, 1, 1).morph(cq.Workplane().sphere(1), t=0.5, **both)
