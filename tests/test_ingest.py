"""The ingestion pipeline: weld -> clean -> validate -> faces, each step and the whole.

The rule under test: what loads is the shape in the file, within the stated
tolerance measured against the file's own surface; nothing moves, nothing is
dropped to make a check pass, and the refusals name what is wrong.
"""
from __future__ import annotations

import re
import warnings

import manifold3d as m3d
import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, cKDTree

from bipcad import shapes
from bipcad.core.errors import InvalidPolyhedron
from bipcad.polyhedron.base import Polyhedron
from bipcad.core.tolerance import TOL, Tolerance
from bipcad.core.triangles import drop_cancelling_pairs, flat_triangles
from bipcad.core.weld import weld_vertices


def _soup(mesh):
    """A triangle soup: every triangle with its own copies of its corners (as STL stores it)."""
    v = np.asarray(mesh.vertices)[np.asarray(mesh.faces)].reshape(-1, 3)
    return v, np.arange(len(v)).reshape(-1, 3)


def _manifold_arrays(solid):
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties, dtype=float)[:, :3], np.asarray(mesh.tri_verts, dtype=np.int64)


def _surface_distance(points, poly):
    """Largest distance from points to the polyhedron's surface."""
    tm = poly.to_trimesh()
    _, dist, _ = trimesh.proximity.closest_point(tm, points)
    return float(dist.max())


# ------------------------------------------------------------------ weld
def test_weld_merges_copies_closer_than_the_radius_and_keeps_caller_points():
    rng = np.random.default_rng(1)
    base = rng.uniform(-1, 1, (50, 3))
    copies = np.concatenate([base, base + rng.normal(scale=1e-16, size=base.shape), base])
    welded, first, inverse = weld_vertices(copies, 1e-12)
    assert len(welded) == 50
    assert np.array_equal(welded, copies[first])  # nothing invented: each kept point is an input point
    assert np.abs(welded[inverse] - copies).max() <= 1e-15


def test_weld_with_radius_zero_merges_only_identical_points():
    p = np.array([[0, 0, 0], [0, 0, 1e-300], [0, 0, 0], [1, 0, 0]], dtype=float)
    welded, _, inverse = weld_vertices(p, 0.0)
    assert len(welded) == 3 and inverse[0] == inverse[2] != inverse[1]


def test_box_soup_with_copies_1e16_apart_is_closed():
    v, f = _soup(trimesh.creation.box())
    rng = np.random.default_rng(0)
    v = v + rng.normal(scale=3e-16, size=v.shape)
    v[np.abs(v) < 1e-3] = 4e-33  # copies of a coordinate 0 written as 0 and as 4e-33
    p = Polyhedron.from_mesh(v, f, name="soup")
    assert len(p.face_loops) == 6 and len(p.vertices) == 8 and p.is_convex
    assert p.volume == pytest.approx(1.0, rel=1e-12)


# --------------------------------------------------------- precision is the file's
def _ridge_obj(tmp_path, dent: bool):
    """A 1x1x1 block at x = 1000 with a 0.05 ridge (or dent) written as round decimals."""
    block = m3d.Manifold.cube((1, 1, 1)).translate((1000, 0, 0))
    bar = m3d.Manifold.cube((0.5, 1, 0.05)).translate((1000.25, 0, 0.95 if dent else 1.0))
    v, t = _manifold_arrays(block - bar if dent else block + bar)
    v = np.round(v, 6)
    path = tmp_path / ("dent.obj" if dent else "ridge.obj")
    with open(path, "w") as fh:
        fh.writelines(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v)
        fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in t)
    return path


@pytest.mark.parametrize("dent", [False, True])
def test_round_decimals_far_from_the_origin_are_exact_data(tmp_path, dent):
    p = Polyhedron.load(_ridge_obj(tmp_path, dent))
    expected = 1.0 - 0.025 if dent else 1.0 + 0.025
    assert p.volume == pytest.approx(expected, rel=1e-9)
    assert not p.is_convex
    assert p.tolerance.absolute == 0.0  # text is exact as written: no floor from counting digits
    assert len(p.face_loops) == 10  # two top faces, three of the ridge or groove, bottom, four sides


