"""Walls of no thickness in a Boolean's result, and how the holes they leave are
closed: faces kept twice inside the solid (two bodies that touch along a face) and
pairs of one triangle and its reverse. A frame's union takes them away: they are
rounding of an internal result, never the user's shape.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.triangles import row_groups
from bipcad.core.weld import identical_rows

__all__ = ["drop_sheets", "drop_walls"]


def drop_sheets(v: np.ndarray, tri: np.ndarray, diag: float) -> np.ndarray:
    """The triangles less the walls inside the solid: where bodies that only touch along
    a face meet (two kept combinations side by side, with a slab over both), the Boolean
    can keep that face twice, triangulated two ways. Candidates are triangles whose plane
    also holds a triangle facing the other way; one is a wall when the solid lies on both
    of its sides (winding number at a point just off each side).

    Parameters
    ----------
    v : (n, 3) float
    tri : (m, 3) int
    diag : float
        The size of the solid (the step off each side is 1e-6 of it).

    Returns
    -------
    (k, 3) int
        The triangles kept, the holes the dropped ones leave joined up.
    """
    from bipcad.core.triangles import winding_numbers as winding_number

    if len(tri) == 0:
        return tri
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    ok = area > 1e-12 * diag * diag  # a sliver's normal is rounding: it never makes a plane two-sided
    n = np.zeros_like(cross)
    n[ok] = cross[ok] / area[ok, None]
    # a plane without its side: the normal up to sign and the offset, rounded to the tolerance
    sign = np.where((n[:, 0] > 1e-9) | ((np.abs(n[:, 0]) <= 1e-9) & ((n[:, 1] > 1e-9) |
                    ((np.abs(n[:, 1]) <= 1e-9) & (n[:, 2] > 0)))), 1.0, -1.0)
    un = n * sign[:, None]
    off = np.einsum("ij,ij->i", un, a)
    key = np.column_stack([np.round(un * 1e7), np.round(off / (1e-7 * diag))]).astype(np.int64)
    plane = identical_rows(key)[2]
    both = np.zeros(plane.max() + 1, dtype=np.int8)
    np.bitwise_or.at(both, plane[ok & (sign > 0)], 1)
    np.bitwise_or.at(both, plane[ok & (sign < 0)], 2)
    cand = np.flatnonzero(ok & (both[plane] == 3))
    if len(cand) == 0:
        return tri
    centre = (a[cand] + b[cand] + c[cand]) / 3.0
    step = 1e-6 * diag
    out = winding_number(v, tri, centre + step * n[cand])
    back = winding_number(v, tri, centre - step * n[cand])
    wall = np.zeros(len(tri), dtype=bool)
    wall[cand[(out > 0.5) & (back > 0.5)]] = True
    if not wall.any():
        return tri
    return _joined(v, tri, wall)


def _joined(v: np.ndarray, tri: np.ndarray, gone: np.ndarray) -> np.ndarray:
    """The triangles not ``gone``, the holes they leave closed: each edge left open is
    joined to the open edge that runs the other way between the same two points (the
    Boolean keeps a point twice where a surface touches itself, so the two sides of a
    removed wall can name different vertices). Only those vertices are joined: a point
    where the solid touches itself elsewhere keeps its two vertices, so no edge ends up
    with four triangles. Where open edges do not pair up one to one, every vertex of
    the gone triangles is joined to one index per point instead."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    group = identical_rows(v)[2]
    kept = tri[~gone]
    he = np.stack([kept, np.roll(kept, -1, axis=1)], axis=-1).reshape(-1, 2)
    n = len(v)
    code = he[:, 0] * n + he[:, 1]
    open_ = ~np.isin(code, he[:, 1] * n + he[:, 0])
    o = he[open_]
    if len(o) == 0:
        return kept
    pos = group[o[:, 0]] * n + group[o[:, 1]]
    back = group[o[:, 1]] * n + group[o[:, 0]]
    order = np.argsort(pos, kind="stable")
    i = np.searchsorted(pos[order], back)
    found = (i < len(o)) & (pos[order][np.minimum(i, len(o) - 1)] == back)
    unique = len(np.unique(pos)) == len(pos)
    if not (found.all() and unique):
        return _joined_by_point(v, kept, tri[gone], group)
    j = order[i]
    a = np.r_[o[:, 0], o[:, 1]]
    b = np.r_[o[j, 1], o[j, 0]]
    _, label = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
    first = np.full(label.max() + 1, n, dtype=np.int64)
    np.minimum.at(first, label, np.arange(n))
    return _proper(first[label][kept])


def _proper(tri: np.ndarray) -> np.ndarray:
    """The triangles less those that joining left with a vertex twice: slivers of no
    area whose two half-edges on the same pair of vertices cancel."""
    same = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0])
    return tri[~same] if same.any() else tri


def _joined_by_point(v: np.ndarray, kept: np.ndarray, gone: np.ndarray, group: np.ndarray) -> np.ndarray:
    """``kept`` with every vertex of the ``gone`` triangles joined to the smallest index
    at its point."""
    first = np.empty(group.max() + 1, dtype=np.int64)
    first[group[::-1]] = np.arange(len(v))[::-1]  # the smallest index at each point
    rep = np.arange(len(v))
    moved = np.unique(gone)
    rep[moved] = first[group[moved]]
    return _proper(rep[kept])


def drop_walls(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """The triangles less every pair of one triangle and its reverse, where the two may
    name different vertices at the same point (a wall's two sides: the Boolean keeps
    a vertex twice where a surface touches itself). The vertices of the walls taken
    away are joined to one index per point, so the faces around them close again."""
    welded = identical_rows(v)[2][tri]
    group, counts = row_groups(np.sort(welded, axis=1))
    wall = counts[group] > 1
    return _joined(v, tri, wall) if wall.any() else tri
