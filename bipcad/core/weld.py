"""Welding vertex copies.

A triangle soup (STL) repeats every vertex once per triangle, and CAD meshers
write the same corner from several faces whose placements differ in the last
bits (build123d's fillet faces carry their own ``TopLoc_Location``: copies
1e-16 apart). Bit-identical merging leaves such a mesh open; welding merges
every pair of points closer than a radius derived from the model's size.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = ["identical_rows", "weld_vertices"]


def identical_rows(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.unique(v, axis=0, return_index=True, return_inverse=True)`` by one stable
    lexicographic sort of the rows (numpy's row-wise unique sorts structured records,
    about three times slower): the distinct rows in lexicographic order, the index of
    each one's first copy, and the distinct row of each input row."""
    order = np.lexsort(v.T[::-1])
    s = v[order]
    new = np.ones(len(v), dtype=bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    first = order[new]
    inverse = np.empty(len(v), dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return s[new], first, inverse


def weld_vertices(vertices: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge points closer than ``radius`` into one.

    Points are first merged when bit-identical (cheap, exact), then every
    cluster of points linked by distances ``<= radius`` becomes the first
    point of the cluster (in input order), so a weld never invents a
    coordinate: each kept point is one of the caller's own points.

    Parameters
    ----------
    vertices : (n, 3) float
    radius : float
        Points at most this far apart are one point. ``0`` merges only
        identical points.

    Returns
    -------
    welded : (k, 3) float
        The kept points, in lexicographic order.
    first : (k,) int
        Index into ``vertices`` of each kept point.
    inverse : (n,) int
        The kept point of each input point: ``welded[inverse]`` is the input
        within ``radius`` (per cluster link).
    """
    v = np.asarray(vertices, dtype=float)
    if len(v) == 0:
        return v.reshape(0, 3), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    uniq, first, inverse = identical_rows(v)
    if radius > 0 and len(uniq) > 1:
        pairs = cKDTree(uniq).query_pairs(radius, output_type="ndarray")
        if len(pairs):
            n = len(uniq)
            _, label = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                                                       shape=(n, n)), directed=False)
            # representative of a cluster: its member that comes first in the input
            rep_first = np.full(label.max() + 1, np.iinfo(np.int64).max, dtype=np.int64)
            np.minimum.at(rep_first, label, first)
            first = rep_first
            inverse = label[inverse]
    # number the kept points in lexicographic order of their coordinates: two meshes that
    # share a face (neighbouring cut pieces) then number its vertices alike, so their loops
    # start at the same vertex and the faces are triangulated alike
    kept = v[first]
    order = np.lexsort(kept.T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return kept[order], first[order], rank[inverse]
