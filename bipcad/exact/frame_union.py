"""A frame of a pruned :class:`~bipcad.exact.exact_bip.ExactBIP`: the union of its kept
combinations and plateau slabs, the cells that union leaves out of ``S(t)`` filled
(:mod:`bipcad.exact.cells`), and what rounding leaves of no volume taken away.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.manifold import from_manifold, to_manifold
from bipcad.exact.cells import complement_cells, fill_cells, shells
from bipcad.exact.membership import Membership

__all__ = ["union_and_cells"]


def union_and_cells(meshes, plateaus, pieces, wholes, w):
    """The union of the kept combinations and of each plateau's slab, with the cells it
    leaves out that lie in ``S(t)`` added (:mod:`bipcad.exact.cells`).

    Parameters
    ----------
    meshes : list of ((V, 3) float, (T, 3) int)
        The frames of the kept combinations' convex BIPs.
    plateaus : list of bipcad.exact.boundary.Plateau
    pieces : list of list of convex Polyhedron
    wholes : list of ((V, 3) float, (T, 3) int) or None
        Each control as one mesh.
    w : (K,) float
        The weights of the frame.

    Returns
    -------
    vertices : (V, 3) float
    triangles : (T, 3) int
    filled : int
        The cells added.
    unsure : int
        The cells left out because no test point fits in them (thinner than the test
        depth, about 1e-6 of the frame's diagonal, everywhere near their largest faces).
    """
    import manifold3d as m3d

    lo = np.min([np.asarray(v).min(axis=0) for v, _ in meshes], axis=0)
    hi = np.max([np.asarray(v).max(axis=0) for v, _ in meshes], axis=0)
    # S(t)'s own box, from the supports (a plateau's far side may be missing from the union)
    slo = sum(wk * np.min([p.vertices.min(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    shi = sum(wk * np.max([p.vertices.max(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    lo, hi = np.minimum(lo, slo), np.maximum(hi, shi)
    centre = 0.5 * (lo + hi)
    diag = float(np.linalg.norm(hi - lo))
    solids = [to_manifold(np.asarray(v) - centre, t) for v, t in meshes]
    solids += _slabs(plateaus, w, centre)
    union = m3d.Manifold.batch_boolean(solids, m3d.OpType.Add)
    tiny = 1e-12 * diag ** 3
    uv, ut = from_manifold(union)
    _, volumes = shells(uv, ut)
    filled = unsure = 0
    if np.any(volumes < -tiny):  # cavities: each is in S(t) or not, one test each
        margin = 0.02 * diag
        cells, _ = complement_cells(union, lo - centre - margin, hi - centre + margin, tiny)
        if cells:
            depth = _DEPTH * diag
            member = Membership(pieces, wholes, w, centre, 1e-3 * depth)
            union, filled, unsure = fill_cells(union, cells, member, depth)
            uv, ut = from_manifold(union)
    v, tri = _without_slivers(uv, ut, tiny, diag)
    return v + centre, tri, filled, unsure


def _without_slivers(v: np.ndarray, tri: np.ndarray, tiny: float, diag: float) -> tuple[np.ndarray, np.ndarray]:
    """The union less what rounding leaves of no volume: shells of less than ``tiny``
    (flat tetrahedra where bodies meet along a face or an edge) and pairs of a triangle
    and its reverse (walls of no thickness)."""
    shell, vol = shells(v, tri)
    keep = np.isin(shell, np.flatnonzero(np.abs(vol) > tiny))
    n = len(tri)
    tri = _drop_walls(v, tri[keep])
    tri = _drop_inner_walls(v, tri, diag)
    if len(tri) == n:
        return v, tri
    used = np.unique(tri)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[tri]


def _drop_inner_walls(v: np.ndarray, tri: np.ndarray, diag: float) -> np.ndarray:
    """The triangles less the walls inside the solid: where bodies that only touch along
    a face meet (two kept combinations side by side, with a slab over both), the Boolean
    can keep that face twice, triangulated two ways. Candidates are triangles whose plane
    also holds a triangle facing the other way; one is a wall when the solid lies on both
    of its sides (winding number at a point just off each side)."""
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
    _, plane, = np.unique(key, axis=0, return_inverse=True)[:2]
    plane = plane.reshape(-1)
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

    _, group = np.unique(v, axis=0, return_inverse=True)
    group = group.reshape(-1)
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


def _drop_walls(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """The triangles less every pair of one triangle and its reverse, where the two may
    name different vertices at the same point (a wall's two sides: the Boolean keeps
    a vertex twice where a surface touches itself). The vertices of the walls taken
    away are joined to one index per point, so the faces around them close again."""
    _, group = np.unique(v, axis=0, return_inverse=True)
    group = group.reshape(-1)
    welded = group[tri]
    key = np.sort(welded, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    wall = counts[inverse.reshape(-1)] > 1
    return _joined(v, tri, wall) if wall.any() else tri


def _slabs(plateaus, w, centre) -> list:
    """Each plateau's slab ``R(t) x [c - depth, c]`` about ``centre``: the region (a 2D
    union of convex polygons) extruded down by the depth its curtains keep inside
    ``S(t)`` (:meth:`bipcad.exact.boundary.Plateau.slab_depth`), so the slab lies in ``S(t)``
    and covers the region with volume (a union that met the plane along edges only
    would leave cells touching there)."""
    slabs = [p.slab(w, centre) for p in plateaus]
    return [s for s in slabs if s is not None]


_DEPTH = 1e-6  # membership test points lie at least this far (times the frame's diagonal) inside a cell