def test_float32_data_gets_a_floor_of_its_precision():
    s = trimesh.creation.icosphere(subdivisions=3)
    v32 = (np.asarray(s.vertices) * 40 + 2000).astype(np.float32).astype(float)
    exact = Polyhedron.from_mesh(v32, s.faces)
    stored = Polyhedron.from_mesh(v32, s.faces, precision="float32")
    assert stored.tolerance.absolute > 0 and exact.tolerance.absolute == 0
    assert stored.volume == pytest.approx(exact.volume, rel=1e-12)


def test_transformed_scales_the_absolute_floor():
    p = Polyhedron.from_mesh(*_soup(trimesh.creation.box()), tolerance=Tolerance(absolute=1e-3))
    m = np.diag([1 / 304.8] * 3 + [1.0])
    q = p.transformed(m)
    assert q.tolerance.absolute == pytest.approx(1e-3 / 304.8)
    assert p.transformed(np.eye(4)).tolerance.absolute == pytest.approx(1e-3)


def test_unknown_precision_is_refused_with_a_suggestion():
    with pytest.raises(ValueError, match="did you mean 'float32'"):
        Polyhedron.from_mesh(*_soup(trimesh.creation.box()), precision="single")


# ---------------------------------------------------- faces: one plane per face
def test_capsule_poles_stay():
    cap = trimesh.creation.capsule(height=2.0, radius=1.0, count=[100, 50])
    p = Polyhedron.from_mesh(cap.vertices, cap.faces, name="capsule")
    assert p.vertices[:, 2].max() == cap.vertices[:, 2].max()
    assert p.vertices[:, 2].min() == cap.vertices[:, 2].min()
    assert p.volume == pytest.approx(cap.volume, rel=1e-12)
    # every vertex of the file lies on the loaded surface (within the tolerance)
    tol = p.tolerance.linear(p.vertices)
    assert _surface_distance(np.asarray(cap.vertices), p) <= 2 * tol


def test_a_fan_that_drifts_is_split_but_a_flat_fan_is_one_face():
    n = 100
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)
    # an apex 80 tolerances above the rim's plane: each fan triangle is coplanar with the next
    tol = TOL.linear(np.concatenate([rim, [[0, 0, -1]]]))
    for height, faces_expected in [(80 * tol, None), (0.0, 1)]:
        v = np.concatenate([rim, [[0, 0, height], [0, 0, -1]]])
        top = [[i, (i + 1) % n, n] for i in range(n)]
        bottom = [[(i + 1) % n, i, n + 1] for i in range(n)]
        if height == 0.0:
            p = Polyhedron.from_mesh(v, top + bottom)
            top_faces = [f for f, nrm in enumerate(p.face_normals) if nrm[2] > 0.999]
            assert len(top_faces) == faces_expected
            continue
        p = Polyhedron.from_mesh(v, top + bottom)
        assert p.vertices[:, 2].max() == height  # the apex is kept
        # faces are re-triangulated from their loops: the volume moves by at most tol x area
        assert abs(p.volume - trimesh.Trimesh(v, top + bottom).volume) <= tol * p.area
        # every face is planar within the tolerance, measured against its own plane
        for loops, normal in zip(p.face_loops, p.face_normals):
            h = p.vertices[np.concatenate(loops)] @ normal
            assert 0.5 * (h.max() - h.min()) <= tol


