"""Crossings of the arcs of two controls' Gaussian maps.

A face of a Minkowski combination that is not a face normal of a control
sits where an arc of one control crosses an arc of another
(docs/design.md, section 1). Two ways find them, with the same result: a
spatial search over short pieces of the arcs (any controls), and for two
convex controls a walk of one map's arcs through the other's vertex cells,
whose cost follows the number of crossings.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from bipcad.core.tolerance import TOL, Tolerance
from bipcad.minkowski.extreme import extreme_at_faces, extreme_features, face_extreme
from bipcad.minkowski.gauss import DENSE_DEGREE, EDGE, FACE, GaussMap, cross, in_arc
from bipcad.minkowski.segments import segment_argmin, segments, unique_ints

__all__ = ["arc_crossings", "walk_crossings", "pair_crossings"]


_FEW_PAIRS = 4096    # arc pairs this few are all tested


_WALK_BUDGET = 2e8  # arcs x degree beyond which a walk could test too many edges (two cones' apexes)


def arc_crossings(ga: GaussMap, gb: GaussMap, tol: Tolerance = TOL):
    """Crossings of the convex arcs of two Gaussian maps, strictly inside both.

    Crossings at an arc's end are a face normal of that control and are found
    as such; overlapping arcs (parallel edges) do not cross.

    Returns
    -------
    normals : (m, 3) float
    edge_a, edge_b : (m,) int
    """
    tree_a, edge_a, ra = ga.arc_samples()
    tree_b, edge_b, rb = gb.arc_samples()
    empty = (np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    if len(edge_a) == 0 or len(edge_b) == 0:
        return empty
    reach = 2.0 * np.sin(min(ra + rb, np.pi) / 2.0) * (1 + 1e-9) + 1e-12
    # Arcs leaving one point (the rims of a cone and a cylinder on a common axis) meet
    # only there, and that point is a face normal, found as such. A pair of controls
    # that share a face normal of many edges (a "hub") would otherwise give
    # deg_a x deg_b candidate pairs: search the spokes of each big shared hub only
    # against the other control's arcs that are not its spokes.
    dist, match = gb.face_tree.query(ga.face_normals)
    match = np.where(dist <= tol.chord, match, -2)  # face of b at each face normal of a
    hub_a = np.full(len(edge_a), -1)
    hub_b = np.full(len(edge_b), -1)
    deg_a = np.bincount(ga.arc_faces.ravel(), minlength=len(ga.face_normals))
    deg_b = np.bincount(gb.arc_faces.ravel(), minlength=len(gb.face_normals))
    big = np.flatnonzero((match >= 0) & (deg_a > DENSE_DEGREE))
    big = big[deg_b[match[big]] > DENSE_DEGREE]
    for h in big:  # an arc is a spoke of at most one big hub unless it joins two (then either)
        hub_a[np.any(ga.arc_faces[edge_a] == h, axis=1)] = h
        hub_b[np.any(gb.arc_faces[edge_b] == match[h], axis=1)] = h
    found = []
    plain_a = np.flatnonzero(hub_a < 0)
    if len(plain_a):
        sub = cKDTree(tree_a.data[plain_a])
        p = sub.sparse_distance_matrix(tree_b, reach, output_type="ndarray")
        found.append((edge_a[plain_a[p["i"]]], edge_b[p["j"]]))
    for h in big:
        ia, ib = np.flatnonzero(hub_a == h), np.flatnonzero(hub_b != h)
        if len(ia) and len(ib):
            p = cKDTree(tree_a.data[ia]).sparse_distance_matrix(cKDTree(tree_b.data[ib]), reach,
                                                                output_type="ndarray")
            found.append((edge_a[ia[p["i"]]], edge_b[ib[p["j"]]]))
    if not found:
        return empty
    ea = np.concatenate([f[0] for f in found])
    eb = np.concatenate([f[1] for f in found])
    if len(ea) == 0:
        return empty
    # the same for hubs too small to be searched apart: drop spokes of a shared hub
    ma1, ma2 = match[ga.arc_faces[ea, 0]], match[ga.arc_faces[ea, 1]]
    fb1, fb2 = gb.arc_faces[eb, 0], gb.arc_faces[eb, 1]
    shared = (ma1 == fb1) | (ma1 == fb2) | (ma2 == fb1) | (ma2 == fb2)
    ea, eb = ea[~shared], eb[~shared]
    return _strict_crossings(ga, gb, ea, eb, tol)


def walk_crossings(ga: GaussMap, gb: GaussMap, tol: Tolerance = TOL, at_faces=None):
    """:func:`arc_crossings` of two *convex* polyhedra, by walking the arcs of
    one map through the vertex cells of the other.

    On a convex polyhedron the directions in which a vertex ``v`` is extreme
    form a cell bounded by the arcs of its edges: along a great-circle arc the
    extreme vertex of the other control changes exactly where the arc crosses
    one of that control's arcs. So each arc is followed cell by cell from its
    start, and each cell change is a crossing: the work is the number of
    crossings times the degree of the cells visited, not the number of arc
    pairs that lie near each other. The arcs walked are those of the map whose
    cells have more edges (a cone's apex is a cell of one edge per side);
    where both maps have such cells (two fine cones) the spatial search of
    :func:`arc_crossings` is used.

    Parameters
    ----------
    at_faces : callable, optional
        ``at_faces(g, h)``: (F_g,) int, the vertex of ``h`` extreme at each
        face normal of ``g`` (a caller that needs these tables too can share
        them); by default :func:`extreme_at_faces`.

    Returns
    -------
    normals : (m, 3) float
    edge_a, edge_b : (m,) int
        As :func:`arc_crossings` (the same crossings, the same tolerance).
    """
    arcs_a, arcs_b = np.flatnonzero(ga.convex), np.flatnonzero(gb.convex)
    if len(arcs_a) * len(arcs_b) <= _FEW_PAIRS:  # a walk's steps cost more than testing them all
        return _strict_crossings(ga, gb, np.repeat(arcs_a, len(arcs_b)), np.tile(arcs_b, len(arcs_a)), tol)
    # a step tests every edge of the cell it is in: walk through the map whose
    # cells are smaller, bounding the work by arcs x largest degree
    cost_ab, cost_ba = len(arcs_a) * _max_degree(gb), len(arcs_b) * _max_degree(ga)
    if min(cost_ab, cost_ba) > _WALK_BUDGET:
        return arc_crossings(ga, gb, tol)
    if cost_ab > cost_ba:
        n, eb, ea = walk_crossings(gb, ga, tol, at_faces)
        return n, ea, eb
    ea, eb, stuck = _walk(ga, gb, arcs_a, (at_faces or extreme_at_faces)(ga, gb), tol)
    if len(stuck):  # cannot happen in exact arithmetic; rounding at a tie: search those arcs
        n2, ea2, eb2 = arc_crossings(_only_arcs(ga, stuck), gb, tol)
        ea, eb = np.concatenate([ea, ea2]), np.concatenate([eb, eb2])
    return _strict_crossings(ga, gb, ea, eb, tol)


def pair_crossings(maps: list[GaussMap], pairs, convex: list[bool], tol: Tolerance = TOL, at_faces=None) -> list:
    """The arc crossings of each pair of controls: :func:`walk_crossings` of two
    convex controls, :func:`arc_crossings` otherwise.

    Pairs of convex controls with so few arcs that :func:`walk_crossings`
    would test every arc pair are tested together, in one batch of arrays
    (at a dozen faces a control, a call's fixed cost is most of its time).

    Parameters
    ----------
    pairs : sequence of (a, b), indices into ``maps``
    convex : list of bool, which controls are convex
    at_faces : callable, optional, as :func:`walk_crossings` takes it

    Returns
    -------
    crossings : list of (normals (m, 3) float, edge_a (m,) int, edge_b (m,) int), one per pair
    """
    arcs = [np.flatnonzero(g.convex) for g in maps]
    out = [None] * len(pairs)
    few = [i for i, (a, b) in enumerate(pairs)
           if convex[a] and convex[b] and len(arcs[a]) * len(arcs[b]) <= _FEW_PAIRS]
    if few:
        for i, found in zip(few, _every_arc_pair(maps, arcs, [pairs[i] for i in few], tol)):
            out[i] = found
    for i, (a, b) in enumerate(pairs):
        if out[i] is None:
            out[i] = (walk_crossings(maps[a], maps[b], tol, at_faces) if convex[a] and convex[b]
                      else arc_crossings(maps[a], maps[b], tol))
    return out


def _every_arc_pair(maps: list[GaussMap], arcs: list[np.ndarray], pairs, tol: Tolerance) -> list:
    """:func:`_strict_crossings` of every arc pair of each pair of controls (the
    same test, the same order), for all the pairs at once."""
    base = np.cumsum([0] + [len(x) for x in arcs])
    edge = np.concatenate(arcs)
    start = np.concatenate([g.arc_start[x] for g, x in zip(maps, arcs)])
    end = np.concatenate([g.arc_end[x] for g, x in zip(maps, arcs)])
    axis = np.concatenate([g.arc_axis[x] for g, x in zip(maps, arcs)])
    a, b = np.array(pairs, dtype=np.int64).T
    na, nb = base[a + 1] - base[a], base[b + 1] - base[b]
    pair = np.repeat(np.arange(len(pairs)), na * nb)
    k = np.arange(len(pair)) - np.repeat(np.cumsum(na * nb) - na * nb, na * nb)  # a-major, as walk_crossings
    ia, ib = base[a][pair] + k // nb[pair], base[b][pair] + k % nb[pair]
    # arcs that cannot cross: one lies wholly on one side of the other's great circle
    # (by far more than rounding: a crossing is on both circles, an arc is shorter than pi)
    apart = _one_side(start @ axis.T, end @ axis.T)
    keep = ~apart[ia, ib] & ~apart[ib, ia]
    ia, ib, pair = ia[keep], ib[keep], pair[keep]
    c = cross(axis[ia], axis[ib])
    norm = np.sqrt(np.einsum("ij,ij->i", c, c))
    eps = np.sin(tol.angle)
    ok = norm > eps
    ia, ib, pair, n = ia[ok], ib[ok], pair[ok], c[ok] / norm[ok, None]
    sa = _side(start[ia], end[ia], axis[ia], n, eps)
    sb = _side(start[ib], end[ib], axis[ib], n, eps)
    hit = (sa != 0) & (sa == sb)
    n, ea, eb, pair = n[hit] * sa[hit, None], edge[ia[hit]], edge[ib[hit]], pair[hit]
    cut = np.searchsorted(pair, np.arange(len(pairs) + 1)).tolist()
    return [(n[i:j], ea[i:j], eb[i:j]) for i, j in zip(cut[:-1], cut[1:])]


def _one_side(start_height: np.ndarray, end_height: np.ndarray, margin: float = 1e-12) -> np.ndarray:
    """(A, B) bool: both ends of arc ``i`` on one side of great circle ``j``, given
    their heights ``start_height[i, j]``, ``end_height[i, j]`` over it."""
    return (((start_height > margin) & (end_height > margin))
            | ((start_height < -margin) & (end_height < -margin)))


def _side(start: np.ndarray, end: np.ndarray, axis: np.ndarray, n: np.ndarray, eps: float) -> np.ndarray:
    """(m,) int: 1 where ``n[i]`` is strictly inside arc ``i``, -1 where its
    antipode is, 0 otherwise (:func:`~bipcad.minkowski.gauss.in_arc`'s test on
    gathered arcs)."""
    p = np.einsum("ij,ij->i", cross(start, n), axis)
    q = np.einsum("ij,ij->i", cross(n, end), axis)
    return np.where((p > eps) & (q > eps), 1, np.where((p < -eps) & (q < -eps), -1, 0))


def _max_degree(g: GaussMap) -> int:
    return int(np.diff(g.ve_offset).max()) if len(g.vertices) else 0


def _only_arcs(g: GaussMap, edges: np.ndarray) -> GaussMap:
    """A view of ``g`` whose only convex arcs are ``edges`` (for the arc search)."""
    convex = np.zeros(len(g.edges), dtype=bool)
    convex[edges] = True
    return replace(g, convex=convex, _face_tree=g.face_tree, _arc_tree=None, _tangents=None, _vertex_tree=None,
                   _fans={})


def _strict_crossings(ga: GaussMap, gb: GaussMap, ea: np.ndarray, eb: np.ndarray, tol: Tolerance):
    """The crossings of arc pairs ``(ea, eb)`` strictly inside both (``arc_crossings``'s test)."""
    key = unique_ints(ea * len(gb.edges) + eb)
    ea, eb = key // len(gb.edges), key % len(gb.edges)
    c = cross(ga.arc_axis[ea], gb.arc_axis[eb])
    norm = np.sqrt(np.einsum("ij,ij->i", c, c))
    ok = norm > np.sin(tol.angle)
    ea, eb, n = ea[ok], eb[ok], c[ok] / norm[ok, None]
    pa, qa = in_arc(ga, ea, n)
    pb, qb = in_arc(gb, eb, n)
    eps = np.sin(tol.angle)
    sa = np.where((pa > eps) & (qa > eps), 1, np.where((pa < -eps) & (qa < -eps), -1, 0))
    sb = np.where((pb > eps) & (qb > eps), 1, np.where((pb < -eps) & (qb < -eps), -1, 0))
    hit = (sa != 0) & (sa == sb)
    return n[hit] * sa[hit, None], ea[hit], eb[hit]


def _walk(ga: GaussMap, gb: GaussMap, arc: np.ndarray, at_face: np.ndarray, tol: Tolerance):
    """Follow each arc of ``ga`` through the vertex cells of ``gb``.

    Along the arc ``n(phi) = s cos(phi) + t sin(phi)`` the height of a
    neighbour ``u`` of the current vertex ``v`` over ``v`` is
    ``(p_u - p_v) . n(phi) = R cos(phi - psi)``; it turns positive at
    ``phi = psi - pi / 2``. The first neighbour to turn positive is the next
    cell, and the edge ``(v, u)`` is the arc crossed there. Crossings within
    the angular tolerance of the arc's ends are not wanted (they are face
    normals, found as such), so the walk runs from ``eps`` to ``L - eps``.

    Parameters
    ----------
    arc : (m,) int, the arcs of ``ga`` to follow
    at_face : (F_a,) int, the vertex of ``gb`` extreme at each face normal of ``ga``

    Returns
    -------
    edge_a, edge_b : (m,) int
        Arc pairs crossed (to be checked by :func:`_strict_crossings`).
    stuck : (k,) int
        Arcs of ``ga`` whose walk did not finish (rounding at ties).
    """
    s = ga.arc_start[arc]
    t = cross(ga.arc_axis[arc], s)
    length = ga.arc_angle[arc]
    eps = 0.5 * tol.angle
    v = _cell_leaving(gb, s, t, at_face[ga.arc_faces[arc, 0]], tol)
    phi = np.zeros(len(arc))
    stop = length - eps
    active = np.arange(len(arc))
    edge_vec, flat_below = _edge_vectors(gb)
    out_a, out_b = [], []
    for _ in range(len(gb.vertices) + 2):  # a walk visits a vertex at most once
        if len(active) == 0:
            break
        pos, row = segments(gb.ve_offset, v[active])
        q = active[row]
        d = edge_vec[pos]
        alpha = np.einsum("ij,ij->i", d, s[q])
        beta = np.einsum("ij,ij->i", d, t[q])
        rise = np.arctan2(beta, alpha) - 0.5 * np.pi  # where the neighbour turns higher
        ahead = np.mod(rise - phi[q] + np.pi, 2 * np.pi) - np.pi
        # a neighbour level with v all along (a parallel edge) never turns higher
        flat = alpha * alpha + beta * beta <= flat_below[pos]
        ok = ~flat & (ahead > -eps) & (ahead < stop[q] - phi[q])
        ahead = np.where(ok, np.maximum(ahead, 0.0), np.inf)
        best = segment_argmin(ahead, row, len(active))
        go = np.isfinite(ahead[best])
        moved, entry = active[go], pos[best[go]]
        out_a.append(arc[moved])
        out_b.append(gb.ve_index[entry])
        phi[moved] += ahead[best[go]]
        v[moved] = gb.nb_index[entry]
        active = moved
    cat = (lambda x: np.concatenate(x) if x else np.zeros(0, dtype=np.int64))
    return cat(out_a), cat(out_b), arc[active]


def _edge_vectors(g: GaussMap) -> tuple[np.ndarray, np.ndarray]:
    """Per CSR entry (vertex, incident edge): the vector to the neighbour, (2E, 3),
    and ``1e-12`` of its squared length, (2E,) (below it a height is level)."""
    if g._edge_vectors is None:
        owner = np.repeat(np.arange(len(g.vertices)), np.diff(g.ve_offset))
        d = g.vertices[g.nb_index] - g.vertices[owner]
        g._edge_vectors = (d, 1e-12 * np.einsum("ij,ij->i", d, d))
    return g._edge_vectors


def _cell_leaving(g: GaussMap, s: np.ndarray, t: np.ndarray, start: np.ndarray, tol: Tolerance) -> np.ndarray:
    """(m,) int: the vertex of ``g`` extreme just after ``s[i]`` on the way to ``t[i]``.

    Where a face or an edge of ``g`` is extreme at ``s`` (an arc that starts at
    a hub both controls share) its vertices tie at ``s``; the one that stays
    extreme is the highest along ``t`` among them. (A tiny step along the arc
    instead would leave the tie to rounding: at 1e-9 radians the rim vertices
    of a cylinder's cap of 100 segments differ by less than the climb's margin.)
    """
    kind, index = extreme_features(g, s, tol, start)
    v = index.copy()
    on_edge = np.flatnonzero(kind == EDGE)
    ends = g.edges[index[on_edge]]
    later = np.einsum("ij,ij->i", g.vertices[ends[:, 1]] - g.vertices[ends[:, 0]], t[on_edge]) > 0
    v[on_edge] = ends[np.arange(len(on_edge)), later.astype(np.int64)]
    on_face = np.flatnonzero(kind == FACE)
    v[on_face] = face_extreme(g, index[on_face], t[on_face])
    return v
