"""CAD front-ends: build123d solids in, real B-rep solids out (issue 4). CadQuery's are in
tests/test_cad_cadquery.py: the two hosts' newest releases cannot share an environment, and
.ci/hosts runs each file where its host is."""
from __future__ import annotations

import math

import numpy as np
import pytest

from build123d import Box, BuildPart, Circle, Cylinder, Pos, Rectangle, Sphere, export_step, import_step

from bipcad import InvalidPolyhedron, Polyhedron
from bipcad.plugins.build123d import Morph
from bipcad.verify.reference import minkowski_manifold
from bipcad.exact.exact_bip import ExactBIP

pytestmark = pytest.mark.build123d


def test_planar_solids_keep_their_faces():
    box = Polyhedron.from_shape(Pos(4, 3, 2) * Box(1, 2, 3))
    assert (len(box.faces), len(box.vertices), len(box.edges)) == (6, 8, 12)
    assert box.volume == pytest.approx(6.0, rel=1e-12) and box.is_convex
    plate = Polyhedron.from_shape(Pos(5, 0, 0) * (Box(3, 3, 0.5) - Cylinder(0.5, 1)))
    holed = [f for f in plate.faces if f.holes]
    assert len(holed) == 2  # top and bottom keep their hole loop


@pytest.mark.parametrize("make, convex", [(lambda: Pos(2, 1, 0) * Cylinder(1, 2), True),
                                          (lambda: Pos(0, 0, 5) * Sphere(1.5), True),
                                          (lambda: Box(2, 2, 2) - Pos(1, 1, 1) * Sphere(0.8), False)])
def test_volume_within_the_tessellation_tolerance(make, convex):
    shape = make()
    for tol in (1e-2, 1e-3):
        p = Polyhedron.from_shape(shape, tolerance=tol)
        # facets lie within tol of the surface: the volumes differ by at most tol x area
        assert abs(p.volume - shape.volume) <= tol * p.area
        # a convex CAD solid gives a convex polyhedron (the mesher's non-hull joins are replaced)
        assert p.is_convex == convex


def test_each_call_tessellates_at_its_own_tolerance():
    # OCP keeps a shape's finest triangulation; a coarser call after a fine one must still be coarse
    ball = Pos(3, 2, 1) * Sphere(1.0)
    fine = Polyhedron.from_shape(ball, tolerance=1e-3)
    coarse = Polyhedron.from_shape(ball, tolerance=5e-2, angular_tolerance=0.5)
    again = Polyhedron.from_shape(ball, tolerance=1e-3)
    assert len(coarse.faces) < len(fine.faces) / 4
    assert len(again.faces) == len(fine.faces)
    assert abs(coarse.volume - ball.volume) <= 5e-2 * coarse.area


def test_non_solids_are_refused():
    from build123d import Shell

    open_shell = Shell(Box(1, 1, 1).faces()[:5])  # a box without its lid
    kinds = [(Rectangle(1, 1).faces()[0], "face"), (Rectangle(1, 1).wires()[0], "wire"),
             (Circle(1).edges()[0], "edge"), (Box(1, 1, 1).faces()[0], "face"), (open_shell, "shell")]
    for shape, kind in kinds:
        with pytest.raises(InvalidPolyhedron, match=f"the shape is a {kind} with no solid in it"):
            Polyhedron.from_shape(shape)
    # the plugins say which control it is
    with pytest.raises(InvalidPolyhedron, match="control 1: the shape is a shell with no solid"):
        Morph(Box(1, 1, 1), open_shell, t=0.5)
    with pytest.raises(InvalidPolyhedron, match="control 1: 'lid.step' is a string, not a CAD shape; to use a file, read it"):
        Morph(Box(1, 1, 1), "lid.step", t=0.5)
    with pytest.raises(InvalidPolyhedron, match="2 solids"):
        Polyhedron.from_shape(Box(1, 1, 1) + Pos(5, 0, 0) * Box(1, 1, 1))
    pieces = Polyhedron.from_shape(Box(1, 1, 1) + Pos(5, 0, 0) * Box(1, 1, 1), pieces=True)
    assert len(pieces) == 2


