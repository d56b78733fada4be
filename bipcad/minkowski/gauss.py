"""Gaussian maps: where on the sphere of directions each feature is extreme.

For a convex polyhedron every direction ``n`` selects one *extreme feature*,
the face, edge or vertex maximising ``n . x``. On the unit sphere the faces
are points (their normals), the edges are great-circle arcs between the
normals of their two faces, and the vertices are the spherical polygons those
arcs bound. The faces of a Minkowski combination are the points of the
overlay of the controls' maps: the controls' face normals and the crossings of
arcs of two different controls (docs/design.md, section 1). This module finds them
(with a spatial search, not all pairs) and answers "which feature is extreme
in direction n" for many directions at once.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["GaussMap", "arc_crossings", "walk_crossings", "extreme_at_faces", "extreme_features", "local_features",
           "cross", "run_starts", "unique_ints", "group_ints", "VERTEX", "EDGE", "FACE"]

VERTEX, EDGE, FACE = 0, 1, 2


def unique_ints(x: np.ndarray) -> np.ndarray:
    """Sorted distinct values of an integer array, by one sort.

    ``np.unique`` of numpy 2.4 hashes plain integer arrays, which costs about
    1.5 us per element at a million elements (a sort costs 0.02 us).

    Parameters
    ----------
    x : (n,) int

    Returns
    -------
    values : (m,) int, sorted
    """
    s = np.sort(x)
    return s[run_starts(s)]


def group_ints(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct values of an integer array with where each first occurs and the
    group of every element (``np.unique`` with ``return_index`` and
    ``return_inverse``, by one stable sort).

    Returns
    -------
    values : (m,) int, sorted
    first : (m,) int, index into ``x`` of the first occurrence of each value
    inverse : (n,) int, ``values[inverse] == x``
    """
    order = np.argsort(x, kind="stable")
    s = x[order]
    start = run_starts(s)
    group = np.cumsum(start) - 1
    inverse = np.empty(len(x), dtype=np.int64)
    inverse[order] = group
    return s[start], order[start], inverse


def run_starts(s: np.ndarray) -> np.ndarray:
    """(n,) bool: where a sorted array starts a run of equal values."""
    start = np.ones(len(s), dtype=bool)
    np.not_equal(s[1:], s[:-1], out=start[1:])
    return start


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


