"""Per-triangle geometry and the clean-up of degenerate triangles.

A closed mesh may hold triangles of no area: caps whose apex lies on the
opposite edge (exporters close T-junctions that way), needles, the rounding
slivers of a Boolean. They have no normal of their own, so they must not take
part in deciding which triangles are coplanar; but they are part of the
closed surface, so they are not simply deleted either (that would open it).
"""
from __future__ import annotations

import numpy as np

__all__ = ["triangle_normals", "row_groups", "longest_edges", "flat_triangles", "drop_collapsed", "drop_cancelling_pairs", "cross3",
           "winding_numbers", "hull_triangles", "edges_pair",
           "directed_edges_pair"]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays, bit for bit ``np.cross(a, b)`` (the same
    products and differences), without its axis handling: about 20 us less a call, which
    is most of the cost on the dozen-face controls of the paper's scale."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def triangle_normals(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and twice the areas.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int

    Returns
    -------
    normals : (m, 3) float
        Unit normal of each triangle (counter-clockwise = outward); zero for
        a triangle of zero area.
    twice_area : (m,) float
    """
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    twice = np.linalg.norm(cross, axis=1)
    safe = np.where(twice > 0, twice, 1.0)
    return cross / safe[:, None], twice


def longest_edges(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The longest edge of each triangle and its length.

    Returns
    -------
    slot : (m,) int
        ``s`` such that the longest edge runs ``triangles[:, s] ->
        triangles[:, (s + 1) % 3]``.
    length : (m,) float
    """
    p = vertices[triangles]
    lengths = np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2)  # edge s runs corner s -> s+1
    slot = np.argmax(lengths, axis=1)
    return slot, lengths[np.arange(len(triangles)), slot]


def flat_triangles(vertices: np.ndarray, triangles: np.ndarray, tol: float) -> np.ndarray:
    """Triangles whose apex lies within ``tol`` of their longest edge.

    The vertex opposite the longest edge always projects inside that edge,
    so its distance to the edge is the triangle's height there: at most
    ``tol`` means the triangle is flat to within the tolerance (a cap or a
    needle) and its normal means nothing.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    tol : float

    Returns
    -------
    flat : (m,) bool
    """
    _, twice = triangle_normals(vertices, triangles)
    _, longest = longest_edges(vertices, triangles)
    height = twice / np.where(longest > 0, longest, 1.0)
    return (height <= tol) | (longest == 0)


def drop_collapsed(triangles: np.ndarray) -> np.ndarray:
    """(m,) bool: triangles that still have three distinct corners (after a weld)."""
    t = triangles
    return (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])


def edges_pair(triangles: np.ndarray) -> bool:
    """True when the triangles close: each has three distinct corners, and every directed
    edge ``u -> v`` occurs once and its reverse ``v -> u`` once (a closed, oriented,
    edge-manifold mesh: every edge shared by exactly two triangles running it opposite
    ways). No triangles at all do not close."""
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(t) == 0 or not drop_collapsed(t).all():
        return False
    return directed_edges_pair(t.ravel(), t[:, [1, 2, 0]].ravel())


def directed_edges_pair(u: np.ndarray, v: np.ndarray) -> bool:
    """True when every directed edge ``u[i] -> v[i]`` (non-negative ints) occurs once and
    its reverse once: the edges of closed, consistently oriented loops or triangles."""
    u, v = np.asarray(u, dtype=np.int64), np.asarray(v, dtype=np.int64)
    if len(u) == 0:
        return True
    n = int(max(u.max(), v.max())) + 1
    key = np.sort(u * n + v)
    if np.any(key[1:] == key[:-1]):
        return False
    return bool(np.array_equal(key, np.sort(v * n + u)))


