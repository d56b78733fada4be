"""The structure of a sum of convex controls from a convex hull (qhull).

For convex controls the faces of ``sum w_i P_i`` are the same for every interior
weight: each is a sum of one face, edge or vertex of each control whose normal
cones meet, whatever the weights. So one hull of every vertex tuple's point, at
one weight, gives the structure of the whole span. It is the paper's structure
(:func:`bipcad.minkowski.construct.convex_structure`) found another way: qhull
in C instead of normal grouping in numpy, about 3.7 times faster on the small
convex pieces of an :class:`~bipcad.exact.exact_bip.ExactBIP` (0.17 ms against
0.61 ms per pair of cones of two 320-triangle stars).

qhull decides coplanarity at its own rounding, at the one weight it sees; a
coincidence of that weight only (a face that is flat there and bent elsewhere)
would be a wrong structure. :func:`checked_hull_structure` therefore takes the
hull at a generic weight and checks the result at a second one against the
support function of the sum, which adds exactly (docs/design.md, section 1).
"""
from __future__ import annotations

import numpy as np

from bipcad.core.tolerance import TOL, Tolerance
from bipcad.core.triangles import hull_triangles
from bipcad.minkowski.construct import Structure, is_closed
from bipcad.minkowski.gauss import GaussMap

__all__ = ["hull_structure", "checked_hull_structure"]


def hull_structure(maps: list[GaussMap], weights: np.ndarray) -> Structure:
    """The structure of convex controls from qhull's hull at ``weights``.

    The vertices of the sum are the tuples that are hull vertices of
    ``sum w_i P_i`` at these (interior) weights; the faces are the hull's
    triangles, kept with their own normals. Also the fallback of
    :meth:`~bipcad.minkowski.bip.BIP.build` where the normal grouping meets data so
    noisy (a mesh file's rounding, a cut's slivers) that its tolerance decisions
    disagree and the result is not closed.

    Parameters
    ----------
    maps : list of GaussMap of convex polyhedra, one per control
    weights : (K,) float, all positive

    Returns
    -------
    structure : Structure, ``closed`` as :func:`~bipcad.minkowski.construct.is_closed` finds it
    """
    s, _ = _hull(maps, np.asarray(weights, dtype=float))
    return s


def _hull(maps: list[GaussMap], weights: np.ndarray) -> tuple[Structure, float]:
    """(structure, the hull's volume) at ``weights``."""
    from scipy.spatial import ConvexHull

    tags = np.arange(len(maps[0].vertices))[:, None]
    pts = maps[0].vertices * weights[0]
    for k in range(1, len(maps)):
        vk = maps[k].vertices
        pts = (pts[:, None, :] + weights[k] * vk[None, :, :]).reshape(-1, 3)
        tags = np.concatenate([np.repeat(tags, len(vk), axis=0), np.tile(np.arange(len(vk)), len(tags))[:, None]],
                              axis=1)
        keep = ConvexHull(pts).vertices  # only hull vertices go on to the next control's sum
        pts, tags = pts[keep], tags[keep]
    hull = ConvexHull(pts)
    tri = hull_triangles(pts, hull)
    used = np.unique(tri)
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    s = Structure(tags[used].astype(np.int64), remap[tri].ravel(), np.arange(0, 3 * len(tri) + 1, 3),
                  hull.equations[:, :3].copy(), closed=False)
    s.closed = is_closed(s)
    return s, float(hull.volume)


def checked_hull_structure(maps: list[GaussMap], weights: np.ndarray, check: np.ndarray,
                           tol: Tolerance = TOL) -> Structure | None:
    """:func:`hull_structure` at ``weights``, or None where it is not the sum's
    structure at the weights ``check`` too.

    The check at ``check``: the structure is closed; each triangle has an area and
    lies, turned outward, on a supporting plane of the sum (its plane's offset is the
    sum's support in its normal, to the tolerance); and at ``weights`` the mesh
    encloses the hull's volume (a closed surface all on the boundary and turned
    outward covers it a whole number of times: once).

    Parameters
    ----------
    maps : list of GaussMap of convex polyhedra, one per control
    weights, check : (K,) float, all positive, two different interior weights of a span
    tol : Tolerance

    Returns
    -------
    structure : Structure or None
    """
    from scipy.spatial import QhullError

    try:
        s, volume = _hull(maps, np.asarray(weights, dtype=float))
    except QhullError:  # a flat sum: the normal grouping handles it
        return None
    if not s.closed:
        return None
    tri = s.loops.reshape(-1, 3)
    if abs(_volume(_points(maps, s, weights), tri) - volume) > 1e-9 * volume:
        return None
    p = _points(maps, s, np.asarray(check, dtype=float))
    a = p[tri[:, 0]]
    n = np.cross(p[tri[:, 1]] - a, p[tri[:, 2]] - a)
    length = np.linalg.norm(n, axis=1)
    lin = tol.linear(p)
    if not np.all(length > lin * lin):
        return None
    n /= length[:, None]
    support = sum(w * (n @ g.vertices.T).max(axis=1) for w, g in zip(check, maps))
    if np.any(np.abs(np.einsum("ij,ij->i", n, a) - support) > lin):
        return None
    return s


def _points(maps: list[GaussMap], s: Structure, weights: np.ndarray) -> np.ndarray:
    """(V, 3) float: the structure's vertices at ``weights``."""
    return sum(w * g.vertices[s.tuples[:, k]] for k, (w, g) in enumerate(zip(weights, maps)))


def _volume(points: np.ndarray, tri: np.ndarray) -> float:
    """The volume a closed, outward triangle mesh encloses (summed about its centroid:
    far from the origin, cones from the origin would cancel each other's digits)."""
    points = points - points.mean(axis=0)
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