@dataclass
class GaussMap:
    """The arrays of one control that the construction reads.

    Attributes
    ----------
    vertices : (V, 3) float
    face_normals : (F, 3) float
    edges : (E, 2) int
        Oriented as in the loop of the left face.
    arc_start, arc_end : (E, 3) float
        Normals of the left and right face of each edge.
    arc_axis : (E, 3) float
        ``unit(arc_start x arc_end)``: parallel to the edge, the pole of its arc.
    arc_angle : (E,) float
        Length of each arc in radians (the exterior dihedral angle).
    convex : (E,) bool
        Convex edges; only they are ever extreme.
    face_first_vertex : (F,) int
    arc_faces : (E, 2) int
        The faces whose normals are ``arc_start`` and ``arc_end``.
    face_loops : tuple of (k,) int
        Outer loop of each face.
    face_pieces : tuple of tuples of (k,) int
        Convex pieces of each face: the face itself if it is a convex polygon
        without holes, else its triangles.
    loop_flat, loop_offset : (L,) int, (F + 1,) int
        The outer loops in CSR form.
    ve_offset, ve_index, nb_index : (V + 1,) int, (2E,) int, (2E,) int
        Per vertex (CSR): incident edges and the neighbour across each.
    """

    vertices: np.ndarray
    face_normals: np.ndarray
    edges: np.ndarray
    arc_start: np.ndarray
    arc_end: np.ndarray
    arc_axis: np.ndarray
    arc_angle: np.ndarray
    convex: np.ndarray
    face_first_vertex: np.ndarray
    arc_faces: np.ndarray
    face_loops: tuple
    face_pieces: tuple
    loop_flat: np.ndarray
    loop_offset: np.ndarray
    ve_offset: np.ndarray
    ve_index: np.ndarray
    nb_index: np.ndarray

    @classmethod
    def of(cls, poly) -> "GaussMap":
        """The Gaussian map of a :class:`~bipcad.polyhedron.base.Polyhedron` (kept on it for reuse)."""
        cached = getattr(poly, "_gauss_map", None)
        if cached is not None:
            return cached
        poly._gauss_map = g = cls._of(poly)
        return g

    @classmethod
    def _of(cls, poly) -> "GaussMap":
        n1 = poly.face_normals[poly.edge_faces[:, 0]]
        n2 = poly.face_normals[poly.edge_faces[:, 1]]
        axis = _unit(cross(n1, n2))
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", n1, n2), -1.0, 1.0))
        first = np.array([loops[0][0] for loops in poly.face_loops], dtype=np.int64)
        outer = tuple(loops[0] for loops in poly.face_loops)
        # convex pieces of each face: the face itself when it is a convex polygon
        # without holes, else its triangles (a Minkowski sum distributes over them)
        order = np.argsort(poly.triangle_faces, kind="stable")
        split = np.cumsum(np.bincount(poly.triangle_faces, minlength=len(outer)))[:-1]
        tris_of = np.split(poly.triangles[order], split)
        convex_face = _convex_loops(poly.vertices, outer, poly.face_normals) & ~poly.face_has_holes
        pieces = [(outer[f],) if convex_face[f] else tuple(tris_of[f]) for f in range(len(outer))]
        loop_flat = np.concatenate(outer)
        loop_offset = np.concatenate([[0], np.cumsum([len(lp) for lp in outer])]).astype(np.int64)
        ve_offset, ve_index = poly._ve_offset, poly._ve_index
        owner = np.repeat(np.arange(len(poly.vertices)), np.diff(ve_offset))
        ends = poly.edges[ve_index]
        nb_index = np.where(ends[:, 0] == owner, ends[:, 1], ends[:, 0])
        return cls(poly.vertices, poly.face_normals, poly.edges, n1, n2, axis, angle,
                   poly.convex_edges, first, poly.edge_faces, outer, tuple(pieces), loop_flat, loop_offset,
                   ve_offset, ve_index, nb_index)

    def downhill_slopes(self, normal: np.ndarray) -> np.ndarray:
        """(2E,) float: ``normal . T`` for the unit tangent T of each edge leaving each vertex (CSR order)."""
        if self._tangents is None:
            owner = np.repeat(np.arange(len(self.vertices)), np.diff(self.ve_offset))
            d = self.vertices[self.nb_index] - self.vertices[owner]
            self._tangents = d / np.linalg.norm(d, axis=1)[:, None]
        return self._tangents @ normal

    # lazily built search structures
    _face_tree: cKDTree | None = None
    _arc_tree: tuple | None = None
    _tangents: np.ndarray | None = None
    _vertex_tree: cKDTree | None = None
    _fans: dict = field(default_factory=dict)
    _rims: tuple | None = None
    _edge_vectors: tuple | None = None

    @property
    def vertex_tree(self) -> cKDTree:
        """KD-tree over each vertex's mean incident face normal: a good first guess
        of the vertex extreme in a direction."""
        if self._vertex_tree is None:
            owner = np.repeat(np.arange(len(self.vertices)), np.diff(self.ve_offset))
            mean = np.zeros((len(self.vertices), 3))
            np.add.at(mean, owner, self.arc_start[self.ve_index] + self.arc_end[self.ve_index])
            self._vertex_tree = cKDTree(_unit(mean))
        return self._vertex_tree

    @property
    def face_tree(self) -> cKDTree:
        if self._face_tree is None:
            self._face_tree = cKDTree(self.face_normals)
        return self._face_tree

    def arc_samples(self) -> tuple[cKDTree, np.ndarray, float]:
        """Cover every convex arc with short pieces for a spatial search.

        Returns
        -------
        tree : cKDTree over piece midpoints
        edge : (P,) int, the edge of each piece
        radius : float, the largest angular half-length of a piece
        """
        if self._arc_tree is None:
            idx = np.flatnonzero(self.convex)
            n_conv = max(len(idx), 1)
            # pieces about as long as the typical spacing of arcs on the sphere
            step = float(np.clip(2.0 * np.sqrt(4.0 * np.pi / n_conv), 0.02, 0.6))
            angle = self.arc_angle[idx]
            pieces = np.maximum(1, np.ceil(angle / step).astype(np.int64))
            edge = np.repeat(idx, pieces)
            k = np.arange(len(edge)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
            frac = (k + 0.5) / np.repeat(pieces, pieces)
            phi = frac * self.arc_angle[edge]
            start = self.arc_start[edge]
            towards = cross(self.arc_axis[edge], start)
            mid = start * np.cos(phi)[:, None] + towards * np.sin(phi)[:, None]
            radius = float((angle / pieces).max() / 2.0) if len(idx) else 0.0
            self._arc_tree = (cKDTree(mid), edge, radius)
        return self._arc_tree


def _convex_loops(points: np.ndarray, loops, normals: np.ndarray) -> np.ndarray:
    """(F,) bool: which loops turn left (about their normal) at every vertex."""
    size = np.array([len(lp) for lp in loops])
    flat = np.concatenate(loops)
    start = np.repeat(np.cumsum(size) - size, size)
    k = np.arange(len(flat)) - start
    nxt = flat[start + (k + 1) % np.repeat(size, size)]
    nxt2 = flat[start + (k + 2) % np.repeat(size, size)]
    d1 = points[nxt] - points[flat]
    d2 = points[nxt2] - points[nxt]
    turn = np.einsum("ij,ij->i", cross(d1, d2), np.repeat(normals, size, axis=0))
    return np.minimum.reduceat(turn, np.cumsum(size) - size) >= 0


def _in_arc(g: GaussMap, edge: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed position of ``n`` against arcs: (p, q) > 0 both inside."""
    axis = g.arc_axis[edge]
    p = np.einsum("ij,ij->i", cross(g.arc_start[edge], n), axis)
    q = np.einsum("ij,ij->i", cross(n, g.arc_end[edge]), axis)
    return p, q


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
    big = np.flatnonzero((match >= 0) & (deg_a > _DENSE_DEGREE))
    big = big[deg_b[match[big]] > _DENSE_DEGREE]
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


_WALK_BUDGET = 2e8  # arcs x degree beyond which a walk could test too many edges (two cones' apexes)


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
    pa, qa = _in_arc(ga, ea, n)
    pb, qb = _in_arc(gb, eb, n)
    eps = np.sin(tol.angle)
    sa = np.where((pa > eps) & (qa > eps), 1, np.where((pa < -eps) & (qa < -eps), -1, 0))
    sb = np.where((pb > eps) & (qb > eps), 1, np.where((pb < -eps) & (qb < -eps), -1, 0))
    hit = (sa != 0) & (sa == sb)
    return n[hit] * sa[hit, None], ea[hit], eb[hit]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis of (..., 3) arrays (written out:
    ``np.cross`` costs about 50 us a call in axis handling, and it is called
    many times a build).

    Returns
    -------
    c : (..., 3) float, broadcast shape of ``a`` and ``b``
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def extreme_at_faces(g: GaussMap, h: GaussMap) -> np.ndarray:
    """(F_g,) int: the vertex of convex ``h`` extreme at each face normal of ``g``."""
    return _extreme_vertex(h, g.face_normals)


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
        pos, row = _segments(gb.ve_offset, v[active])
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
        best = _segment_argmin(ahead, row, len(active))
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
    v[on_face] = _face_extreme(g, index[on_face], t[on_face])
    return v


def _segment_argmin(values: np.ndarray, row: np.ndarray, n_rows: int) -> np.ndarray:
    """Position (into ``values``) of the smallest value of each row (``row`` non-decreasing, rows non-empty)."""
    return _segment_argmax(-values, row, n_rows)


def _segments(offset: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flattened positions of CSR rows ``which`` and the row (0..len(which)) of each."""
    length = offset[which + 1] - offset[which]
    row = np.repeat(np.arange(len(which)), length)
    pos = np.repeat(offset[which], length) + (np.arange(len(row)) - np.repeat(np.cumsum(length) - length, length))
    return pos, row


def _segment_argmax(values: np.ndarray, row: np.ndarray, n_rows: int) -> np.ndarray:
    """Position (into ``values``) of the largest value of each row; ``row`` is
    non-decreasing and every row is non-empty."""
    starts = np.searchsorted(row, np.arange(n_rows))
    top = np.maximum.reduceat(values, starts)
    pos = np.flatnonzero(values >= top[row])
    return pos[np.searchsorted(row[pos], np.arange(n_rows))]


_DENSE_DEGREE = 32  # vertices with more edges (a cone's apex) are searched by angle (_fan)


def _split_by_degree(g: GaussMap, v: np.ndarray):
    """Queries at ordinary vertices (flat CSR gather) and, per high-degree
    vertex (a cone's apex), the queries sitting there."""
    deg = g.ve_offset[v + 1] - g.ve_offset[v]
    low = np.flatnonzero(deg <= _DENSE_DEGREE)
    high = np.flatnonzero(deg > _DENSE_DEGREE)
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
    c = _unit((a + b).sum(axis=0))
    helper = np.array([1.0, 0.0, 0.0]) if abs(c[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _unit(cross(c, helper))
    e2 = cross(c, e1)
    ta, tb = np.arctan2(a @ e2, a @ e1), np.arctan2(b @ e2, b @ e1)
    swap = np.mod(tb - ta, 2 * np.pi) > np.pi  # orient every arc counter-clockwise about c
    a[swap], b[swap], ta[swap] = b[swap], a[swap], tb[swap]
    pole = _unit(cross(a, b))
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
    pos, row = _segments(g.ve_offset, v[low])
    dots = np.einsum("ij,ij->i", nb_points[pos], n[low[row]])
    best = _segment_argmax(dots, row, len(low))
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
    pos, row = _segments(g.ve_offset, v[low])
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
    """The loops of the faces of more than ``_DENSE_DEGREE`` vertices, ready for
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
    big = np.flatnonzero(size > _DENSE_DEGREE)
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
    e1 = _unit(cross(normal, helper))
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


def _face_extreme(g: GaussMap, face: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(m,) int: the vertex of face ``face[i]`` extreme along ``d[i]`` (the first of a tie)."""
    out = np.empty(len(face), dtype=np.int64)
    rank = _rims(g)[6][face]
    big = np.flatnonzero(rank >= 0)
    out[big] = _rim_extreme(g, rank[big], d[big])
    small = np.flatnonzero(rank < 0)
    if len(small):
        pos, row = _segments(g.loop_offset, face[small])
        vert = g.loop_flat[pos]
        out[small] = vert[_segment_argmax(np.einsum("ij,ij->i", g.vertices[vert], d[small[row]]), row, len(small))]
    return out


_FEW_VERTICES = 64   # controls this small are searched by brute force
_FEW_PAIRS = 4096    # arc pairs this few are all tested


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
    p, q = _in_arc(g, e, n[row])
    hit = np.flatnonzero((p >= -eps) & (q >= -eps))
    if len(hit):
        order = hit[np.lexsort((off[hit], row[hit]))]
        first = order[run_starts(row[order])]
        kind[rest[row[first]]] = EDGE
        index[rest[row[first]]] = e[first]
    return kind, index


def local_features(g: GaussMap, normal: np.ndarray, tol: Tolerance = TOL) -> tuple[list, list, list]:
    """All features of a (possibly non-convex) polyhedron locally extreme in one direction.

    A face is locally extreme when its normal is ``normal``; a convex edge
    when ``normal`` lies inside its arc; a vertex when every edge leaving it
    runs downhill (``normal . T <= 0``, the paper's test) and it is not already
    part of a selected face or edge.

    Returns
    -------
    faces, edges, vertices : lists of int
    """
    eps = np.sin(tol.angle)
    faces = g.face_tree.query_ball_point(normal, tol.chord)
    axis = g.arc_axis
    on = np.abs(axis @ normal) <= eps
    cand = np.flatnonzero(on & g.convex)
    if len(cand):
        p, q = _in_arc(g, cand, np.broadcast_to(normal, (len(cand), 3)))
        cand = cand[(p > eps) & (q > eps)]
    covered = set()
    for f in faces:
        for piece in g.face_pieces[f]:
            covered.update(np.ravel(piece).tolist())
    covered.update(g.edges[cand].ravel().tolist())
    # vertices whose every edge runs downhill (the paper's N . T <= 0)
    slope = g.downhill_slopes(normal)
    top = np.flatnonzero(np.maximum.reduceat(slope, g.ve_offset[:-1]) <= eps)
    verts = [int(v) for v in top if int(v) not in covered]
    return sorted(faces), cand.tolist(), verts
