"""Minkowski sum of convex planar features sharing one normal.

For a normal ``n`` the face of ``S = sum w_i P_i`` is ``sum w_i F_i(n)``,
where ``F_i(n)`` is the face, edge or vertex of ``P_i`` extreme in ``n``
(docs/design.md, section 2). All of them lie in planes perpendicular to ``n``, so the
sum is a 2-D Minkowski sum of convex polygons: merge their edges by angle.
Parallel edges of different controls (a box on a box) are merged into one
edge of the sum, so a sum edge never carries a vertex in its interior; the
decision depends only on the two edges' directions, so both faces that share
the edge make it the same way and the result stays closed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["planar_sum", "planar_sums"]


def _frame(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors with e1 x e2 = normal (written out: this runs once per face)."""
    x, y, z = normal
    if abs(x) < 0.9:  # normal x (1, 0, 0)
        e1 = np.array([0.0, z, -y])
    else:  # normal x (0, 1, 0)
        e1 = np.array([-z, 0.0, x])
    e1 /= np.sqrt(e1 @ e1)
    a, b, c = e1
    return e1, np.array([y * c - z * b, z * a - x * c, x * b - y * a])


def planar_sum(normal: np.ndarray, loops, points, tol: Tolerance = TOL) -> np.ndarray | None:
    """The loop of vertex tuples of ``sum_k loops[k]`` about ``normal``.

    Parameters
    ----------
    normal : (3,) float
        Unit normal; every loop lies in a plane perpendicular to it.
    loops : sequence of (m_k,) int
        One convex feature per control, counter-clockwise about ``normal``:
        a face loop, an edge ``[u, v]`` or a single vertex ``[v]``.
    points : sequence of (V_k, 3) float
        Vertex positions of each control.

    Returns
    -------
    tuples : (L, K) int or None
        The vertices of the sum polygon in counter-clockwise order, each as
        one vertex index per control; ``None`` when the sum is not a polygon
        (a point or a segment).
    """
    edges = _sorted_edge_angles(normal, loops, points)
    if edges is None:
        return None
    ang, owner, slot = edges
    # group parallel edges (equal angle within tolerance)
    groups = np.split(np.arange(len(ang)), np.flatnonzero(np.diff(ang) > tol.angle) + 1)
    if len(groups) < 3:
        return None
    return _corner_tuples(loops, owner, slot, groups)


def _sorted_edge_angles(normal: np.ndarray, loops, points):
    """Every edge of the loops of two or more vertices, sorted by angle about
    ``normal`` from the middle of the widest gap (no edge sits at the seam).

    Returns
    -------
    ang, owner, slot : (E,) float, int, int, or None where no loop has an edge
        Each edge's angle, its loop and its position in that loop.
    """
    e1, e2 = _frame(normal)
    ang, owner, slot = [], [], []
    for k, lp in enumerate(loops):
        m = len(lp)
        if m < 2:
            continue
        p = points[k][lp]
        d = p[np.r_[1:m, 0]] - p
        ang.append(np.arctan2(d @ e2, d @ e1))
        owner.append(np.full(m, k))
        slot.append(np.arange(m))
    if not ang:
        return None
    ang = np.concatenate(ang)
    s = np.sort(ang)
    gaps = np.diff(np.concatenate([s, s[:1] + 2 * np.pi]))
    g = int(gaps.argmax())
    ang = np.mod(ang - (s[g] + 0.5 * gaps[g]), 2 * np.pi)
    order = np.argsort(ang, kind="stable")
    return ang[order], np.concatenate(owner)[order], np.concatenate(slot)[order]


def _corner_tuples(loops, owner: np.ndarray, slot: np.ndarray, groups: list[np.ndarray]) -> np.ndarray:
    """(len(groups), K) int: the vertex of each loop at each corner, walking the
    edge groups in angular order (a corner's vertex of loop ``k`` is the tail
    of ``k``'s next edge)."""
    # each loop starts at the tail of its edge with the smallest angle
    current = np.array([lp[0] for lp in loops], dtype=np.int64)
    for k, lp in enumerate(loops):
        mine = np.flatnonzero(owner == k)
        if len(mine):
            current[k] = lp[slot[mine[0]]]
    out = np.empty((len(groups), len(loops)), dtype=np.int64)
    for i, grp in enumerate(groups):
        out[i] = current
        for j in grp:
            k = owner[j]
            lp = loops[k]
            current[k] = lp[(slot[j] + 1) % len(lp)]
    return out


