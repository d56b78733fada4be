"""A closed frame made storable in 32-bit floats (binary STL).

A binary STL rounds every coordinate to a 32-bit float. A union of convex BIPs
keeps edges far shorter than that rounding where its operands nearly touch
(5,196 edges under four units in the last place in the frame of OpenSCAD's
example004 with a torus), so the file as stored had triangles of no area and
edges of four triangles: 4 of the 10 real-part frames of the tests were no
longer watertight once written, while the manifest said they were.
:func:`float32_solid` collapses those edges first, with manifold3d (which keeps
the surface a manifold), then rounds and welds.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.core.manifold import simplified
from bipcad.core.triangles import drop_cancelling_pairs, drop_collapsed

__all__ = ["float32_solid", "ULPS"]

ULPS = 2  # edges shorter than this many units in the last place of the largest coordinate are collapsed


def float32_solid(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed mesh as it can be stored in 32-bit floats.

    A mesh whose edges are all at least :data:`ULPS` units in the last place (of the
    largest coordinate's 32-bit float) long is returned as it is: rounding keeps
    every edge's ends apart. Otherwise those edges are collapsed by manifold3d's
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
        # step): the mesh is stored as it is, the file as it always was
        return v, tri
    try:
        v, tri = simplified(v, tri, ULPS * step)
    except BipcadError:  # refused by manifold3d: only rounded and welded
        pass
    return _rounded(v, tri, step)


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
    uniq, inverse = np.unique(r, axis=0, return_inverse=True)
    t = inverse.reshape(-1)[tri]
    t = t[drop_collapsed(t)]
    t = t[drop_cancelling_pairs(t)]
    used = np.unique(t)
    remap = np.full(len(uniq), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return uniq[used], remap[t]
