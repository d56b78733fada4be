"""3MF read exactly as written: build items, components, transforms, units and
production paths as the 3MF core and production specifications define them.

The reference is an oracle written here on its own terms: the standard library's
ElementTree (not lxml), a recursion from each build item down (not a stack), each
transform as a 4x4 column-vector matrix multiplied onto homogeneous points (not
composed 4x3 row matrices), and the signed volume summed from the placed triangles.
The real files are the 3MF Consortium's (lib3mf's test files, 3mf-samples;
tests/data/SOURCES). trimesh's scene graph, which bipcad used before, snaps
near-rigid transforms to rotations and ignores the unit: on these files it misplaced
vertices by 5.8 (WagonWithWheels) to 4,300 (3mfbase2_material093) times the
loading tolerance (1e-9 of the diagonal), and read the inch, meter and centimeter
files as millimeters.
"""
from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from bipcad import Polyhedron
from bipcad.core.errors import InvalidPolyhedron
from bipcad.io import limits
from bipcad.io.readers import read_mesh

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "3mf")
_MM = {"micron": 0.001, "millimeter": 1.0, "centimeter": 10.0, "inch": 25.4, "foot": 304.8, "meter": 1000.0}
_PATH = "{http://schemas.microsoft.com/3dmanufacturing/production/2015/06}path"
CORE = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"


# ---------------------------------------------------------------- the oracle


def _column_matrix(text):
    """A 3MF transform as a 4x4 matrix acting on column points ``[x y z 1]``."""
    out = np.eye(4)
    if text:
        m = [float(w) for w in text.split()]
        for row in range(3):
            for col in range(3):
                out[row, col] = m[3 * col + row]  # x'_row = sum_col m[col][row] x_col + m[3][row]
            out[row, 3] = m[9 + row]
    return out


def oracle(path):
    """(placed vertices in mm, signed volume in mm^3) of a 3MF file, in build order."""
    z = zipfile.ZipFile(path)
    names = {n.lower(): n for n in z.namelist()}
    rels = ET.fromstring(z.read(names["_rels/.rels"]))
    root = next(r.get("Target") for r in rels if r.get("Type", "").endswith("/3dmodel")).lstrip("/").lower()
    docs = {}

    def objects(part):
        if part not in docs:
            model = ET.fromstring(z.read(names[part]))
            ns = model.tag[1:model.tag.index("}")]
            docs[part] = (model, ns, {o.get("id"): o for o in model.iter(f"{{{ns}}}object")})
        return docs[part]

    model, ns, _ = objects(root)
    mm = _MM[model.get("unit", "millimeter")]
    points, volume = [], [0.0]

    def place(part, oid, m):
        _, ns, objs = objects(part)
        obj = objs[oid]
        mesh = obj.find(f"{{{ns}}}mesh")
        if mesh is not None and obj.get("type", "model") in ("model", "solidsupport"):
            v = np.array([[float(e.get(k)) for k in "xyz"] for e in mesh.iter(f"{{{ns}}}vertex")])
            t = np.array([[int(e.get(k)) for k in ("v1", "v2", "v3")] for e in mesh.iter(f"{{{ns}}}triangle")])
            w = (np.c_[v, np.ones(len(v))] @ m.T)[:, :3] * mm
            a, b, c = w[t[:, 0]], w[t[:, 1]], w[t[:, 2]]
            volume[0] += np.sign(np.linalg.det(m[:3, :3])) * np.einsum("ij,ij->", a, np.cross(b, c)) / 6
            points.append(w)
        for comp in obj.iterfind(f"{{{ns}}}components/{{{ns}}}component"):
            target = comp.get(_PATH, "/" + part).lstrip("/").lower()
            place(target, comp.get("objectid"), m @ _column_matrix(comp.get("transform")))

    for item in model.find(f"{{{ns}}}build"):
        place(item.get(_PATH, "/" + root).lstrip("/").lower(), item.get("objectid"),
              _column_matrix(item.get("transform")))
    return np.vstack(points), volume[0]


def _signed_volume(v, t):
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6)


# ---------------------------------------------------------------- real files

