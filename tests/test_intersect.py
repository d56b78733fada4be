"""bipcad.polyhedron.intersect: crossing triangles, shells, their nesting, and the union of bodies."""
import time

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from bipcad import shapes
from bipcad.polyhedron.intersect import crossing_triangles, shell_problems, shells, union_shells, winding_numbers

TOL = 1e-9


def _box(lo, hi, inward=False):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = trimesh.creation.box(bounds=np.array([lo, hi]))
    v = np.asarray(m.vertices)
    f = np.asarray(m.faces)
    assert m.volume > 0
    return v, (f[:, ::-1] if inward else f)


def _cube(corner, size=1.0, inward=False):
    corner = np.asarray(corner, float) * np.ones(3)
    return _box(corner, corner + size, inward)


def _cat(*meshes):
    vs, fs, off = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.vstack(vs), np.vstack(fs)


def _volume(v, f):
    return np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0


def _rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _grid_box(n):
    """A cube whose faces are n x n grids of quads (2 n^2 triangles each), outward."""
    m = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]])
    for _ in range(n):
        m = m.subdivide()
    return np.asarray(m.vertices), np.asarray(m.faces)


# ---------------------------------------------------------------- crossings


def test_overlapping_cubes_cross():
    v, f = _cat(_cube(0), _cube(0.5))
    pairs = crossing_triangles(v, f, TOL)
    assert len(pairs) > 0
    assert np.all(pairs[:, 0] < pairs[:, 1])
    # every pair is one triangle of each cube (neither cube crosses itself)
    assert np.all(pairs[:, 0] < 12) and np.all(pairs[:, 1] >= 12)
    assert np.array_equal(pairs, np.unique(pairs, axis=0))
    one = crossing_triangles(v, f, TOL, max_pairs=1)
    assert one.shape == (1, 2) and any((one[0] == p).all() for p in pairs)


def _on_an_edge(point, v, f):
    """Whether ``point`` lies on an edge (not at a corner) of one of the triangles."""
    for t in f:
        for i, j in ((0, 1), (1, 2), (2, 0)):
            a, b = v[t[i]], v[t[j]]
            s = np.dot(point - a, b - a) / np.dot(b - a, b - a)
            if 0 < s < 1 and np.allclose(a + s * (b - a), point):
                return True
    return False


def test_crossing_through_diagonals_is_found():
    # cubes offset by half their size: B's edges meet A's faces x = 1, y = 1, z = 1 at their
    # centres, and A's edges meet B's faces at theirs; trimesh's boxes split every face by a
    # diagonal through its centre, so no edge passes through a triangle's interior
    v, f = _cat(_cube(0), _cube(0.5))
    for c in ([1, 0.5, 0.5], [0.5, 1, 0.5], [0.5, 0.5, 1]):
        assert _on_an_edge(np.array(c, float), v, f[:12])
    for c in ([0.5, 1, 1], [1, 0.5, 1], [1, 1, 0.5]):
        assert _on_an_edge(np.array(c, float), v, f[12:])
    assert len(crossing_triangles(v, f, TOL)) > 0


def test_disjoint_cubes_do_not_cross():
    v, f = _cat(_cube(0), _cube(2), _cube((0, 0, 1.5)))
    assert crossing_triangles(v, f, TOL).shape == (0, 2)


@pytest.mark.parametrize("offset", [(1, 0, 0), (1, 0.3, 0.2), (1, 0.5, 0.5)])
def test_cubes_touching_along_a_face_do_not_cross(offset):
    v, f = _cat(_cube(0), _cube(offset))
    assert len(crossing_triangles(v, f, TOL)) == 0


def test_tolerance_decides_a_touch():
    # the second cube sinks 1e-12 into the first: a touch within 1e-9, a crossing at 0
    v, f = _cat(_cube(0), _cube((1 - 1e-12, 0.3, 0.2)))
    assert len(crossing_triangles(v, f, 1e-9)) == 0
    assert len(crossing_triangles(v, f, 0.0)) > 0
    # and a cube that sinks 1e-6 crosses at 1e-9
    v, f = _cat(_cube(0), _cube((1 - 1e-6, 0.3, 0.2)))
    assert len(crossing_triangles(v, f, 1e-9)) > 0


