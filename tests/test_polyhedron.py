"""The control polyhedron: B-rep construction, measures, file loading, validation."""
from __future__ import annotations

import warnings
import zipfile

import numpy as np
import pytest
import trimesh

from bipcad import InvalidPolyhedron, Polyhedron, shapes
from _oracles import winding_number


# ------------------------------------------------------------------ helpers
def loop_vector_area(points: np.ndarray) -> np.ndarray:
    """Newell's vector area of a closed polygon (half the sum of p_i x p_{i+1})."""
    return 0.5 * np.cross(points, np.roll(points, -1, axis=0)).sum(axis=0)


def input_mesh(poly: Polyhedron) -> trimesh.Trimesh:
    return trimesh.Trimesh(poly.vertices, poly.triangles, process=False)


def check_brep(poly: Polyhedron) -> None:
    """Invariants every valid Polyhedron must satisfy."""
    v = poly.vertices
    scale = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    tol = 1e-9 * scale
    assert len(poly.faces) == len(poly.face_normals)
    # unit normals, planar faces, outer loop CCW and holes CW about the normal
    for face in poly.faces:
        n = face.normal
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        offset = n @ v[face.outer[0]]
        for lp in face.loops:
            assert len(lp) >= 3
            assert np.all(np.abs(v[lp] @ n - offset) <= tol)
        assert loop_vector_area(v[face.outer]) @ n > 0
        for hole in face.holes:
            assert loop_vector_area(v[hole]) @ n < 0
    # the face triangles tile each polygon: areas agree with the loops' areas
    tri = v[poly.triangles]
    tri_area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    for f, face in enumerate(poly.faces):
        polygon_area = sum(loop_vector_area(v[lp]) @ face.normal for lp in face.loops)
        assert tri_area[poly.triangle_faces == f].sum() == pytest.approx(polygon_area, rel=1e-9, abs=1e-12)
        # each triangle is wound like its face
        t = tri[poly.triangle_faces == f]
        assert np.all(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) @ face.normal > 0)
    # edges: left face runs u -> v, right face runs v -> u, each edge once
    runs = {}
    for f, face in enumerate(poly.faces):
        for lp in face.loops:
            for a, b in zip(lp, np.roll(lp, -1)):
                assert (int(a), int(b)) not in runs
                runs[(int(a), int(b))] = f
    assert len(runs) == 2 * len(poly.edges)
    for (a, b), (left, right) in zip(poly.edges.tolist(), poly.edge_faces.tolist()):
        assert runs[(a, b)] == left
        assert runs[(b, a)] == right
        assert left != right
    undirected = {tuple(sorted(e)) for e in poly.edges.tolist()}
    assert len(undirected) == len(poly.edges)
    # vertex -> edges
    for vert in range(len(v)):
        expect = set(np.flatnonzero((poly.edges == vert).any(axis=1)).tolist())
        assert set(poly.vertex_edges(vert).tolist()) == expect
    # outward normals: just outside each face is outside the solid, just inside is inside
    mesh_tris = v[poly.triangles]
    first = np.array([np.flatnonzero(poly.triangle_faces == f)[0] for f in range(len(poly.faces))])
    centroids = mesh_tris[first].mean(axis=1)
    step = 1e-4 * scale
    out = winding_number(centroids + step * poly.face_normals, mesh_tris)
    inside = winding_number(centroids - step * poly.face_normals, mesh_tris)
    assert np.all(np.abs(out) < 1e-6)
    assert np.all(np.abs(inside - 1.0) < 1e-6)


def euler_genus(poly: Polyhedron) -> float:
    """Genus from V - E + F - H = 2 - 2g (H: hole loops of the polygon faces)."""
    holes = sum(len(f.holes) for f in poly.faces)
    chi = len(poly.vertices) - len(poly.edges) + len(poly.faces) - holes
    return (2 - chi) / 2


