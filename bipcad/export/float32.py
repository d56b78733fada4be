"""A closed frame made storable in 32-bit floats (binary STL).

A binary STL rounds every coordinate to a 32-bit float. A union of convex BIPs
keeps edges far shorter than that rounding where its operands nearly touch
(5,196 edges under four units in the last place in the frame of OpenSCAD's
example004 with a torus), so the file as stored had triangles of no area and
edges of four triangles: 4 of the 10 real-part frames of the tests were no
longer watertight once written, while the manifest said they were.
:func:`float32_solid` collapses those edges first, with manifold3d (which keeps
the surface a manifold), then rounds and welds. Where no edge is that short but two
sheets of the surface pass closer than the rounding, two vertices that no edge joins
would round to one point (1 of 36 real-part frames: 45 bodies with a torus); one of
them is then moved to the next float instead.

What no collapse or move can keep, a frame thinner than the rounding (a box
1e-7 thick, whose every edge across it collapses: the file would hold no
triangle at all), :func:`stored_loss` names, and the frame is refused rather
than written empty or open (3MF holds every digit).
"""
from __future__ import annotations

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.core.manifold import simplified
from bipcad.core.triangles import drop_cancelling_pairs, drop_collapsed, edges_pair
from bipcad.core.weld import identical_rows
from bipcad.polyhedron.validate import signed_volume

__all__ = ["float32_solid", "stored_loss", "ULPS", "VOLUME_TOLERANCE"]

ULPS = 2  # edges shorter than this many units in the last place of the largest coordinate are collapsed
VOLUME_TOLERANCE = 1e-3  # a stored closed frame may differ from the frame's volume by this fraction of it


