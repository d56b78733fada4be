"""The reduced convolution of two non-convex parts, feature by feature.

Every boundary point of ``w_a A + w_b B`` is ``x + y`` with ``x`` on a feature of ``A``
and ``y`` on a feature of ``B``, both locally extreme at one normal ``n`` (the AGREL
candidates of the paper; Behar & Lien's reduced convolution). Generically the pair is a
triangle of one part and a vertex of the other (FV, VF) or two convex edges whose arcs
of normals cross (EE); CAD parts add the degenerate pairs: a triangle and an edge at
right angles to its normal (a ridge: FE, EF), and two parallel flat faces (FF), whose
sum is one planar face of the sum (:mod:`bipcad.exact.convolution.pair_slabs`).

Each non-parallel pair is carried by the sum of two triangles, one holding each
feature: a triangle ``g`` holding a vertex ``v`` that is extreme at ``n`` has ``v`` (or
an edge or face through it) as its own feature at ``n``, so ``f + g`` has ``f + v`` in
its face at ``n``. The tests here are generous (a pair on the edge of the tolerance is
kept): an extra operand costs time, never exactness, since every ``f + g`` lies in the
sum.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.exact.faces.operands import ragged

__all__ = ["Side", "PARALLEL", "triangle_pairs", "parallel_faces"]

PARALLEL = 1.0 - 1e-9  # two unit normals this close are one direction (4.5e-5 rad)


class Side:
    """One part's triangles, normals, neighbours, pseudo-normals and edges.

    Attributes
    ----------
    X : (V, 3) float
    T : (M, 3) int
    n : (M, 3) float
        Each triangle's normal: its face's, exactly.
    lin : float
        The part's linear tolerance.
    nbr_start, nbr : (V + 1,) int, (2E,) int
        Each vertex's neighbours (CSR).
    tri_start, tri_of : (V + 1,) int, (3M,) int
        Each vertex's triangles (CSR).
    pseudo : (V, 3) float
        Angle-weighted pseudo-normals.
    key : (E,) int
        Each edge ``min * V + max``, sorted.
    t1, t2 : (E,) int
        The two triangles of each edge.
    convex : (E,) bool
        Edges whose second triangle's third corner lies below the first's plane by more
        than ``lin``: their arc of normals runs from ``n[t1]`` to ``n[t2]``.
    """

    def __init__(self, poly):
        X, T = poly.vertices, poly.triangles
        self.poly, self.X, self.T = poly, X, T
        self.n = poly.face_normals[poly.triangle_faces]
        self.lin = poly.tolerance.linear(X)
        nv, m = len(X), len(T)
        e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
        e = np.unique(np.concatenate([e, e[:, ::-1]]), axis=0)
        self.nbr_start, self.nbr = np.searchsorted(e[:, 0], np.arange(nv + 1)), e[:, 1]
        order = np.argsort(T.ravel(), kind="stable")
        self.tri_of = (order // 3).astype(np.int64)
        self.tri_start = np.searchsorted(T.ravel()[order], np.arange(nv + 1))
        P = X[T]
        ang = np.zeros((m, 3))
        for k in range(3):
            a, b = P[:, (k + 1) % 3] - P[:, k], P[:, (k + 2) % 3] - P[:, k]
            c = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
            ang[:, k] = np.arccos(np.clip(c, -1, 1))
        self.pseudo = np.zeros((nv, 3))
        np.add.at(self.pseudo, T.ravel(), (ang[:, :, None] * self.n[:, None, :]).reshape(-1, 3))
        keys = np.concatenate([T[:, [0, 1, 2]], T[:, [1, 2, 0]], T[:, [2, 0, 1]]])
        tri = np.tile(np.arange(m), 3)
        code = np.minimum(keys[:, 0], keys[:, 1]) * nv + np.maximum(keys[:, 0], keys[:, 1])
        order = np.argsort(code, kind="stable")
        code, keys, tri = code[order], keys[order], tri[order]
        if len(code) % 2 or np.any(code[0::2] != code[1::2]):
            raise BipcadError("internal error: a part of the pair has an edge not on exactly two triangles")
        self.key, self.t1, self.t2 = code[0::2], tri[0::2], tri[1::2]
        third = keys[1::2, 2]
        h = np.einsum("ij,ij->i", X[third] - X[keys[0::2, 0]], self.n[self.t1])
        self.convex = h < -self.lin
        # each triangle's neighbours across its three edges
        self.adj = np.zeros((m, 3), dtype=np.int64)
        fill = np.zeros(m, dtype=np.int64)
        for x, y in ((self.t1, self.t2), (self.t2, self.t1)):
            for i, j in zip(x, y):
                self.adj[i, fill[i]] = j
                fill[i] += 1

    def edge_of(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(k,) int: the edge between vertices ``u`` and ``v`` (they must share one)."""
        code = np.minimum(u, v) * len(self.X) + np.maximum(u, v)
        return np.searchsorted(self.key, code)