# ----------------------------------------------------------- construction
def test_box_has_six_faces_twelve_edges_eight_vertices():
    b = shapes.box((1.0, 2.0, 3.0), center=(4.0, 5.0, 6.0))
    assert len(b.vertices) == 8
    assert len(b.edges) == 12
    assert len(b.faces) == 6
    assert all(len(f.outer) == 4 and not f.holes for f in b.faces)
    assert sorted(map(tuple, np.round(b.face_normals, 12).tolist())) == sorted(
        map(tuple, np.concatenate([np.eye(3), -np.eye(3)]).tolist()))
    check_brep(b)
    # each face's plane is a supporting plane of the box
    for face in b.faces:
        assert np.all(b.vertices @ face.normal <= face.normal @ b.vertices[face.outer[0]] + 1e-12)
    assert b.volume == pytest.approx(6.0, rel=1e-12)
    assert b.area == pytest.approx(2 * (2 + 3 + 6), rel=1e-12)
    assert np.allclose(b.bounds, [[3.5, 4.0, 4.5], [4.5, 6.0, 7.5]])
    assert euler_genus(b) == 0


def test_subdivided_box_merges_back_to_six_faces():
    base = trimesh.creation.box(extents=(2.0, 1.0, 1.5))
    v, f = trimesh.remesh.subdivide(base.vertices, base.faces)
    v, f = trimesh.remesh.subdivide(v, f)
    assert len(f) == 12 * 16
    p = Polyhedron.from_mesh(v, f)
    assert (len(p.vertices), len(p.edges), len(p.faces)) == (8, 12, 6)
    assert p.volume == pytest.approx(3.0, rel=1e-12)
    check_brep(p)


def test_polygon_faces_input_l_prism():
    # built from a list of polygons of several sizes (two L-shaped caps, six quads)
    p = shapes.l_prism(2.0, 1.0, 1.0)
    assert len(p.faces) == 8
    assert len(p.vertices) == 12
    assert len(p.edges) == 18
    assert p.volume == pytest.approx(3.0, rel=1e-12)
    assert p.area == pytest.approx(2 * 3.0 + 8.0, rel=1e-12)
    caps = [f for f in p.faces if abs(abs(f.normal[2]) - 1) < 1e-12]
    assert len(caps) == 2 and all(len(f.outer) == 6 for f in caps)
    check_brep(p)
    assert euler_genus(p) == 0