def planar_sums(normals: np.ndarray, features, points, tol: Tolerance = TOL) -> tuple[np.ndarray, np.ndarray]:
    """:func:`planar_sum` of many faces at once (the same rule, the same tolerance).

    All edges of all faces are sorted once by (face, angle); the vertex of
    control ``k`` at a corner of the sum is the tail of ``k``'s first edge at
    or after that corner's angle, i.e. ``k``'s first vertex advanced by the
    number of ``k``'s edges before the corner: a running count per control.

    Parameters
    ----------
    normals : (R, 3) float
        Unit normal of each face of the sum.
    features : sequence of (flat, offset), one per control
        ``flat[offset[r]:offset[r + 1]]`` (int) is control ``k``'s feature at
        face ``r``, counter-clockwise about its normal: a face loop, an edge
        ``[u, v]`` or a single vertex ``[v]`` (never empty).
    points : sequence of (V_k, 3) float

    Returns
    -------
    tuples : (L, K) int
        The corners of every face that is a polygon, face after face, each
        counter-clockwise, as one vertex index per control.
    sizes : (R,) int
        Corners of each face; 0 where the sum is not a polygon (a point or a
        segment).
    """
    R = len(normals)
    e1, e2 = _frames(normals)
    table = _FeatureTable.of(features, points)
    row, ang, owner, slot = _edge_angles(e1, e2, table)
    order = np.lexsort((ang, row))
    row, ang, owner, slot = row[order], ang[order], owner[order], slot[order]
    ang = _from_widest_gap(row, ang, R)
    order = np.lexsort((ang, row))  # rows stay together: only the order within a row changes
    ang, owner, slot = ang[order], owner[order], slot[order]
    head = np.ones(len(row), dtype=bool)  # first edge of a corner group
    head[1:] = (row[1:] != row[:-1]) | (np.diff(ang) > tol.angle)
    sizes = np.bincount(row[head], minlength=R)
    sizes[sizes < 3] = 0
    corner = head & (sizes[row] > 0)
    return _corner_vertices(table, row, owner, slot, corner), sizes


@dataclass(frozen=True)
class _FeatureTable:
    """The features of all controls at all faces in one CSR table, control after control.

    Attributes
    ----------
    flat : (L,) int, vertex indices local to each control
    start, size : (R, K) int, where control ``k``'s feature at face ``r`` is in ``flat``, and its length
    points : (sum V_k, 3) float, all controls' vertices
    vertex_base : (L,) int, where the control of each entry of ``flat`` starts in ``points``
    """

    flat: np.ndarray
    start: np.ndarray
    size: np.ndarray
    points: np.ndarray
    vertex_base: np.ndarray

    @classmethod
    def of(cls, features, points) -> "_FeatureTable":
        flat_base = np.cumsum([0] + [len(f) for f, _ in features])
        start = np.stack([offset[:-1] + base for (_, offset), base in zip(features, flat_base)], axis=1)
        size = np.stack([np.diff(offset) for _, offset in features], axis=1)
        vbase = np.cumsum([0] + [len(p) for p in points])[:-1]
        vertex_base = np.repeat(vbase, np.diff(flat_base))
        return cls(np.concatenate([f for f, _ in features]), start, size, np.concatenate(points), vertex_base)