def test_vertex_on_another_face_is_a_touch():
    # a tetrahedron standing with its apex exactly on the cube's top face
    cube = _cube(0)
    tet_v = np.array([[0.5, 0.4, 1.0], [0.2, 0.2, 2.0], [0.8, 0.2, 2.0], [0.5, 0.8, 2.0]])
    tet_f = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    assert _volume(tet_v, tet_f) > 0
    v, f = _cat(cube, (tet_v, tet_f))
    assert len(crossing_triangles(v, f, TOL)) == 0
    # pushed 0.01 into the cube, the apex crosses
    v2 = v.copy()
    v2[8, 2] -= 0.01
    assert len(crossing_triangles(v2, f, TOL)) > 0


def test_self_intersecting_single_shell():
    v, f = _grid_box(1)
    centre = np.flatnonzero(np.all(np.isclose(v, [0.5, 0.5, 1.0]), axis=1))
    assert len(centre) == 1 and len(np.unique(shells(f, len(v)))) == 1
    assert len(crossing_triangles(v, f, TOL)) == 0
    v = v.copy()
    v[centre[0]] = [0.5, 0.5, -0.5]  # pushed down through the bottom face
    pairs = crossing_triangles(v, f, TOL)
    assert len(pairs) > 0
    fan = np.any(f == centre[0], axis=1)
    bottom = np.all(np.isclose(v[f][:, :, 2], 0.0), axis=1)
    for a, b in pairs:  # each crossing is a fan triangle through a bottom triangle
        assert (fan[a] and bottom[b]) or (fan[b] and bottom[a])


@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_torus_and_sphere_do_not_cross(offset):
    for poly in (shapes.torus(segments=24, sections=16), shapes.uv_sphere(segments=32, rings=16)):
        v = poly.vertices + offset
        assert len(crossing_triangles(v, poly.triangles, TOL)) == 0


@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_far_from_origin_crossings_are_found(offset):
    v, f = _cat(_cube(0), _cube(0.5))
    assert len(crossing_triangles(v + offset, f, 1e-7)) == len(crossing_triangles(v, f, 1e-7)) > 0
    t = shapes.torus()
    two_v, two_f = _cat((t.vertices, t.triangles), (t.vertices + [0.3, 0.0, 0.0], t.triangles))
    assert len(crossing_triangles(two_v + offset, two_f, 1e-7)) > 0


def test_degenerate_and_tiny_inputs():
    assert crossing_triangles(np.zeros((0, 3)), np.zeros((0, 3), dtype=int), TOL).shape == (0, 2)
    v, f = _cube(0)
    assert crossing_triangles(v, f[:1], TOL).shape == (0, 2)
    # a zero-area triangle lying across a face crosses nothing
    v2 = np.vstack([v, [[0.5, 0.5, -1], [0.5, 0.5, 0.5], [0.5, 0.5, 2]]])
    f2 = np.vstack([f, [[8, 9, 10]]])
    assert len(crossing_triangles(v2, f2, TOL)) == 0


# hypothesis: random boxes

_gap = st.floats(0.05, 1.0)


@st.composite
def _disjoint_boxes(draw):
    """Boxes in separate cells of a grid; a box may fill its cell, touching its neighbours."""
    n = draw(st.integers(2, 6))
    cells = draw(st.lists(st.tuples(*[st.integers(0, 2)] * 3), min_size=n, max_size=n, unique=True))
    boxes = []
    for c in cells:
        lo, hi = [], []
        for k in range(3):
            a = draw(st.sampled_from([0.0, 0.0, draw(st.floats(0.0, 0.45))]))
            b = draw(st.sampled_from([1.0, 1.0, draw(st.floats(0.55, 1.0))]))
            lo.append(c[k] + a)
            hi.append(c[k] + b)
        boxes.append((lo, hi))
    return boxes, draw(st.integers(0, 10 ** 6))


@settings(max_examples=60)
@given(_disjoint_boxes())
def test_random_disjoint_boxes_never_cross(case):
    boxes, seed = case
    v, f = _cat(*[_box(lo, hi) for lo, hi in boxes])
    assert len(crossing_triangles(v, f, TOL)) == 0
    rotated = v @ _rotation(seed).T * 3.7 + [1e3, -2e3, 5e2]
    assert len(crossing_triangles(rotated, f, TOL * 1e4)) == 0