def test_prism_from_triangles_merges_coplanar_faces():
    # a U-shaped prism given as triangles: its flat caps are non-convex polygons
    outline = np.array([[0, 0], [3, 0], [3, 2], [2, 2], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    cap = np.array([[0, 1, 4], [1, 2, 3], [1, 3, 4], [0, 4, 5], [0, 5, 6], [0, 6, 7]])  # CCW, area 5
    n = len(outline)
    v = np.concatenate([np.c_[outline, np.zeros(n)], np.c_[outline, np.full(n, 0.5)]])
    tri = [cap[:, ::-1], cap + n]
    for i in range(n):
        j = (i + 1) % n
        tri.append([[i, j, n + j], [i, n + j, n + i]])
    m = trimesh.Trimesh(v + [5.0, 6.0, 7.0], np.concatenate(tri), process=False)
    assert len(m.faces) > 10
    p = Polyhedron.from_mesh(m.vertices, m.faces)
    assert len(p.faces) == 2 + len(outline)
    assert len(p.vertices) == 2 * len(outline)
    assert len(p.edges) == 3 * len(outline)
    assert p.volume == pytest.approx(m.volume, rel=1e-12)
    assert p.volume == pytest.approx(0.5 * (6 - 1), rel=1e-12)
    check_brep(p)


def test_plate_with_hole_has_faces_with_hole_loops():
    p = shapes.plate_with_hole(3.0, 1.0, 0.5)
    holed = [f for f in p.faces if f.holes]
    assert len(holed) == 2  # top and bottom
    for f in holed:
        assert len(f.holes) == 1 and len(f.outer) == 4 and len(f.holes[0]) == 4
        assert abs(abs(f.normal[2]) - 1) < 1e-12
    assert len(p.faces) == 10
    assert p.volume == pytest.approx((9 - 1) * 0.5, rel=1e-12)
    check_brep(p)
    assert euler_genus(p) == 1


@pytest.mark.parametrize("make", [
    lambda: trimesh.creation.icosphere(subdivisions=2, radius=1.5),
    lambda: trimesh.creation.capsule(height=2.0, radius=0.5, count=[8, 8]),
    lambda: trimesh.creation.annulus(r_min=1.0, r_max=2.0, height=0.7, sections=10),
    lambda: trimesh.creation.torus(major_radius=2.0, minor_radius=0.5, major_sections=10, minor_sections=6),
    lambda: trimesh.creation.cylinder(radius=1.0, height=3.0, sections=9),
], ids=["icosphere", "capsule", "annulus", "torus", "cylinder"])
def test_volume_and_area_match_trimesh(make):
    m = make()
    m.apply_translation([7.0, -3.0, 11.0])
    assert m.is_watertight and m.volume > 0
    p = Polyhedron.from_mesh(m.vertices, m.faces)
    assert p.volume == pytest.approx(m.volume, rel=1e-9)
    assert p.area == pytest.approx(m.area, rel=1e-9)
    assert p.to_trimesh().is_watertight
    assert p.to_trimesh().volume == pytest.approx(m.volume, rel=1e-9)
    check_brep(p)


def test_annulus_genus_and_holes():
    m = trimesh.creation.annulus(r_min=1.0, r_max=2.0, height=0.7, sections=10)
    p = Polyhedron.from_mesh(m.vertices, m.faces)
    assert len(p.faces) == 10 + 10 + 2
    assert sum(len(f.holes) for f in p.faces) == 2
    assert euler_genus(p) == 1


def test_box_support_matches_formula():
    size = np.array([1.0, 2.0, 3.0])
    c = np.array([4.0, -5.0, 6.0])
    b = shapes.box(size, center=c)
    rng = np.random.default_rng(3)
    u = rng.normal(size=(50, 3))
    expect = u @ c + np.abs(u) @ (size / 2)
    assert np.allclose(b.support(u), expect, rtol=0, atol=1e-12)
    assert b.support(u[0]) == pytest.approx(expect[0], abs=1e-12)


def test_transforms():
    b = shapes.l_prism(2.0, 1.0, 1.0)
    rot = trimesh.transformations.rotation_matrix(0.7, [1, 2, 3])
    r = b.transformed(rot)
    assert r.volume == pytest.approx(b.volume, rel=1e-12)
    assert np.allclose(r.face_normals, b.face_normals @ rot[:3, :3].T, atol=1e-12)
    check_brep(r)
    s = b.transformed(np.diag([2.0, 2.0, 2.0, 1.0]))
    assert s.volume == pytest.approx(8 * b.volume, rel=1e-12)
    assert s.area == pytest.approx(4 * b.area, rel=1e-12)
    t = b.translated((1.0, 2.0, 3.0))
    assert np.allclose(t.vertices, b.vertices + [1.0, 2.0, 3.0])
    assert np.array_equal(t.face_normals, b.face_normals)
    with pytest.raises(ValueError):
        b.transformed(np.diag([-1.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError):
        b.transformed(np.eye(3))


# ------------------------------------------------------------- convexity
@pytest.mark.parametrize("make", [
    lambda: shapes.box((1, 2, 3)),
    lambda: shapes.uv_sphere(1.0, 12, 6),
    lambda: shapes.octahedron(2.0),
    lambda: shapes.cone(1.0, 2.0, 12),
    lambda: shapes.cylinder(1.0, 2.0, 10, axis="x"),
    lambda: shapes.half_sphere(1.0, 12, 6),
    lambda: shapes.random_convex(8, seed=1),
    lambda: shapes.random_convex(20, seed=2, scale=3.0, center=(10, 10, 10)),
    lambda: shapes.random_convex(4, seed=3),
], ids=["box", "sphere", "octahedron", "cone", "cylinder", "half-sphere", "rc8", "rc20", "tet"])
def test_is_convex_true(make):
    p = make()
    assert p.is_convex
    check_brep(p)


@pytest.mark.parametrize("seed", [2911, 3577])
def test_random_convex_thin_tetrahedron(seed):
    # The hull of these 4 points has its smallest height 1.2e-5 to 1.6e-5 of its
    # bounding-box diagonal: more than 10 times the linear tolerance, so it is
    # not flat by the library's own measure, and random_convex must return it.
    # (With relative = 1e-6, from_mesh refused it as "zero volume": its volume
    # test, |V| <= relative * diagonal**3, is far stricter than the linear one.)
    from bipcad import TOL

    rng = np.random.default_rng(seed)
    p = rng.normal(size=(4, 3))
    p *= (rng.uniform(0.5, 1.0, size=4) / np.linalg.norm(p, axis=1))[:, None]
    from scipy.spatial import ConvexHull

    h = ConvexHull(p)
    diag = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    heights = np.abs(h.equations[:, :3] @ p.T + h.equations[:, 3:]).max(axis=1)
    assert heights.min() > 10 * TOL.relative * diag
    poly = shapes.random_convex(4, seed=seed)
    assert poly.volume == pytest.approx(h.volume, rel=1e-9)


def two_boxes() -> Polyhedron:
    a = trimesh.creation.box()
    b = trimesh.creation.box()
    b.apply_translation([3.0, 0.0, 0.0])
    return Polyhedron.from_mesh(np.concatenate([a.vertices, b.vertices]), np.concatenate([a.faces, b.faces + 8]))


@pytest.mark.parametrize("make", [
    lambda: shapes.l_prism(),
    lambda: shapes.torus(2.0, 0.75, 8, 6),
    lambda: shapes.plate_with_hole(),
    lambda: shapes.half_torus(2.0, 0.75, 8, 6),
    two_boxes,
], ids=["L-prism", "torus", "plate", "half-torus", "two-boxes"])
def test_is_convex_false(make):
    p = make()
    assert not p.is_convex
    assert p.volume > 0


def test_two_disjoint_boxes_are_valid():
    p = two_boxes()
    assert len(p.faces) == 12 and len(p.vertices) == 16
    assert p.volume == pytest.approx(2.0, rel=1e-12)


# --------------------------------------------------------------- loading
FORMATS = ["stl", "stl_ascii", "obj", "off", "ply"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_load_formats(tmp_path, fmt):
    src = shapes.l_prism(2.0, 1.0, 1.0, center=(0.5, 1.25, 2.0))
    mesh = src.to_trimesh()
    ext = "stl" if fmt.startswith("stl") else fmt
    path = tmp_path / f"part.{ext}"
    mesh.export(path, file_type=fmt)
    assert path.stat().st_size > 0
    for p in (Polyhedron.load(path), Polyhedron.load(str(path))):
        assert len(p.faces) == 8 and len(p.vertices) == 12 and len(p.edges) == 18
        assert p.volume == pytest.approx(3.0, rel=1e-6)
        assert not p.is_convex
        got = p.vertices[np.lexsort(p.vertices.T)]
        want = src.vertices[np.lexsort(src.vertices.T)]
        assert np.allclose(got, want, atol=1e-6)


@pytest.mark.parametrize("fmt", FORMATS)
def test_load_box_formats(tmp_path, fmt):
    mesh = trimesh.creation.box(extents=(1.0, 2.0, 4.0))
    ext = "stl" if fmt.startswith("stl") else fmt
    path = tmp_path / f"box.{ext}"
    mesh.export(path, file_type=fmt)
    p = Polyhedron.load(path)
    assert (len(p.vertices), len(p.edges), len(p.faces)) == (8, 12, 6)
    assert p.is_convex
    assert p.volume == pytest.approx(8.0, rel=1e-7)


def _write_3mf(path, mesh: trimesh.Trimesh) -> None:
    verts = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in mesh.vertices.tolist())
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in mesh.faces.tolist())
    model = ('<?xml version="1.0" encoding="UTF-8"?><model unit="millimeter" '
             'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02"><resources>'
             f'<object id="1" type="model"><mesh><vertices>{verts}</vertices><triangles>{tris}</triangles>'
             '</mesh></object></resources><build><item objectid="1"/></build></model>')
    types = ('<?xml version="1.0" encoding="UTF-8"?><Types '
             'xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
             '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
             '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
             '</Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?><Relationships '
            'xmlns="http://schemas.openxmlformats.org/package/2006/relationships"><Relationship '
            'Target="/3D/3dmodel.model" Id="rel0" '
            'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("[Content_Types].xml", types)
        z.writestr("_rels/.rels", rels)
        z.writestr("3D/3dmodel.model", model)


def test_load_3mf(tmp_path):
    # a 3MF written by hand (read by bipcad.io.threemf), and one trimesh exports
    path = tmp_path / "box.3mf"
    _write_3mf(path, trimesh.creation.box(extents=(1.0, 2.0, 4.0)))
    exported = tmp_path / "exported.3mf"
    shapes.l_prism(2.0, 1.0, 1.0).to_trimesh().export(exported)
    p = Polyhedron.load(path)
    assert len(p.faces) == 6
    assert p.volume == pytest.approx(8.0, rel=1e-9)
    q = Polyhedron.load(exported)
    assert len(q.faces) == 8 and not q.is_convex
    assert q.volume == pytest.approx(3.0, rel=1e-6)


# ------------------------------------------------------------ bad inputs
def permuted_box():
    """A unit box whose vertex order is not lexicographic (so a library that
    renumbers vertices internally would name different indices)."""
    m = trimesh.creation.box()
    perm = np.array([5, 2, 7, 0, 3, 6, 1, 4])  # new index of old vertex i
    v = np.empty_like(m.vertices)
    v[perm] = m.vertices
    return v, perm[m.faces]


def test_open_mesh():
    m = trimesh.creation.box()
    with pytest.raises(InvalidPolyhedron, match=r"not closed: 3 boundary edges, first between vertices \d+ and \d+"):
        Polyhedron.from_mesh(m.vertices, m.faces[1:])


def test_open_mesh_names_the_callers_vertices():
    v, f = permuted_box()
    removed = f[0]
    boundary = {frozenset((int(a), int(b))) for a, b in zip(removed, np.roll(removed, -1))}
    with pytest.raises(InvalidPolyhedron) as err:
        Polyhedron.from_mesh(v, f[1:])
    import re

    a, b = map(int, re.search(r"between vertices (\d+) and (\d+)", str(err.value)).groups())
    assert frozenset((a, b)) in boundary, f"{err.value} (boundary edges in input numbering: {boundary})"


def tets_sharing_an_edge():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, -1]], dtype=float)
    f1 = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    f2 = np.array([[0, 1, 4], [0, 5, 1], [0, 4, 5], [1, 5, 4]])
    return v, np.concatenate([f1, f2])


def test_non_manifold_edge():
    v, f = tets_sharing_an_edge()
    # each tetrahedron alone is fine
    assert Polyhedron.from_mesh(v, f[:4]).volume == pytest.approx(1 / 6)
    with pytest.raises(InvalidPolyhedron, match=r"not manifold.*more than two faces.*\(4 faces\)"):
        Polyhedron.from_mesh(v, f)


def test_non_manifold_edge_names_the_callers_vertices():
    v, f = tets_sharing_an_edge()  # the shared edge is 0-1 in the caller's numbering
    with pytest.raises(InvalidPolyhedron, match=r"edge between vertices 0 and 1 "):
        Polyhedron.from_mesh(v, f)


def test_non_manifold_vertex():
    a = trimesh.creation.box()
    b = trimesh.creation.box()
    b.apply_translation([1.0, 1.0, 1.0])  # touches a at the corner (0.5, 0.5, 0.5)
    v = np.concatenate([a.vertices, b.vertices])
    f = np.concatenate([a.faces, b.faces + 8])
    with pytest.raises(InvalidPolyhedron, match=r"not manifold at vertex \d+: 2 separate cones"):
        Polyhedron.from_mesh(v, f)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_coordinates(bad):
    m = trimesh.creation.box()
    v = m.vertices.copy()
    v[3, 1] = bad
    with pytest.raises(InvalidPolyhedron, match=r"1 vertices have non-finite coordinates, first vertex 3"):
        Polyhedron.from_mesh(v, m.faces)


def test_zero_volume_doubled_triangle():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    with pytest.raises(InvalidPolyhedron, match="zero volume"):
        Polyhedron.from_mesh(v, [[0, 1, 2], [0, 2, 1]])


def test_zero_volume_flat_tetrahedron():
    # a "tetrahedron" on four coplanar points: closed, manifold, oriented, flat
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    f = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    with pytest.raises(InvalidPolyhedron, match="zero volume"):
        Polyhedron.from_mesh(v, f)


def test_inconsistent_orientation():
    m = trimesh.creation.box()
    f = m.faces.copy()
    f[3] = f[3][::-1]
    with pytest.raises(InvalidPolyhedron, match=r"not consistently oriented: faces \d+ and \d+ both run the edge"):
        Polyhedron.from_mesh(m.vertices, f)


def test_inconsistent_orientation_names_the_callers_face_and_edge():
    v, f = permuted_box()
    f = f.copy()
    f[3] = f[3][::-1]
    edges = {(int(a), int(b)) for a, b in zip(f[3], np.roll(f[3], -1))}
    with pytest.raises(InvalidPolyhedron) as err:
        Polyhedron.from_mesh(v, f)
    import re

    g = re.search(r"faces (\d+) and (\d+) both run the edge (\d+) -> (\d+)", str(err.value))
    assert g, str(err.value)
    f1, f2, a, b = map(int, g.groups())
    assert 3 in (f1, f2)
    assert (a, b) in edges, f"{err.value} (edges of flipped face 3 in input numbering: {edges})"


def test_inward_mesh_is_flipped_with_warning():
    m = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    with pytest.warns(UserWarning, match="inward"):
        p = Polyhedron.from_mesh(m.vertices, m.faces[:, ::-1])
    assert p.volume == pytest.approx(6.0, rel=1e-12)
    assert len(p.faces) == 6
    check_brep(p)


def test_outward_mesh_gives_no_warning():
    m = trimesh.creation.box()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Polyhedron.from_mesh(m.vertices, m.faces)


def test_other_bad_inputs():
    m = trimesh.creation.box()
    with pytest.raises(InvalidPolyhedron, match="shape"):
        Polyhedron.from_mesh(m.vertices[:, :2], m.faces)
    with pytest.raises(InvalidPolyhedron, match="refers to vertex"):
        Polyhedron.from_mesh(m.vertices, np.concatenate([m.faces, [[0, 1, 99]]]))
    with pytest.raises(InvalidPolyhedron, match="no faces"):
        Polyhedron.from_mesh(m.vertices, np.zeros((0, 3), dtype=int))
    with pytest.raises(InvalidPolyhedron, match="at least 3"):
        Polyhedron.from_mesh(m.vertices, [[0, 1, 3, 2], [0, 1]])


def test_error_is_value_error_and_names_the_mesh():
    m = trimesh.creation.box()
    with pytest.raises(ValueError, match=r"^bracket: the mesh is not closed"):
        Polyhedron.from_mesh(m.vertices, m.faces[1:], name="bracket")


def test_empty_file(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(b"")
    with pytest.raises(InvalidPolyhedron, match=r"empty\.stl: the file is empty"):
        Polyhedron.load(path)


def test_missing_file(tmp_path):
    with pytest.raises(InvalidPolyhedron, match=r"nothere\.stl: no such file"):
        Polyhedron.load(tmp_path / "nothere.stl")


def test_folder_instead_of_file(tmp_path):
    with pytest.raises(InvalidPolyhedron, match="folder"):
        Polyhedron.load(tmp_path)


def test_garbage_file(tmp_path):
    path = tmp_path / "garbage.stl"
    path.write_text("this is not a mesh\n")
    with pytest.raises(InvalidPolyhedron, match=r"garbage\.stl"):
        Polyhedron.load(path)


def test_invalid_mesh_file_names_the_file(tmp_path):
    m = trimesh.creation.box()
    open_mesh = trimesh.Trimesh(m.vertices, m.faces[1:], process=False)
    path = tmp_path / "open.obj"
    open_mesh.export(path)
    with pytest.raises(InvalidPolyhedron, match=r"open\.obj: the mesh is not closed"):
        Polyhedron.load(path)


def test_non_manifold_vertex_names_the_callers_vertex():
    va, fa = permuted_box()
    vb = va + 1.0  # shares the point (0.5, 0.5, 0.5) with the first box
    v = np.concatenate([va, vb])
    f = np.concatenate([fa, fa + 8])
    corner = np.flatnonzero(np.all(np.isclose(v, 0.5), axis=1))
    assert len(corner) == 2
    with pytest.raises(InvalidPolyhedron) as err:
        Polyhedron.from_mesh(v, f)
    import re

    g = re.search(r"not manifold at vertex (\d+)", str(err.value))
    assert g, str(err.value)
    assert int(g.group(1)) in corner.tolist(), f"{err.value} (the touching corner is vertex {corner.tolist()})"


def test_face_touching_itself_and_off_with_mixed_polygons(tmp_path):
    """A block with a heptagonal peg whose corner touches the block's side: the block's top
    face is a ring whose hole meets its outer loop at one vertex. Written as OFF with
    quads, pentagons and triangles mixed (as OpenSCAD writes), read back whole."""
    import manifold3d as m3d

    block = m3d.Manifold.cube([2.0, 2.0, 2.0])
    peg = m3d.Manifold.cylinder(3.0, 1.0, 1.0, 7).translate([1.0, 1.0, 1.0])
    solid = block + peg
    mesh = solid.to_mesh64()
    v = np.asarray(mesh.vert_properties)[:, :3]
    t = np.asarray(mesh.tri_verts)
    p = Polyhedron.from_mesh(v, t)
    assert p.volume == pytest.approx(solid.volume(), rel=1e-12)
    # every edge pairs up and the top face z = 2 is one face
    tops = [f for f in p.faces if np.allclose(f.normal, [0, 0, 1]) and np.allclose(p.vertices[f.outer][:, 2], 2)]
    assert len(tops) == 1
    polys = [list(f.outer) for f in p.faces if not f.holes]
    if any(f.holes for f in p.faces):
        polys = [list(tri) for tri in p.triangles]
    path = tmp_path / "mixed.off"
    lines = [f"OFF\n{len(p.vertices)} {len(polys)} 0"] + [" ".join(f"{c:.17g}" for c in x) for x in p.vertices]
    lines += [f"{len(q)} " + " ".join(map(str, q)) for q in polys]
    path.write_text("\n".join(lines) + "\n")
    assert {len(q) for q in polys} != {3}
    back = Polyhedron.load(path)
    assert back.volume == pytest.approx(p.volume, rel=1e-12)
    assert len(back.faces) == len(p.faces)
