"""Planar faces of a closed triangle mesh: its triangles grouped into coplanar regions.

The Minkowski construction works on faces, not triangles: a box must be six
faces. A *face* is a connected set of triangles whose every vertex lies
within the tolerance of one plane, the face's own plane. That is measured
against the face's plane, never from neighbour to neighbour: a fan of a
hundred triangles round a capsule's pole is coplanar from each triangle to
the next, but its apex is far off the plane of the rim, so it must stay
several faces.

Flat triangles (no area to speak of, see :func:`bipcad.core.triangles.flat_triangles`)
have no normal; each joins the face across its longest edge, whose plane
holds it to within the tolerance.

The loops of the faces are :func:`bipcad.polyhedron.loops.region_loops`.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from bipcad.core.errors import InvalidPolyhedron
from bipcad.core.triangles import longest_edges, triangle_normals

__all__ = ["HalfEdges", "coplanar_regions"]


class HalfEdges:
    """Half-edges of a closed, oriented, edge-manifold triangle mesh.

    Half-edge ``h = 3 t + s`` runs ``triangles[t, s] -> triangles[t, (s+1) % 3]``.

    Attributes
    ----------
    tail, head : (3m,) int
    triangle : (3m,) int
    twin : (3m,) int
        The half-edge running the other way along the same edge.
    """

    def __init__(self, triangles: np.ndarray, n_vertices: int):
        t = np.asarray(triangles, dtype=np.int64)
        self.tail = t.ravel()
        self.head = t[:, [1, 2, 0]].ravel()
        self.triangle = np.repeat(np.arange(len(t)), 3)
        key = self.tail * n_vertices + self.head
        order = np.argsort(key)
        self.twin = order[np.searchsorted(key[order], self.head * n_vertices + self.tail)]
        self.opposite = t[:, [2, 0, 1]].ravel()  # the corner facing each half-edge


def coplanar_regions(vertices: np.ndarray, triangles: np.ndarray, tol: float, flat: np.ndarray,
                     half: HalfEdges | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Group triangles into planar faces.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
        Closed, oriented, edge-manifold.
    tol : float
        Every vertex of a face lies within ``tol`` of the face's plane.
    flat : (m,) bool
        Triangles without a meaningful normal (they join a neighbour's face).

    Returns
    -------
    region : (m,) int
        The face of each triangle, ``0 .. R-1``.
    normals : (R, 3) float
        Outward unit normal of each face.

    Raises
    ------
    InvalidPolyhedron
        When a connected set of flat triangles touches no face with an area
        (a part of the mesh with no volume at all).
    """
    v = np.asarray(vertices, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64)
    m = len(tri)
    if half is None:
        half = HalfEdges(tri, len(v))
    normals, twice = triangle_normals(v, tri)
    offsets = np.einsum("ij,ij->i", normals, v[tri[:, 0]])
    t1, t2 = half.triangle, half.triangle[half.twin]
    far2 = half.opposite[half.twin]
    # the far corner of one triangle against the plane of the other, measured against the
    # plane that is better defined: the triangle whose smallest height is larger (a thin
    # triangle's own plane tilts with any rounding of its corners)
    _, longest = longest_edges(v, tri)
    height = twice / np.where(longest > 0, longest, 1.0)
    first_is_better = height[t1] >= height[t2]
    d12 = np.abs(np.einsum("ij,ij->i", normals[t1], v[far2]) - offsets[t1])
    d21 = np.abs(np.einsum("ij,ij->i", normals[t2], v[half.opposite]) - offsets[t2])
    near = np.where(first_is_better, d12, d21) <= tol
    same = near & ~flat[t1] & ~flat[t2] & (np.einsum("ij,ij->i", normals[t1], normals[t2]) > 0)
    graph = coo_matrix((np.ones(int(same.sum())), (t1[same], t2[same])), shape=(m, m))
    _, region = connected_components(graph, directed=False)
    region = _split_drifting(v, tri, region, normals, twice, flat, same, half, tol)
    region = _absorb_small(v, tri, region, normals, twice, flat, half, tol)
    region = _absorb_flat(v, tri, region, flat, half)
    _, region = np.unique(region, return_inverse=True)
    region = region.reshape(-1)
    return region, _region_normals(v, tri, region, normals, twice, flat)


def _region_normals(v, tri, region, normals, twice, flat):
    n_regions = int(region.max()) + 1
    rn = np.zeros((n_regions, 3))
    w = np.where(flat, 0.0, twice)
    np.add.at(rn, region, normals * w[:, None])
    norm = np.linalg.norm(rn, axis=1)
    return rn / np.where(norm > 0, norm, 1.0)[:, None]


def _deviation(v, tri, region, rn):
    """(R,) float: half the spread of ``n_R . x`` over each region's vertices (the
    distance of the farthest vertex from the best plane of that normal)."""
    n_regions = len(rn)
    corner_region = np.repeat(region, 3)
    proj = np.einsum("ij,ij->i", rn[corner_region], v[tri.ravel()])
    lo = np.full(n_regions, np.inf)
    hi = np.full(n_regions, -np.inf)
    np.minimum.at(lo, corner_region, proj)
    np.maximum.at(hi, corner_region, proj)
    return 0.5 * (hi - lo)


