"""Independent reference computations for the bipcad tests.

Nothing here calls bipcad's geometry: the oracles are brute force (convex
hulls of all weighted vertex sums), textbook formulas (Cox-de Boor), or
manifold3d's Minkowski sum for non-convex solids.
"""
from __future__ import annotations

from math import comb

import numpy as np
from scipy.spatial import ConvexHull


# ----------------------------------------------------------------- directions
def random_directions(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) unit vectors, plus the 6 axis directions and 8 diagonals."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    diag = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
    d = np.concatenate([d, axes, diag])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def support_of_points(points: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """max over points of u . x, for each direction u."""
    return (np.asarray(dirs) @ np.asarray(points, dtype=float).T).max(axis=1)


def expected_support(control_vertices, weights, dirs) -> np.ndarray:
    """sum_i w_i h_{P_i}(u), from the raw vertex arrays."""
    return sum(w * support_of_points(v, dirs) for w, v in zip(weights, control_vertices))


# ------------------------------------------------------------------ the bases
def bernstein_formula(t: float, n: int) -> np.ndarray:
    return np.array([comb(n, i) * t ** i * (1 - t) ** (n - i) for i in range(n + 1)])


def cox_de_boor(t: float, degree: int, knots) -> np.ndarray:
    """Textbook recursive B-spline basis; the right end of the domain belongs
    to the last non-empty span."""
    k = [float(x) for x in knots]
    n = len(k) - degree - 1
    hi = k[n]
    last = max(s for s in range(degree, n) if k[s] < k[s + 1])

    def N(i, p):
        if p == 0:
            if t == hi:
                return 1.0 if i == last else 0.0
            return 1.0 if k[i] <= t < k[i + 1] else 0.0
        out = 0.0
        if k[i + p] != k[i]:
            out += (t - k[i]) / (k[i + p] - k[i]) * N(i, p - 1)
        if k[i + p + 1] != k[i + 1]:
            out += (k[i + p + 1] - t) / (k[i + p + 1] - k[i + 1]) * N(i + 1, p - 1)
        return out

    return np.array([N(i, degree) for i in range(n)])


def clamped_uniform_knots(n_controls: int, degree: int) -> np.ndarray:
    inner = np.linspace(0.0, 1.0, n_controls - degree + 1)
    return np.concatenate([np.zeros(degree), inner, np.ones(degree)])


# --------------------------------------------------- brute-force convex sums
def minkowski_hull(control_vertices, weights) -> ConvexHull:
    """Convex hull of every sum sum_i w_i v_i (one vertex per control),
    built pairwise with a hull after each step; zero weights are skipped."""
    pts = None
    for w, v in zip(weights, control_vertices):
        if w == 0:
            continue
        wv = w * np.asarray(v, dtype=float)
        if pts is None:
            pts = wv
        else:
            pts = (pts[:, None, :] + wv[None, :, :]).reshape(-1, 3)
        pts = pts[ConvexHull(pts).vertices]
    return ConvexHull(pts)


def hull_distinct_planes(hull: ConvexHull, angle_tol: float = 1e-7) -> int:
    """Number of distinct facet planes (qhull splits flat facets into triangles):
    clusters of facet normals closer than angle_tol."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = hull.equations[:, :3]
    pairs = cKDTree(n).query_pairs(angle_tol, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(n), len(n)))
    return int(connected_components(graph, directed=False)[0])


def max_facet_violation(hull: ConvexHull, points: np.ndarray) -> float:
    """Largest n . x + d over facets and points (<= 0 inside)."""
    eq = hull.equations
    return float((np.asarray(points) @ eq[:, :3].T + eq[:, 3]).max())


def bbox_diagonal(points) -> float:
    p = np.asarray(points, dtype=float)
    return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))


# -------------------------------------------------------------- mesh checks
def faces_unique(triangles: np.ndarray) -> bool:
    s = np.sort(np.asarray(triangles), axis=1)
    return len(np.unique(s, axis=0)) == len(s)


def edges_paired(triangles: np.ndarray) -> bool:
    """Every directed edge occurs once and its reverse once."""
    t = np.asarray(triangles)
    d = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    fwd = {tuple(e) for e in d.tolist()}
    if len(fwd) != len(d):
        return False
    return all((b, a) in fwd for a, b in fwd)


def signed_volume(vertices, triangles) -> float:
    v = np.asarray(vertices, dtype=float)
    t = v[np.asarray(triangles)]
    c = v.mean(axis=0)  # about the centroid: less cancellation far from the origin
    a, b, d = t[:, 0] - c, t[:, 1] - c, t[:, 2] - c
    return float(np.einsum("ij,ij->i", a, np.cross(b, d)).sum() / 6.0)


def surface_area(vertices, triangles) -> float:
    t = np.asarray(vertices, dtype=float)[np.asarray(triangles)]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


# ------------------------------------------------- points, distances, inside
def sample_on_triangles(vertices, triangles, n: int, rng) -> np.ndarray:
    """n random points on the triangles, area-weighted, plus every vertex."""
    t = np.asarray(vertices, dtype=float)[np.asarray(triangles)]
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    pick = rng.choice(len(t), size=n, p=area / area.sum())
    r = rng.random((n, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    tri = t[pick]
    pts = tri[:, 0] + r[:, :1] * (tri[:, 1] - tri[:, 0]) + r[:, 1:] * (tri[:, 2] - tri[:, 0])
    return np.concatenate([pts, np.asarray(vertices, dtype=float)])


def point_triangle_distance(points, tris, chunk: int = 200) -> np.ndarray:
    """Unsigned distance from each point to the nearest triangle (brute force)."""
    from trimesh.triangles import closest_point

    points = np.asarray(points, dtype=float)
    tris = np.asarray(tris, dtype=float)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        pp = np.repeat(p, len(tris), axis=0)
        tt = np.tile(tris, (len(p), 1, 1))
        cp = closest_point(tt, pp)
        out[s:s + chunk] = np.linalg.norm(cp - pp, axis=1).reshape(len(p), len(tris)).min(axis=1)
    return out


def winding_number(points, tris, chunk: int = 200) -> np.ndarray:
    """Generalised winding number (van Oosterom-Strackee solid angles)."""
    points = np.asarray(points, dtype=float)
    tris = np.asarray(tris, dtype=float)
    out = np.empty(len(points))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk]
        a = tris[None, :, 0] - p[:, None]
        b = tris[None, :, 1] - p[:, None]
        c = tris[None, :, 2] - p[:, None]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        num = np.einsum("pij,pij->pi", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pij,pij->pi", a, b) * lc + np.einsum("pij,pij->pi", b, c) * la
               + np.einsum("pij,pij->pi", c, a) * lb)
        out[s:s + chunk] = (2 * np.arctan2(num, den)).sum(axis=1) / (4 * np.pi)
    return out