def row_groups(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The group of each row of sorted corner triples (groups numbered in lexicographic
    order of the rows) and the size of each group, as ``np.unique(key, axis=0,
    return_inverse=True, return_counts=True)`` gives them, by one sort of a 1-D key
    where the triples fit one 64-bit integer (row-wise unique sorts records, slowly)."""
    n = int(key.max()) + 1 if len(key) else 1
    if n ** 3 >= 2 ** 63:
        _, group, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        return group.reshape(-1), counts
    flat = (key[:, 0] * n + key[:, 1]) * n + key[:, 2]
    _, group, counts = np.unique(flat, return_inverse=True, return_counts=True)
    return group.reshape(-1), counts


def drop_cancelling_pairs(triangles: np.ndarray) -> np.ndarray:
    """(m,) bool: keep-mask that removes pairs of triangles on the same three
    vertices with opposite orientation.

    Such a pair is a flat pillow of no volume (what a weld leaves of a fin or
    a sliver); each is the other's neighbour across all three edges, so
    taking both away keeps the rest of the mesh closed. Same-orientation
    copies are left in place (they are a real error, reported later).
    """
    if len(triangles) == 0:
        return np.zeros(0, dtype=bool)
    t = np.asarray(triangles)
    key = np.sort(t, axis=1)
    # orientation parity: even permutation of the sorted corners or not
    rot = np.argmin(t, axis=1)
    rolled = np.take_along_axis(t, (rot[:, None] + np.arange(3)) % 3, axis=1)
    parity = rolled[:, 1] < rolled[:, 2]
    group, counts = row_groups(key)
    keep = np.ones(len(t), dtype=bool)
    # the triangles of each repeated corner set, found with one sort (not a pass over all per set)
    repeated = np.flatnonzero(counts[group] > 1)
    repeated = repeated[np.argsort(group[repeated], kind="stable")]
    bounds = np.flatnonzero(np.diff(group[repeated])) + 1
    for members in np.split(repeated, bounds) if len(repeated) else []:
        pos, neg = members[parity[members]], members[~parity[members]]
        k = min(len(pos), len(neg))
        keep[pos[:k]] = False
        keep[neg[:k]] = False
    return keep


def winding_numbers(vertices, triangles, points) -> np.ndarray:
    """Generalised winding number of a closed triangle mesh at points.

    The sum of the signed solid angles of the triangles seen from each point
    (Van Oosterom–Strackee), over 4π: 1 inside an outward shell, -1 inside an
    inward one, 0 outside, 1/2 on a face.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    points : (p, 3) float

    Returns
    -------
    w : (p,) float
    """
    v = np.asarray(vertices, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    out = np.zeros(len(pts))
    if len(tri) == 0 or len(pts) == 0:
        return out
    corners = v[tri]                                 # (m, 3, 3)
    step = max(1, 400_000 // len(tri))  # points per batch: (p, m, 3, 3) stays ~30 MB
    for s in range(0, len(pts), step):
        q = pts[s:s + step]
        r = corners[None, :, :, :] - q[:, None, None, :]  # (p, m, 3, 3)
        a, b, c = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        num = np.einsum("pmi,pmi->pm", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pmi,pmi->pm", a, b) * lc + np.einsum("pmi,pmi->pm", b, c) * la
               + np.einsum("pmi,pmi->pm", c, a) * lb)
        out[s:s + step] = np.arctan2(num, den).sum(axis=1) / (2.0 * np.pi)
    return out


def hull_triangles(points: np.ndarray, hull) -> np.ndarray:
    """The triangles of a convex hull, each turned to face outward.

    qhull does not orient its simplices: each one is turned to agree with the
    outward normal of its facet (``hull.equations``).

    Parameters
    ----------
    points : (n, 3) float
        The points ``hull`` was taken of.
    hull : scipy.spatial.ConvexHull

    Returns
    -------
    triangles : (T, 3) int, counter-clockwise seen from outside
    """
    tri = hull.simplices.copy()
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    inward = np.einsum("ij,ij->i", cross3(b - a, c - a), hull.equations[:, :3]) < 0  # once per convex BIP
    tri[inward] = tri[inward][:, ::-1]
    return tri
