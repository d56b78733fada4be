"""Minkowski sum of convex planar features sharing one normal.

For a normal ``n`` the face of ``S = sum w_i P_i`` is ``sum w_i F_i(n)``,
where ``F_i(n)`` is the face, edge or vertex of ``P_i`` extreme in ``n``
(DESIGN section 2). All of them lie in planes perpendicular to ``n``, so the
sum is a 2-D Minkowski sum of convex polygons: merge their edges by angle.
Parallel edges of different controls (a box on a box) are merged into one
edge of the sum, so a sum edge never carries a vertex in its interior; the
decision depends only on the two edges' directions, so both faces that share
the edge make it the same way and the result stays closed.
"""
from __future__ import annotations

import numpy as np

from .tolerance import TOL, Tolerance

__all__ = ["planar_sum"]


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
    e1, e2 = _frame(normal)
    K = len(loops)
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
    start = np.array([lp[0] for lp in loops], dtype=np.int64)
    if not ang:
        return None
    ang = np.concatenate(ang)
    owner = np.concatenate(owner)
    slot = np.concatenate(slot)
    # put the angular origin in the widest gap so that no edge sits at the seam
    s = np.sort(ang)
    gaps = np.diff(np.concatenate([s, s[:1] + 2 * np.pi]))
    g = int(gaps.argmax())
    origin = s[g] + 0.5 * gaps[g]
    ang = np.mod(ang - origin, 2 * np.pi)
    order = np.argsort(ang, kind="stable")
    ang, owner, slot = ang[order], owner[order], slot[order]
    # each loop starts at the tail of its edge with the smallest angle
    current = start.copy()
    for k, lp in enumerate(loops):
        mine = np.flatnonzero(owner == k)
        if len(mine):
            current[k] = lp[slot[mine[0]]]
    # group parallel edges (equal angle within tolerance)
    breaks = np.flatnonzero(np.diff(ang) > tol.angle) + 1
    groups = np.split(np.arange(len(ang)), breaks)
    if len(groups) < 3:
        return None
    out = np.empty((len(groups), K), dtype=np.int64)
    for i, grp in enumerate(groups):
        out[i] = current
        for j in grp:
            k = owner[j]
            lp = loops[k]
            current[k] = lp[(slot[j] + 1) % len(lp)]
    return out
