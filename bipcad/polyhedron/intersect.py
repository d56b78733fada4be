"""Self-intersection and overlapping shells of closed triangle meshes.

A closed, consistently oriented, manifold triangle mesh is the boundary of a
solid only when no two of its triangles cross and its shells nest properly.
These functions find what breaks that:

* :func:`crossing_triangles` — pairs of triangles that properly cross: each
  has corners more than ``tol`` on both sides of the other's plane, and where
  they meet the planes' common line their segments overlap by more than
  ``tol`` (an edge of one passes through the other, or two edges pass through
  each other where faces are split by diagonals). Exactly touching CAD faces
  (a vertex or an edge on another face, coplanar faces) do not count. Broad
  phase: an R-tree (rtree, bulk loaded from numpy, bulk queried with the
  boxes of Morton-ordered groups of triangles); narrow phase: the interval
  test on every candidate pair, vectorised.
* :func:`shells` — the shell (edge-connected component) of every triangle.
* :func:`shell_problems` — shells that nest wrongly: a solid inside a solid
  (same orientation), or an inward (cavity) shell inside no solid. The test
  is the winding number of the other shells at a point of each shell
  (signed solid angles, Van Oosterom–Strackee).
* :func:`union_shells` — the union of the bodies (outward shells with their
  cavities), by one manifold3d batch union, for ``union_bodies=True``.

All take ``vertices : (n, 3) float`` and ``triangles : (m, 3) int`` and are
pure numpy functions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.triangles import winding_numbers

__all__ = ["crossing_triangles", "shells", "shell_problems", "ShellProblem", "union_shells"]

_GROUP = 16       # triangles per R-tree query (see _candidate_pairs)
_BATCH = 32768    # triangles per batch of queries (bounds memory, allows an early exit)


# ---------------------------------------------------------------- crossings


def crossing_triangles(vertices, triangles, tol: float, max_pairs: int | None = None) -> np.ndarray:
    """Pairs of triangles that properly cross.

    A pair counts when each triangle has corners more than ``tol`` on both
    sides of the other's plane and the two segments in which they meet the
    other's plane overlap, on the planes' common line, by more than ``tol``:
    an edge of one passes through the interior of the other (or through one
    of its edges, where a face is split by a diagonal). Pairs sharing a
    vertex are not tested; coplanar and merely touching triangles (a vertex
    or an edge lying on the other) do not count.

    Cost: near-linear, about 9 us of CPU per triangle (100k triangles: 0.9 s
    of CPU on this machine).

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    tol : float
        Length (model units) below which a crossing is a touch.
    max_pairs : int, optional
        Stop once this many pairs are found (``1`` answers "is there a
        crossing, and which two triangles?"). The pairs returned are then
        some of the crossings, not necessarily the first in order.

    Returns
    -------
    pairs : (k, 2) int64
        ``i < j``, sorted by ``(i, j)``; at most ``max_pairs`` rows.
    """
    v = np.asarray(vertices, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    m = len(tri)
    if m < 2:
        return np.zeros((0, 2), dtype=np.int64)
    tol = float(tol)
    # about the centre: coordinates far from the origin keep their digits
    v = v - 0.5 * (v.min(axis=0) + v.max(axis=0))
    p = v[tri]                                       # (m, 3, 3) corners
    lo, hi = p.min(axis=1), p.max(axis=1)
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(normal, axis=1)
    ok = length > 0                                  # zero-area triangles cannot be crossed through
    normal[ok] /= length[ok, None]

    found = []
    n_found = 0
    for a, b in _candidate_pairs(tri, lo, hi):
        hit = _pairs_cross(p, normal, ok, a, b, tol)
        if hit.any():
            found.append(np.stack([a[hit], b[hit]], axis=1))
            n_found += int(hit.sum())
            if max_pairs is not None and n_found >= max_pairs:
                break
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.concatenate(found)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs[:max_pairs] if max_pairs is not None else pairs


def _candidate_pairs(tri, lo, hi, group: int = _GROUP):
    """Pairs ``(a, b)``, ``a < b``, of triangles whose boxes overlap and that share no
    vertex, in batches.

    The R-tree holds every triangle's box; it is queried with the boxes of
    groups of ``group`` triangles consecutive along a Morton curve (so close
    together), and the group's members are then matched to the answers box
    by box in numpy. One query per group instead of one per triangle: an
    rtree query costs ~15 us, which for 100k triangles would be the whole
    budget.

    Yields
    ------
    a, b : (k,) int64
    """
    from rtree import index

    m = len(tri)
    prop = index.Property(dimension=3, leaf_capacity=16, index_capacity=16)
    tree = index.Index((np.arange(m, dtype=np.int64), lo, hi), properties=prop)
    order = np.argsort(_morton(0.5 * (lo + hi)), kind="stable")
    n_g = -(-m // group)
    members = np.full(n_g * group, -1, dtype=np.int64)
    members[:m] = order
    members = members.reshape(n_g, group)
    starts = np.arange(0, m, group)
    g_lo = np.minimum.reduceat(lo[order], starts, axis=0)
    g_hi = np.maximum.reduceat(hi[order], starts, axis=0)
    # the member-against-answer box test, on float32 boxes rounded outwards (half the memory traffic)
    box = np.hstack([_round32(lo, -np.inf), _round32(hi, np.inf)])
    per_batch = max(1, _BATCH // group)
    for s in range(0, n_g, per_batch):
        e = min(n_g, s + per_batch)
        ids, counts = tree.intersection_v(g_lo[s:e], g_hi[s:e])
        rows = np.repeat(np.arange(s, e, dtype=np.int64), counts.astype(np.int64))
        a = members[rows]                              # (r, group): each answer against every member
        b = np.broadcast_to(ids[:, None], a.shape)
        keep = (a >= 0) & (a < b)
        a, b = a[keep], b[keep]
        ba, bb = box[a], box[b]
        keep = np.all((ba[:, :3] <= bb[:, 3:]) & (bb[:, :3] <= ba[:, 3:]), axis=1)
        a, b = a[keep], b[keep]
        shared = (tri[a][:, :, None] == tri[b][:, None, :]).any(axis=(1, 2))
        if (~shared).any():
            yield a[~shared], b[~shared]


def _round32(x: np.ndarray, towards: float) -> np.ndarray:
    """float32 copy of ``x`` with every entry rounded towards ``towards`` (a conservative box)."""
    y = x.astype(np.float32)
    off = (y > x) if towards < 0 else (y < x)
    y[off] = np.nextafter(y[off], np.float32(towards))
    return y


def _morton(points: np.ndarray) -> np.ndarray:
    """(n,) uint64 Morton codes of points, 21 bits per axis over their bounding box."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    q = ((points - lo) / span * (2 ** 21 - 1)).astype(np.uint64)
    code = np.zeros(len(points), dtype=np.uint64)
    for k in range(3):
        x = q[:, k]
        x = (x | (x << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
        x = (x | (x << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
        x = (x | (x << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
        x = (x | (x << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
        x = (x | (x << np.uint64(2))) & np.uint64(0x1249249249249249)
        code |= x << np.uint64(k)
    return code


def _pairs_cross(p, normal, ok, a, b, tol) -> np.ndarray:
    """(k,) bool: triangles ``a[i]`` and ``b[i]`` properly cross.

    Each must have corners more than ``tol`` on both sides of the other's
    plane, and the two segments in which they meet the other's plane (on the
    planes' common line) must overlap by more than ``tol``. This is the
    interval test of Moller (1997) with a tolerance; it also catches an edge
    that passes exactly through the other's edge (two faces split by
    diagonals that cross at the diagonals), where no edge passes through a
    triangle's interior.

    ``p`` : (m, 3, 3) corners, ``normal`` : (m, 3) unit normals, ``ok`` :
    (m,) non-degenerate.
    """
    out = np.zeros(len(a), dtype=bool)
    good = ok[a] & ok[b]
    a, b = a[good], b[good]
    if len(a) == 0:
        return out
    origin = p[b, 0]                                 # work about one corner: small numbers
    pa = p[a] - origin[:, None, :]                   # (k, 3, 3)
    pb = p[b] - origin[:, None, :]
    na, nb = normal[a], normal[b]
    da = np.einsum("kij,kj->ki", pa, nb)             # a's corners against b's plane
    db = np.einsum("kij,kj->ki", pb, na) - np.einsum("kj,kj->k", pa[:, 0], na)[:, None]
    sa = np.where(da > tol, 1, np.where(da < -tol, -1, 0))
    sb = np.where(db > tol, 1, np.where(db < -tol, -1, 0))
    both = (sa.max(axis=1) > 0) & (sa.min(axis=1) < 0) & (sb.max(axis=1) > 0) & (sb.min(axis=1) < 0)
    if not both.any():
        return out
    idx = np.flatnonzero(both)
    direction = np.cross(na[idx], nb[idx])
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    lo_a, hi_a = _interval(pa[idx], da[idx], sa[idx], direction)
    lo_b, hi_b = _interval(pb[idx], db[idx], sb[idx], direction)
    cross = np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b) > tol
    hit = np.zeros(len(a), dtype=bool)
    hit[idx[cross]] = True
    out[np.flatnonzero(good)] = hit
    return out


def _interval(corners, d, s, direction):
    """Where a triangle meets the other's plane, as an interval along ``direction``.

    ``corners`` : (k, 3, 3), ``d`` : (k, 3) signed distances to the plane, ``s``
    : (k, 3) their signs (0 within the tolerance), ``direction`` : (k, 3).
    Returns lo, hi : (k,) float.
    """
    t = np.einsum("kij,kj->ki", corners, direction)  # the corners along the line
    t_next, d_next, s_next = (np.roll(x, -1, axis=1) for x in (t, d, s))
    on_edge = s * s_next < 0                         # edges whose ends are on opposite sides
    lam = np.divide(d, d - d_next, out=np.zeros_like(d), where=on_edge)
    t_edge = t + lam * (t_next - t)
    on_vertex = s == 0                               # corners within the tolerance of the plane
    cand = np.concatenate([t_edge, t], axis=1)
    mask = np.concatenate([on_edge, on_vertex], axis=1)
    lo = np.where(mask, cand, np.inf).min(axis=1)
    hi = np.where(mask, cand, -np.inf).max(axis=1)
    return lo, hi


# ---------------------------------------------------------------- shells


def shells(triangles, n_vertices: int) -> np.ndarray:
    """The shell of every triangle: connected components through shared edges.

    Parameters
    ----------
    triangles : (m, 3) int
    n_vertices : int

    Returns
    -------
    labels : (m,) int64
        ``0 .. s - 1``, numbered in the order of each shell's first triangle.
        Shells meeting only at a vertex are separate.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    tri = np.asarray(triangles, dtype=np.int64)
    m = len(tri)
    if m == 0:
        return np.zeros(0, dtype=np.int64)
    u = tri.ravel()
    w = tri[:, [1, 2, 0]].ravel()
    key = np.minimum(u, w) * int(n_vertices) + np.maximum(u, w)
    owner = np.repeat(np.arange(m, dtype=np.int64), 3)
    order = np.argsort(key, kind="stable")
    ks, os_ = key[order], owner[order]
    same = ks[1:] == ks[:-1]                         # consecutive half-edges of one edge: link their triangles
    graph = coo_matrix((np.ones(int(same.sum())), (os_[:-1][same], os_[1:][same])), shape=(m, m))
    _, raw = connected_components(graph, directed=False)
    # renumber by first appearance
    _, first = np.unique(raw, return_index=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[raw]


@dataclass(frozen=True)
class ShellProblem:
    """A shell that does not bound the solid properly.

    Attributes
    ----------
    shell : int
        The shell's label (see :func:`shells`).
    kind : str
        ``"nested"``: an outward shell inside solid material (a solid inside a
        solid, its volume counted twice), or an inward shell inside a cavity;
        ``"cavity outside"``: an inward shell inside no solid.
    containers : tuple of int
        The shells it lies inside (empty for ``"cavity outside"``).
    triangle : int
        One triangle of the shell, to name in a message.
    message : str
        The problem in words.
    """

    shell: int
    kind: str
    containers: tuple
    triangle: int
    message: str


def shell_problems(vertices, triangles, labels, tol: float) -> list:
    """Shells that nest wrongly, for meshes whose shells do not cross.

    For each shell ``B``, ``W`` is the winding number of all other shells at a
    point of ``B``. On ``B``'s outer side the solid's winding number is ``W``,
    on its inner side ``W + 1`` (``B`` outward) or ``W - 1`` (``B`` inward);
    both must be 0 or 1. So an outward shell must lie in empty space
    (``W = 0``: outside every body, or inside a cavity), an inward shell in
    material (``W = 1``). A valid solid with a cavity (outer outward, inner
    inward) has no problem; a cube inside a cube, both outward, has one.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    labels : (m,) int
        From :func:`shells`.
    tol : float
        Points within ``tol`` of another shell (touching shells) are not used.

    Returns
    -------
    list of ShellProblem
        Empty when the shells nest properly.
    """
    v = np.asarray(vertices, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    labels = np.asarray(labels, dtype=np.int64)
    if len(tri) == 0:
        return []
    v = v - 0.5 * (v.min(axis=0) + v.max(axis=0))
    n_s = int(labels.max()) + 1
    groups = [np.flatnonzero(labels == s) for s in range(n_s)]
    vol = np.array([_signed_volume(v, tri[g]) for g in groups])
    lo = np.array([v[tri[g]].reshape(-1, 3).min(axis=0) for g in groups])
    hi = np.array([v[tri[g]].reshape(-1, 3).max(axis=0) for g in groups])
    problems = []
    for s in range(n_s):
        W, containers = _winding_around(v, tri, groups, s, lo, hi, tol)
        problem = _nesting_problem(s, int(groups[s][0]), vol[s] > 0, W, containers)
        if problem is not None:
            problems.append(problem)
    return problems


def _winding_around(v, tri, groups: list, s: int, lo, hi, tol: float):
    """The winding number ``W`` of the shells other than ``s`` at shell ``s`` (the majority
    over points of ``s`` not on another shell), and the shells that make it.

    Parameters
    ----------
    v : (n, 3) float
    tri : (m, 3) int
    groups : list of (k,) int, the triangles of each shell
    s : int
    lo, hi : (S, 3) float, the bounding box of each shell
    tol : float, points this close to another shell's box are tested against it

    Returns
    -------
    W : int
    containers : tuple of int, the shells whose winding number is nonzero at a point of ``s`` with ``W``
    """
    n_s = len(groups)
    pts, _ = _sample_points(v, tri, groups[s])
    w = np.zeros((n_s, len(pts)))
    for o in range(n_s):
        if o == s:
            continue
        near = np.all((pts >= lo[o] - tol) & (pts <= hi[o] + tol), axis=1)
        if near.any():
            w[o, near] = winding_numbers(v, tri[groups[o]], pts[near])
    total = w.sum(axis=0)
    clean = np.abs(total - np.round(total)) < 0.25   # points on another shell give halves
    if not clean.any():
        clean[:] = True
    # the majority over the usable points
    vals, cnt = np.unique(np.round(total[clean]).astype(np.int64), return_counts=True)
    W = int(vals[np.argmax(cnt)])
    col = np.flatnonzero(clean)[0] if W == 0 else np.flatnonzero(clean & (np.round(total) == W))[0]
    return W, tuple(int(o) for o in np.flatnonzero(np.abs(w[:, col]) > 0.5))


def _nesting_problem(s: int, first: int, outward: bool, W: int, containers: tuple) -> ShellProblem | None:
    """The problem of shell ``s`` (``first``: one of its triangles) at winding number ``W``
    of the other shells, or None when it nests properly."""
    plural = "s" if len(containers) > 1 else ""
    if outward and W != 0:
        kind = "nested"
        msg = (f"shell {s} (triangle {first}) lies inside shell{plural} {', '.join(map(str, containers))} with the "
               "same orientation: a solid inside a solid, its volume counted twice")
    elif not outward and W == 0:
        kind = "cavity outside"
        msg = (f"shell {s} (triangle {first}) faces inward (a cavity) but lies inside no "
               "solid: a cavity outside the solid, or an inside-out body")
    elif not outward and W != 1:
        kind = "nested"
        msg = (f"shell {s} (triangle {first}) faces inward (a cavity) but lies inside a "
               f"cavity of shell{plural} {', '.join(map(str, containers))}")
    else:
        return None
    return ShellProblem(s, kind, containers if kind == "nested" else (), first, msg)


def _signed_volume(v, tri) -> float:
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _sample_points(v, tri, group, n: int = 8):
    """Centroids of the ``n`` largest triangles of a shell and of ``n`` spread over it."""
    p = v[tri[group]]
    area = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    pick = np.unique(np.concatenate([np.argsort(-area, kind="stable")[:n],
                                     np.linspace(0, len(group) - 1, min(n, len(group))).astype(np.int64)]))
    pick = pick[area[pick] > 0] if (area[pick] > 0).any() else pick
    return p[pick].mean(axis=1), group[pick]


# ---------------------------------------------------------------- union


def union_shells(vertices, triangles, labels) -> tuple[np.ndarray, np.ndarray]:
    """The union of the bodies of a multi-body mesh, by one manifold3d batch union.

    A body is an outward shell with the inward shells (cavities) it holds
    (each cavity goes with the smallest outward shell around it); cavities
    inside no outward shell are dropped.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    labels : (m,) int
        From :func:`shells`.

    Returns
    -------
    vertices : (V, 3) float
    triangles : (T, 3) int64
    """
    from bipcad.core.manifold import union_arrays

    v = np.asarray(vertices, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    labels = np.asarray(labels, dtype=np.int64)
    n_s = int(labels.max()) + 1 if len(labels) else 0
    groups = [np.flatnonzero(labels == s) for s in range(n_s)]
    vc = v - 0.5 * (v.min(axis=0) + v.max(axis=0))
    vol = np.array([_signed_volume(vc, tri[g]) for g in groups])
    outer = [s for s in range(n_s) if vol[s] > 0]
    members = {s: [s] for s in outer}
    for s in range(n_s):
        if vol[s] > 0:
            continue
        pts, _ = _sample_points(vc, tri, groups[s])
        around = [o for o in outer if np.median(winding_numbers(vc, tri[groups[o]], pts)) > 0.5]
        if around:
            members[min(around, key=lambda o: vol[o])].append(s)
    bodies = []
    for s in outer:
        t = tri[np.concatenate([groups[k] for k in members[s]])]
        used, inv = np.unique(t, return_inverse=True)
        bodies.append((v[used], inv.reshape(-1, 3)))
    if not bodies:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return union_arrays(bodies)
