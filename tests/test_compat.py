"""The CAD releases bipcad supports (issue 31): pyproject's ranges are bipcad.cad.compat's, the
installed releases lie in them, and what differs between releases works on the installed one.

.ci/hosts runs this file in an environment of the newest build123d alone (OCP 8) and one of the
newest CadQuery alone (OCP 7.9), the shared pinned environment runs it on build123d 0.10 and
CadQuery 2.7 (OCP 7.8.1): each test here failed on OCP 8 or build123d 0.13 before the compat module.
"""
from __future__ import annotations

import pathlib
import tomllib

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.version import Version

from _hosts import b3d, bd, cq
from bipcad import Polyhedron
from bipcad.cad import compat

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_extras_are_the_supported_ranges():
    extras = _project()["optional-dependencies"]
    for extra in ("build123d", "cadquery"):
        reqs = {Requirement(r).name: Requirement(r).specifier for r in extras[extra]}
        assert reqs == {extra: SpecifierSet(compat.SUPPORTED[extra])}, extra


def test_dependencies_are_ranges_not_points():
    for text in _project()["dependencies"] + sum(_project()["optional-dependencies"].values(), []):
        req = Requirement(text)
        assert not any(s.operator in ("==", "===", "~=") for s in req.specifier), \
            f"{text}: an exact pin belongs in the lock files, pyproject gives the range that works"
    manifold = next(Requirement(r) for r in _project()["dependencies"] if r.startswith("manifold3d"))
    assert {s.operator for s in manifold.specifier} == {">=", "<"}  # the tested lowest and the next untested


def test_installed_releases_are_supported():
    found = compat.host_versions()
    assert found, "no CAD host installed: the CAD tests need build123d or CadQuery (make test installs both)"
    for name, version in found.items():
        assert Version(version) in SpecifierSet(compat.SUPPORTED[name]), (name, version, compat.SUPPORTED[name])
    assert compat.support_note().startswith("build123d >=0.10")


def _box(x=1.0, y=2.0, z=3.0):
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox

    return BRepPrimAPI_MakeBox(x, y, z).Shape()


def test_box_corners_of_the_installed_kernel():
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(_box(), box, False)
    corners = compat.box_corners(box)
    gap = box.GetGap()
    assert corners.shape == (6,) and gap > 0
    assert corners == pytest.approx([-gap, -gap, -gap, 1 + gap, 2 + gap, 3 + gap], abs=1e-15)


def test_downcasts_and_shape_maps_of_the_installed_kernel():
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID, TopAbs_VERTEX
    from OCP.TopExp import TopExp, TopExp_Explorer
    from OCP.TopoDS import TopoDS_Edge, TopoDS_Face, TopoDS_Solid

    box = _box()
    for kind, enum, cls in (("Solid", TopAbs_SOLID, TopoDS_Solid), ("Face", TopAbs_FACE, TopoDS_Face),
                            ("Edge", TopAbs_EDGE, TopoDS_Edge)):
        found = TopExp_Explorer(box, enum)
        assert isinstance(compat.downcast(found.Current(), kind), cls)
    counts = []
    for enum in (TopAbs_FACE, TopAbs_EDGE, TopAbs_VERTEX):
        shapes = compat.indexed_shape_map()
        TopExp.MapShapes_s(box, enum, shapes)
        counts.append(shapes.Extent())
    assert counts == [6, 12, 8]
    numbered = compat.indexed_shape_map()
    assert (numbered.Add(box), numbered.Add(box), numbered.Extent()) == (1, 1, 1)


def test_an_ocp_shape_loads():
    # the bounding box of Polyhedron.from_shape (Bnd_Box.Get() cannot be converted on OCP 8)
    poly = Polyhedron.from_shape(_box(2.0, 1.0, 1.0))
    assert (len(poly.faces), len(poly.vertices)) == (6, 8) and poly.volume == pytest.approx(2.0, rel=1e-12)


