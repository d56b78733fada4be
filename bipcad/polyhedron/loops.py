"""The boundary loops of planar faces (coplanar regions of a triangle mesh).

Loops keep every boundary vertex except those within the tolerance of the
line through the kept neighbours on the same chain (the boundary between the
same two faces), so the loaded surface stays within the tolerance of the
file's. The regions come from :func:`bipcad.polyhedron.faces.coplanar_regions`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from bipcad.polyhedron.faces import HalfEdges

__all__ = ["region_loops"]


@dataclass(frozen=True)
class _Loops:
    """Every loop of every face, loop after loop (face after face).

    Attributes
    ----------
    flat : (H,) int, the vertices of every loop, one loop after another
    sizes : (L,) int, the length of each loop
    owner : (L,) int, the face of each loop
    every : list of (k,) int, each loop as a view of ``flat``
    """

    flat: np.ndarray
    sizes: np.ndarray
    owner: np.ndarray
    every: list

    @property
    def starts(self) -> np.ndarray:
        """(L,) int: where each loop starts in ``flat``."""
        return np.concatenate([[0], np.cumsum(self.sizes)[:-1]]).astype(np.int64)


def region_loops(vertices: np.ndarray, triangles: np.ndarray, region: np.ndarray, tol: float,
                 half: HalfEdges | None = None) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """The boundary loops of each face, with straight-run vertices dropped.

    A vertex on the boundary of exactly two faces is dropped when it lies
    within ``tol`` of the segment between the kept vertices around it on
    that boundary (Douglas-Peucker along each chain between the same two
    faces, decided once per chain so both faces drop the same vertices).
    Vertices inside a face (on no loop) are dropped with it.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    region : (m,) int
    tol : float

    Returns
    -------
    loops_of : list of list of (k,) int
        Per face, its loops (in the caller's vertex numbers; not yet ordered
        outer first).
    kept : (n,) bool
        Vertices that stay in some loop.
    """
    v = np.asarray(vertices, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64)
    n_regions = int(region.max()) + 1
    if half is None:
        half = HalfEdges(tri, len(v))
    hregion = region[half.triangle]
    boundary = hregion != hregion[half.twin]
    # every loop, face after face (each face's loops in the order of their first half-edge)
    flat_loops, sizes, owner = _chain_loops(half.tail, hregion, half.twin, boundary, n_regions)
    loops = _Loops(flat_loops, sizes, owner, _split(flat_loops, sizes))
    dropped = _straight_run_vertices(v, tri, region, n_regions, loops, tol)
    return _shortened(loops, dropped, n_regions)


def _straight_run_vertices(v, tri, region, n_regions: int, loops: _Loops, tol: float) -> np.ndarray:
    """(n,) bool: the vertices that lie within ``tol`` of the line through their kept
    neighbours on the chain between the same two faces (:func:`_simplify` on each
    chain, once, from the face with the smaller number)."""
    n_v = len(v)
    pairs = _vertex_face_pairs(tri, region, n_regions)
    regions_at = np.bincount(pairs[:, 0], minlength=n_v)
    # a vertex met twice by one face's loops (a pinch) is a corner whatever its count
    appear = np.bincount(loops.flat, minlength=n_v)
    candidate = (regions_at == 2) & (appear == 2)
    # the two faces at each candidate vertex (pairs is sorted by vertex, then face)
    first = np.searchsorted(pairs[:, 0], np.arange(n_v))
    face_a = pairs[np.minimum(first, len(pairs) - 1), 1]
    face_b = pairs[np.minimum(first + 1, len(pairs) - 1), 1]
    dropped = np.zeros(n_v, dtype=bool)
    with_candidates = np.flatnonzero(np.add.reduceat(candidate[loops.flat], loops.starts) > 0) if loops.every else []
    for i in with_candidates:
        r, lp = loops.owner[i], loops.every[i]
        for run in _chains(lp, candidate):
            w = run[1]
            other = face_b[w] if face_a[w] == r else face_a[w]
            if other > r:  # each chain once: from the face with the smaller number
                _simplify(v, run, tol, dropped)
    return dropped


def _shortened(loops: _Loops, dropped: np.ndarray, n_regions: int):
    """The loops of each face without the ``dropped`` vertices, except in a loop that
    would keep fewer than three (a face that thin is kept exactly as its triangles
    made it).

    Returns
    -------
    loops_of : list of list of (k,) int, per face its loops
    kept : (n,) bool, the vertices that stay in some loop
    """
    every, flat_loops = loops.every, loops.flat
    kept = ~dropped
    if not dropped.any():
        loops_of = _per_face(every, loops.owner, n_regions)
    else:
        touched = np.flatnonzero(np.add.reduceat(dropped[flat_loops], loops.starts) > 0)
        changed = True
        while changed:  # a face that thin is kept exactly as its triangles made it
            changed = False
            for i in touched:
                lp = every[i]
                if np.count_nonzero(kept[lp]) < 3 and not kept[lp].all():
                    kept[lp] = True
                    changed = True
        shortened = [lp for lp in every]
        for i in touched:
            shortened[i] = every[i][kept[every[i]]]
        loops_of = _per_face(shortened, loops.owner, n_regions)
    used = np.zeros(len(dropped), dtype=bool)
    used[flat_loops[kept[flat_loops]]] = True
    return loops_of, used


def _vertex_face_pairs(tri, region, n_regions):
    """(k, 2) int: the distinct (vertex, face) incidences, sorted by vertex then face.

    One sort of a 1-D key: ``np.unique(..., axis=0)`` on the (3m, 2) rows sorts
    structured records and was the slowest step of a large load."""
    key = tri.ravel() * n_regions + np.repeat(region, 3)
    key.sort()
    keep = np.ones(len(key), dtype=bool)
    keep[1:] = key[1:] != key[:-1]
    key = key[keep]
    return np.stack([key // n_regions, key % n_regions], axis=1)


def _chains(loop, candidate):
    """Split a loop into runs between corners (non-candidate vertices), each with
    at least one interior vertex; the interior vertices of a run all lie on the
    boundary with the same other face. A loop made only of candidates is one
    closed run, split in two at its smallest vertex and the one halfway round."""
    k = len(loop)
    corners = np.flatnonzero(~candidate[loop])
    if len(corners) == 0:
        ring = np.roll(loop, -int(np.argmin(loop)))
        half_k = k // 2
        return [ring[:half_k + 1], np.concatenate([ring[half_k:], ring[:1]])]
    out = []
    for i, c in enumerate(corners):
        nxt = corners[(i + 1) % len(corners)]
        idx = np.arange(c, nxt + (k if nxt <= c else 0) + 1) % k
        if len(idx) > 2:
            out.append(loop[idx])
    return out


def _simplify(v, run, tol, dropped):
    """Douglas-Peucker: mark the interior vertices of ``run`` that lie within ``tol``
    of the segment between the vertices kept around them."""
    stack = [(0, len(run) - 1)]
    p = v[run]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = p[i], p[j]
        seg = b - a
        length2 = float(seg @ seg)
        q = p[i + 1:j] - a
        if length2 > 0:
            s = np.clip(q @ seg / length2, 0.0, 1.0)
            dist = np.linalg.norm(q - s[:, None] * seg, axis=1)
        else:
            dist = np.linalg.norm(q, axis=1)
        k = int(np.argmax(dist))
        if dist[k] <= tol:
            dropped[run[i + 1:j]] = True
        else:
            stack.append((i, i + 1 + k))
            stack.append((i + 1 + k, j))


def _chain_loops(hu, hregion, twin, boundary, n_regions):
    """Chain the boundary half-edges of each region (planar face) into loops.

    The successor of a boundary half-edge u -> v is found by turning about v
    inside the region (next half-edge of the triangle, across its twin, ...)
    until the region's boundary is met again. That stays right where a face
    touches itself at a vertex (a hole touching the outer loop), where "the
    boundary half-edge leaving v" is ambiguous.

    Parameters
    ----------
    hu : (3T,) int, the vertex each half-edge 3t+s leaves
    hregion : (3T,) int, the region of each half-edge's triangle
    twin : (3T,) int, the opposite half-edge
    boundary : (3T,) bool, half-edges whose twin is in another region

    Returns
    -------
    flat : (H,) int
        The vertices of every loop, loop after loop: region by region, a
        region's loops in the order of their first half-edge (by tail vertex),
        each from that half-edge on.
    sizes : (L,) int, the length of each loop
    owner : (L,) int, the region of each loop
    """
    def nxt(h):
        return 3 * (h // 3) + (h % 3 + 1) % 3

    hb = np.flatnonzero(boundary)
    # visit boundary half-edges by region, then by tail vertex (a stable order for loop starts)
    hb = hb[np.lexsort((hu[hb], hregion[hb]))]
    where = np.full(len(hu), -1, dtype=np.int64)
    where[hb] = np.arange(len(hb))
    c = nxt(hb)
    active = np.flatnonzero(~boundary[c])
    while len(active):  # turn about the head vertex until the region's boundary
        c[active] = nxt(twin[c[active]])
        active = active[~boundary[c[active]]]
    succ = where[c]
    order, sizes = _cycles(succ)
    owner = hregion[hb[order[np.cumsum(sizes) - sizes]]] if len(sizes) else np.zeros(0, dtype=np.int64)
    return hu[hb[order]].astype(np.int64), sizes, owner


def _split(flat: np.ndarray, sizes: np.ndarray) -> list:
    """Views of ``flat`` in consecutive pieces of ``sizes`` (``np.split`` costs several
    microseconds a piece; a slice a fraction of one)."""
    ends = np.cumsum(sizes).tolist()
    return [flat[a:b] for a, b in zip([0] + ends[:-1], ends)]


def _per_face(loops: list, owner: np.ndarray, n_regions: int) -> list:
    """The loops of each face: ``loops`` (in face order) grouped by ``owner``."""
    loops_of = [[] for _ in range(n_regions)]
    for r, lp in zip(owner.tolist(), loops):
        loops_of[r].append(lp)
    return loops_of


def _cycles(succ):
    """The cycles of a permutation, each from its smallest element.

    Parameters
    ----------
    succ : (n,) int, a permutation of ``0 .. n-1`` (the successor of each element)

    Returns
    -------
    order : (n,) int
        The elements cycle by cycle, the cycles in order of their smallest
        element, each cycle from its smallest element on along ``succ`` (the
        order of walking the elements in turn and following each unseen one's
        cycle).
    sizes : (k,) int
        The length of each cycle, in that order.

    The position of each element along its cycle comes from list ranking by
    pointer jumping (``log2`` of the longest cycle passes over the arrays), not
    from a walk per element.
    """
    n = len(succ)
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ids = np.arange(n)
    n_cycles, cycle = connected_components(coo_matrix((np.ones(n), (ids, succ)), shape=(n, n)), directed=False)
    start = np.full(n_cycles, n, dtype=np.int64)
    np.minimum.at(start, cycle, ids)
    size = np.bincount(cycle, minlength=n_cycles)
    # cut each cycle before its start: the element whose successor is the start ends the list
    jump = np.where(succ == start[cycle][succ], -1, succ)
    dist = (jump >= 0).astype(np.int64)  # steps to the end of the list, once the jumps reach it
    while True:
        live = np.flatnonzero(jump >= 0)
        if len(live) == 0:
            break
        ahead = jump[live]
        dist[live] += dist[ahead]  # reads the values of before this pass: live and ahead never
        jump[live] = jump[ahead]   # collide within one fancy assignment's source
    position = size[cycle] - 1 - dist
    order = np.argsort(start[cycle] * n + position, kind="stable")
    return order, size[np.argsort(start, kind="stable")]
