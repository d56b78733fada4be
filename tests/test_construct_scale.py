"""The convex construction at CAD scale (issue 15), against brute force.

The controls are the benchmark's (``bench/bench_core.py``): a box, a UV
sphere, a cone and a cylinder, coaxial (hubs that coincide, parallel faces)
or each turned a different way (general position), at up to 6,000 input
triangles. The references are the iterated convex hull of all weighted vertex
sums (``_oracles.minkowski_hull``) and the support identity
``h_S(t)(d) = sum w_i h_{P_i}(d)``; the construction's parts (the walk that
finds arc crossings, the guided extreme-feature look-up, the batched planar
sums) are checked against the simpler routines they replace.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from bipcad import BIP, bernstein, shapes
from bipcad.minkowski.crossings import arc_crossings, walk_crossings
from bipcad.minkowski.extreme import extreme_features
from bipcad.minkowski.gauss import EDGE, FACE, VERTEX, GaussMap
from bipcad.minkowski.planar import planar_sum, planar_sums
from bipcad.core.tolerance import TOL
from _oracles import (bbox_diagonal, expected_support, max_facet_violation, minkowski_hull, random_directions,
                      signed_volume, support_of_points)

T = 0.4
REL = 1e-9


def controls(target: int, turned: bool):
    """The benchmark's four controls of about ``target`` triangles each (the box: 12)."""
    s = int(round(np.sqrt(target / 2.0)))
    s += s % 2
    out = [shapes.box((2.0, 1.0, 1.0), center=(-3, 0, 0)), shapes.uv_sphere(1.0, s, s // 2),
           shapes.cone(1.0, 2.0, int(round(target / 2.0)), center=(3, 0, 2)),
           shapes.cylinder(1.0, 2.0, int(round(target / 4.0)), center=(6, 0, 2))]
    if turned:
        out = [p.transformed(trimesh.transformations.rotation_matrix(a, [1.0, 2.0, 3.0 - i]))
               for i, (p, a) in enumerate(zip(out, [0.2, 0.5, 0.9, 1.3]))]
    return out


def check_support(bip, ctrl, t=T):
    pts = bip.evaluate(t)
    dirs = random_directions(500, seed=3)
    expect = expected_support([c.vertices for c in ctrl], bip.weights(t), dirs)
    assert np.max(np.abs(support_of_points(pts, dirs) - expect)) <= REL * bbox_diagonal(pts)


def check_faces_on_support_planes(bip, ctrl, t=T):
    """Every vertex of every face lies on the supporting plane of the face's normal."""
    s = bip.structure
    pts = bip.evaluate(t)
    h = expected_support([c.vertices for c in ctrl], bip.weights(t), s.normals)
    face = np.repeat(np.arange(s.n_faces), np.diff(s.offsets))
    height = np.einsum("ij,ij->i", pts[s.loops], s.normals[face])
    assert np.max(np.abs(height - h[face])) <= REL * bbox_diagonal(pts)


def check_closed_polyhedron(bip):
    """Closed, each edge in two faces, Euler characteristic 2, no two faces with one normal."""
    s = bip.structure
    assert s.closed
    n_edges = len(s.loops) // 2  # closed: every directed edge has its reverse
    assert bip.n_vertices - n_edges + bip.n_faces == 2
    assert not cKDTree(s.normals).query_pairs(1e-9)
    m = bip.mesh(T)
    assert m.is_watertight and m.is_winding_consistent


@pytest.mark.parametrize("target, turned", [(300, True), (200, False)])
def test_sum_is_the_iterated_hull(target, turned):
    """Vertex for vertex the iterated hull of the weighted vertex sums (900 input
    triangles in general position, 7,000 BIP faces; coaxial at 600)."""
    ctrl = controls(target, turned)
    bip = BIP.build(ctrl)
    assert bip.exact
    check_closed_polyhedron(bip)
    w = bip.weights(T)
    hull = minkowski_hull([c.vertices for c in ctrl], w)
    pts = bip.evaluate(T)
    scale = bbox_diagonal(pts)
    assert bip.n_vertices == len(hull.vertices)
    dist, _ = cKDTree(pts).query(hull.points[hull.vertices])
    assert dist.max() <= REL * scale  # every vertex of S(t) is a BIP vertex
    assert max_facet_violation(hull, pts) <= REL * scale  # and every BIP vertex is in S(t)
    m = bip.mesh(T)
    assert signed_volume(m.vertices, m.faces) == pytest.approx(hull.volume, rel=REL)
    check_support(bip, ctrl)


@pytest.mark.parametrize("target, turned", [(2000, False), (700, True)])
def test_large_sum_support_and_faces(target, turned):
    """6,000 coaxial input triangles (22,000 BIP faces), 2,100 in general position
    (25,000 BIP faces): closed, every face on its supporting plane, the support
    identity in 500 directions at several t."""
    ctrl = controls(target, turned)
    bip = BIP.build(ctrl)
    check_closed_polyhedron(bip)
    for t in (0.1, T, 0.9):
        check_support(bip, ctrl, t)
        check_faces_on_support_planes(bip, ctrl, t)


@pytest.mark.parametrize("turned", [False, True])
def test_walk_finds_the_spatial_search_crossings(turned):
    """Walking arcs through cells gives the same crossings as the spatial search,
    for every pair of controls (hubs, parallel edges, a cone's apex of 250 edges)."""
    maps = [GaussMap.of(c) for c in controls(500, turned)]
    for a, b in itertools.combinations(range(len(maps)), 2):
        n1, ea1, eb1 = arc_crossings(maps[a], maps[b], TOL)
        n2, ea2, eb2 = walk_crossings(maps[a], maps[b], TOL)
        assert len(ea2) == len(set(zip(ea2.tolist(), eb2.tolist())))  # each pair once
        assert set(zip(ea1.tolist(), eb1.tolist())) == set(zip(ea2.tolist(), eb2.tolist()))
        order1, order2 = np.lexsort((eb1, ea1)), np.lexsort((eb2, ea2))
        assert np.allclose(n1[order1], n2[order2], atol=1e-15)


def directions_to_test(g: GaussMap, rng) -> np.ndarray:
    """Random directions, the face normals, and points inside arcs (ties of two vertices)."""
    e = rng.choice(len(g.edges), size=min(300, len(g.edges)), replace=False)
    f = rng.uniform(0.1, 0.9, size=len(e))[:, None]
    on_arc = g.arc_start[e] * (1 - f) + g.arc_end[e] * f
    d = np.concatenate([rng.normal(size=(500, 3)), g.face_normals, on_arc])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.parametrize("make", [lambda: shapes.cone(1.0, 2.0, 2000), lambda: shapes.cylinder(1.0, 2.0, 1000),
                                  lambda: shapes.uv_sphere(1.0, 40, 20)])
def test_extreme_features_from_any_start(make):
    """From any start vertex (the construction passes a guess) the look-up finds the
    feature the brute force finds: the face within tolerance, else the highest
    vertex, and the edge whose arc holds the direction."""
    g = GaussMap.of(make())
    rng = np.random.default_rng(5)
    d = directions_to_test(g, rng)
    heights = d @ g.vertices.T
    top = heights.max(axis=1)
    kind0, index0 = extreme_features(g, d, TOL)
    for start in (rng.integers(0, len(g.vertices), len(d)), np.zeros(len(d), dtype=np.int64)):
        kind, index = extreme_features(g, d, TOL, start)
        assert np.array_equal(kind, kind0)
        v = kind == VERTEX
        assert np.all(heights[np.flatnonzero(v), index[v]] >= top[v] - 1e-12)
        e = kind == EDGE
        assert np.array_equal(index[e], index0[e])
        f = kind == FACE
        assert np.array_equal(index[f], index0[f])
        ends = g.edges[index[e]]
        rows = np.flatnonzero(e)
        assert np.all(heights[rows, ends[:, 0]] >= top[e] - 1e-12)
        assert np.all(heights[rows, ends[:, 1]] >= top[e] - 1e-12)


def random_features(rng, normal, kind):
    """A convex polygon, an edge or a vertex in a plane perpendicular to ``normal``."""
    from bipcad.minkowski.planar import _frame

    e1, e2 = _frame(normal)
    c = rng.normal(size=3)
    if kind == 1:
        return c[None]
    if kind == 2:
        a = rng.uniform(0, 2 * np.pi)
        return np.array([c, c + np.cos(a) * e1 + np.sin(a) * e2])
    # a regular-ish polygon: angles from a coarse set, so that edges of
    # different controls are often exactly parallel (a box on a box)
    m = rng.integers(3, 7)
    a = np.sort(rng.choice(np.arange(12) * np.pi / 6, size=m, replace=False))
    r = rng.uniform(0.5, 2.0)
    return c + r * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)