_relation = st.sampled_from(["low", "high", "within", "spans"])


@st.composite
def _overlapping_pair(draw):
    """Two boxes whose boundaries cross: on every axis B overlaps A's low end, its high end,
    lies within it or spans it (strictly, with gaps), not 'within' on every axis (B inside A)
    nor 'spans' on every axis (A inside B)."""
    rel = draw(st.lists(_relation, min_size=3, max_size=3).filter(
        lambda r: r != ["within"] * 3 and r != ["spans"] * 3))
    a_lo, a_hi, b_lo, b_hi = [], [], [], []
    for r in rel:
        x = np.cumsum([draw(st.floats(-2, 2))] + [draw(_gap) for _ in range(3)])
        order = {"low": (0, 2, 1, 3), "high": (1, 3, 0, 2), "within": (0, 3, 1, 2), "spans": (1, 2, 0, 3)}[r]
        a_lo.append(x[order[0]]), a_hi.append(x[order[1]]), b_lo.append(x[order[2]]), b_hi.append(x[order[3]])
    return (a_lo, a_hi), (b_lo, b_hi), draw(st.integers(0, 10 ** 6))


@settings(max_examples=60)
@given(_overlapping_pair())
def test_random_overlapping_boxes_always_cross(case):
    (a_lo, a_hi), (b_lo, b_hi), seed = case
    v, f = _cat(_box(a_lo, a_hi), _box(b_lo, b_hi))
    pairs = crossing_triangles(v, f, TOL)
    assert len(pairs) > 0
    assert np.all(pairs[:, 0] < 12) and np.all(pairs[:, 1] >= 12)
    rotated = v @ _rotation(seed).T + [1e3, -2e3, 5e2]
    assert len(crossing_triangles(rotated, f, TOL * 1e4)) > 0


def test_timing_printout():
    """Not an assertion on time: prints the cost at 10k and 100k triangles."""
    for minor in (20, 200):
        m = trimesh.creation.torus(major_radius=2.0, minor_radius=0.5, major_sections=250, minor_sections=minor)
        v, f = np.asarray(m.vertices), np.asarray(m.faces)
        t0, c0 = time.perf_counter(), time.process_time()
        none = crossing_triangles(v, f, TOL)
        t1, c1 = time.perf_counter(), time.process_time()
        two_v, two_f = _cat((v, f), (v + [0.4, 0.0, 0.0], f))
        t2, c2 = time.perf_counter(), time.process_time()
        first = crossing_triangles(two_v, two_f, TOL, max_pairs=1)
        t3, c3 = time.perf_counter(), time.process_time()
        print(f"\ncrossing_triangles: {len(f)} triangles, none found: {t1 - t0:.3f} s ({c1 - c0:.3f} s CPU); "
              f"{len(two_f)} triangles, first crossing: {t3 - t2:.3f} s ({c3 - c2:.3f} s CPU)")
        assert len(none) == 0 and len(first) == 1


# ---------------------------------------------------------------- shells