@pytest.mark.build123d
def test_build123d_morph_is_a_part_object():
    a, b = bd.Box(2, 1, 1), bd.Pos(3, 0, 0) * bd.Box(1, 1, 2)
    alone = b3d.Morph(a, b, t=0.5)  # build123d 0.13 on: the import failed (validate_inputs)
    assert alone.volume == pytest.approx(1.5 * 1 * 1.5, rel=1e-9) and alone.is_valid
    with bd.BuildPart() as p:
        b3d.Morph(a, b, t=0.5, align=bd.Align.MIN)  # [0, 1.5] x [0, 1] x [0, 1.5]
        with bd.Locations((-0.5, 0.5, 0)):  # cuts the corner x > 0.25, y > 0.5, z < 0.75 away
            b3d.Morph(a, b, t=0.5, mode=bd.Mode.SUBTRACT)
    lo, size = p.part.bounding_box().min, p.part.bounding_box().size
    assert (lo.X, lo.Y, lo.Z) == pytest.approx((0, 0, 0), abs=1e-9)
    assert (size.X, size.Y, size.Z) == pytest.approx((1.5, 1, 1.5), rel=1e-9)
    turned = b3d.Morph(a, b, t=0.5, rotation=(0, 0, 90)).bounding_box().size
    assert (turned.X, turned.Y, turned.Z) == pytest.approx((1, 1.5, 1.5), rel=1e-9)
    assert p.part.volume < alone.volume and p.part.is_valid
    with bd.BuildSketch():  # a part object in a sketch builder: build123d's own error
        with pytest.raises(RuntimeError, match="BuildSketch doesn't have a Morph"):
            b3d.Morph(a, b, t=0.5)


@pytest.mark.cadquery
def test_cadquery_morph_is_a_workplane():
    w = cq.Workplane().box(2, 1, 1).morph(cq.Workplane().box(1, 1, 2).translate((3, 0, 0)), t=0.5)
    assert w.val().isValid() and w.val().Volume() == pytest.approx(2.25, rel=1e-9)
    assert len(w.faces().vals()) == 6


@pytest.mark.parametrize("missing, says", [("build123d", "needs build123d: pip install 'bipcad[build123d]'"),
                                           ("cadquery", "needs cadquery: pip install 'bipcad[cadquery]'"),
                                           ("OCP", "needs a CAD kernel: pip install 'bipcad[build123d]' or "
                                                   "'bipcad[cadquery]'")])
def test_a_model_without_its_host_names_the_extra(tmp_path, missing, says):
    # as `bipcad demo` (a build123d model) says in an environment of CadQuery alone (.ci/hosts)
    from bipcad.core.errors import BipcadError
    from bipcad.cli.modelfile import load_model

    model = tmp_path / "model.py"
    text = f"No module named {missing!r}"
    model.write_text(f"raise ModuleNotFoundError({text!r}, name={missing!r})\n"
                     "def controls():\n    return []\n")
    with pytest.raises(BipcadError, match="no module named") as caught:
        load_model(str(model))
    assert says in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.build123d
def test_an_empty_part_is_named_empty():
    # build123d 0.10 to 0.12: Part().wrapped is None; 0.13: asking for it asserts; 0.14: an empty compound
    from bipcad import InvalidPolyhedron

    empty = bd.Part()
    compat.wrapped_shape(empty)  # None or the empty compound, never the AssertionError
    assert compat.is_host_shape(empty) and compat.holds_nothing(empty)
    assert not compat.holds_nothing(bd.Compound([])) and not compat.holds_nothing(bd.Box(1, 1, 1))
    assert not compat.is_host_shape(3) and not compat.is_host_shape([bd.Box(1, 1, 1)])
    with pytest.raises(InvalidPolyhedron, match=r"^control 1 is an empty Part \(no solid in it\)$"):
        b3d.Morph(bd.Box(1, 1, 1), empty, t=0.5)


@pytest.mark.build123d
def test_an_empty_part_given_as_a_control_or_a_frame_is_named_empty():
    """Not only through the plugin: an empty ``Part()`` handed to an Assembly or to
    ``assert_matches_minkowski`` (build123d 0.13's asserts when asked for ``wrapped``:
    ``hasattr`` raised a bare AssertionError there) is named empty, in one line."""
    from bipcad import InvalidPolyhedron, shapes
    from bipcad.exact.assembly import Assembly, Component
    from bipcad.testing import assert_matches_minkowski

    box = shapes.box()
    with pytest.raises(InvalidPolyhedron, match=r"^a Part that is empty \(no solid in it\)$"):
        assert_matches_minkowski(bd.Part(), controls=[box, box], weights=[0.5, 0.5])
    with pytest.raises(InvalidPolyhedron, match=r"Part that is empty \(no solid in it\)"):
        Assembly.build([Component([bd.Part(), box], name="lid")])

