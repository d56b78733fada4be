"""Planar regions, each computed in its own plane, joined into one closed mesh.

Two regions that meet along an edge compute its ends each in its own plane, so
the ends agree only to rounding: points closer than the weld tolerance become one
vertex. A region's outline may also run straight past a vertex where two regions
of the other side meet (a T-junction): such vertices are put into the outline
before it is triangulated. The result is accepted only where every edge then has
exactly two sides, of opposite directions, and the mesh is one shell of positive
volume (or, where the caller asks for it, of positive volume in all, in several
shells: bodies and cavities); anything else (a weld that rounding defeats) gives
None, for the caller to take another way.
"""
from __future__ import annotations

import numpy as np

__all__ = ["closed_mesh"]


def closed_mesh(planes, loops, tol: float, several: bool = False, defects: list | None = None):
    """The regions' outlines ``loops`` (canvas polygons of :class:`bipcad.exact.faces.boundary.Planes`),
    welded, triangulated and checked.

    Parameters
    ----------
    planes : bipcad.exact.faces.boundary.Planes
    loops : list of (n, 2) float
        Outlines counter-clockwise, holes clockwise, on the canvas.
    tol : float
        Points closer than this are one vertex (model units).
    several : bool
        Accept several shells (bodies, cavities) of positive volume in all; else one.
    defects : list, optional
        Where the mesh does not close, its edges without a reverse or with a twin, as a
        (k, 2, 3) float array of their ends, are appended here.

    Returns
    -------
    (vertices (V, 3) float, triangles (T, 3) int) or None
    """
    import manifold3d as m3d

    sizes = np.array([len(p) for p in loops], dtype=np.int64)
    flat = np.concatenate(loops)
    g, x = planes.from_canvas(flat)
    label, n = _welded(x, tol)
    point = np.zeros((n, 3))
    point[label] = x
    start = np.cumsum(sizes) - sizes
    nxt = np.arange(len(flat)) + 1
    nxt[start + sizes - 1] = start
    edge, extra = _t_junctions(point, label, label[nxt], tol)
    xy, ids = flat, label
    if len(edge):
        xy, ids, sizes = _with_junctions(planes, flat, label, sizes, g, point, edge, extra)
    ends = np.cumsum(sizes).tolist()
    polys = [xy[a:b] for a, b in zip([0] + ends[:-1], ends)]
    tri = np.asarray(m3d.triangulate(polys), dtype=np.int64).reshape(-1, 3)
    tri = ids[tri]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 2] != tri[:, 0])]
    tri = _without_walls(tri)
    used, tri = np.unique(tri, return_inverse=True)
    tri = tri.reshape(-1, 3)
    v = point[used]
    if not _closed(tri, len(v)):
        if defects is not None:
            defects.append(v[_unpaired(tri, len(v))])
        return None
    if not (_positive(v, tri) if several else _one_shell(v, tri)):
        return None
    return v, tri


def _welded(x: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    """(label of each point, number of labels): points within ``tol``, chained, share one."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(x).query_pairs(tol, output_type="ndarray")
    m = len(x)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    n, label = connected_components(graph, directed=False)
    return label, n


def _t_junctions(point: np.ndarray, a: np.ndarray, b: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(outline edges, vertices): the vertices lying on the directed edges ``a[i] -> b[i]``
    that have no reverse edge, by edge and then in order from its start."""
    from scipy.spatial import cKDTree

    n = len(point)
    none = np.zeros(0, dtype=np.int64)
    code = a.astype(np.int64) * n + b
    lone = np.flatnonzero(~np.isin(code, b.astype(np.int64) * n + a) & (a != b))
    if len(lone) == 0:
        return none, none
    cand = np.unique(np.concatenate([a[lone], b[lone]]))
    pa, pb = point[a[lone]], point[b[lone]]
    hits = cKDTree(point[cand]).query_ball_point(0.5 * (pa + pb), 0.5 * np.linalg.norm(pb - pa, axis=1) + tol)
    e = np.repeat(lone, [len(h) for h in hits])
    if len(e) == 0:
        return none, none
    c = cand[np.concatenate(hits).astype(np.int64)]
    p, d = point[a[e]], point[b[e]] - point[a[e]]
    s = np.einsum("ij,ij->i", point[c] - p, d) / np.einsum("ij,ij->i", d, d)
    off = np.linalg.norm(p + s[:, None] * d - point[c], axis=1)
    on = (c != a[e]) & (c != b[e]) & (s > 0) & (s < 1) & (off <= tol)
    e, c, s = e[on], c[on], s[on]
    order = np.lexsort((s, e))
    return e[order], c[order]


def _with_junctions(planes, flat, label, sizes, g, point, edge, extra):
    """(canvas points, vertex labels, outline sizes) with the T-junction vertices
    ``extra`` put into the outlines after the start of their ``edge`` (their canvas
    points in the outline's own plane)."""
    more = np.bincount(edge, minlength=len(flat))
    at = np.cumsum(1 + more) - (1 + more)  # where each outline point goes
    out = np.zeros((len(flat) + len(edge), 2))
    ids = np.zeros(len(flat) + len(edge), dtype=np.int64)
    out[at], ids[at] = flat, label
    first = np.searchsorted(edge, edge)  # the first junction of each one's edge (sorted by edge)
    slot = at[edge] + 1 + np.arange(len(edge)) - first
    out[slot] = planes.to_canvas(g[edge], point[extra])
    ids[slot] = extra
    owner = np.repeat(np.arange(len(sizes)), sizes)
    return out, ids, sizes + np.bincount(owner[edge], minlength=len(sizes))


def _without_walls(tri: np.ndarray) -> np.ndarray:
    """The triangles less each pair of a triangle and its reverse: two operands' faces
    that touch, each covering the other's outer side (where rounding kept both), are
    inside the union."""
    n = int(tri.max()) + 1 if len(tri) else 1
    if n >= 2 ** 21:
        return tri

    def code(t):  # a triangle's corners from its least, as one number
        r = np.argmin(t, axis=1)
        k = np.arange(len(t))
        a, b, c = t[k, r], t[k, (r + 1) % 3], t[k, (r + 2) % 3]
        return (a * n + b) * n + c

    fwd, rev = code(tri), code(tri[:, ::-1])
    wall = np.isin(fwd, rev)
    return tri[~wall] if wall.any() else tri


def _closed(tri: np.ndarray, n: int) -> bool:
    """Every directed edge once, and its reverse once."""
    if len(tri) < 4:
        return False
    he = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]).astype(np.int64)
    code = he[:, 0] * n + he[:, 1]
    if len(np.unique(code)) != len(code):
        return False
    return bool(np.isin(he[:, 1] * n + he[:, 0], code).all())


def _unpaired(tri: np.ndarray, n: int) -> np.ndarray:
    """(k, 2) int: the directed edges with no reverse, or that occur more than once."""
    he = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]).astype(np.int64)
    code = he[:, 0] * n + he[:, 1]
    _, inverse, count = np.unique(code, return_inverse=True, return_counts=True)
    bad = ~np.isin(he[:, 1] * n + he[:, 0], code) | (count[inverse.ravel()] > 1)
    return he[bad]


def _one_shell(v: np.ndarray, tri: np.ndarray) -> bool:
    """One shell through edges, of positive volume."""
    from bipcad.polyhedron.intersect import shells

    if int(shells(tri, len(v)).max()) != 0:
        return False
    return _positive(v, tri)


def _positive(v: np.ndarray, tri: np.ndarray) -> bool:
    """Of positive volume in all."""
    a, b, c = (v[tri[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) > 0.0
