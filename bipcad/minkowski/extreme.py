"""The feature of a convex control extreme in each of many directions.

On a convex polyhedron a local maximum of ``n . x`` over the edge graph is
the maximum, so the extreme vertex is found by climbing from a nearby guess;
steps around high-degree vertices (a cone's apex) and along big faces' rims
(a cylinder's cap) are binary searches by angle instead of one step per
edge. The face or edge extreme in ``n``, where there is one, is then read off
near that vertex.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.tolerance import TOL, Tolerance
from bipcad.minkowski.gauss import DENSE_DEGREE, EDGE, FACE, VERTEX, GaussMap, cross, in_arc, unit
from bipcad.minkowski.segments import run_starts, segment_argmax, segment_argmin, segments

__all__ = ["extreme_features", "extreme_features_of", "extreme_at_faces", "face_extreme", "climbs", "brute_force"]


_FEW_VERTICES = 64   # controls this small are searched by brute force


def climbs(g: GaussMap) -> bool:
    """True when :func:`extreme_features` of ``g`` climbs from a start vertex;
    a control this small is searched by brute force, and a start is not used."""
    return len(g.vertices) > _FEW_VERTICES


def brute_force(g: GaussMap) -> bool:
    """True when ``g`` is small enough for :func:`extreme_features_of` (few
    vertices, none of high degree): every feature is tested, no search."""
    return len(g.vertices) <= _FEW_VERTICES and int(np.diff(g.ve_offset).max()) <= DENSE_DEGREE


@dataclass(frozen=True)
class _Stacked:
    """Small controls' tables, one after another, indices made global.

    Attributes
    ----------
    face_base, vertex_base, edge_base : (K + 1,) int, where each control starts
    face_normals : (sum F, 3) float
    vertices : (sum V, 3) float
    ve_offset, ve_index : (sum V + 1,) int, (2 sum E,) int, the vertex-edge CSR
    arc_start, arc_end, arc_axis : (sum E, 3) float
    convex : (sum E,) bool
    """

    face_base: np.ndarray
    vertex_base: np.ndarray
    edge_base: np.ndarray
    face_normals: np.ndarray
    vertices: np.ndarray
    ve_offset: np.ndarray
    ve_index: np.ndarray
    arc_start: np.ndarray
    arc_end: np.ndarray
    arc_axis: np.ndarray
    convex: np.ndarray

    @classmethod
    def of(cls, maps: list[GaussMap]) -> "_Stacked":
        base = (lambda sizes: np.cumsum([0] + sizes))
        fb, vb = base([len(g.face_normals) for g in maps]), base([len(g.vertices) for g in maps])
        eb, cb = base([len(g.edges) for g in maps]), base([len(g.ve_index) for g in maps])
        ve_offset = np.concatenate([g.ve_offset[:-1] + c for g, c in zip(maps, cb)] + [cb[-1:]])
        cat = (lambda name: np.concatenate([getattr(g, name) for g in maps]))
        return cls(fb, vb, eb, cat("face_normals"), cat("vertices"), ve_offset,
                   np.concatenate([g.ve_index + e for g, e in zip(maps, eb)]),
                   cat("arc_start"), cat("arc_end"), cat("arc_axis"), cat("convex"))


def extreme_features_of(maps: list[GaussMap], control: np.ndarray, normals: np.ndarray,
                        tol: Tolerance = TOL) -> tuple[np.ndarray, np.ndarray]:
    """:func:`extreme_features` of several small convex controls (:func:`brute_force`)
    at once: query ``i`` asks control ``control[i]`` about ``normals[i]``.

    The same tests (the nearest face normal within the tolerance; else the
    highest vertex and, among its convex edges whose arc holds the direction,
    the one nearest its great circle), each over all of a control's features:
    at a dozen faces a control one batch costs less than a call per control.

    Parameters
    ----------
    maps : list of GaussMap
    control : (N,) int, index into ``maps`` (controls for which :func:`brute_force` holds)
    normals : (N, 3) float, unit

    Returns
    -------
    kind, index : (N,) int, as :func:`extreme_features` (indices into each query's control)
    """
    st = _Stacked.of(maps)
    N = len(normals)
    kind = np.full(N, VERTEX, dtype=np.int64)
    pos, row = segments(st.face_base, control)
    diff = normals[row] - st.face_normals[pos]
    dist = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    near = segment_argmin(dist, row, N)
    is_face = dist[near] <= tol.chord
    kind[is_face] = FACE
    index = pos[near] - st.face_base[control]
    rest = np.flatnonzero(~is_face)
    n, c = normals[rest], control[rest]
    pos, row = segments(st.vertex_base, c)
    v = pos[segment_argmax(np.einsum("ij,ij->i", st.vertices[pos], n[row]), row, len(rest))]
    index[rest] = v - st.vertex_base[c]
    # is n on the arc of an edge at v?  (at most one, else n would be a face normal)
    eps = np.sin(tol.angle)
    pos, row = segments(st.ve_offset, v)
    e = st.ve_index[pos]
    off = np.abs(np.einsum("ij,ij->i", st.arc_axis[e], n[row]))
    keep = (off <= eps) & st.convex[e]
    e, row, off = e[keep], row[keep], off[keep]
    axis, m = st.arc_axis[e], n[row]
    p = np.einsum("ij,ij->i", cross(st.arc_start[e], m), axis)
    q = np.einsum("ij,ij->i", cross(m, st.arc_end[e]), axis)
    hit = np.flatnonzero((p >= -eps) & (q >= -eps))
    if len(hit):
        order = hit[np.lexsort((off[hit], row[hit]))]
        first = order[run_starts(row[order])]
        kind[rest[row[first]]] = EDGE
        index[rest[row[first]]] = e[first] - st.edge_base[c[row[first]]]
    return kind, index


def extreme_at_faces(g: GaussMap, h: GaussMap) -> np.ndarray:
    """(F_g,) int: the vertex of convex ``h`` extreme at each face normal of ``g``."""
    return _extreme_vertex(h, g.face_normals)


def extreme_features(g: GaussMap, normals: np.ndarray, tol: Tolerance = TOL,
                     start: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The feature of a convex polyhedron extreme in each direction.

    Parameters
    ----------
    g : GaussMap of a convex polyhedron
    normals : (N, 3) float, unit
    start : (N,) int, optional
        A vertex near the extreme one for each normal, where the search for it
        starts (see :func:`_extreme_vertex`).

    Returns
    -------
    kind : (N,) int
        :data:`FACE`, :data:`EDGE` or :data:`VERTEX`.
    index : (N,) int
        Index of that face, edge or vertex.
    """
    normals = np.asarray(normals, dtype=float)
    kind = np.full(len(normals), VERTEX, dtype=np.int64)
    index = np.zeros(len(normals), dtype=np.int64)
    if len(normals) == 0:
        return kind, index
    # only a face within the tolerance matters: a bounded query prunes the rest of the tree
    dist, face = g.face_tree.query(normals, distance_upper_bound=tol.chord * (1 + 1e-9) + 1e-300)
    is_face = dist <= tol.chord
    kind[is_face] = FACE
    index[is_face] = face[is_face]
    rest = np.flatnonzero(~is_face)
    if len(rest) == 0:
        return kind, index
    n = normals[rest]
    v = _extreme_vertex(g, n, None if start is None else np.asarray(start)[rest])
    index[rest] = v
    # is n on the arc of an edge at v?  (at most one, else n would be a face normal)
    eps = np.sin(tol.angle)
    row, e, off = _arcs_through(g, v, n, eps)
    p, q = in_arc(g, e, n[row])
    hit = np.flatnonzero((p >= -eps) & (q >= -eps))
    if len(hit):
        order = hit[np.lexsort((off[hit], row[hit]))]
        first = order[run_starts(row[order])]
        kind[rest[row[first]]] = EDGE
        index[rest[row[first]]] = e[first]
    return kind, index


def _extreme_vertex(g: GaussMap, normals: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """Index of a vertex maximising ``n . x`` for each normal (convex ``g``):
    climb the edge graph from ``start`` (on a convex polyhedron a local
    maximum is the maximum), by default from a vertex whose mean normal is
    near: an approximate nearest neighbour (within twice the nearest
    distance), as an exact query costs about 10 us where the mean normals
    lie on a circle (a cone's rim). Steps along big faces' rims and around
    high-degree vertices are jumps (:func:`_rim_jump`, :func:`_facing_arc`),
    so a climb from a rough guess is a few steps.

    Parameters
    ----------
    normals : (N, 3) float
    start : (N,) int, optional
        A vertex near the answer for each normal (the answer for a nearby
        direction): the climb from it is a few steps.
    """
    if len(g.vertices) <= _FEW_VERTICES:  # a few dot products each beat any search
        return np.argmax(normals @ g.vertices.T, axis=1).astype(np.int64)
    if start is None:
        _, start = g.vertex_tree.query(normals, eps=1.0)
    v = np.array(start, dtype=np.int64)
    nb_points = g.vertices[g.nb_index]
    margin = 1e-13 * (np.abs(g.vertices).max() + 1.0)
    active = np.arange(len(normals))
    while len(active):
        n = normals[active]
        entry, height = _best_neighbour(g, v[active], n, nb_points)
        here = np.einsum("ij,ij->i", g.vertices[v[active]], n)
        jump = _rim_jump(g, v[active], n)
        across = np.einsum("ij,ij->i", g.vertices[jump], n)
        # climb only on a real gain: dots computed two ways may differ in the last bit
        better = np.maximum(height, across) > here + margin
        v[active] = np.where(~better, v[active], np.where(across > height, jump, g.nb_index[entry]))
        active = active[better]
    return v


def _split_by_degree(g: GaussMap, v: np.ndarray):
    """Queries at ordinary vertices (flat CSR gather) and, per high-degree
    vertex (a cone's apex), the queries sitting there."""
    deg = g.ve_offset[v + 1] - g.ve_offset[v]
    low = np.flatnonzero(deg <= DENSE_DEGREE)
    high = np.flatnonzero(deg > DENSE_DEGREE)
    groups = []
    if len(high):
        verts, group = np.unique(v[high], return_inverse=True)
        order = np.argsort(group, kind="stable")
        split = np.cumsum(np.bincount(group, minlength=len(verts)))[:-1]
        groups = list(zip(verts, np.split(high[order], split)))
    return low, groups


def _fan(g: GaussMap, vert: int):
    """The normal cone of a high-degree vertex, ready for angular search.

    On a convex polyhedron the directions in which ``vert`` is extreme form a
    convex spherical polygon bounded by the arcs of its edges. Seen from its
    centre ``c`` the arcs tile the circle of angles, so the arc facing a
    direction ``n`` is found by binary search, and ``n`` is inside the cone
    exactly when it is on ``c``'s side of that arc's great circle; otherwise
    the neighbour across that arc's edge is higher. O(log degree) per query.

    Returns
    -------
    frame : (e1, e2) vectors about the centre
    starts : (d,) float, sorted start angle of each arc
    rows : (d,) int, CSR entry of each arc's edge
    poles : (d, 3) float, unit normal of each arc's great circle, toward the centre
    """
    cache = g._fans
    if vert in cache:
        return cache[vert]
    rows = np.arange(g.ve_offset[vert], g.ve_offset[vert + 1])
    e = g.ve_index[rows]
    a, b = g.arc_start[e].copy(), g.arc_end[e].copy()
    c = unit((a + b).sum(axis=0))
    helper = np.array([1.0, 0.0, 0.0]) if abs(c[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = unit(cross(c, helper))
    e2 = cross(c, e1)
    ta, tb = np.arctan2(a @ e2, a @ e1), np.arctan2(b @ e2, b @ e1)
    swap = np.mod(tb - ta, 2 * np.pi) > np.pi  # orient every arc counter-clockwise about c
    a[swap], b[swap], ta[swap] = b[swap], a[swap], tb[swap]
    pole = unit(cross(a, b))
    order = np.argsort(ta)
    cache[vert] = out = ((e1, e2), ta[order], rows[order], pole[order])
    return out


def _facing_arc(g: GaussMap, vert: int, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(CSR entry of the arc of ``vert`` facing each direction, signed side: > 0 inside the cone)."""
    (e1, e2), starts, rows, poles = _fan(g, vert)
    theta = np.arctan2(n @ e2, n @ e1)
    k = (np.searchsorted(starts, theta, side="right") - 1) % len(starts)
    return rows[k], np.einsum("ij,ij->i", poles[k], n)


def _best_neighbour(g: GaussMap, v: np.ndarray, n: np.ndarray, nb_points: np.ndarray):
    """For each query i: the CSR entry of a neighbour of ``v[i]`` higher along
    ``n[i]`` when there is one (the highest, at ordinary vertices), and its height."""
    entry = np.empty(len(v), dtype=np.int64)
    low, groups = _split_by_degree(g, v)
    pos, row = segments(g.ve_offset, v[low])
    dots = np.einsum("ij,ij->i", nb_points[pos], n[low[row]])
    best = segment_argmax(dots, row, len(low))
    entry[low] = pos[best]
    for vert, qs in groups:
        entry[qs], _ = _facing_arc(g, vert, n[qs])
    height = np.einsum("ij,ij->i", nb_points[entry], n)
    return entry, height


def _arcs_through(g: GaussMap, v: np.ndarray, n: np.ndarray, eps: float):
    """(query, edge, |axis . n|) for the convex edges at ``v[i]`` whose arc's great
    circle passes within ``eps`` of ``n[i]``."""
    axis = g.arc_axis[g.ve_index]
    low, groups = _split_by_degree(g, v)
    pos, row = segments(g.ve_offset, v[low])
    off = np.abs(np.einsum("ij,ij->i", axis[pos], n[low[row]]))
    keep = off <= eps
    query, entry, offs = [low[row[keep]]], [pos[keep]], [off[keep]]
    for vert, qs in groups:
        ent, _ = _facing_arc(g, vert, n[qs])
        o = np.abs(np.einsum("ij,ij->i", axis[ent], n[qs]))
        k = o <= eps
        query.append(qs[k])
        entry.append(ent[k])
        offs.append(o[k])
    e = g.ve_index[np.concatenate(entry)]
    query, offs = np.concatenate(query), np.concatenate(offs)
    ok = g.convex[e]
    return query[ok], e[ok], offs[ok]


def _rims(g: GaussMap) -> tuple:
    """The loops of the faces of more than ``DENSE_DEGREE`` vertices, ready for
    angular search (a climb along such a rim, a cylinder's cap, would take one
    step per vertex).

    For a convex loop, counter-clockwise about its normal, the vertex
    extreme in a direction ``d`` of the plane is the tail of the first edge
    whose direction turns past ``d`` by a right angle; the edge directions'
    angles increase along the loop, so that edge is found by binary search.

    Returns
    -------
    face_of : (V,) int
        For each vertex, the rank of a big face it is on, or -1.
    frame : (B, 2, 3) float
        Two unit vectors in each big face's plane.
    first : (B,) float
        Angle of each big face's first (smallest-angle) edge.
    key : (L,) float
        ``8 * rank + angle - first`` of every edge, sorted.
    tail : (L,) int
        The edge's first vertex.
    offset : (B + 1,) int
        Face ``r`` owns ``key[offset[r]:offset[r + 1]]``.
    rank : (F,) int
        The rank of each face among the big ones, or -1.
    """
    if g._rims is not None:
        return g._rims
    size = np.diff(g.loop_offset)
    big = np.flatnonzero(size > DENSE_DEGREE)
    face_of = np.full(len(g.vertices), -1, dtype=np.int64)
    frames, firsts, keys, tails = [], [], [], []
    for r, f in enumerate(big):
        loop = g.loop_flat[g.loop_offset[f]:g.loop_offset[f + 1]]
        face_of[loop] = r
        e1, e2 = _plane_frame(g.face_normals[f])
        d = g.vertices[np.roll(loop, -1)] - g.vertices[loop]
        ang = np.arctan2(d @ e2, d @ e1)
        k = int(np.argmin(ang))
        ang, loop = np.roll(ang, -k), np.roll(loop, -k)
        rel = np.maximum.accumulate(np.mod(ang - ang[0], 2 * np.pi))  # rounding must not unsort them
        frames.append((e1, e2))
        firsts.append(ang[0])
        keys.append(8.0 * r + rel)
        tails.append(loop)
    cat = (lambda x, empty: np.concatenate(x) if x else empty)
    offset = np.concatenate([[0], np.cumsum([len(t) for t in tails])]).astype(np.int64)
    rank = np.full(len(size), -1, dtype=np.int64)
    rank[big] = np.arange(len(big))
    g._rims = (face_of, np.array(frames).reshape(-1, 2, 3), np.array(firsts),
               cat(keys, np.zeros(0)), cat(tails, np.zeros(0, dtype=np.int64)), offset, rank)
    return g._rims


def _plane_frame(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors with ``e1 x e2 = normal``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = unit(cross(normal, helper))
    return e1, cross(normal, e1)


def _rim_jump(g: GaussMap, v: np.ndarray, n: np.ndarray) -> np.ndarray:
    """For each query, the vertex of the big face at ``v[i]`` extreme along
    ``n[i]`` (``v[i]`` itself where it is on no big face)."""
    out = v.copy()
    r = _rims(g)[0][v]
    on = np.flatnonzero(r >= 0)
    if len(on):
        out[on] = _rim_extreme(g, r[on], n[on])
    return out


def _rim_extreme(g: GaussMap, r: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(m,) int: the vertex of big face of rank ``r[i]`` extreme along ``n[i]`` (angular search)."""
    _, frame, first, key, tail, offset, _ = _rims(g)
    e1, e2 = frame[r, 0], frame[r, 1]
    theta = np.arctan2(np.einsum("ij,ij->i", n, e2), np.einsum("ij,ij->i", n, e1))
    target = np.mod(theta + 0.5 * np.pi - first[r], 2 * np.pi)
    k = np.searchsorted(key, 8.0 * r + target)
    k = np.where(k >= offset[r + 1], offset[r], k)  # past the last edge: the first one
    return tail[k]


def face_extreme(g: GaussMap, face: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(m,) int: the vertex of face ``face[i]`` extreme along ``d[i]`` (the first of a tie)."""
    out = np.empty(len(face), dtype=np.int64)
    rank = _rims(g)[6][face]
    big = np.flatnonzero(rank >= 0)
    out[big] = _rim_extreme(g, rank[big], d[big])
    small = np.flatnonzero(rank < 0)
    if len(small):
        pos, row = segments(g.loop_offset, face[small])
        vert = g.loop_flat[pos]
        out[small] = vert[segment_argmax(np.einsum("ij,ij->i", g.vertices[vert], d[small[row]]), row, len(small))]
    return out