def test_large_polyhedra_become_valid_solids_face_for_face(tmp_path):
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_VERTEX
    from OCP.TopExp import TopExp
    from build123d import Solid

    from bipcad import shapes
    from bipcad.cad.compat import indexed_shape_map

    def count(shape, kind):
        found = indexed_shape_map()
        TopExp.MapShapes_s(shape, kind, found)
        return found.Extent()

    # a 64 x 32 uv sphere (4,224 faces), a face with a hole, a torus (genus 1)
    for poly in (shapes.uv_sphere(1, 64, 32, center=(40, -3, 7)), shapes.plate_with_hole(), shapes.torus()):
        s = poly.to_shape()
        assert BRepCheck_Analyzer(s).IsValid()
        # one vertex and one edge per polyhedron vertex and edge: shared, not sewn copies
        assert (count(s, TopAbs_FACE), count(s, TopAbs_EDGE), count(s, TopAbs_VERTEX)) == \
            (len(poly.faces), len(poly.edges), len(poly.vertices))
        part = Solid(s)
        assert part.volume == pytest.approx(poly.volume, rel=1e-9)
    # it can be filleted (the torus has convex and reflex edges) and written to STEP
    rounded = part.fillet(0.05, part.edges()[:4])
    assert rounded.is_valid and 0 < abs(rounded.volume - part.volume) < 1e-2 * part.volume
    path = tmp_path / "torus.step"
    export_step(part, str(path))
    assert import_step(str(path)).volume == pytest.approx(part.volume, rel=1e-9)


def test_morph_is_a_valid_planar_solid_equal_to_the_exact_sum(tmp_path):
    a, b, c = Box(2, 1, 1), Pos(4, 0, 1) * Box(1, 1, 2), Pos(0, 5, 0) * Box(1, 3, 1)
    m = Morph(a, b, c, t=0.4)
    assert m.is_valid
    ref = ExactBIP.build([Polyhedron.from_shape(s) for s in (a, b, c)]).solid(0.4)
    assert m.volume == pytest.approx(ref.volume, rel=1e-9)
    assert len(m.faces()) == 6  # box + box + box is a box: coplanar facets merged
    with BuildPart() as part:
        Morph(a, b, t=0.5)
    assert part.part.volume == pytest.approx(Morph(a, b, t=0.5).volume, rel=1e-12)
    path = tmp_path / "morph.step"
    export_step(m, str(path))
    back = import_step(str(path))
    assert back.volume == pytest.approx(m.volume, rel=1e-9)


def test_morph_of_curved_controls_keeps_modelling():
    from build123d import Align, Axis, Cylinder, Locations, Mode, fillet

    from bipcad.plugins.cad_common import controls_of

    a, b, c = Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), Pos(6, 0, 0) * Box(1, 1, 2)
    m = Morph(a, b, c, t=0.4, tolerance=0.01, angular_tolerance=0.3)
    assert m.is_valid
    ref = ExactBIP.build(controls_of([a, b, c], 0.01, 0.3)).solid(0.4)
    assert m.volume == pytest.approx(ref.volume, rel=1e-9)
    merged = Polyhedron.from_mesh(ref.vertices, ref.faces)
    assert len(m.faces()) == len(merged.faces) < len(ref.faces)  # coplanar facets merged into planar faces
    with BuildPart() as part:
        Morph(a, b, c, t=0.4, tolerance=0.01, angular_tolerance=0.3, align=(Align.MIN, Align.MIN, Align.MIN))
        lo = part.part.bounding_box().min
        assert (lo.X, lo.Y, lo.Z) == pytest.approx((0, 0, 0), abs=1e-9)  # build123d's align
        before = part.part.volume
        with Locations((1, 0.7, 0)):
            Cylinder(0.2, 10, mode=Mode.SUBTRACT)
        cut = part.part.volume
        assert cut < before - 0.05 and part.part.is_valid  # a hole through it
        fillet(part.edges().group_by(Axis.Z)[-1], 0.02)
    assert part.part.is_valid and part.part.volume < cut
    turned = Morph(a, b, c, t=0.4, tolerance=0.01, angular_tolerance=0.3, rotation=(0, 0, 90))
    size = turned.bounding_box().size
    assert (size.X, size.Y) == pytest.approx((m.bounding_box().size.Y, m.bounding_box().size.X), rel=1e-9)