#: file: (volume checked by hand or None, loads as one solid)
REAL = {
    "box.3mf": (6000.0, True),                      # 10 x 20 x 30
    "HierarchicalComponent.3mf": (1e6, True),       # a 100 mm box two components deep
    "Box_ExtensionCustom.3mf": (1e6, True),         # root part named 3dmodel.custom
    "detachedmodel.3mf": (9 * 100.0 ** 3 + 18 * 50.0 ** 3, True),  # 27 boxes of 100 mm from another part,
                                                                  # 18 scaled by 0.5
    "multiprop-opaque.3mf": (1e6, True),            # a 10 cm cube, unit="centimeter"
    "3mfbase12_holed_cube.3mf": (None, True),       # unit="inch"
    "PartsForBoundingBox.3mf": (None, True),        # rotated components and items
    "WagonWithWheels.3mf": (None, True),            # wheels placed by near-rotations
    "3mfbase2_material093.3mf": (None, False),      # items 25.4 x components 0.03937; two bodies touch
    "Globo.3mf": (None, False),                     # 25.4 x 0.0393701; its bodies overlap
    "Color_093.3mf": (None, False),                 # unit="meter"; its bodies overlap
}


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_file_reads_as_written(name):
    """Every placed vertex where the oracle puts it (to 1e-12 of the diagonal; the
    loading tolerance is 1e-9), and the same signed volume."""
    path = os.path.join(DATA, name)
    expected_points, expected_volume = oracle(path)
    data = read_mesh(path)
    diagonal = float(np.linalg.norm(np.ptp(expected_points, axis=0)))
    assert data.format == "3mf" and data.precision is None
    assert data.vertices.shape == expected_points.shape
    off = float(np.abs(data.vertices - expected_points).max())
    assert off <= 1e-12 * diagonal, f"{name}: a vertex {off:.3g} = {off / diagonal:.3g} of the diagonal off"
    volume = _signed_volume(data.vertices, data.faces)
    assert volume == pytest.approx(expected_volume, rel=1e-12)
    hand = REAL[name][0]
    if hand is not None:
        assert volume == pytest.approx(hand, rel=1e-12)


@pytest.mark.parametrize("name", sorted(n for n, (_, solid) in REAL.items() if solid))
def test_real_file_loads_as_a_solid_in_place(name):
    """``Polyhedron.load``: the oracle's volume and bounding box, within the tolerance."""
    path = os.path.join(DATA, name)
    points, volume = oracle(path)
    poly = Polyhedron.load(path)
    tol = poly.tolerance.linear(poly.vertices)
    assert abs(poly.volume - volume) <= max(1e-12 * volume, tol * poly.area)
    assert np.abs(poly.vertices.min(axis=0) - points.min(axis=0)).max() <= tol
    assert np.abs(poly.vertices.max(axis=0) - points.max(axis=0)).max() <= tol


def test_overlapping_items_are_refused_or_united():
    """Globo's two items overlap: refused naming the file, or united on request
    (the 3MF core spec: overlapping items are united)."""
    path = os.path.join(DATA, "Globo.3mf")
    with pytest.raises(InvalidPolyhedron, match=r"Globo\.3mf: the mesh holds 2 bodies that overlap"):
        Polyhedron.load(path)
    united = Polyhedron.load(path, union_bodies=True)
    _, total = oracle(path)
    assert 0.5 * total < united.volume < total


def test_malformed_xml_is_refused_by_name():
    """lib3mf's negative test: a component with two transform attributes is not XML."""
    path = os.path.join(DATA, "GEN-C-ADA-COMPONENT-TRANSFORM-0.3mf")
    with pytest.raises(InvalidPolyhedron, match=r"GEN-C-ADA-COMPONENT-TRANSFORM-0\.3mf is not a mesh file "
                                                r"\(3D/3dmodel\.model is not well-formed XML: Attribute transform"):
        read_mesh(path)


# ---------------------------------------------------------------- written here

_CORNERS = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
_TRIS = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
         (0, 6, 4), (1, 5, 7), (1, 7, 3)]
_RELS = ('<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.openxmlformats.org/'
         'package/2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" '
         'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')


def _cube(oid, kind="model", corners=_CORNERS):
    v = "".join(f'<vertex x="{a}" y="{b}" z="{c}"/>' for a, b, c in corners)
    t = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in _TRIS)
    return f'<object id="{oid}" type="{kind}"><mesh><vertices>{v}</vertices><triangles>{t}</triangles></mesh></object>'


