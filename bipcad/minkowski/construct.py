"""Construction of a BIP's structure from its controls (paper section 6).

The paper generates candidate faces (each face of each control with vertices
of the others; parallelograms of two edges of two controls with vertices of
the rest) and keeps the associations that pass a strict normal test. That
test fails on CAD input (docs/design.md, section 2: box + box yields no top face), so
we group by *normal direction* instead:

1. candidate normals: every face normal of every control, and every crossing
   of two arcs of two different controls' Gaussian maps (found by a spatial
   search over arcs, so the cost follows the output, not all edge pairs);
2. normals closer than the angular tolerance are one normal;
3. for each normal ``n`` and control ``i`` the extreme feature ``F_i(n)``
   (convex: the one face/edge/vertex; non-convex: every *locally* extreme
   feature, as the paper's "vertices where N is pointing out");
4. the face of the BIP at ``n`` is the planar sum of those features, its
   vertices tuples of control vertices (the paper's footnote 2).

Convex controls give exactly the boundary of ``S(t)``, closed, for every t
in the open span. Non-convex controls give the paper's AGRELs: a surface
inside ``S(t)`` that contains its boundary.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from bipcad.minkowski.convex_faces import Extremes, convex_faces
from bipcad.minkowski.crossings import pair_crossings
from bipcad.minkowski.extreme import brute_force, climbs, extreme_at_faces, extreme_features, extreme_features_of
from bipcad.minkowski.gauss import EDGE, FACE, GaussMap, local_features
from bipcad.minkowski.segments import group_ints, run_starts
from bipcad.minkowski.planar import planar_sum
from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["Structure", "candidate_normals", "convex_structure", "agrel_structure", "open_edges", "is_closed"]


@dataclass
class Structure:
    """The fixed part of a BIP: what does not depend on ``t``.

    Attributes
    ----------
    tuples : (V, K) int
        For each BIP vertex, one vertex index into each control.
    loops : (L,) int
        Face loops, concatenated, as indices into ``tuples``.
    offsets : (F + 1,) int
        Face ``f`` is ``loops[offsets[f]:offsets[f + 1]]``.
    normals : (F, 3) float
        Constant outward normal of each face.
    closed : bool
        True when every edge is shared by exactly two faces in opposite
        directions (always, for convex controls).
    zigzag : (F,) int or None
        How :meth:`triangles` cuts each (convex) face: None, a fan from its first
        corner; else a strip zigzagging from its first corner, its first step forward
        along the loop (+1) or back (-1).
    """

    tuples: np.ndarray
    loops: np.ndarray
    offsets: np.ndarray
    normals: np.ndarray
    closed: bool
    zigzag: np.ndarray | None = None

    @property
    def n_faces(self) -> int:
        """Number of faces."""
        return len(self.normals)

    def face(self, f: int) -> np.ndarray:
        """(k,) int: the loop of face ``f``, indices into ``tuples``."""
        return self.loops[self.offsets[f]:self.offsets[f + 1]]

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """Triangulation of the (convex) face loops: fans, or strips (``zigzag``).

        Returns
        -------
        triangles : (T, 3) int, each counter-clockwise as its loop
        face : (T,) int, the face of each triangle
        """
        size = np.diff(self.offsets)
        n_tri = np.maximum(size - 2, 0)
        face = np.repeat(np.arange(len(size)), n_tri)
        k = np.arange(len(face)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
        base = self.offsets[face]
        if self.zigzag is None:
            tri = np.stack([self.loops[base], self.loops[base + k + 1], self.loops[base + k + 2]], axis=1)
            return tri, face
        # the strip's j-th corner is 0, 1, -1, 2, -2, ... steps from the first (times the
        # direction); three positions taken in increasing order run as the loop does
        m, d = size[face], self.zigzag[face]
        pos = np.stack([(d * np.where(j % 2 == 1, (j + 1) // 2, -(j // 2))) % m for j in (k, k + 1, k + 2)], axis=1)
        pos.sort(axis=1)
        return self.loops[base[:, None] + pos], face


def candidate_normals(maps: list[GaussMap], tol: Tolerance = TOL, provenance: bool = False,
                      convex: list[bool] | None = None):
    """The distinct directions that can carry a face of the sum.

    Parameters
    ----------
    convex : list of bool, optional
        Which controls are convex polyhedra: the arc crossings of two convex
        controls are found by walking one's arcs through the other's cells
        (:func:`~bipcad.minkowski.crossings.walk_crossings`), the others by a spatial
        search (:func:`~bipcad.minkowski.crossings.arc_crossings`); both give the same set.

    Returns
    -------
    normals : (N, 3) float
        Face normals of the controls first (a control's own normal is kept
        exactly), then arc crossings; one per direction within tolerance.
    kind, index : (N, K) int, only with ``provenance``
        Where a direction came from one source alone (a face of control k, or
        the crossing of an edge of k with an edge of another control), the
        feature of k known from that source (``kind`` FACE or EDGE); -1 where
        it has to be looked up.
    """
    normals, kind, index, _ = _candidates(maps, tol, convex or [False] * len(maps))
    return (normals, kind, index) if provenance else normals


@dataclass
class _Sources:
    """Where each candidate direction was first found (columns: up to two controls).

    Attributes
    ----------
    ctrl : (N, 2) int
        The control(s) of the source; -1 in the second column for a face normal.
    kind : (N, 2) int
        FACE (a face normal of ``ctrl[:, 0]``) or EDGE (a crossing of an edge
        of each of the two controls).
    index : (N, 2) int
        That face, or those two edges.
    """

    ctrl: np.ndarray
    kind: np.ndarray
    index: np.ndarray


def _candidates(maps: list[GaussMap], tol: Tolerance, convex: list[bool], at_faces=None):
    """:func:`candidate_normals` with provenance, and the source of every direction.

    Returns
    -------
    normals : (N, 3) float
    kind, index : (N, K) int
    sources : _Sources
    """
    K = len(maps)
    allnormals, src = _all_sources(maps, tol, convex, at_faces)
    first, count = _merge_directions(allnormals, tol)
    kind = np.full((len(first), K), -1, dtype=np.int64)
    index = np.full((len(first), K), -1, dtype=np.int64)
    alone = np.flatnonzero(count == 1)  # a merged direction is looked up afresh
    ctrl, sk, si = src.ctrl[first[alone]], src.kind[first[alone]], src.index[first[alone]]
    for j in range(2):
        ok = ctrl[:, j] >= 0
        kind[alone[ok], ctrl[ok, j]] = sk[ok, j]
        index[alone[ok], ctrl[ok, j]] = si[ok, j]
    return allnormals[first], kind, index, _Sources(src.ctrl[first], src.kind[first], src.index[first])


def _all_sources(maps: list[GaussMap], tol: Tolerance, convex: list[bool],
                 at_faces=None) -> tuple[np.ndarray, _Sources]:
    """Every face normal of every control, then every arc crossing of every pair.

    ``at_faces`` is passed to :func:`~bipcad.minkowski.crossings.walk_crossings`.

    Returns
    -------
    normals : (M, 3) float
    sources : _Sources of (M, 2) arrays
    """
    K = len(maps)
    n_faces = np.array([len(g.face_normals) for g in maps])
    pairs = list(itertools.combinations(range(K), 2))
    found = pair_crossings(maps, pairs, convex, tol, at_faces)
    n_cross = np.array([len(f[0]) for f in found], dtype=np.int64)
    a, b = np.array(pairs, dtype=np.int64).reshape(-1, 2).T
    face_base = np.repeat(np.cumsum(n_faces) - n_faces, n_faces)
    ctrl = np.stack([np.concatenate([np.repeat(np.arange(K), n_faces), np.repeat(a, n_cross)]),
                     np.concatenate([np.full(n_faces.sum(), -1), np.repeat(b, n_cross)])], axis=1)
    kind = np.stack([np.concatenate([np.full(n_faces.sum(), FACE), np.full(n_cross.sum(), EDGE)]),
                     np.concatenate([np.full(n_faces.sum(), -1), np.full(n_cross.sum(), EDGE)])], axis=1)
    ids = np.stack([np.concatenate([np.arange(n_faces.sum()) - face_base] + [f[1] for f in found]),
                    np.concatenate([np.full(n_faces.sum(), -1)] + [f[2] for f in found])], axis=1)
    normals = np.concatenate([g.face_normals for g in maps] + [f[0] for f in found])
    return normals, _Sources(ctrl.astype(np.int64), kind.astype(np.int64), ids.astype(np.int64))


def _merge_directions(normals: np.ndarray, tol: Tolerance) -> tuple[np.ndarray, np.ndarray]:
    """Directions closer than the tolerance (transitively) are one.

    Returns
    -------
    first : (N,) int, increasing
        The first of each group (a control's own face normal comes first).
    count : (N,) int
        How many directions each group merged.
    """
    n = len(normals)
    # an unbalanced tree builds in half the time and finds the same pairs
    tree = cKDTree(normals, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(tol.chord, output_type="ndarray")
    if len(pairs) == 0:
        return np.arange(n), np.ones(n, dtype=np.int64)
    if len(pairs) > _FEW_MERGES:
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        _, first, inverse = group_ints(label)
        count = np.bincount(inverse, minlength=len(first))
        order = np.argsort(first)
        return first[order], count[order]
    label = _smallest_connected(n, pairs)
    first = np.flatnonzero(label == np.arange(n))
    return first, np.bincount(label, minlength=n)[first]


_FEW_MERGES = 256  # pairs this few are joined by label propagation (a sparse graph costs ~100 us to set up)


def _smallest_connected(n: int, pairs: np.ndarray) -> np.ndarray:
    """(n,) int: the smallest node joined to each node by ``pairs`` ((p, 2) int),
    by propagating the smaller label across every pair until none changes."""
    label = np.arange(n)
    i, j = pairs[:, 0], pairs[:, 1]
    while True:
        m = np.minimum(label[i], label[j])
        if np.array_equal(label[i], m) and np.array_equal(label[j], m):
            return label
        np.minimum.at(label, i, m)
        np.minimum.at(label, j, m)
        label = label[label]  # a label's own label is no larger, and joined to it


class _FaceTables:
    """The vertex of control ``k`` extreme at each face normal of control ``j``,
    computed once per pair and shared by the walks and the look-ups of a build."""

    def __init__(self):
        self._memo = {}

    def __call__(self, g: GaussMap, h: GaussMap) -> np.ndarray:
        key = (id(g), id(h))  # the maps outlive this object (one build)
        if key not in self._memo:
            self._memo[key] = extreme_at_faces(g, h)
        return self._memo[key]


def _vertex_guesses(maps: list[GaussMap], k: int, normals: np.ndarray, src: _Sources,
                    at_faces: _FaceTables) -> np.ndarray:
    """A vertex of control ``k`` near the one extreme in each direction, from where
    the direction came from: at a face normal of control ``j`` the vertex of ``k``
    extreme there; at a crossing on an arc of ``j``, the vertex of ``k`` extreme
    at the nearer end of that arc (a few cells away on ``k``'s map).

    Parameters
    ----------
    normals : (N, 3) float
    src : _Sources of the N directions

    Returns
    -------
    start : (N,) int
    """
    g = maps[k]
    start = np.zeros(len(normals), dtype=np.int64)
    face = np.where(src.kind[:, 0] == FACE, src.index[:, 0], -1)
    # at a crossing, the face at the nearer end of the first control's arc
    cross = np.flatnonzero(src.kind[:, 0] == EDGE)
    for j in np.unique(src.ctrl[cross, 0]):
        rows = cross[src.ctrl[cross, 0] == j]
        e = src.index[rows, 0]
        gj = maps[j]
        nearer_end = (np.einsum("ij,ij->i", normals[rows], gj.arc_end[e])
                      > np.einsum("ij,ij->i", normals[rows], gj.arc_start[e]))
        face[rows] = gj.arc_faces[e, nearer_end.astype(np.int64)]
    for j in range(len(maps)):
        rows = np.flatnonzero(src.ctrl[:, 0] == j)
        if len(rows) == 0:
            continue
        if j == k:  # one's own face or edge: a vertex of it
            own = src.kind[rows, 0] == FACE
            start[rows[own]] = g.face_first_vertex[src.index[rows[own], 0]]
            start[rows[~own]] = g.edges[src.index[rows[~own], 0], 0]
            continue
        start[rows] = at_faces(maps[j], g)[face[rows]]
    # a crossing whose second control is k: a vertex of k's edge
    mine = (src.kind[:, 1] == EDGE) & (src.ctrl[:, 1] == k)
    start[mine] = g.edges[src.index[mine, 1], 0]
    return start


def _loops_to_structure(rows: list[np.ndarray], sizes: list[np.ndarray], normals: list[np.ndarray],
                        n_vertices: list[int]) -> Structure:
    rows_all = np.concatenate(rows) if rows else np.zeros((0, len(n_vertices)), dtype=np.int64)
    sizes_all = np.concatenate(sizes) if sizes else np.zeros(0, dtype=np.int64)
    normals_all = np.concatenate(normals) if normals else np.zeros((0, 3))
    # a tuple of control vertices is one BIP vertex wherever it appears (footnote 2)
    radix = np.array(n_vertices, dtype=object)
    if np.prod(radix.astype(float)) < 2.0 ** 62:
        mult = np.cumprod([1] + list(n_vertices[:-1])).astype(np.int64)
        code = rows_all @ mult
        # one sort of the codes numbers the tuples (any copy of a tuple stands for it)
        order = np.argsort(code)
        start = run_starts(code[order])
        inverse = np.empty(len(code), dtype=np.int64)
        inverse[order] = np.cumsum(start) - 1
        tuples = rows_all[order[start]]
    else:
        tuples, inverse = np.unique(rows_all, axis=0, return_inverse=True)
    loops = inverse.reshape(-1).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes_all)]).astype(np.int64)
    s = Structure(tuples.astype(np.int64), loops, offsets, normals_all, closed=False)
    s.closed = is_closed(s)
    return s


def is_closed(s: Structure) -> bool:
    """True when every directed edge of the face loops has exactly one partner
    ``(v, u)`` (``open_edges`` is empty), by one sort of the edges keyed by
    their ends, smaller first, and their direction."""
    u, v = _directed_edges(s)
    if len(u) % 2:
        return False
    nv = max(len(s.tuples), 1)
    key = np.sort((np.minimum(u, v) * nv + np.maximum(u, v)) * 2 + (u > v))
    a, b = key[0::2], key[1::2]  # closed: each edge, then its reverse, once
    return bool(np.all((a >> 1 == b >> 1) & (a & 1 == 0) & (b & 1 == 1))
                and np.all(a[1:] >> 1 != a[:-1] >> 1))


def _directed_edges(s: Structure) -> tuple[np.ndarray, np.ndarray]:
    """(u, v): every edge of every face loop, as it runs."""
    nxt = np.arange(len(s.loops)) + 1
    nxt[s.offsets[1:] - 1] = s.offsets[:-1]
    return s.loops, s.loops[nxt]


def open_edges(s: Structure) -> np.ndarray:
    """Directed edges ``(u, v)`` of the face loops without exactly one partner ``(v, u)``.

    Returns
    -------
    edges : (m, 2) int
    """
    u, v = _directed_edges(s)
    if len(u) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    nv = max(len(s.tuples), 1)
    key = u * nv + v
    order = np.argsort(key)  # one sort: repeated edges and each edge's reverse
    sk = key[order]
    start = run_starts(sk)
    run = np.cumsum(start) - 1
    repeated = np.empty(len(key), dtype=bool)
    repeated[order] = np.bincount(run)[run] > 1
    uk = sk[start]
    rev = v * nv + u
    pos = np.minimum(np.searchsorted(uk, rev), len(uk) - 1)
    bad = (uk[pos] != rev) | repeated
    return np.stack([u[bad], v[bad]], axis=1)


def convex_structure(maps: list[GaussMap], tol: Tolerance = TOL) -> Structure:
    """The boundary of ``sum w_i P_i`` for convex controls, as one fixed structure.

    Parameters
    ----------
    maps : list of GaussMap of convex polyhedra, one per control
    """
    blocks = convex_faces(maps, _extremes(maps, tol), tol)
    return _loops_to_structure([b.corners for b in blocks], [b.sizes for b in blocks], [b.normals for b in blocks],
                               [len(g.vertices) for g in maps])


_BATCH_QUERIES = 4096  # look-ups in small controls this few are made in one batch


def _extremes(maps: list[GaussMap], tol: Tolerance) -> Extremes:
    """Every candidate direction of convex controls and each control's extreme
    feature there: from where the direction came from when that tells, else
    looked up: for all small controls in one brute-force batch, for each
    larger one by a climb from a nearby vertex."""
    at_faces = _FaceTables()
    normals, kinds, ids, src = _candidates(maps, tol, [True] * len(maps), at_faces)
    which = np.flatnonzero([brute_force(g) for g in maps])
    row, j = np.nonzero(kinds[:, which] < 0)
    batched = len(row) <= _BATCH_QUERIES  # beyond, a call per control's searches cost less than the batch
    if batched and len(row):
        kinds[row, which[j]], ids[row, which[j]] = extreme_features_of([maps[k] for k in which], j, normals[row], tol)
    for k, g in enumerate(maps):
        if batched and k in which:
            continue
        todo = np.flatnonzero(kinds[:, k] < 0)
        start = None
        if climbs(g):
            start = _vertex_guesses(maps, k, normals[todo], _Sources(src.ctrl[todo], src.kind[todo],
                                                                     src.index[todo]), at_faces)
        kinds[todo, k], ids[todo, k] = extreme_features(g, normals[todo], tol, start)
    return Extremes(normals, kinds, ids)


def agrel_structure(maps: list[GaussMap], tol: Tolerance = TOL, convex: list[bool] | None = None) -> Structure:
    """The paper's AGRELs for controls of which some are not convex.

    Every combination of locally extreme features, one per control, for each
    candidate normal, gives an AGREL (a face of faces of the controls split
    into convex pieces where needed). The result lies in ``S(t)`` and
    contains its boundary; it is a display surface, not a closed solid.

    Parameters
    ----------
    convex : list of bool, optional
        Which controls are convex: their one extreme feature per normal is
        found for all normals at once instead of by the local test.
    """
    convex = convex or [False] * len(maps)
    normals = candidate_normals(maps, tol, convex=convex)
    known = {k: extreme_features(g, normals, tol) for k, g in enumerate(maps) if convex[k]}
    pts = [g.vertices for g in maps]
    rows, sizes, out_normals = [], [], []
    seen = set()
    for i, n in enumerate(normals):
        choices = []
        for k, g in enumerate(maps):
            if k in known:
                kind, index = known[k][0][i], known[k][1][i]
                choices.append([g.face_loops[index] if kind == FACE else
                                g.edges[index] if kind == EDGE else np.array([index])])
                continue
            faces, edges, verts = local_features(g, n, tol)
            opts = [piece for f in faces for piece in g.face_pieces[f]]
            opts += [g.edges[e] for e in edges]
            opts += [np.array([v]) for v in verts]
            choices.append(opts)
        for combo in itertools.product(*choices):
            loop = planar_sum(n, combo, pts, tol)
            if loop is None:
                continue
            key = (i, loop.tobytes())
            if key in seen:
                continue
            seen.add(key)
            rows.append(loop)
            sizes.append(np.array([len(loop)]))
            out_normals.append(n[None])
    return _loops_to_structure(rows, sizes, out_normals, [len(g.vertices) for g in maps])