def test_morph_of_non_convex_controls_matches_manifold3d():
    a = Pos(4, 3, 2) * (Box(2, 2, 1) - Pos(0.5, 0.5, 0) * Box(1, 1, 2))  # an L-shaped block
    b = Pos(-3, 1, 0) * Box(1, 1, 1)
    m = Morph(a, b, t=0.5)
    assert m.is_valid
    ref = minkowski_manifold([Polyhedron.from_shape(a), Polyhedron.from_shape(b)], [0.5, 0.5])
    assert m.volume == pytest.approx(ref.volume, rel=1e-9)


def test_morph_in_separate_pieces_is_a_part_of_several_solids(tmp_path):
    from build123d import Align, Compound, Locations, Mode

    from bipcad.plugins.cad_common import controls_of

    frame = Compound([Box(1, 1, 1), Pos(3, 0, 0) * Box(1, 1, 1)])  # one control in two pieces that stay apart
    ball = Pos(0, 0, 5) * Sphere(0.5)
    coarse = dict(tolerance=0.01, angular_tolerance=0.3)  # a coarse sphere keeps the test quick
    exact = ExactBIP.build(controls_of([frame, ball], 0.01, 0.3))
    for t in (0.0, 0.5):
        m = Morph(frame, ball, t=t, **coarse)
        ref = exact.solid(t).volume
        assert len(m.solids()) == 2 and m.is_valid and all(s.is_valid for s in m.solids())
        assert m.volume == pytest.approx(ref, rel=1e-9)
        path = tmp_path / f"pieces_{t}.step"
        export_step(m, str(path))
        back = import_step(str(path))
        assert len(back.solids()) == 2 and back.is_valid
        assert back.volume == pytest.approx(ref, rel=1e-9)
    m = Morph(frame, ball, t=0.5, **coarse)
    size = m.bounding_box().size
    with BuildPart() as part:
        Morph(frame, ball, t=0.5, rotation=(0, 0, 90), **coarse)
        assert len(part.part.solids()) == 2 and part.part.volume == pytest.approx(m.volume, rel=1e-12)
        turned = part.part.bounding_box().size
        assert (turned.X, turned.Y) == pytest.approx((size.Y, size.X), rel=1e-9)
    with BuildPart() as part:
        Morph(frame, ball, t=0.5, **coarse)
        with Locations((1.5, 0, 0)):  # the pieces lie 1.5 apart: this copy's first piece takes the second away
            Morph(frame, ball, t=0.5, mode=Mode.SUBTRACT, **coarse)
    assert len(part.part.solids()) == 1 and part.part.is_valid
    assert part.part.volume == pytest.approx(m.volume / 2, rel=1e-9)
    with BuildPart() as part:
        Morph(frame, ball, t=0.5, align=(Align.MIN, Align.MIN, Align.MIN), **coarse)
        lo = part.part.bounding_box().min
        assert (lo.X, lo.Y, lo.Z) == pytest.approx((0, 0, 0), abs=1e-9)


def _shells(*parts):
    """One triangle mesh of several closed shells: (Polyhedron, turned inward?) pairs."""
    vs, ts, n = [], [], 0
    for p, inward in parts:
        ts.append((p.triangles[:, ::-1] if inward else p.triangles) + n)
        vs.append(p.vertices)
        n += len(p.vertices)
    return np.concatenate(vs), np.concatenate(ts)