def face_vertex(a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: (triangle of ``a``, vertex of ``b``) with the vertex locally extreme
    for ``b`` at the triangle's normal: every neighbour below (within ``b``'s
    tolerance), and its pseudo-normal out (not the top of a pit's roof)."""
    rows = np.repeat(np.arange(len(b.X)), np.diff(b.nbr_start))
    D = b.X[b.nbr] - b.X[rows]
    out = []
    step = max(1, 4_000_000 // max(len(b.X), 1))
    for s in range(0, len(a.n), step):
        nf = a.n[s:s + step]
        bad = np.zeros((len(b.X), len(nf)), dtype=bool)
        np.logical_or.at(bad, rows, D @ nf.T > b.lin)
        ok = ~bad & (b.pseudo @ nf.T > 0)
        f, v = np.nonzero(ok.T)
        out.append(np.stack([f + s, v], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), dtype=np.int64)


def edge_edge(a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: (convex edge of ``a``, convex edge of ``b``) whose arcs of normals cross
    inside both (a crossing at an end of an arc is a triangle with an edge:
    :func:`face_edge`)."""
    ia, ib = np.flatnonzero(a.convex), np.flatnonzero(b.convex)
    if not len(ia) or not len(ib):
        return np.zeros((0, 2), dtype=np.int64)
    p1, p2 = a.n[a.t1[ia]], a.n[a.t2[ia]]
    q1, q2 = b.n[b.t1[ib]], b.n[b.t2[ib]]
    nq = np.cross(q1, q2)
    out = []
    step = max(1, 2_000_000 // len(ib))
    for s in range(0, len(ia), step):
        P1, P2 = p1[s:s + step, None], p2[s:s + step, None]
        npl = np.cross(P1, P2)
        s1, s2 = (q1[None] * npl).sum(-1), (q2[None] * npl).sum(-1)
        s3, s4 = (P1 * nq[None]).sum(-1), (P2 * nq[None]).sum(-1)
        d = np.cross(npl, nq[None])
        d = d * np.sign((d * (P1 + P2)).sum(-1))[..., None]
        cross = (s1 * s2 < 0) & (s3 * s4 < 0) & ((d * (q1 + q2)[None]).sum(-1) > 0)
        i, j = np.nonzero(cross)
        out.append(np.stack([ia[i + s], ib[j]], axis=1))
    return np.concatenate(out)


def _on_parallel(f: np.ndarray, v: np.ndarray, a: Side, b: Side) -> tuple[np.ndarray, np.ndarray]:
    """(parallel (k,) bool, tilted (k,) int): for each pair (triangle ``f`` of ``a``,
    vertex ``v`` of ``b``), whether a triangle of ``b`` round ``v`` is parallel to ``f``
    (the pair then lies in two parallel flat faces' sum), and the triangle round ``v``
    nearest to a right angle with ``f``'s normal."""
    rows, local = ragged(b.tri_start[v + 1] - b.tri_start[v])
    g = b.tri_of[b.tri_start[v][rows] + local]
    dot = np.einsum("ij,ij->i", b.n[g], a.n[f[rows]])
    par = np.zeros(len(f), dtype=bool)
    np.logical_or.at(par, rows, dot > PARALLEL)
    order = np.lexsort((np.abs(dot), rows))  # nearest to a right angle: never flat with f
    first = np.searchsorted(rows[order], np.arange(len(f)))
    return par, g[order[first]]


def face_edge(a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: (triangle ``f`` of ``a``, convex edge of ``b``) with ``f``'s normal on
    the edge's arc of normals (the edge at right angles to it within ``b``'s tolerance: a
    ridge): ``f`` plus the edge is a face of the sum that its ends' pairs do not cover."""
    ib = np.flatnonzero(b.convex)
    if not len(ib) or not len(a.n):
        return np.zeros((0, 2), dtype=np.int64)
    q1, q2 = b.n[b.t1[ib]], b.n[b.t2[ib]]
    c = np.cross(q1, q2)
    u = b.key[ib] // len(b.X)
    w = b.key[ib] % len(b.X)
    d = b.X[w] - b.X[u]
    length = np.linalg.norm(d, axis=1)
    d = d / np.where(length > 0, length, 1.0)[:, None]
    slack = b.lin / np.maximum(length, b.lin)  # the edge's normal plane, within b's tolerance
    out = []
    step = max(1, 2_000_000 // len(ib))
    for s in range(0, len(a.n), step):
        n = a.n[s:s + step, None, :]
        on = np.abs((n * d[None]).sum(-1)) <= slack[None]
        between = ((np.cross(q1[None], n) * c[None]).sum(-1) >= -1e-12) & \
                  ((np.cross(n, q2[None]) * c[None]).sum(-1) >= -1e-12) & ((n * (q1 + q2)[None]).sum(-1) > 0)
        i, j = np.nonzero(on & between)
        out.append(np.stack([i + s, ib[j]], axis=1))
    return np.concatenate(out)


def _face_edge_pairs(fe: np.ndarray, a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: per (triangle of ``a``, edge of ``b``), the triangle pair that carries
    ``f`` plus the edge: ``f`` and the edge's first triangle (the one the edge pairs take,
    :func:`_edge_pairs`), dropped where either of the edge's triangles is parallel to
    ``f`` (the pair then lies in two parallel faces' sum)."""
    f, e = fe[:, 0], fe[:, 1]
    d1 = np.abs(np.einsum("ij,ij->i", b.n[b.t1[e]], a.n[f]))
    d2 = np.abs(np.einsum("ij,ij->i", b.n[b.t2[e]], a.n[f]))
    keep = (d1 <= PARALLEL) & (d2 <= PARALLEL)
    return np.stack([f[keep], b.t1[e[keep]]], axis=1)


def _one_side(a: Side, b: Side) -> tuple[np.ndarray, int]:
    """((k, 2) int, feature pairs): (triangle of ``a``, triangle of ``b``) pairs that
    carry the FV and FE faces of ``a``'s triangles, the parallel ones left to the flat
    faces' sums."""
    fv = face_vertex(a, b)
    par, tilted = _on_parallel(fv[:, 0], fv[:, 1], a, b)
    fe = face_edge(a, b)
    out = np.concatenate([np.stack([fv[~par, 0], tilted[~par]], axis=1), _face_edge_pairs(fe, a, b),
                          _flat_seams(fv[~par], a, b)])
    return out, len(fv) + len(fe)


def _flat_seams(fv: np.ndarray, a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: per face-vertex pair ``(f, v)``, ``f`` with each triangle round ``v``
    parallel to a neighbour of ``f``: where the face ``f + v`` meets the sum of two
    parallel flat faces (``f``'s neighbour's and that triangle's), this operand holds
    both (``f + v`` and the edge of ``f`` plus that triangle), so it overlaps the flat
    faces' slabs across the edge between them."""
    if not len(fv):
        return np.zeros((0, 2), dtype=np.int64)
    v = fv[:, 1]
    rows, local = ragged(b.tri_start[v + 1] - b.tri_start[v])
    g = b.tri_of[b.tri_start[v][rows] + local]
    f = fv[rows, 0]
    dots = np.einsum("kj,kij->ki", b.n[g], a.n[a.adj[f]])
    hit = np.any(dots > PARALLEL, axis=1)
    return np.stack([f[hit], g[hit]], axis=1)


def parallel_edges(a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: (convex edge of ``a``, convex edge of ``b``), parallel, whose arcs of
    normals (on one great circle) overlap or touch: their sum is an edge of the sum
    between two faces that each of the four triangle pairs but the parallel ones
    holds one of (two flat faces' sums meeting at a corner of a box on a box)."""
    ia, ib = np.flatnonzero(a.convex), np.flatnonzero(b.convex)
    if not len(ia) or not len(ib):
        return np.zeros((0, 2), dtype=np.int64)
    da, db = _direction(a, ia), _direction(b, ib)
    out = []
    step = max(1, 2_000_000 // len(ib))
    for s in range(0, len(ia), step):
        i, j = np.nonzero(np.abs(da[s:s + step] @ db.T) > PARALLEL)
        i = i + s
        p1, p2 = a.n[a.t1[ia[i]]], a.n[a.t2[ia[i]]]
        q1, q2 = b.n[b.t1[ib[j]]], b.n[b.t2[ib[j]]]
        touch = _on_arc(p1, q1, q2) | _on_arc(p2, q1, q2) | _on_arc(q1, p1, p2) | _on_arc(q2, p1, p2)
        out.append(np.stack([ia[i[touch]], ib[j[touch]]], axis=1))
    return np.concatenate(out)


def _direction(side: Side, edges: np.ndarray) -> np.ndarray:
    u, w = side.key[edges] // len(side.X), side.key[edges] % len(side.X)
    d = side.X[w] - side.X[u]
    return d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]


def _on_arc(n: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """(k,) bool: whether each ``n`` lies on the short arc from ``q1`` to ``q2`` (all on
    one great circle), its ends included."""
    c = np.cross(q1, q2)
    return ((np.einsum("ij,ij->i", np.cross(q1, n), c) >= -1e-12) & (np.einsum("ij,ij->i", np.cross(n, q2), c) >= -1e-12)
            & (np.einsum("ij,ij->i", n, q1 + q2) > 0))


def _edge_pairs(ee: np.ndarray, a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: per pair of crossing edges ``(e, e')``, the triangle pairs
    ``(t1(e), t1(e'))``, ``(t2(e), t1(e'))`` and ``(t1(e), t2(e'))``. Each carries the face
    ``e + e'``; the three together share a triangle pair with every neighbouring face's
    operands (an edge's first triangle is the one its face-edge pairs take too), so the
    operands overlap in volume across the edges between faces of the sum. With one pair
    each they could meet along such an edge only, and the complement's cells of the
    union leaked through it (an L-prism and a torus: 0.8 % of the volume missing)."""
    out = np.concatenate([np.stack([a.t1[ee[:, 0]], b.t1[ee[:, 1]]], axis=1),
                          np.stack([a.t2[ee[:, 0]], b.t1[ee[:, 1]]], axis=1),
                          np.stack([a.t1[ee[:, 0]], b.t2[ee[:, 1]]], axis=1)])
    return out[np.abs(np.einsum("ij,ij->i", a.n[out[:, 0]], b.n[out[:, 1]])) <= PARALLEL]


def triangle_pairs(a: Side, b: Side) -> tuple[np.ndarray, dict]:
    """(pairs (k, 2) int, counts dict): the (triangle of ``a``, triangle of ``b``) pairs
    whose sums carry every non-parallel face of the reduced convolution, each once."""
    ab, n_ab = _one_side(a, b)
    ba, n_ba = _one_side(b, a)
    ee = edge_edge(a, b)
    pe = parallel_edges(a, b)
    corners = np.concatenate([np.stack([ta[pe[:, 0]], tb[pe[:, 1]]], axis=1) for ta in (a.t1, a.t2) for tb in (b.t1, b.t2)])
    corners = corners[np.abs(np.einsum("ij,ij->i", a.n[corners[:, 0]], b.n[corners[:, 1]])) <= PARALLEL]
    allp = np.concatenate([ab, ba[:, ::-1], _edge_pairs(ee, a, b), corners]).astype(np.int64)
    code = np.unique(allp[:, 0] * len(b.T) + allp[:, 1])
    counts = {"fv_fe": n_ab, "vf_ef": n_ba, "ee": len(ee), "parallel_ee": len(pe), "pairs": len(code)}
    return np.stack([code // len(b.T), code % len(b.T)], axis=1), counts


def parallel_faces(a: Side, b: Side) -> np.ndarray:
    """(k, 2) int: (face of ``a``, face of ``b``) with one outward normal: their sum is a
    flat face of the sum, built from their convex pieces (:mod:`bipcad.exact.convolution.pair_slabs`)."""
    na, nb = a.poly.face_normals, b.poly.face_normals
    out = []
    step = max(1, 4_000_000 // max(len(nb), 1))
    for s in range(0, len(na), step):
        i, j = np.nonzero(na[s:s + step] @ nb.T > PARALLEL)
        out.append(np.stack([i + s, j], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2), dtype=np.int64)
