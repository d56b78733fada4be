"""Large inputs load to the same faces as the algorithms they replaced (issue 15).

The loading steps that were rewritten for size (loop chaining by list ranking,
small-face absorption from one sort, one-sort replacements of ``np.unique``)
are compared here against the old implementations, kept below as oracles, on
meshes large enough to have many faces, holes and long loops; and large loads
are checked against invariants (face count, Euler characteristic, planarity,
area and volume).
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from bipcad import Polyhedron, shapes
from bipcad.minkowski.bip import BIP
from bipcad.cad.solid import _nest_shells
from bipcad.polyhedron.faces import HalfEdges, _absorb_small, coplanar_regions
from bipcad.polyhedron.loops import _chain_loops, _cycles, _vertex_face_pairs
from bipcad.core.tolerance import TOL
from bipcad.core.triangles import drop_cancelling_pairs, flat_triangles, triangle_normals
from bipcad.core.weld import identical_rows


# ------------------------------------------------------------------ oracles (the code before issue 15)
def _old_chain_loops(hu, hregion, twin, boundary, n_regions):
    """The walk of every loop, one half-edge at a time (bipcad before issue 15)."""
    def nxt(h):
        return 3 * (h // 3) + (h % 3 + 1) % 3

    hb = np.flatnonzero(boundary)
    hb = hb[np.lexsort((hu[hb], hregion[hb]))]
    where = np.full(len(hu), -1, dtype=np.int64)
    where[hb] = np.arange(len(hb))
    c = nxt(hb)
    active = np.flatnonzero(~boundary[c])
    while len(active):
        c[active] = nxt(twin[c[active]])
        active = active[~boundary[c[active]]]
    succ = where[c]
    loops_of = [[] for _ in range(n_regions)]
    seen = np.zeros(len(hb), dtype=bool)
    for start in range(len(hb)):
        if seen[start]:
            continue
        loop = []
        i = start
        while not seen[i]:
            seen[i] = True
            loop.append(hu[hb[i]])
            i = succ[i]
        loops_of[hregion[hb[start]]].append(np.array(loop, dtype=np.int64))
    return loops_of


def _old_absorb_targets(v, tri, region, rn, centre, flat, pairs, tol):
    """The small-face merges, one pass over the mesh per candidate pair (before issue 15)."""
    target = np.arange(len(rn))
    merged_into = np.zeros(len(rn), dtype=bool)
    for a, b in pairs:
        if target[a] != a or merged_into[a] or target[b] != b:
            continue
        if rn[a] @ rn[b] <= 0:
            continue
        corners = np.unique(tri[(region == a) & ~flat].ravel())
        if np.all(np.abs(v[corners] @ rn[b] - centre[b]) <= tol):
            target[a] = b
            merged_into[b] = True
    return target[region]


def _old_drop_cancelling_pairs(triangles):
    t = np.asarray(triangles)
    key = np.sort(t, axis=1)
    rot = np.argmin(t, axis=1)
    rolled = np.take_along_axis(t, (rot[:, None] + np.arange(3)) % 3, axis=1)
    parity = rolled[:, 1] < rolled[:, 2]
    _, group, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    group = group.reshape(-1)
    keep = np.ones(len(t), dtype=bool)
    for g in np.flatnonzero(counts > 1):
        members = np.flatnonzero(group == g)
        pos, neg = members[parity[members]], members[~parity[members]]
        k = min(len(pos), len(neg))
        keep[pos[:k]] = False
        keep[neg[:k]] = False
    return keep


# ------------------------------------------------------------------ meshes
def _frame(segments=48):
    """A BIP frame: thousands of faces, long loops round the box's swept faces."""
    m = BIP.build([shapes.box((2.0, 1.0, 1.0)), shapes.uv_sphere(1.0, segments, segments // 2, center=(3, 0, 0))]
                  ).mesh(0.5)
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def _perforated_plate(n=12):
    """A plate with an n x n grid of square holes, its top and bottom triangulated finely:
    two faces of n * n hole loops each, and many rim faces."""
    import manifold3d as m3d

    plate = m3d.Manifold.cube((3.0 * n, 3.0 * n, 1.0))
    holes = [m3d.Manifold.cube((1.0, 1.0, 3.0)).translate((3.0 * i + 1.0, 3.0 * j + 1.0, -1.0))
             for i in range(n) for j in range(n)]
    mesh = (plate - m3d.Manifold.batch_boolean(holes, m3d.OpType.Add)).to_mesh()
    return np.asarray(mesh.vert_properties[:, :3], dtype=float), np.asarray(mesh.tri_verts, dtype=np.int64)


def _torus_grid(n, m, major=3.0, minor=1.0):
    """A torus of an n x m grid of planar quads, each two triangles (as bench/bench_load.py)."""
    u = np.linspace(0, 2 * np.pi, n, endpoint=False)
    w = np.linspace(0, 2 * np.pi, m, endpoint=False)
    uu, ww = np.meshgrid(u, w, indexing="ij")
    pts = np.stack([(major + minor * np.cos(ww)) * np.cos(uu), (major + minor * np.cos(ww)) * np.sin(uu),
                    minor * np.sin(ww)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = i * m + j, ((i + 1) % n) * m + j
    c, d = ((i + 1) % n) * m + (j + 1) % m, i * m + (j + 1) % m
    return pts, np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])


def _regions(v, tri):
    lin = TOL.linear(v)
    flat = flat_triangles(v, tri, 0.5 * lin)
    half = HalfEdges(tri, len(v))
    region, rn = coplanar_regions(v, tri, lin, flat, half)
    return region, rn, half


MESHES = {"frame": _frame, "plate": _perforated_plate,
          "torus": lambda: (shapes.torus(2.0, 0.75, 96, 48).vertices, shapes.torus(2.0, 0.75, 96, 48).triangles)}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_chain_loops_equal_the_walk(name):
    v, tri = MESHES[name]()
    region, _, half = _regions(v, tri)
    n_regions = int(region.max()) + 1
    hregion = region[half.triangle]
    boundary = hregion != hregion[half.twin]
    flat, sizes, owner = _chain_loops(half.tail, hregion, half.twin, boundary, n_regions)
    old = _old_chain_loops(half.tail, hregion, half.twin, boundary, n_regions)
    assert sizes.sum() == len(flat) == int(boundary.sum())
    assert owner.tolist() == [r for r, loops in enumerate(old) for _ in loops]
    assert sizes.tolist() == [len(lp) for loops in old for lp in loops]
    assert np.array_equal(flat, np.concatenate([lp for loops in old for lp in loops]))
    if name == "plate":  # the holes are there: two faces of 144 hole loops each
        assert max(np.bincount(owner)) >= 145


def test_cycles_of_random_permutations():
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 1000, 20000):
        succ = rng.permutation(n)
        order, sizes = _cycles(succ)
        # the walk: each unseen element in turn, then its cycle
        seen = np.zeros(n, dtype=bool)
        walk, lengths = [], []
        for s in range(n):
            if seen[s]:
                continue
            i, k = s, 0
            while not seen[i]:
                seen[i] = True
                walk.append(i)
                i, k = succ[i], k + 1
            lengths.append(k)
        assert order.tolist() == walk and sizes.tolist() == lengths


def _shallow_dome(n=30, sag=1e-7):
    """A box whose top, an n x n grid, bulges by a few tolerances: coplanar from each
    triangle to the next but not as a whole, so the top is grown again from seeds
    and leaves small faces for the small-face absorption to merge."""
    box = trimesh.creation.box((1.0, 1.0, 0.2)).subdivide_to_size(1.0 / n)
    v = np.array(box.vertices, dtype=float)
    top = np.isclose(v[:, 2], 0.1)
    v[top, 2] += sag * (0.25 - (v[top, 0] ** 2 + v[top, 1] ** 2)).clip(0)
    return v, np.asarray(box.faces, dtype=np.int64)


@pytest.mark.parametrize("make", [_frame, _shallow_dome, _perforated_plate], ids=["frame", "dome", "plate"])
def test_absorb_small_equals_the_pairwise_merge(make, monkeypatch):
    import bipcad.polyhedron.faces as faces

    v, tri = make()
    lin = TOL.linear(v)
    flat = flat_triangles(v, tri, 0.5 * lin)
    half = HalfEdges(tri, len(v))
    normals, twice = triangle_normals(v, tri)
    seen = {}

    def spy(v_, tri_, region, normals_, twice_, flat_, half_, tol, small=16):
        out = _absorb_small(v_, tri_, region, normals_, twice_, flat_, half_, tol, small)
        seen["before"], seen["after"] = region.copy(), out
        return out

    monkeypatch.setattr(faces, "_absorb_small", spy)
    faces.coplanar_regions(v, tri, lin, flat, half)
    # the oracle on the same input region
    _, region = np.unique(seen["before"], return_inverse=True)
    region = region.reshape(-1)
    rn = faces._region_normals(v, tri, region, normals, twice, flat)
    counts = np.bincount(region[~flat], minlength=len(rn))
    r1, r2 = region[half.triangle], region[half.triangle[half.twin]]
    cross = (r1 != r2) & (counts[r1] <= 16) & (counts[r1] > 0) & (counts[r2] > counts[r1])
    if cross.any():
        pairs = np.unique(np.stack([r1[cross], r2[cross]], axis=1), axis=0)
        dev = faces._deviation(v, tri, region, rn)
        corner_region = np.repeat(region, 3)
        proj = np.einsum("ij,ij->i", rn[corner_region], v[tri.ravel()])
        lo = np.full(len(rn), np.inf)
        np.minimum.at(lo, corner_region, proj)
        pairs = pairs[np.argsort(-counts[pairs[:, 1]], kind="stable")]
        expected = _old_absorb_targets(v, tri, region, rn, lo + dev, flat, pairs, lin)
    else:
        expected = region
    assert np.array_equal(seen["after"], expected)
    if make is _shallow_dome:  # not vacuous: small faces were merged
        assert len(np.unique(seen["after"])) < len(np.unique(region))


def testidentical_rows_equal_numpy_unique():
    rng = np.random.default_rng(5)
    v = np.round(rng.normal(size=(5000, 3)), 1)
    v[::7, 0] = -0.0  # signed zeros are one value, as np.unique has them
    v[3::7, 0] = 0.0
    v = np.concatenate([v, v[::3]])
    uniq, first, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
    got = identical_rows(v)
    assert np.array_equal(got[0], uniq) and np.array_equal(got[1], first)
    assert np.array_equal(got[2], inverse.reshape(-1))


def test_drop_cancelling_pairs_equals_the_old_groups():
    rng = np.random.default_rng(2)
    tri = np.array([rng.choice(300, 3, replace=False) for _ in range(4000)])
    pillows = tri[rng.choice(len(tri), 400)][:, ::-1]  # opposite copies: cancel in pairs
    same = tri[rng.choice(len(tri), 50)]               # same-orientation copies: kept
    t = np.concatenate([tri, pillows, same])[rng.permutation(4450)]
    keep = drop_cancelling_pairs(t)
    assert np.array_equal(keep, _old_drop_cancelling_pairs(t))
    assert (~keep).sum() >= 2 * 350


def test_vertex_face_pairs_equal_numpy_unique():
    v, tri = _frame(24)
    region, _, _ = _regions(v, tri)
    expected = np.unique(np.stack([tri.ravel(), np.repeat(region, 3)], axis=1), axis=0)
    assert np.array_equal(_vertex_face_pairs(tri, region, int(region.max()) + 1), expected)


# ------------------------------------------------------------------ invariants of large loads
def _check_faces(p: Polyhedron, v, tri, euler: int):
    assert len(p.vertices) - len(p.edges) + len(p.face_loops) == euler
    lin = p.tolerance.linear(p.vertices)
    for normal, loops in zip(p.face_normals, p.face_loops):
        h = p.vertices[np.concatenate(loops)] @ normal
        assert h.max() - h.min() <= 2 * lin  # every vertex of a face within the tolerance of its plane
    mesh = trimesh.Trimesh(v, tri, process=False)
    assert p.volume == pytest.approx(mesh.volume, rel=1e-9)
    assert p.area == pytest.approx(mesh.area, rel=1e-9)


def test_large_icosphere_loads_every_triangle_as_a_face():
    s = trimesh.creation.icosphere(subdivisions=6)  # 81,920 triangles, no two coplanar
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    p = Polyhedron.from_mesh(v, f)
    assert len(p.face_loops) == len(f) == 81920
    assert p.is_convex
    _check_faces(p, v, f, 2)


def test_large_torus_soup_loads_to_its_quads():
    v, f = _torus_grid(160, 80)  # 25,600 triangles in 12,800 planar quads
    rng = np.random.default_rng(0)
    soup = v[f].reshape(-1, 3)
    soup = soup + rng.normal(scale=1e-16, size=soup.shape)  # every corner its own copy, as CAD exports write
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = Polyhedron.from_mesh(soup, np.arange(len(soup)).reshape(-1, 3))
    assert len(p.face_loops) == 12800 and all(len(loops) == 1 and len(loops[0]) == 4 for loops in p.face_loops)
    assert not p.is_convex
    _check_faces(p, v, f, 0)


def test_nest_shells_of_many_pieces():
    """Shells grouped by one sort: 27 separate boxes, one with a cavity holding a box."""
    parts = [shapes.box((0.5, 0.5, 0.5), center=(i, j, k)) for i in range(3) for j in range(3) for k in range(3)]
    vs, ts, base = [], [], 0
    for q in parts:
        vs.append(q.vertices)
        ts.append(q.triangles + base)
        base += len(q.vertices)
    outer = shapes.box((3.0, 3.0, 3.0), center=(6.0, 0.0, 0.0))
    cavity = shapes.box((2.0, 2.0, 2.0), center=(6.0, 0.0, 0.0))
    inner = shapes.box((1.0, 1.0, 1.0), center=(6.0, 0.0, 0.0))
    for q, flip in ((outer, False), (cavity, True), (inner, False)):
        vs.append(q.vertices)
        ts.append((q.triangles[:, ::-1] if flip else q.triangles) + base)
        base += len(q.vertices)
    p = Polyhedron.from_mesh(np.concatenate(vs), np.concatenate(ts))
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n_f = len(p.face_loops)
    n, shell_of = connected_components(coo_matrix((np.ones(len(p.edges)), tuple(p.edge_faces.T)), shape=(n_f, n_f)),
                                       directed=False)
    assert n == 30
    volume6 = np.zeros(n)
    for s in range(n):
        t = p.triangles[shell_of[p.triangle_faces] == s]
        a, b, c = (p.vertices[t[:, k]] for k in range(3))
        volume6[s] = np.einsum("ij,ij->i", a, np.cross(b, c)).sum()
    solids = _nest_shells(p, shell_of, volume6)
    assert len(solids) == 29  # 27 boxes, the hollow box with its cavity, the box in the cavity
    hollow = [s for s in solids if len(s) == 2]
    assert len(hollow) == 1 and volume6[hollow[0][0]] > 0 > volume6[hollow[0][1]]
