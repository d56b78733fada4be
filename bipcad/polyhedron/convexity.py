"""Is a closed, locally convex mesh convex? Near-linear checks for meshes with many faces.

A surface can have every edge convex and still not bound a convex solid (a face
folded back over itself); a convex one has every vertex behind every face's
plane. Testing that vertex by face costs ``V * F`` (50,000-gon caps: 5e9), and
qhull without a joggle takes minutes on the many co-circular points of a fine
cylinder, while its joggled hull (``QJ``) moves the points by more than the
mesh's tolerance when it retries. So here each face's plane is tested by
climbing the joggled hull's vertex graph to the vertex highest along the face's
normal: on a convex polytope a vertex no neighbour beats is the highest of
all, and a face whose plane supports the mesh is reached in one step.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

__all__ = ["planes_support"]


def _hull_graph(points: np.ndarray):
    """The joggled hull's vertex graph as CSR arrays ``(offsets, neighbours)`` and the hull's volume."""
    hull = ConvexHull(points, qhull_options="QJ")
    s = hull.simplices
    pairs = np.concatenate([s[:, [0, 1]], s[:, [1, 2]], s[:, [2, 0]]])
    pairs = np.unique(np.concatenate([pairs, pairs[:, ::-1]]), axis=0)
    offsets = np.searchsorted(pairs[:, 0], np.arange(len(points) + 1))
    return offsets, pairs[:, 1], float(hull.volume)


def planes_support(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray, start: np.ndarray,
                   slack: float, stats: dict | None = None) -> tuple[bool, float]:
    """Whether every plane ``normals[i] . x = offsets[i]`` has all ``points`` within ``slack`` behind it.

    Parameters
    ----------
    points : (V, 3) float
    normals : (F, 3) float, unit
    offsets : (F,) float
    start : (F,) int, a point on each plane (the face's first vertex) to climb from
    slack : float
    stats : dict, optional
        Receives ``"steps"``: the neighbour values computed in all (the work done).

    Returns
    -------
    ok : bool
    hull_volume : float, the joggled hull's volume
    """
    nbr_at, nbr, volume = _hull_graph(points)
    degree = np.diff(nbr_at)
    cur = np.where(degree[start] > 0, start, int(np.argmax(degree > 0)))
    value = np.einsum("ij,ij->i", points[cur], normals)
    active = np.arange(len(normals))
    steps = 0
    while len(active):
        if np.any(value[active] > offsets[active] + slack):
            break
        c = cur[active]
        deg = degree[c]
        first = np.cumsum(deg) - deg
        idx = nbr[np.repeat(nbr_at[c], deg) + np.arange(deg.sum()) - np.repeat(first, deg)]
        val = np.einsum("ij,ij->i", points[idx], np.repeat(normals[active], deg, axis=0))
        steps += len(val)
        best = np.maximum.reduceat(val, first)
        moved = best > value[active]
        hit = np.flatnonzero(val == np.repeat(best, deg))
        # the first neighbour reaching each row's best
        row_of_hit = np.repeat(np.arange(len(c)), deg)[hit]
        pick = hit[np.unique(row_of_hit, return_index=True)[1]]
        cur[active[moved]] = idx[pick][moved]
        value[active[moved]] = best[moved]
        active = active[moved]
    if stats is not None:
        stats["steps"] = steps
    return bool(np.all(value <= offsets + slack)), volume