def test_tiny_tilted_triangle_inside_a_face_joins_it():
    """The "band" case: a one-triangle region that the neighbour test cannot join (its own
    normal is poorly defined) once made the surrounding face's loop shrink to two vertices."""
    import mapbox_earcut

    box = trimesh.creation.box()
    v = np.asarray(box.vertices, dtype=float)
    f = [list(t) for t in np.asarray(box.faces) if not np.allclose(v[t, 2], 0.5)]
    tol = TOL.linear(v)
    # the top face: the square with the tiny triangle as a hole, then the tiny triangle itself
    square = sorted([i for i in range(8) if v[i, 2] > 0], key=lambda i: np.arctan2(v[i, 1], v[i, 0]))
    tiny = np.array([[0.0, 0.0, 0.5], [0.0, 1e-7, 0.5], [1e-7, 0.0, 0.5 + 0.3 * tol]])  # clockwise: a hole
    base = len(v)
    v = np.concatenate([v, tiny])
    ring = np.array(square + [base, base + 1, base + 2])
    tri = mapbox_earcut.triangulate_float64(v[ring][:, :2], np.array([4, 7], dtype=np.uint32))
    top = ring[np.asarray(tri, dtype=np.int64).reshape(-1, 3)]
    a, b, c = (v[top[:, k]] for k in range(3))
    up = np.cross(b - a, c - a)[:, 2] < 0
    top[up] = top[up][:, ::-1]
    faces = f + top.tolist() + [[base, base + 2, base + 1]]
    mesh = trimesh.Trimesh(v, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    p = Polyhedron.from_mesh(v, faces)
    assert len(p.face_loops) == 6
    assert p.volume == pytest.approx(mesh.volume, rel=1e-9)


def test_cap_triangle_closing_a_t_junction_joins_a_face_with_a_warning():
    # a unit cube whose front face has a vertex m at the middle of its top edge; the top face
    # does not, and a zero-area cap (a, m, b) closes the gap, as exporters do
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1],
                  [0.5, 0, 1]], dtype=float)
    m = 8
    faces = [[0, 3, 2], [0, 2, 1],  # bottom
             [4, 5, 6], [4, 6, 7],  # top (edge 4-5 runs through m)
             [0, 1, 5], [0, 5, m], [0, m, 4],  # front, with m
             [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7],
             [4, m, 5]]  # the cap: zero area
    with pytest.warns(UserWarning, match="1 triangles have no area"):
        p = Polyhedron.from_mesh(v, faces)
    assert len(p.face_loops) == 6 and p.is_convex
    assert p.volume == pytest.approx(1.0, rel=1e-12)


def test_flat_triangles_are_those_within_tolerance_of_their_longest_edge():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-10, 0], [0.5, 1e-3, 0]], dtype=float)
    t = np.array([[0, 1, 2], [0, 1, 3]])
    assert flat_triangles(v, t, 1e-9).tolist() == [True, False]


def test_cancelling_pairs_go_same_orientation_copies_stay():
    t = np.array([[0, 1, 2], [0, 2, 1], [3, 4, 5], [3, 4, 5], [6, 7, 8], [7, 8, 6], [8, 7, 6]])
    keep = drop_cancelling_pairs(t)
    assert keep.tolist() == [False, False, True, True, False, True, False] or \
        keep.tolist() == [False, False, True, True, True, False, False]


def test_needle_loads():
    nd = trimesh.creation.box(extents=(1e-6, 1e-6, 1.0))
    p = Polyhedron.from_mesh(nd.vertices, nd.faces, name="needle")
    assert p.volume == pytest.approx(1e-12, rel=1e-9) and len(p.face_loops) == 6


def test_flat_solid_is_refused():
    sheet = trimesh.creation.box(extents=(1.0, 1.0, 1e-13))
    with pytest.raises(InvalidPolyhedron, match="zero volume"):
        Polyhedron.from_mesh(sheet.vertices, sheet.faces)


# ------------------------------------------------- hypothesis: same solid after loading
def _refine(v, t, rng):
    """Re-triangulate a mesh without changing its surface: split random triangles at an interior
    point, then split random edges at their midpoints (both triangles of the edge)."""
    v = [tuple(p) for p in v]
    tris = [list(x) for x in t]
    out = []
    for a, b, c in tris:
        if rng.random() < 0.4:
            w = rng.dirichlet([1, 1, 1])
            p = w[0] * np.array(v[a]) + w[1] * np.array(v[b]) + w[2] * np.array(v[c])
            v.append(tuple(p))
            k = len(v) - 1
            out += [[a, b, k], [b, c, k], [c, a, k]]
        else:
            out.append([a, b, c])
    tris = out
    # edge splits
    edges = {}
    for i, tr in enumerate(tris):
        for s in range(3):
            edges.setdefault(frozenset((tr[s], tr[(s + 1) % 3])), []).append(i)
    chosen = [e for e in edges if rng.random() < 0.2]
    done = set()
    for e in chosen:
        ts = edges[e]
        if any(i in done for i in ts):
            continue
        a, b = tuple(e)
        mid = 0.5 * (np.array(v[a]) + np.array(v[b]))
        v.append(tuple(mid))
        k = len(v) - 1
        for i in ts:
            tr = tris[i]
            s = [j for j in range(3) if {tr[j], tr[(j + 1) % 3]} == {a, b}][0]
            p, q, r = tr[s], tr[(s + 1) % 3], tr[(s + 2) % 3]
            tris[i] = [p, k, r]
            tris.append([k, q, r])
            done.add(i)
    return np.array(v, dtype=float), np.array(tris, dtype=np.int64)


