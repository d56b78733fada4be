"""The structure of a sum of convex controls from a convex hull (qhull).

For convex controls the faces of ``sum w_i P_i`` are the same for every interior
weight: each is a sum of one face, edge or vertex of each control whose normal
cones meet, whatever the weights. So one hull of every vertex tuple's point, at
one weight, gives the structure of the whole span. It is the paper's structure
(:func:`bipcad.minkowski.construct.convex_structure`) found another way: qhull
in C instead of normal grouping in numpy. For many small sums at once (the convex
pieces of an :class:`~bipcad.exact.exact_bip.ExactBIP`) everything but the hulls
themselves is done in one pass over all of them: 0.17-0.21 ms a sum against 0.61 ms
for the normal grouping, on the pairs of cones of two 320-triangle stars.

qhull decides coplanarity at its own rounding, at the one weight it sees; a
coincidence of that weight only (a face that is flat there and bent elsewhere)
would be a wrong structure. :func:`checked_hull_structures` therefore takes the
hull at a generic weight and checks the result at a second one against the
support function of the sum, which adds exactly (docs/design.md, section 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.tolerance import TOL, Tolerance
from bipcad.core.triangles import hull_triangles
from bipcad.core.weld import identical_rows
from bipcad.minkowski.construct import Structure, is_closed
from bipcad.minkowski.gauss import GaussMap

__all__ = ["hull_structure", "checked_hull_structure", "checked_hull_structures"]

_CHUNK = 20000  # triangles whose supports are taken in one batch (memory: chunk x corners x 24 bytes)
_PAD_WIDTH = 64  # pieces of more corners than this get their supports sum by sum


def hull_structure(maps: list[GaussMap], weights: np.ndarray) -> Structure:
    """The structure of convex controls from qhull's hull at ``weights``.

    The vertices of the sum are the tuples that are hull vertices of
    ``sum w_i P_i`` at these (interior) weights; the faces are the hull's facets.
    Also the fallback of :meth:`~bipcad.minkowski.bip.BIP.build` where the normal
    grouping meets data so noisy (a mesh file's rounding, a cut's slivers, faces planar
    only to the tolerance) that its tolerance decisions disagree and the result, or its
    frames' triangles, do not close (:func:`~bipcad.minkowski.soundness.frames_close`).

    Parameters
    ----------
    maps : list of GaussMap of convex polyhedra, one per control
    weights : (K,) float, all positive

    Returns
    -------
    structure : Structure, ``closed`` as :func:`~bipcad.minkowski.construct.is_closed` finds it
    """
    hull = _Hulls([maps], np.asarray(weights, dtype=float))
    return hull.structures()[0]


def checked_hull_structure(maps: list[GaussMap], weights: np.ndarray, check: np.ndarray,
                           tol: Tolerance = TOL) -> Structure | None:
    """:func:`checked_hull_structures` of one sum."""
    return checked_hull_structures([maps], weights, check, tol)[0]


def checked_hull_structures(sums: list[list[GaussMap]], weights: np.ndarray, check: np.ndarray,
                            tol: Tolerance = TOL) -> list[Structure | None]:
    """:func:`hull_structure` of each sum at ``weights``, or None where it is not that
    sum's structure at the weights ``check`` too.

    The check at ``check``: the structure is closed; each triangle of its faces has an
    area and lies, turned outward, on a supporting plane of the sum (its plane's offset
    is the sum's support in its normal, to the tolerance); and at ``weights`` the mesh
    encloses the hull's volume (a closed surface all on the boundary and turned
    outward covers it a whole number of times: once).

    Parameters
    ----------
    sums : list of list of GaussMap of convex polyhedra, K per sum
    weights, check : (K,) float, all positive, two different interior weights of a span
    tol : Tolerance

    Returns
    -------
    structures : list of Structure or None, one per sum
    """
    w0, w1 = np.asarray(weights, dtype=float), np.asarray(check, dtype=float)
    hulls = _Hulls(sums, w0)
    out = hulls.structures()
    if not len(hulls.tri):  # qhull made none of the hulls
        return [None] * len(out)
    good = np.array([st.closed for st in out], dtype=bool)  # closed implies qhull made the hull
    tri, owner = hulls.triangles()
    good &= hulls.volumes_match(tri, owner)
    good &= hulls.on_support(w1, tol, tri, owner)
    return [s if g else None for s, g in zip(out, good)]


@dataclass
class _Face:
    """The facets of many hulls, as loops over their vertices (ids shared by all)."""

    loops: np.ndarray
    offsets: np.ndarray
    normals: np.ndarray
    sum_of: np.ndarray  # the sum each face belongs to
    zigzag: np.ndarray  # Structure.zigzag of each face


class _Hulls:
    """qhull's hulls of many sums at one weight, their vertices numbered in one array
    (each sum's ids one run) so that what follows is done for all at once."""

    def __init__(self, sums: list[list[GaussMap]], w: np.ndarray):
        from scipy.spatial import QhullError

        self.sums = sums
        self.ok = np.ones(len(sums), dtype=bool)
        tags, pts, tris, eqs, vols, owner = [], [], [], [], [], []
        base = 0
        for i, maps in enumerate(sums):
            try:
                tg, p, tri, eq, vol = _hull(maps, w)
            except QhullError:  # a flat sum: left to the normal grouping
                self.ok[i] = False
                tg, p, tri, eq, vol = np.zeros((0, len(maps)), np.int64), np.zeros((0, 3)), \
                    np.zeros((0, 3), np.int64), np.zeros((0, 4)), 0.0
            tags.append(tg)
            pts.append(p)
            tris.append(tri + base)
            eqs.append(eq)
            vols.append(vol)
            owner.append(np.full(len(tri), i))
            base += len(p)
        self.tri = np.concatenate(tris).astype(np.int64)
        self.tags = np.concatenate(tags)
        self.points = np.concatenate(pts)
        self.vertex_sum = np.repeat(np.arange(len(sums)), [len(p) for p in pts])
        self.vertex_start = np.searchsorted(self.vertex_sum, np.arange(len(sums) + 1))
        self.volume = np.array(vols)
        self.face = _facet_loops(self.points, self.tri, np.concatenate(eqs), np.concatenate(owner))
        self.face_start = np.searchsorted(self.face.sum_of, np.arange(len(sums) + 1))

    def structures(self) -> list[Structure]:
        """One Structure per sum (``closed`` from :func:`is_closed`)."""
        out = []
        f = self.face
        for i in range(len(self.sums)):
            v0, v1 = self.vertex_start[i], self.vertex_start[i + 1]
            f0, f1 = self.face_start[i], self.face_start[i + 1]
            s = Structure(self.tags[v0:v1].astype(np.int64), f.loops[f.offsets[f0]:f.offsets[f1]] - v0,
                          f.offsets[f0:f1 + 1] - f.offsets[f0], f.normals[f0:f1], closed=False,
                          zigzag=f.zigzag[f0:f1])
            s.closed = bool(self.ok[i]) and is_closed(s)
            out.append(s)
        return out

    def triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """(the triangles of every face, cut as frames cut them; the sum of each)."""
        whole = Structure(self.tags, self.face.loops, self.face.offsets, self.face.normals, closed=False,
                          zigzag=self.face.zigzag)
        tri, face = whole.triangles()
        return tri, self.face.sum_of[face]

    def volumes_match(self, tri: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """(S,) bool: at the hull's weight each mesh encloses the hull's volume (1e-9),
        summed about each sum's centroid (far from the origin, cones from there would
        cancel each other's digits). ``tri``, ``owner``: :meth:`triangles`."""
        n = len(self.sums)
        count = np.maximum(np.bincount(self.vertex_sum, minlength=n), 1)
        centre = np.stack([np.bincount(self.vertex_sum, weights=self.points[:, k], minlength=n) for k in range(3)],
                          axis=1) / count[:, None]
        p = self.points - centre[self.vertex_sum]
        a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        vol = np.bincount(owner, weights=np.einsum("ij,ij->i", a, np.cross(b, c)), minlength=n) / 6.0
        return np.abs(vol - self.volume) <= 1e-9 * np.abs(self.volume)

    def on_support(self, w: np.ndarray, tol: Tolerance, tri: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """(S,) bool: at weights ``w`` every triangle has an area and lies, outward, on
        a supporting plane of its sum. ``tri``, ``owner``: :meth:`triangles`."""
        n_sums, K = len(self.sums), len(w)
        verts = [[maps[k].vertices for maps in self.sums] for k in range(K)]
        pts = np.zeros_like(self.points)
        for k in range(K):
            start = np.r_[0, np.cumsum([len(v) for v in verts[k]])]
            pts += w[k] * np.concatenate(verts[k])[start[self.vertex_sum] + self.tags[:, k]]
        lo = np.full((n_sums, 3), np.inf)
        hi = np.full((n_sums, 3), -np.inf)
        np.minimum.at(lo, self.vertex_sum, pts)
        np.maximum.at(hi, self.vertex_sum, pts)
        lin = tol.relative * np.linalg.norm(hi - lo, axis=1)  # Tolerance.linear of each sum
        lin = np.maximum(np.where(lin > 0, lin, tol.relative), tol.absolute)
        a = pts[tri[:, 0]]
        n = np.cross(pts[tri[:, 1]] - a, pts[tri[:, 2]] - a)
        length = np.linalg.norm(n, axis=1)
        flat = length <= lin[owner] ** 2
        n /= np.where(flat, 1.0, length)[:, None]
        support = _supports(n, owner, verts, w)
        bad = flat | (np.abs(np.einsum("ij,ij->i", n, a) - support) > lin[owner])
        good = np.ones(n_sums, dtype=bool)
        good[owner[bad]] = False
        return good


def _supports(n: np.ndarray, owner: np.ndarray, verts: list, w: np.ndarray) -> np.ndarray:
    """(T,) float: the support of each triangle's sum in its normal ``n``, the weighted
    sum of its pieces' supports. Small pieces are padded to one width (copies of a
    vertex) and done in chunks of ``_CHUNK`` triangles; where a piece is wider than
    ``_PAD_WIDTH`` (a fine convex control), sum by sum, so that no gather holds a
    chunk times the widest piece."""
    out = np.zeros(len(n))
    for k, vk in enumerate(verts):
        width = max(len(v) for v in vk)
        if width > _PAD_WIDTH:
            bounds = np.searchsorted(owner, np.arange(len(vk) + 1))  # a sum's triangles are one run
            for i, v in enumerate(vk):
                lo, hi = bounds[i], bounds[i + 1]
                if hi > lo:
                    out[lo:hi] += w[k] * (n[lo:hi] @ v.T).max(axis=1)
            continue
        pad = np.stack([np.vstack([v, np.repeat(v[:1], width - len(v), axis=0)]) for v in vk])
        for s in range(0, len(n), _CHUNK):
            o = owner[s:s + _CHUNK]
            out[s:s + _CHUNK] += w[k] * np.einsum("ij,ikj->ik", n[s:s + _CHUNK], pad[o]).max(axis=1)
    return out


def _hull(maps: list[GaussMap], weights: np.ndarray):
    """qhull's hull of one sum at ``weights``: (tags (n, K) int, points (n, 3), triangles
    (T, 3) outward, equations (T, 4), volume)."""
    from scipy.spatial import ConvexHull

    tags = np.arange(len(maps[0].vertices))[:, None]
    pts = maps[0].vertices * weights[0]
    for k in range(1, len(maps)):
        vk = maps[k].vertices
        pts = (pts[:, None, :] + weights[k] * vk[None, :, :]).reshape(-1, 3)
        tags = np.concatenate([np.repeat(tags, len(vk), axis=0), np.tile(np.arange(len(vk)), len(tags))[:, None]],
                              axis=1)
        if k < len(maps) - 1:  # only hull vertices go on to the next control's sum
            keep = ConvexHull(pts).vertices
            pts, tags = pts[keep], tags[keep]
    hull = ConvexHull(pts)
    keep = hull.vertices  # kept per sum: the candidates are every tuple, the product of the corners
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    return tags[keep], pts[keep], remap[hull_triangles(pts, hull)], hull.equations, float(hull.volume)


def _facet_loops(points: np.ndarray, tri: np.ndarray, equations: np.ndarray, owner: np.ndarray) -> _Face:
    """The facets of hulls as polygons: qhull's triangles of one facet (they share its
    plane, equation for equation, and their sum) joined into the facet's corners,
    counter-clockwise seen from outside, each loop starting at its lexicographically
    smallest point; faces in the order of their sums.

    Why polygons: operands of a frame's union that touch along a face (two pieces'
    sums across a cut) then triangulate that face the same way, and the Boolean
    takes both copies away; qhull's own triangles, which differ from one hull to the
    next, left walls of no thickness there (134 triangles in a frame of two 32x24 tori,
    24 this way). The way is a strip (``Structure.zigzag``) from the smallest point
    towards its smaller neighbour, the same seen from either side: manifold3d's union
    of strips took 8-12% less time than of fans (tori 8x6, 32x24, star prisms).

    Parameters
    ----------
    points : (V, 3) float
    tri : (T, 3) int, outward
    equations : (T, 4) float, qhull's plane of each triangle
    owner : (T,) int, the sum of each triangle
    """
    if len(tri) == 0:
        return _Face(np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros((0, 3)), np.zeros(0, np.int64),
                     np.zeros(0, np.int64))
    group = identical_rows(np.column_stack([owner, equations]))[2]  # sums first: faces in their order
    n_faces = int(group.max()) + 1
    nv = len(points)
    u, v = tri.ravel(), np.roll(tri, -1, axis=1).ravel()
    g = np.repeat(group, 3)
    edge = ~np.isin((g * nv + u) * nv + v, (g * nv + v) * nv + u)  # half-edges on the facet's border
    fg, corner = g[edge], u[edge]
    normal = np.zeros((n_faces, 3))
    normal[group] = equations[:, :3]
    sum_of = np.zeros(n_faces, dtype=np.int64)
    sum_of[group] = owner
    # a basis of each facet's plane; the corners' angles about their centroid order them
    e1 = np.cross(normal, np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    e2 = np.cross(normal, e1)
    size = np.bincount(fg, minlength=n_faces)
    centre = np.stack([np.bincount(fg, weights=points[corner, k], minlength=n_faces) for k in range(3)],
                      axis=1) / size[:, None]
    d = points[corner] - centre[fg]
    angle = np.arctan2(np.einsum("ij,ij->i", d, e2[fg]), np.einsum("ij,ij->i", d, e1[fg]))
    order = np.lexsort((angle, fg))
    loops, offsets, zigzag = _strips(points, fg[order], corner[order], size)
    return _Face(loops, offsets, normal, sum_of, zigzag)


def _strips(points: np.ndarray, fg: np.ndarray, corner: np.ndarray, size: np.ndarray) -> tuple:
    """(loops, offsets, zigzag) of faces whose corners ``corner`` are given in loop
    order, face by face (``fg``, ``size``): each loop started at its lexicographically
    smallest point, each strip's first step towards the smaller of that point's
    neighbours, so that a face and the same face seen from its other side (its loop
    runs the other way) are cut into the same triangles."""
    nv, n_faces = len(points), len(size)
    offsets = np.r_[0, np.cumsum(size)]
    rank = np.empty(nv, dtype=np.int64)
    rank[np.lexsort(points.T[::-1])] = np.arange(nv)
    pos = np.arange(len(corner)) - offsets[fg]
    best = np.full(n_faces, nv, dtype=np.int64)
    np.minimum.at(best, fg, rank[corner])
    first = np.zeros(n_faces, dtype=np.int64)
    at_best = rank[corner] == best[fg]
    first[fg[at_best]] = pos[at_best]
    loops = corner[offsets[fg] + (pos + first[fg]) % size[fg]]
    zigzag = np.where(rank[loops[offsets[:-1] + 1]] < rank[loops[offsets[1:] - 1]], 1, -1)
    return loops, offsets, zigzag