def _frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_frame` of each row: (R, 3) e1 and e2 with ``e1 x e2 = normal``."""
    x, y, z = normals.T
    use_x = np.abs(x) < 0.9
    e1 = np.where(use_x[:, None], np.stack([np.zeros_like(x), z, -y], axis=1), np.stack([-z, np.zeros_like(x), x], axis=1))
    e1 /= np.sqrt(np.einsum("ij,ij->i", e1, e1))[:, None]
    a, b, c = e1.T
    return e1, np.stack([y * c - z * b, z * a - x * c, x * b - y * a], axis=1)


def _edge_angles(e1, e2, table: _FeatureTable):
    """Every edge of every feature (a loop of m >= 2 vertices has m edges, the
    last one back to the start): its face, angle in the face's frame, control
    and position in the loop; control after control, face after face.

    Returns
    -------
    row, ang, owner, slot : (E,) arrays
    """
    R, K = table.size.shape
    m = table.size.T.ravel()  # control-major, as the flat table
    r = np.repeat(np.tile(np.arange(R), K), m)
    owner = np.repeat(np.arange(K), table.size.sum(axis=0))
    pos = np.arange(len(table.flat))
    first = np.repeat(table.start.T.ravel(), m)
    within = pos - first
    mr = np.repeat(m, m)
    keep = mr >= 2
    r, pos, within, first, mr, owner = r[keep], pos[keep], within[keep], first[keep], mr[keep], owner[keep]
    nxt = first + (within + 1) % mr
    vertex = table.flat + table.vertex_base
    d = table.points[vertex[nxt]] - table.points[vertex[pos]]
    ang = np.arctan2(np.einsum("ij,ij->i", d, e2[r]), np.einsum("ij,ij->i", d, e1[r]))
    return r, ang, owner, within


def _from_widest_gap(row: np.ndarray, ang: np.ndarray, n_rows: int) -> np.ndarray:
    """Angles (sorted within each row) measured from the middle of each row's
    widest gap, in [0, 2 pi): no group of parallel edges straddles the seam."""
    start = np.searchsorted(row, np.arange(n_rows))
    stop = np.searchsorted(row, np.arange(n_rows), side="right")
    gap = np.empty(len(ang))
    gap[:-1] = ang[1:] - ang[:-1]
    has = stop > start
    last = stop[has] - 1
    gap[last] = ang[start[has]] + 2 * np.pi - ang[last]  # from a row's last edge round to its first
    widest = np.zeros(n_rows, dtype=np.int64)
    rows_with = np.flatnonzero(has)
    if len(rows_with):
        top = np.zeros(n_rows)
        top[rows_with] = np.maximum.reduceat(gap, start[rows_with])
        at = np.flatnonzero(gap >= top[row])  # the first widest gap of each row
        widest[rows_with] = at[np.searchsorted(row[at], rows_with)]
    origin = ang[widest] + 0.5 * gap[widest]
    return np.mod(ang - origin[row], 2 * np.pi)


_BATCH_CORNERS = 1 << 14  # (edges x controls) up to which all controls are counted at once


def _corner_vertices(table: _FeatureTable, row, owner, slot, corner) -> np.ndarray:
    """(C, K) int: each control's vertex at every corner: its first edge's tail (in
    the row's angular order) advanced by the number of its edges before the corner.

    All controls at once for few edges (fewer calls); control by control for
    many (2-D running counts along the long axis cost twice as much as K 1-D ones).
    """
    R, K = table.size.shape
    row_start = np.minimum(np.searchsorted(row, np.arange(R)), max(len(row) - 1, 0))
    r = row[corner]
    if len(row) * K > _BATCH_CORNERS:
        return np.stack([_control_corners(table, k, row, owner == k, slot, row_start, corner) for k in range(K)],
                        axis=1)
    mine = owner[:, None] == np.arange(K)
    before = np.cumsum(mine, axis=0) - mine  # k's edges before each element, over all rows
    count = before - before[row_start][row]
    # the slot of k's first edge in each row (k's loop starts there)
    first_slot = np.zeros((R, K), dtype=np.int64)
    at, k = np.nonzero(mine & (count == 0))
    first_slot[row[at], k] = slot[at]
    mk = table.size[r]
    within = np.where(mk >= 2, (first_slot[r] + count[corner]) % np.maximum(mk, 1), 0)
    return table.flat[table.start[r] + within]


def _control_corners(table: _FeatureTable, k: int, row, mine, slot, row_start, corner) -> np.ndarray:
    """(C,) int: :func:`_corner_vertices` of control ``k`` alone (``mine``: (E,) bool, its edges)."""
    before = np.cumsum(mine) - mine
    count = before - before[row_start][row]
    first_slot = np.zeros(len(row_start), dtype=np.int64)
    is_first = mine & (count == 0)
    first_slot[row[is_first]] = slot[is_first]
    r = row[corner]
    mk = table.size[r, k]
    within = np.where(mk >= 2, (first_slot[r] + count[corner]) % np.maximum(mk, 1), 0)
    return table.flat[table.start[r, k] + within]