def _write(path, resources, build, unit="millimeter", head="", parts=None):
    unit_attr = "" if unit is None else f' unit="{unit}"'
    model = (f'<?xml version="1.0" encoding="UTF-8"?>{head}<model{unit_attr} xmlns="{CORE}" xmlns:p='
             f'"http://schemas.microsoft.com/3dmanufacturing/production/2015/06"><resources>{resources}</resources>'
             f'<build>{build}</build></model>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("_rels/.rels", _RELS)
        z.writestr("3D/3dmodel.model", model)
        for name, text in (parts or {}).items():
            z.writestr(name, text)
    return path


@pytest.mark.parametrize("unit", [None, *_MM])
def test_every_unit_is_read_in_millimeters(tmp_path, unit):
    path = _write(tmp_path / "u.3mf", _cube(1), '<item objectid="1" transform="2 0 0 0 2 0 0 0 2 1 0 0"/>', unit)
    mm = _MM[unit or "millimeter"]
    poly = Polyhedron.load(path)
    assert poly.volume == pytest.approx((2 * mm) ** 3, rel=1e-12)
    assert poly.vertices.min(axis=0) == pytest.approx([mm, 0, 0], abs=1e-15 * mm)
    assert oracle(path)[1] == pytest.approx(poly.volume, rel=1e-12)


def test_a_mirrored_item_keeps_a_positive_volume(tmp_path):
    """A transform of negative determinant reverses the triangles (core spec 3.3)."""
    path = _write(tmp_path / "m.3mf", _cube(1), '<item objectid="1" transform="-1 0 0 0 3 0 0 0 1 0 0 0"/>')
    poly = Polyhedron.load(path)
    assert poly.volume == pytest.approx(3.0, rel=1e-12)
    assert poly.vertices.min(axis=0).tolist() == [-1.0, 0.0, 0.0]


def test_components_compose_child_first(tmp_path):
    """A component scaled by 2, placed by an item rotated a quarter turn about z and
    moved: the child's matrix applies first (translation 10 along x, then turned to y)."""
    resources = (_cube(1) + '<object id="2"><components><component objectid="1" '
                 'transform="2 0 0 0 2 0 0 0 2 10 0 0"/></components></object>')
    path = _write(tmp_path / "c.3mf", resources, '<item objectid="2" transform="0 1 0 -1 0 0 0 0 1 0 0 5"/>')
    v = read_mesh(path).vertices
    assert v.min(axis=0).tolist() == [-2.0, 10.0, 5.0] and v.max(axis=0).tolist() == [0.0, 12.0, 7.0]


def test_support_objects_are_left_out_with_a_warning(tmp_path):
    resources = (_cube(1) + _cube(2, "support", [(x + 5, y, z) for x, y, z in _CORNERS])
                 + '<object id="3"><components><component objectid="1"/><component objectid="2"/></components>'
                 '</object>')
    path = _write(tmp_path / "s.3mf", resources, '<item objectid="3"/>')
    with pytest.warns(UserWarning, match=r"s\.3mf: left out 1 placed support/surface meshes"):
        data = read_mesh(path)
    assert len(data.vertices) == 8 and data.vertices.max() == 1.0


_PROD_PART = (f'<?xml version="1.0" encoding="UTF-8"?><model unit="millimeter" xmlns="{CORE}"><resources>'
              f'{_cube(7)}</resources><build/></model>')


def test_a_production_path_places_an_object_of_another_part(tmp_path):
    resources = '<object id="2"><components><component objectid="7" p:path="/3D/other.model"/></components></object>'
    build = '<item objectid="2"/><item objectid="7" p:path="/3D/other.model" transform="1 0 0 0 1 0 0 0 1 3 0 0"/>'
    path = _write(tmp_path / "p.3mf", resources, build, parts={"3D/other.model": _PROD_PART})
    poly = Polyhedron.load(path)
    assert poly.volume == pytest.approx(2.0) and poly.vertices.max(axis=0).tolist() == [4.0, 1.0, 1.0]


def _refused(path, pattern):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InvalidPolyhedron, match=pattern) as err:
            read_mesh(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)
    return str(err.value)