def test_shells_become_solids_and_cavities(tmp_path):
    from build123d import Compound, Solid, Vector

    from bipcad import shapes
    from bipcad.cad.solid import mesh_to_solid
    from bipcad.export.step import step_bytes

    big, hole, island = shapes.box((4, 4, 4)), shapes.box((2, 2, 2)), shapes.box((1, 1, 1))
    far = shapes.box((1, 1, 1), center=(10, 0, 0))
    # a cavity is an inner shell of the solid around it
    v, t = _shells((big, False), (hole, True))
    s = mesh_to_solid(Polyhedron.from_mesh(v, t))
    hollow = Solid(s)
    assert type(s).__name__ == "TopoDS_Solid" and len(hollow.shells()) == 2 and hollow.is_valid
    assert hollow.volume == pytest.approx(56.0, rel=1e-12)
    assert not hollow.is_inside(Vector(0, 0, 0)) and hollow.is_inside(Vector(1.5, 0, 0))
    # a solid in the cavity is a second solid; so is a solid apart
    for parts, n, volume in ((((big, False), (hole, True), (island, False)), 2, 57.0),
                             (((big, False), (far, False)), 2, 65.0)):
        v, t = _shells(*parts)
        s = mesh_to_solid(Polyhedron.from_mesh(v, t))
        assert type(s).__name__ == "TopoDS_Compound"
        c = Compound(s)
        assert len(c.solids()) == n and c.is_valid and c.volume == pytest.approx(volume, rel=1e-12)
        path = tmp_path / "shells.step"
        path.write_bytes(step_bytes(v, t))
        back = import_step(str(path))
        assert len(back.solids()) == n and back.volume == pytest.approx(volume, rel=1e-12)
    # shells that bound no solid
    v, t = _shells((big, False), (far, True))
    with pytest.raises(InvalidPolyhedron, match="an inward-facing shell .* lies inside no body"):
        Polyhedron.from_mesh(v, t)  # a user's mesh is refused on loading
    with pytest.raises(InvalidPolyhedron, match="has a cavity .* in no other shell"):
        mesh_to_solid(Polyhedron.from_internal(v, t))  # and the B-rep writer refuses it too
    v, t = _shells((big, False), (hole, False))
    with pytest.raises(InvalidPolyhedron, match="a body lies inside another body with the same orientation"):
        Polyhedron.from_mesh(v, t)
    with pytest.raises(InvalidPolyhedron, match="a shell inside another shell that faces the same way"):
        mesh_to_solid(Polyhedron.from_internal(v, t))


def test_docstring_example_keeps_the_controls_out_of_the_part():
    from build123d import Mode

    a, b, c = Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), Pos(6, 0, 0) * Box(1, 1, 2)
    with BuildPart() as p:
        Morph(a, b, c, t=0.4, tolerance=0.05, angular_tolerance=0.5)
    alone = Morph(a, b, c, t=0.4, tolerance=0.05, angular_tolerance=0.5).volume
    assert p.part.volume == pytest.approx(alone, rel=1e-12) and len(p.part.solids()) == 1
    with BuildPart() as private:  # controls made in the builder with mode=Mode.PRIVATE stay out of it
        a, b, c = (Box(2, 1, 1, mode=Mode.PRIVATE), Pos(3, 0, 0) * Sphere(1, mode=Mode.PRIVATE),
                   Pos(6, 0, 0) * Box(1, 1, 2, mode=Mode.PRIVATE))
        Morph(a, b, c, t=0.4, tolerance=0.05, angular_tolerance=0.5)
    assert private.part.volume == pytest.approx(alone, rel=1e-12)
    with BuildPart() as added:  # made in the builder without it, they are added to the part
        a, b, c = Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), Pos(6, 0, 0) * Box(1, 1, 2)
        Morph(a, b, c, t=0.4, tolerance=0.05, angular_tolerance=0.5)
    assert added.part.volume > alone + 1


def test_morph_writes_step_frames_from_the_command_line(tmp_path):
    from bipcad import shapes
    from bipcad.cli import main

    a, b = tmp_path / "l.stl", tmp_path / "b.stl"
    lp, bx = shapes.l_prism(center=(3, 3, 3)), shapes.box((1, 2, 1), center=(-3, 0, 0))
    lp.to_trimesh().export(a)
    bx.to_trimesh().export(b)
    out = tmp_path / "frames"
    assert main(["morph", str(a), str(b), "-t", "0,0.5,1", "-o", str(out), "--format", "step", "-q"]) == 0
    ref = ExactBIP.build([lp, bx])
    for i, t in enumerate((0.0, 0.5, 1.0)):
        solid = import_step(str(out / f"frame_{i:04d}_t{t:.4f}.step"))
        assert solid.is_valid
        assert solid.volume == pytest.approx(ref.solid(t).volume, rel=1e-6)  # STL inputs are 32-bit
    # planar faces, not triangles: the L-prism at t = 0 has its 8 faces
    assert len(import_step(str(out / "frame_0000_t0.0000.step")).faces()) == 8