def test_planar_sums_is_planar_sum_in_a_batch():
    """Face by face the same corners, in the same cyclic order, as planar_sum
    (parallel edges merged, sums that are a segment or a point left out)."""
    rng = np.random.default_rng(2)
    R, K = 400, 3
    normals = rng.normal(size=(R, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    pts = [[] for _ in range(K)]
    loops = [[] for _ in range(K)]
    for i in range(R):
        for k in range(K):
            p = random_features(rng, normals[i], rng.choice([1, 1, 2, 3]))
            base = sum(len(x) for x in pts[k])
            pts[k].append(p)
            loops[k].append(np.arange(base, base + len(p)))
    pts = [np.concatenate(p) for p in pts]
    features = [(np.concatenate(lp), np.concatenate([[0], np.cumsum([len(x) for x in lp])])) for lp in loops]
    tuples, sizes = planar_sums(normals, features, pts, TOL)
    offset = np.concatenate([[0], np.cumsum(sizes)])
    n_none = 0
    for i in range(R):
        ref = planar_sum(normals[i], [loops[k][i] for k in range(K)], pts, TOL)
        got = tuples[offset[i]:offset[i + 1]]
        if ref is None:
            n_none += 1
            assert sizes[i] == 0
            continue
        assert len(got) == len(ref)
        assert any(np.array_equal(np.roll(got, j, axis=0), ref) for j in range(len(ref)))
    assert 0 < n_none < R  # both kinds were exercised


def test_is_closed_agrees_with_open_edges():
    """The one-sort closedness test says closed exactly when no edge is open,
    on a closed BIP and on copies with a corner moved or a face left out."""
    from bipcad.minkowski.construct import Structure, is_closed, open_edges

    s = BIP.build(controls(200, False)).structure
    assert is_closed(s) and len(open_edges(s)) == 0
    rng = np.random.default_rng(4)
    verdicts = set()
    for _ in range(100):
        loops = s.loops.copy()
        loops[rng.integers(len(loops))] = rng.integers(len(s.tuples))
        t = Structure(s.tuples, loops, s.offsets, s.normals, closed=False)
        verdicts.add(is_closed(t))
        assert is_closed(t) == (len(open_edges(t)) == 0)
    assert False in verdicts
    t = Structure(s.tuples, s.loops[:s.offsets[-2]], s.offsets[:-1], s.normals[:-1], closed=False)
    assert not is_closed(t) and len(open_edges(t)) > 0