def _random_solid(kind, seed):
    rng = np.random.default_rng(seed)
    if kind == "convex":
        pts = rng.normal(size=(12, 3))
        hull = ConvexHull(pts)
        tri = hull.simplices.copy()
        a, b, c = (pts[tri[:, k]] for k in range(3))
        inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
        tri[inward] = tri[inward][:, ::-1]
        return pts, tri
    # non-convex: a union of three random boxes
    solid = None
    for _ in range(3):
        box = m3d.Manifold.cube(tuple(rng.uniform(0.5, 1.5, 3))).translate(tuple(rng.uniform(-0.6, 0.2, 3)))
        solid = box if solid is None else solid + box
    return _manifold_arrays(solid)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["convex", "nonconvex"]), seed=st.integers(0, 10**6),
       far=st.sampled_from([0.0, 1e6]))
def test_retriangulated_jittered_translated_solid_loads_as_itself(kind, seed, far):
    v, t = _random_solid(kind, seed)
    reference = Polyhedron.from_mesh(v, t)
    rng = np.random.default_rng(seed + 1)
    rv, rt = _refine(v, t, rng)
    tol = TOL.linear(rv)
    jitter = rng.normal(scale=0.02 * tol, size=rv.shape)
    shift = np.array([far, -far, 0.5 * far])
    loaded = Polyhedron.from_mesh(rv + jitter + shift, rt)
    assert len(loaded.face_loops) == len(reference.face_loops)
    assert loaded.volume == pytest.approx(reference.volume, rel=1e-8)
    assert loaded.is_convex == reference.is_convex
    # the same corners: every corner of the reference is a vertex of the loaded solid
    tree = cKDTree(loaded.vertices - shift)
    d, _ = tree.query(reference.vertices)
    assert d.max() <= 4 * tol, d.max()
    assert len(loaded.vertices) == len(reference.vertices)
    # support functions agree in every direction
    dirs = rng.normal(size=(64, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    assert np.abs(loaded.support(dirs) - dirs @ shift - reference.support(dirs)).max() <= 4 * tol


# ------------------------------------------------------- CAD input closes (named cases)
def test_filleted_build123d_box_loads_closed():
    import build123d as bd
    part = bd.fillet(bd.Box(2, 1, 1).edges().filter_by(bd.Axis.Z), 0.2)
    p = Polyhedron.from_shape(part)
    assert p.is_convex
    # volume within the tessellation error of OCCT's own
    assert abs(p.volume - part.volume) <= 2e-3 * np.linalg.norm([2, 1, 1]) * part.area


def test_internal_results_are_cleaned_without_blaming_the_user():
    # a union's result with a zero-area sliver and vertex copies: from_internal cleans it quietly
    v, f = _soup(trimesh.creation.box())
    v = v + np.random.default_rng(3).normal(scale=1e-17, size=v.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = Polyhedron.from_internal(v, f, name="S(t)")
    assert len(p.face_loops) == 6


def test_shapes_and_their_faces_are_unchanged():
    """The generated test shapes keep the structure the rest of the suite relies on."""
    assert len(shapes.box((2, 1, 1)).face_loops) == 6
    assert len(shapes.torus().face_loops) == 192
    assert len(shapes.l_prism().face_loops) == 8
    assert shapes.plate_with_hole().face_has_holes.sum() == 2


# ------------------------------------------------- bodies that cross, overlap or nest
def _cubes(*placements):
    parts = []
    for size, offset in placements:
        b = trimesh.creation.box(extents=(size,) * 3)
        b.apply_translation(offset)
        parts.append(b)
    m = trimesh.util.concatenate(parts)
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_overlapping_bodies_are_refused_naming_two_faces_or_unioned_when_asked():
    v, f = _cubes((1.0, (0, 0, 0)), (1.0, (0.5, 0.5, 0.5)))
    with pytest.raises(InvalidPolyhedron, match=r"two\.stl: the mesh holds 2 bodies that overlap: face \d+ "
                                                r"crosses face \d+.*union_bodies=True"):
        Polyhedron.from_mesh(v, f, name="two.stl")
    p = Polyhedron.from_mesh(v, f, name="two.stl", union_bodies=True)
    assert p.volume == pytest.approx(2 - 0.125, rel=1e-12) and len(p.face_loops) == 12


def test_a_body_inside_a_body_is_refused_a_cavity_is_a_solid():
    v, f = _cubes((3.0, (0, 0, 0)), (1.0, (0, 0, 0)))
    with pytest.raises(InvalidPolyhedron, match="inside another body with the same orientation"):
        Polyhedron.from_mesh(v, f, name="nested.stl")
    assert Polyhedron.from_mesh(v, f, union_bodies=True).volume == pytest.approx(27.0, rel=1e-12)
    inner = np.arange(len(f)) >= 12
    f = f.copy()
    f[inner] = f[inner][:, ::-1]  # the small cube facing inward: a cavity
    p = Polyhedron.from_mesh(v, f, name="cavity.stl")
    assert p.volume == pytest.approx(26.0, rel=1e-12) and not p.is_convex


def test_disjoint_bodies_load_as_one_solid_of_several_shells():
    v, f = _cubes((1.0, (0, 0, 0)), (1.0, (3, 0, 0)))
    assert Polyhedron.from_mesh(v, f).volume == pytest.approx(2.0, rel=1e-12)


def test_a_surface_that_crosses_itself_is_refused():
    # an L-prism whose far end is bent back through the prism's own wall
    box = trimesh.creation.box(extents=(4.0, 1.0, 1.0))
    v = np.asarray(box.vertices, dtype=float).copy()
    right = v[:, 0] > 0
    v[right & (v[:, 2] > 0), 2] = -2.0  # the top corners of the right end pushed through the bottom
    with pytest.raises(InvalidPolyhedron, match=r"bent\.stl: the surface crosses itself: faces \d+ and \d+"), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its signed volume is negative too: "flipped" comes first
        Polyhedron.from_mesh(v, box.faces, name="bent.stl")


def test_cli_union_bodies(tmp_path, capsys):
    from bipcad.cli import main

    v, f = _cubes((1.0, (0, 0, 0)), (1.0, (0.5, 0.5, 0.5)))
    path = tmp_path / "two.stl"
    trimesh.Trimesh(v, f, process=False).export(path)
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err
    assert "overlap" in err and "--union-bodies" in err and "Traceback" not in err
    assert main(["info", str(path), "--union-bodies"]) == 0
    assert "volume    : 1.875" in capsys.readouterr().out


def test_precision_said_by_the_user_overrides_the_format(tmp_path):
    """An OBJ written with 8 decimals is a slightly dented sphere as written; a user who says the
    numbers are accurate to 1e-8 gets the convex sphere they meant."""
    s = shapes.uv_sphere(1.0, 24, 12)
    path = tmp_path / "s.obj"
    s.to_trimesh().export(path, digits=8)
    as_written = Polyhedron.load(path)
    said = Polyhedron.load(path, precision=1e-8)
    assert not as_written.is_convex and said.is_convex
    assert len(said.face_loops) == len(s.face_loops)
    assert said.volume == pytest.approx(as_written.volume, rel=1e-12)


def test_a_part_that_32_bit_floats_collapse_says_why(tmp_path):
    path = tmp_path / "far.stl"
    shapes.box((1, 1, 1), center=(1e7, 0, 0)).to_trimesh().export(path)  # binary STL: float32
    with pytest.raises(InvalidPolyhedron, match=r"far\.stl: .*32-bit floats, which at coordinates up to 1e\+07 "
                                                r"are 1 apart"):
        Polyhedron.load(path)


def test_a_loaded_control_is_named_by_its_file_and_errors_give_the_path(tmp_path):
    folder = tmp_path / "parts"
    folder.mkdir()
    good, bad = folder / "block.stl", folder / "open.stl"
    shapes.box((1, 2, 3)).to_trimesh().export(good)
    box = trimesh.creation.box()
    trimesh.Trimesh(box.vertices, box.faces[:-1], process=False).export(bad)
    assert Polyhedron.load(good).name == "block.stl"  # no folder of the user's machine in outputs
    with pytest.raises(InvalidPolyhedron, match=rf"^{re.escape(str(bad))}: the mesh is not closed"):
        Polyhedron.load(bad)