def test_step_frames_of_a_morph_in_pieces_hold_each_solid(tmp_path):
    import trimesh

    from bipcad import shapes
    from bipcad.cli import main

    two, one = tmp_path / "two.stl", tmp_path / "one.stl"
    trimesh.util.concatenate([shapes.box((1, 1, 1)).to_trimesh(),
                              shapes.box((1, 1, 1), center=(3, 0, 0)).to_trimesh()]).export(two)
    shapes.box((0.5, 0.5, 0.5), center=(0, 0, 5)).to_trimesh().export(one)
    out = tmp_path / "frames"
    assert main(["morph", str(two), str(one), "-t", "0,0.5", "-o", str(out), "--format", "step", "-q"]) == 0
    for i, (t, edge) in enumerate(((0.0, 1.0), (0.5, 0.75))):
        frame = import_step(str(out / f"frame_{i:04d}_t{t:.4f}.step"))
        assert len(frame.solids()) == 2 and frame.is_valid
        assert frame.volume == pytest.approx(2 * edge ** 3, rel=1e-9)


def test_model_files_from_the_command_line(tmp_path, capsys):
    import os

    from bipcad.cli import main
    from bipcad.cli.modelfile import load_model

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    fig3 = os.path.join(root, "models", "fig3.py")
    cone, dome = load_model(fig3)
    assert cone.is_convex and dome.is_convex  # tessellated convex CAD solids stay convex
    assert abs(dome.volume - 2 / 3 * math.pi) <= 0.01 * dome.area  # models/fig3.py: TOLERANCE = 0.01
    out = tmp_path / "f"
    assert main(["morph", fig3, "-t", "0,0.5,1", "-o", str(out), "-q"]) == 0
    assert "exact: every control is convex" in capsys.readouterr().out
    assert len([n for n in os.listdir(out) if n.endswith(".stl")]) == 3
    assert main(["morph", os.path.join(root, "models", "fig4.py"), "-t", "0.5", "-o", str(tmp_path / "g"),
                 "-q"]) == 0
    bad = tmp_path / "bad.py"
    bad.write_text("x = 1\n")
    assert main(["morph", str(bad), "-o", str(tmp_path / "h")]) == 2
    assert "must define controls()" in capsys.readouterr().err
    bad.write_text("def controls():\n    raise ValueError('the leg is longer than the table')\n")
    assert main(["morph", str(bad), "-o", str(tmp_path / "h")]) == 2
    err = capsys.readouterr().err
    assert "controls() failed to run (ValueError: the leg is longer than the table)" in err
    assert "Traceback" not in err
    bad.write_text("import no_such_cad_kernel\ndef controls():\n    return []\n")
    assert main(["morph", str(bad), "-o", str(tmp_path / "h")]) == 2
    assert "no module named 'no_such_cad_kernel'" in capsys.readouterr().err