def _split_drifting(v, tri, region, normals, twice, flat, same, half, tol):
    """Regions whose vertices do not all lie within ``tol`` of one plane (coplanar
    only from neighbour to neighbour) are grown again from their largest
    triangles, each new face keeping the plane of its seed."""
    rn = _region_normals(v, tri, region, normals, twice, flat)
    bad = np.flatnonzero(_deviation(v, tri, region, rn) > tol)
    if len(bad) == 0:
        return region
    region = region.copy()
    next_label = int(region.max()) + 1
    # the non-flat triangles of every bad region, largest first, found in one sort
    candidates = np.flatnonzero(np.isin(region, bad) & ~flat)
    candidates = candidates[np.lexsort((-twice[candidates], region[candidates]))]
    starts = np.searchsorted(region[candidates], bad)
    ends = np.searchsorted(region[candidates], bad, side="right")
    for r, lo, hi in zip(bad, starts, ends):
        members = candidates[lo:hi]
        assigned = {}
        for seed in members:
            if seed in assigned:
                continue
            label = next_label
            next_label += 1
            n, d = normals[seed], float(normals[seed] @ v[tri[seed, 0]])
            assigned[seed] = label
            stack = [seed]
            while stack:
                t = stack.pop()
                for h in range(3 * t, 3 * t + 3):
                    if not same[h]:
                        continue
                    u = int(half.triangle[half.twin[h]])
                    if u in assigned or region[u] != r:
                        continue
                    if np.all(np.abs(v[tri[u]] @ n - d) <= tol):
                        assigned[u] = label
                        stack.append(u)
        for t, label in assigned.items():
            region[t] = label
    return region


def _absorb_small(v, tri, region, normals, twice, flat, half, tol, small: int = 16):
    """A small face whose vertices all lie within ``tol`` of a neighbouring face's
    plane belongs to that face (a tiny, slightly tilted triangle in the middle
    of a flat face fails the neighbour test only because its own normal is
    poorly defined)."""
    _, region = np.unique(region, return_inverse=True)
    region = region.reshape(-1)
    rn = _region_normals(v, tri, region, normals, twice, flat)
    counts = np.bincount(region[~flat], minlength=len(rn))
    r1 = region[half.triangle]
    r2 = region[half.triangle[half.twin]]
    cross = (r1 != r2) & (counts[r1] <= small) & (counts[r1] > 0) & (counts[r2] > counts[r1])
    if not cross.any():
        return region
    pairs = np.unique(np.stack([r1[cross], r2[cross]], axis=1), axis=0)
    # the plane of each target face: normal and the centre of its projections
    dev = _deviation(v, tri, region, rn)
    corner_region = np.repeat(region, 3)
    proj = np.einsum("ij,ij->i", rn[corner_region], v[tri.ravel()])
    lo = np.full(len(rn), np.inf)
    np.minimum.at(lo, corner_region, proj)
    centre = lo + dev
    order = np.argsort(-counts[pairs[:, 1]], kind="stable")  # prefer the largest neighbour
    pairs = pairs[order]
    fits = _fits_plane(v, tri, region, flat, pairs, rn, centre, tol)
    target = np.arange(len(rn))
    merged_into = np.zeros(len(rn), dtype=bool)
    # the merges in order of preference: which pair merges depends on the ones before it
    for a, b in pairs[fits].tolist():
        if target[a] != a or merged_into[a] or target[b] != b:
            continue
        target[a] = b
        merged_into[b] = True
    return target[region]


def _fits_plane(v, tri, region, flat, pairs, rn, centre, tol):
    """(P,) bool: for each pair ``(a, b)`` of faces, ``a`` faces the same way as ``b``
    and every corner of ``a``'s non-flat triangles lies within ``tol`` of ``b``'s plane.

    The triangles are grouped by face with one sort, so the cost follows the
    corners tested (a small face's few triangles per pair), not the mesh size
    per pair."""
    a, b = pairs[:, 0], pairs[:, 1]
    members = np.flatnonzero(~flat)
    members = members[np.argsort(region[members], kind="stable")]
    start = np.searchsorted(region[members], a)
    count = np.searchsorted(region[members], a, side="right") - start
    # the triangles of a, pair after pair: member positions start[p] .. start[p] + count[p] - 1
    pair_of = np.repeat(np.arange(len(pairs)), count)
    offset = np.arange(len(pair_of)) - np.repeat(np.cumsum(count) - count, count)
    t = members[np.repeat(start, count) + offset]
    depth = np.abs(np.einsum("ikj,ij->ik", v[tri[t]], rn[b[pair_of]]) - centre[b[pair_of]][:, None])
    worst = np.zeros(len(pairs))
    np.maximum.at(worst, pair_of, depth.max(axis=1))
    return (np.einsum("ij,ij->i", rn[a], rn[b]) > 0) & (worst <= tol)


def _absorb_flat(v, tri, region, flat, half):
    """Each flat triangle joins the face across its longest edge (whose plane
    holds its apex); chains of flat triangles follow each other to a real face."""
    if not flat.any():
        return region
    region = region.copy()
    slot, _ = longest_edges(v, tri)
    todo = np.flatnonzero(flat)
    resolved = ~flat.copy()
    across = half.triangle[half.twin[3 * todo + slot[todo]]]
    for _ in range(len(todo) + 1):
        ok = resolved[across]
        if not ok.any():
            break
        region[todo[ok]] = region[across[ok]]
        resolved[todo[ok]] = True
        todo, across = todo[~ok], across[~ok]
        if len(todo) == 0:
            break
    if len(todo):  # a flat triangle whose longest edge meets another flat one: any resolved neighbour
        for _ in range(len(todo) + 1):
            progress = False
            keep = []
            for t in todo:
                nb = [int(half.triangle[half.twin[h]]) for h in range(3 * t, 3 * t + 3)]
                nb = [u for u in nb if resolved[u]]
                if nb:
                    region[t] = region[nb[0]]
                    resolved[t] = True
                    progress = True
                else:
                    keep.append(t)
            todo = np.array(keep, dtype=np.int64)
            if not progress or len(todo) == 0:
                break
    if len(todo):
        raise InvalidPolyhedron(f"{len(todo)} triangles of no area form a part of the surface that encloses "
                                f"nothing (first triangle {int(todo[0])})")
    return region