def _cycle():
    return ('<object id="1"><components><component objectid="2"/></components></object>'
            '<object id="2"><components><component objectid="1"/></components></object>')


@pytest.mark.parametrize("resources, build, pattern", [
    (_cube(1), '<item objectid="9"/>', r"build item 1 refers to object 9, which the file does not define"),
    (_cycle(), '<item objectid="1"/>', r"a cycle of components"),
    (_cube(1), '<item objectid="1" transform="1 0 0 0 1 0 0 0 0 0 0 0"/>', r"singular transform"),
    (_cube(1), '<item objectid="1" transform="1 0 0"/>', r"a 3MF transform is 12 finite numbers"),
    (_cube(1), '<item objectid="1" transform="1 0 0 0 1 0 0 0 nan 0 0 0"/>', r"12 finite numbers"),
    (_cube(1, "other"), '<item objectid="1"/>', r"places object 1 of type 'other'"),
    (_cube(1, "solid"), '<item objectid="1"/>', r"object 1 has type 'solid', not a 3MF object type"),
    (_cube(1).replace('v3="3"', 'v3="8"', 1), '<item objectid="1"/>', r"object 1: triangle 0 refers to a vertex "
                                                                      r"outside 0\.\.7"),
    (_cube(1).replace('x="1"', 'x="1,5"', 1), '<item objectid="1"/>', r"object 1: vertex 4 has x='1,5', not a number"),
    (_cube(1).replace(' y="0"', "", 1), '<item objectid="1"/>', r"object 1: vertex 0 has no y"),
    (_cube(1) + _cube(1), '<item objectid="1"/>', r"two objects have the id 1"),
    ('<object id="1"><components><component objectid="2" p:path="/3D/none.model"/></components></object>',
     '<item objectid="1"/>', r"refers to the model part '3d/none\.model', which is not in the package"),
    ("", "", r"the file contains no triangles \(its build places no mesh\)"),
])
def test_broken_structure_is_one_line(tmp_path, resources, build, pattern):
    _refused(_write(tmp_path / "b.3mf", resources, build), pattern)


def test_bad_unit_doctype_and_foreign_root_are_refused(tmp_path):
    _refused(_write(tmp_path / "u.3mf", _cube(1), '<item objectid="1"/>', "furlong"),
             r"unit 'furlong' is not a 3MF unit \(one of micron, millimeter")
    _refused(_write(tmp_path / "d.3mf", _cube(1), '<item objectid="1"/>', head='<!DOCTYPE model [<!ENTITY a "1">]>'),
             r"3D/3dmodel\.model has a DOCTYPE, which 3MF parts do not have")
    path = tmp_path / "f.3mf"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("_rels/.rels", _RELS)
        z.writestr("3D/3dmodel.model", '<svg xmlns="http://www.w3.org/2000/svg"/>')
    _refused(path, r"f\.3mf is not a mesh file \(3D/3dmodel\.model.s root element is .*svg.*not a 3MF <model>\)")


def test_a_path_outside_the_root_part_is_refused(tmp_path):
    """The production spec: a consumer MUST refuse a component path in a non-root part."""
    other = _PROD_PART.replace("<build/>", "").replace(
        "</resources>", '<object id="8"><components><component objectid="7" p:path="/3D/other.model"/>'
                        '</components></object></resources><build/>').replace(
        "<model ", '<model xmlns:p="http://schemas.microsoft.com/3dmanufacturing/production/2015/06" ')
    path = _write(tmp_path / "n.3mf", "", '<item objectid="8" p:path="/3D/other.model"/>',
                  parts={"3D/other.model": other})
    _refused(path, r"n\.3mf: 3D/other\.model: a component of object 8 has a path \(production extension\), which "
                   r"only the root model part may have")


def test_a_beam_lattice_is_refused(tmp_path):
    beams = ('<b:beamlattice xmlns:b="http://schemas.microsoft.com/3dmanufacturing/beamlattice/2017/02" '
             'radius="1"><b:beams><b:beam v1="0" v2="7"/></b:beams></b:beamlattice>')
    path = _write(tmp_path / "l.3mf", _cube(1).replace("</triangles>", "</triangles>" + beams), '<item objectid="1"/>')
    _refused(path, r"object 1 is a beam lattice \(1 beams")