def float32_solid(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed mesh as it can be stored in 32-bit floats.

    A mesh whose edges are all at least :data:`ULPS` units in the last place (of the
    largest coordinate's 32-bit float) long is returned as it is (rounding keeps every
    edge's ends apart), but for points that no edge joins and rounding would put on
    one 32-bit point: one of each such pair is moved to the next float
    (:func:`_kept_apart`). Otherwise the short edges are collapsed by manifold3d's
    ``simplify`` (every surface moves by less than that, and the mesh stays a
    manifold); then every vertex is rounded to the grid of that spacing, vertices
    that round to one point are welded, and the triangles that collapse, and pairs
    on the same corners facing apart, are dropped.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
        A closed, oriented, manifold mesh (a frame); one manifold3d refuses is
        only rounded and welded.

    Returns
    -------
    vertices : (k, 3) float
        Each exactly a 32-bit float where the mesh had short edges.
    triangles : (l, 3) int
    """
    v = np.asarray(vertices, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64)
    if len(v) == 0:
        return v, tri
    step = float(np.spacing(np.float32(np.abs(v).max())))
    if _shortest_edge(v, tri) >= ULPS * step:
        # every edge keeps its two ends apart once rounded (each moves by at most 0.87 of a
        # step): the mesh is stored as it is, less points that rounding would join
        return _kept_apart(v, tri), tri
    try:
        v, tri = simplified(v, tri, ULPS * step)
    except BipcadError:  # refused by manifold3d: only rounded and welded
        pass
    return _rounded(v, tri, step)


def stored_loss(vertices: np.ndarray, triangles: np.ndarray, volume: float) -> str | None:
    """What a closed frame loses as a reader gets it back from a binary STL, or None.

    The mesh as the file holds it: every coordinate a 32-bit float, the points that
    are then equal one vertex (as a reader joins them). It must keep every triangle
    (three distinct corners each), stay closed and oriented (every edge shared by two
    triangles running it opposite ways) and enclose ``volume`` to within
    :data:`VOLUME_TOLERANCE` of it.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
        What :func:`float32_solid` made of the frame.
    volume : float
        The frame's own volume (positive).

    Returns
    -------
    str or None : what is lost, as words that follow "which would" (None: nothing)
    """
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(tri) == 0:
        return "leave none of its triangles (the file would be empty)"
    points, _, of = identical_rows(np.asarray(vertices, dtype=float).astype(np.float32).astype(float))
    stored = of[tri]
    collapsed = int(len(tri) - drop_collapsed(stored).sum())
    if collapsed:
        return f"collapse {collapsed} of its {len(tri)} triangles"
    if not edges_pair(stored):
        return "leave its surface open (edges not shared by exactly two triangles)"
    kept = signed_volume(points, stored)
    if not abs(kept - volume) <= VOLUME_TOLERANCE * abs(volume):
        return f"change its volume from {volume:.3g} to {kept:.3g}"
    return None


def _kept_apart(v: np.ndarray, tri: np.ndarray, tries: int = 4) -> np.ndarray:
    """The vertices, where two distinct points that no edge joins round to one 32-bit
    point (two sheets of the surface that pass within a rounding of each other: the
    frame of 45 bodies with a torus at t = 0.5, two vertices 4.8e-7 apart), with each
    point but the nearest to that float moved one float further along its largest
    offset from it, written as that float. A reader that joins equal points would
    otherwise join the sheets (edges of four triangles). Unchanged where no points
    meet, or where a move would turn a triangle over or meet another point."""
    points, _, of = identical_rows(v)  # the distinct points (equal ones are the frame's own)
    f = points.astype(np.float32)
    _, _, group = identical_rows(f)
    if group.max() + 1 == len(points):
        return v
    taken = {tuple(x) for x in f}
    moved = f.copy()
    for g in np.flatnonzero(np.bincount(group) > 1):
        members = np.flatnonzero(group == g)
        keep = members[np.argmin(np.linalg.norm(points[members] - f[members[0]], axis=1))]
        for m in members[members != keep]:
            d = points[m] - points[keep]
            axis = int(np.argmax(np.abs(d)))
            x = moved[m].copy()
            for _ in range(tries):
                x[axis] = np.nextafter(x[axis], np.float32(np.inf if d[axis] > 0 else -np.inf))
                if tuple(x) not in taken:
                    break
            else:
                return v
            taken.add(tuple(x))
            moved[m] = x
    changed = np.any(moved != f, axis=1)[of]
    out = np.where(changed[:, None], moved.astype(float)[of], v)
    near = tri[changed[tri].any(axis=1)]  # the triangles at a moved point, as the file will hold them
    if not _same_sides(v, out.astype(np.float32).astype(float), near):
        return v
    return out


def _same_sides(v: np.ndarray, w: np.ndarray, tri: np.ndarray) -> bool:
    """True when no triangle faces the other way at ``w`` than at ``v``."""
    def normals(p):
        return np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])

    return bool(np.all(np.einsum("ij,ij->i", normals(v), normals(w)) > 0))


def _shortest_edge(v: np.ndarray, tri: np.ndarray) -> float:
    if len(tri) == 0:
        return np.inf
    d = v[tri] - v[np.roll(tri, 1, axis=1)]
    return float(np.sqrt((d * d).sum(axis=2)).min())


def _rounded(v: np.ndarray, tri: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices rounded to the grid of ``step`` (a power of two: the spacing of 32-bit floats
    at the largest coordinate, so every point of the grid is a 32-bit float), those that
    meet welded, collapsed triangles and opposite pairs dropped, unused vertices dropped.

    The grid, not each coordinate's own 32-bit rounding: near zero that is finer, and an
    edge that manifold3d left shorter than the rounding (150 of them, down to 3e-12, in
    example004's frame with a torus) would stay an edge of 1e-12 in the file, which a
    reader that welds close points (trimesh: 1e-8) collapses into an open mesh."""
    r = np.round(v / step) * step
    uniq, _, inverse = identical_rows(r)
    t = inverse[tri]
    t = t[drop_collapsed(t)]
    t = t[drop_cancelling_pairs(t)]
    used = np.unique(t)
    remap = np.full(len(uniq), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return uniq[used], remap[t]