@pytest.mark.parametrize("name, n", [("fig1", 4), ("fig2", 2), ("fig3", 2), ("fig4", 4)])
def test_paper_models_give_valid_controls(name, n):
    import importlib.util
    import os

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spec = importlib.util.spec_from_file_location(name, os.path.join(root, "models", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    shapes_ = mod.controls()
    assert len(shapes_) == n
    for s in shapes_:
        p = s if isinstance(s, Polyhedron) else Polyhedron.from_shape(s, tolerance=1e-2)
        if not isinstance(s, Polyhedron):
            assert abs(p.volume - s.volume) <= 1e-2 * p.area
        assert p.volume > 0


def test_fig4_model_is_the_papers_figure():
    from bipcad.models import fig4

    parts = fig4.fig4_parts()
    assert all(p.is_valid for p in parts)
    block, sphere, cone, arch = controls = fig4.fig4_controls()
    assert [c.name for c in controls] == ["block", "sphere", "cone", "half-torus"]
    assert block.is_convex and sphere.is_convex and cone.is_convex and not arch.is_convex
    assert len(block.faces) == 6
    for part, c in zip(parts, controls):
        assert abs(c.volume - part.volume) <= fig4.TOLERANCE * c.area
    R, r = 1.2, 0.45
    assert arch.volume == pytest.approx(math.pi ** 2 * R * r * r, rel=2e-2)  # half of 2 pi^2 R r^2
    lo, hi = arch.bounds
    assert lo[2] == pytest.approx(0, abs=1e-9) and hi[2] == pytest.approx(R + r, rel=1e-3)  # an arch on z = 0
    assert hi[0] - lo[0] == pytest.approx(2 * (R + r), rel=1e-3) and hi[1] - lo[1] == pytest.approx(2 * r, rel=1e-3)
    assert [c.bounds.mean(axis=0)[0] < d.bounds.mean(axis=0)[0] for c, d in
            zip((block, sphere, cone), (sphere, cone, arch))] == [True] * 3  # left to right
    with pytest.raises(ValueError, match="torus_major"):
        fig4.fig4_parts(torus_major=0.3, torus_minor=0.45)


def test_which_morph_edges_fillet_as_the_readme_says():
    """plugins/build123d/README.md: the hole's rims fillet; the morph's own edges next to a curved control's facets
    (near-tangent planes) do not, at any radius, and a selection mixing both rounds only the rims;
    a morph of planar controls keeps real corners, which fillet; rounded controls morph."""
    from build123d import Axis, GeomType, Locations, Mode, Select, fillet

    a, b, c = Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), Pos(6, 0, 0) * Box(1, 1, 2)
    with BuildPart() as p:
        Morph(a, b, c, t=0.4, linear_deflection=0.01, angular_deflection=0.3)
        with Locations((2.4, 0, 0)):
            Cylinder(0.2, 5, mode=Mode.SUBTRACT)
        holed = p.part
        rims = p.edges(Select.LAST).filter_by(GeomType.CIRCLE)
        top = p.edges().group_by(Axis.Z)[-1]
    assert len(rims) == 2 and len(top) == 5  # the hole's top rim and the flat top's four straight edges
    lines = top.filter_by(GeomType.LINE)
    assert len(lines) == 4
    # the faces beside the flat top meet it at a few degrees (facets of the sphere's contribution)
    flat = holed.faces().sort_by(Axis.Z)[-1]
    n0 = np.array([flat.normal_at().X, flat.normal_at().Y, flat.normal_at().Z])
    angles = []
    for f in holed.faces():
        if f.area > 0 and any(any((x.center() - e.center()).length < 1e-9 for x in f.edges()) for e in lines):
            n = np.array([f.normal_at().X, f.normal_at().Y, f.normal_at().Z])
            if n @ n0 < 1 - 1e-12:
                angles.append(math.degrees(math.acos(min(1.0, float(n @ n0)))))
    assert angles and 3 < min(angles) and max(angles) < 12
    n_faces = len(holed.faces())
    assert len(fillet(rims, 0.02).faces()) == n_faces + 2
    for radius in (0.02, 0.002):
        with pytest.raises(ValueError, match="Failed creating a fillet"):
            fillet(lines, radius)
    mixed = fillet(top, 0.02)
    assert len(mixed.faces()) == n_faces + 1 and mixed.is_valid  # only the rim: the lines left as they were
    corners = fillet(Morph(Box(2, 1, 1), Pos(6, 0, 0) * Box(1, 1, 2), t=0.4).edges(), 0.05)
    assert corners.is_valid and len(corners.faces()) == 6 + 12 + 8  # faces, edge rounds, corner patches
    rounded = Morph(fillet(Box(2, 1, 1).edges(), 0.2), Pos(6, 0, 0) * Box(1, 1, 2), t=0.4)
    assert rounded.is_valid and rounded.volume < Morph(Box(2, 1, 1), Pos(6, 0, 0) * Box(1, 1, 2), t=0.4).volume