def test_components_that_repeat_past_the_bound_are_refused_before_placing(tmp_path, monkeypatch):
    """Ten levels of ten components place 10^10 cubes from a file of 3 KB: counted,
    not placed (here with the bound lowered, and at the real bound)."""
    resources = _cube(1) + "".join(
        f'<object id="{k + 1}"><components>' + f'<component objectid="{k}"/>' * 10 + '</components></object>'
        for k in range(1, 11))
    path = _write(tmp_path / "bomb.3mf", resources, '<item objectid="11"/>')
    assert path.stat().st_size < 5000
    _refused(path, r"bomb\.3mf: its build places 120,000,000,000 triangles \(components repeat objects\), more "
                   r"than the 50,000,000 bipcad reads")
    monkeypatch.setattr(limits, "MAX_PLACED_TRIANGLES", 200)
    assert len(read_mesh(_write(tmp_path / "ten.3mf", resources, '<item objectid="2"/>')).faces) == 120
    _refused(_write(tmp_path / "hundred.3mf", resources, '<item objectid="3"/>'), r"places 1,200 triangles")


def test_not_a_zip_and_a_damaged_zip(tmp_path):
    p = tmp_path / "t.3mf"
    p.write_bytes(b"PK\x03\x04" + b"\0" * 100)
    _refused(p, r"t\.3mf is not a mesh file \(not a zip archive")


def test_meshes_read_in_chunks_are_the_same(tmp_path, monkeypatch):
    """Rows are turned into numbers a chunk at a time: the same mesh, and a bad number named
    by its place in the whole mesh."""
    from bipcad.io import threemf

    path = _write(tmp_path / "c.3mf", _cube(1), '<item objectid="1" transform="1 0 0 0 1 0 0 0 1 0.5 0 0"/>')
    whole = read_mesh(path)
    monkeypatch.setattr(threemf, "_CHUNK", 3)
    chunked = read_mesh(path)
    assert np.array_equal(whole.vertices, chunked.vertices) and np.array_equal(whole.faces, chunked.faces)
    _refused(_write(tmp_path / "b.3mf", _cube(1).replace('z="1"', 'z="one"'), '<item objectid="1"/>'),
             r"object 1: vertex 1 has z='one', not a number")
    bad = _cube(1).replace('<triangle v1="0" v2="4" v3="5"/>', '<triangle v1="0" v2="4" v3="x"/>')
    _refused(_write(tmp_path / "t.3mf", bad, '<item objectid="1"/>'), r"object 1: triangle 4 has v3='x', not a number")


def test_vertices_placed_past_the_bound_are_refused_too(tmp_path, monkeypatch):
    """A mesh of many vertices and few triangles, repeated: its vertices are counted as well."""
    monkeypatch.setattr(limits, "MAX_PLACED_TRIANGLES", 100)
    spare = "".join(f'<vertex x="{i}" y="0" z="0"/>' for i in range(2, 40))
    resources = (_cube(1).replace("</vertices>", spare + "</vertices>")
                 + '<object id="2"><components>' + '<component objectid="1"/>' * 3 + '</components></object>')
    _refused(_write(tmp_path / "v.3mf", resources, '<item objectid="2"/>'), r"places 138 vertices")


def test_an_other_object_placed_through_components_is_refused(tmp_path):
    resources = _cube(1, "other") + '<object id="2"><components><component objectid="1"/></components></object>'
    _refused(_write(tmp_path / "o.3mf", resources, '<item objectid="2"/>'),
             r"build item 1 places object 1 of type 'other', which 3MF build items must not, directly or through")


def test_a_3mf_frame_checked_by_bipcad_testing_is_read_as_written():
    """``bipcad.testing`` reads a frame file as bipcad reads controls (not through trimesh's scene)."""
    from bipcad.verify.regression import _frame_mesh

    path = os.path.join(DATA, "PartsForBoundingBox.3mf")
    points, volume = oracle(path)
    mesh = _frame_mesh(path)
    assert np.abs(np.asarray(mesh.vertices) - points).max() <= 1e-12 * np.linalg.norm(np.ptp(points, axis=0))
    assert mesh.volume == pytest.approx(volume, rel=1e-12)