def test_shells_label_edge_connected_components():
    v, f = _cat(_cube(0), _cube(2), _cube(4))
    lab = shells(f, len(v))
    assert np.array_equal(lab, np.repeat([0, 1, 2], 12))
    # numbered by first appearance, whatever the triangle order
    perm = np.random.default_rng(1).permutation(len(f))
    lab = shells(f[perm], len(v))
    first = [lab[np.flatnonzero((perm // 12) == k)[0]] for k in range(3)]
    assert sorted(first) == [0, 1, 2]
    assert np.array_equal(lab, np.array(first)[perm // 12])
    assert lab[0] == 0


def test_shells_meeting_at_one_vertex_are_separate():
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    tf = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    v = np.vstack([tet, -tet[1:]])  # the second tetrahedron shares vertex 0
    f = np.vstack([tf, np.where(tf == 0, 0, tf + 3)[:, ::-1]])
    assert np.array_equal(shells(f, len(v)), [0, 0, 0, 0, 1, 1, 1, 1])


def test_winding_numbers():
    v, f = _cube(0)
    pts = np.array([[0.5, 0.5, 0.5], [2, 2, 2], [0.5, 0.5, 1.0], [0.1, 0.9, 0.2], [-1e-3, 0.5, 0.5]])
    w = winding_numbers(v, f, pts)
    assert np.allclose(w, [1, 0, 0.5, 1, 0], atol=1e-9)
    assert np.allclose(winding_numbers(v, f[:, ::-1], pts), -w)
    t = shapes.torus()
    w = winding_numbers(t.vertices, t.triangles, [[2.0, 0, 0], [0, 0, 0], [0, 2.0, 0.3], [9, 9, 9]])
    assert np.allclose(w, [1, 0, 1, 0], atol=1e-9)


def _problems(*meshes):
    v, f = _cat(*meshes)
    return shell_problems(v, f, shells(f, len(v)), TOL)


def test_cube_with_a_cavity_is_fine():
    assert _problems(_cube(-1, 3), _cube(0, 1, inward=True)) == []
    assert _problems(_cube(0, 1, inward=True), _cube(-1, 3)) == []  # the cavity listed first


def test_island_in_a_cavity_is_fine():
    # a cube with a cavity, and a solid cube floating in the cavity
    assert _problems(_cube(-2, 5), _cube(-1, 3, inward=True), _cube(0, 1)) == []


def test_disjoint_and_touching_bodies_are_fine():
    assert _problems(_cube(0), _cube(2)) == []
    assert _problems(_cube(0), _cube((1, 0.3, 0.2))) == []


def test_cube_in_cube_both_outward():
    v, f = _cat(_cube(-1, 3), _cube(0))
    assert np.isclose(_volume(v, f), 28.0)  # what loading it unchecked would give (the solid is 27)
    probs = shell_problems(v, f, shells(f, len(v)), TOL)
    assert len(probs) == 1
    p = probs[0]
    assert (p.shell, p.kind, p.containers) == (1, "nested", (0,))
    assert 12 <= p.triangle < 24
    assert "shell 1" in p.message and "inside shell 0" in p.message and "same orientation" in p.message


def test_cube_in_cube_three_deep():
    probs = _problems(_cube(-2, 5), _cube(-1, 3), _cube(0))
    assert [(p.shell, p.kind, p.containers) for p in probs] == [(1, "nested", (0,)), (2, "nested", (0, 1))]


def test_cavity_outside_the_solid():
    probs = _problems(_cube(0), _cube(3, 1, inward=True))
    assert [(p.shell, p.kind, p.containers) for p in probs] == [(1, "cavity outside", ())]
    assert "inside no solid" in probs[0].message


def test_cavity_inside_a_cavity():
    probs = _problems(_cube(-2, 5), _cube(-1, 3, inward=True), _cube(0, 1, inward=True))
    # in the first cavity it is in empty space: a cavity outside the solid
    assert [(p.shell, p.kind, p.containers) for p in probs] == [(2, "cavity outside", ())]


# ---------------------------------------------------------------- union


def test_union_of_overlapping_cubes():
    v, f = _cat(_cube(0), _cube(0.5))
    uv, uf = union_shells(v, f, shells(f, len(v)))
    assert np.isclose(_volume(uv, uf), 2.0 - 0.5 ** 3)  # 1.875
    assert len(crossing_triangles(uv, uf, TOL)) == 0
    assert len(np.unique(shells(uf, len(uv)))) == 1


def test_union_keeps_a_body_cavity():
    # a 3-cube with a unit cavity, and a 1.5 x 3 x 3 slab overlapping its side
    v, f = _cat(_cube(0, 3), _cube(1, 1, inward=True), _box([2.5, 0, 0], [4, 3, 3]))
    uv, uf = union_shells(v, f, shells(f, len(v)))
    assert np.isclose(_volume(uv, uf), 27 - 1 + 1.0 * 9)
    assert len(np.unique(shells(uf, len(uv)))) == 2  # outer boundary and the cavity


def test_union_of_nested_cubes_far_away():
    v, f = _cat(_cube(-1, 3), _cube(0))
    uv, uf = union_shells(v + 1e6, f, shells(f, len(v)))
    assert np.isclose(_volume(uv - 1e6, uf), 27.0)
