"""Planar faces of a closed triangle mesh: coplanar regions and their loops.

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

Loops keep every boundary vertex except those within the tolerance of the
line through the kept neighbours on the same chain (the boundary between the
same two faces), so the loaded surface stays within the tolerance of the
file's.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from bipcad.core.errors import InvalidPolyhedron
from bipcad.core.triangles import longest_edges, triangle_normals

__all__ = ["HalfEdges", "coplanar_regions", "region_loops"]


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


def region_loops(vertices: np.ndarray, triangles: np.ndarray, region: np.ndarray, tol: float,
                 half: HalfEdges | None = None) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """The boundary loops of each face, with straight-run vertices dropped.

    A vertex on the boundary of exactly two faces is dropped when it lies
    within ``tol`` of the segment between the kept vertices around it on
    that boundary (Douglas-Peucker along each chain between the same two
    faces, decided once per chain so both faces drop the same vertices).
    Vertices inside a face (on no loop) are dropped with it.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    region : (m,) int
    tol : float

    Returns
    -------
    loops_of : list of list of (k,) int
        Per face, its loops (in the caller's vertex numbers; not yet ordered
        outer first).
    kept : (n,) bool
        Vertices that stay in some loop.
    """
    v = np.asarray(vertices, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64)
    n_v = len(v)
    n_regions = int(region.max()) + 1
    if half is None:
        half = HalfEdges(tri, n_v)
    hregion = region[half.triangle]
    boundary = hregion != hregion[half.twin]
    # every loop, face after face (each face's loops in the order of their first half-edge)
    flat_loops, sizes, owner = _chain_loops(half.tail, hregion, half.twin, boundary, n_regions)
    every = _split(flat_loops, sizes)
    pairs = _vertex_face_pairs(tri, region, n_regions)
    regions_at = np.bincount(pairs[:, 0], minlength=n_v)
    # a vertex met twice by one face's loops (a pinch) is a corner whatever its count
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    appear = np.bincount(flat_loops, minlength=n_v)
    candidate = (regions_at == 2) & (appear == 2)
    # the two faces at each candidate vertex (pairs is sorted by vertex, then face)
    first = np.searchsorted(pairs[:, 0], np.arange(n_v))
    face_a = pairs[np.minimum(first, len(pairs) - 1), 1]
    face_b = pairs[np.minimum(first + 1, len(pairs) - 1), 1]
    dropped = np.zeros(n_v, dtype=bool)
    with_candidates = np.flatnonzero(np.add.reduceat(candidate[flat_loops], starts) > 0) if every else []
    for i in with_candidates:
        r, lp = owner[i], every[i]
        for run in _chains(lp, candidate):
            w = run[1]
            other = face_b[w] if face_a[w] == r else face_a[w]
            if other > r:  # each chain once: from the face with the smaller number
                _simplify(v, run, tol, dropped)
    kept = ~dropped
    if not dropped.any():
        loops_of = _per_face(every, owner, n_regions)
    else:
        touched = np.flatnonzero(np.add.reduceat(dropped[flat_loops], starts) > 0)
        changed = True
        while changed:  # a face that thin is kept exactly as its triangles made it
            changed = False
            for i in touched:
                lp = every[i]
                if np.count_nonzero(kept[lp]) < 3 and not kept[lp].all():
                    kept[lp] = True
                    changed = True
        shortened = [lp for lp in every]
        for i in touched:
            shortened[i] = every[i][kept[every[i]]]
        loops_of = _per_face(shortened, owner, n_regions)
    used = np.zeros(n_v, dtype=bool)
    used[flat_loops[kept[flat_loops]]] = True
    return loops_of, used


def _vertex_face_pairs(tri, region, n_regions):
    """(k, 2) int: the distinct (vertex, face) incidences, sorted by vertex then face.

    One sort of a 1-D key: ``np.unique(..., axis=0)`` on the (3m, 2) rows sorts
    structured records and was the slowest step of a large load."""
    key = tri.ravel() * n_regions + np.repeat(region, 3)
    key.sort()
    keep = np.ones(len(key), dtype=bool)
    keep[1:] = key[1:] != key[:-1]
    key = key[keep]
    return np.stack([key // n_regions, key % n_regions], axis=1)


def _chains(loop, candidate):
    """Split a loop into runs between corners (non-candidate vertices), each with
    at least one interior vertex; the interior vertices of a run all lie on the
    boundary with the same other face. A loop made only of candidates is one
    closed run, split in two at its smallest vertex and the one halfway round."""
    k = len(loop)
    corners = np.flatnonzero(~candidate[loop])
    if len(corners) == 0:
        ring = np.roll(loop, -int(np.argmin(loop)))
        half_k = k // 2
        return [ring[:half_k + 1], np.concatenate([ring[half_k:], ring[:1]])]
    out = []
    for i, c in enumerate(corners):
        nxt = corners[(i + 1) % len(corners)]
        idx = np.arange(c, nxt + (k if nxt <= c else 0) + 1) % k
        if len(idx) > 2:
            out.append(loop[idx])
    return out


def _simplify(v, run, tol, dropped):
    """Douglas-Peucker: mark the interior vertices of ``run`` that lie within ``tol``
    of the segment between the vertices kept around them."""
    stack = [(0, len(run) - 1)]
    p = v[run]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = p[i], p[j]
        seg = b - a
        length2 = float(seg @ seg)
        q = p[i + 1:j] - a
        if length2 > 0:
            s = np.clip(q @ seg / length2, 0.0, 1.0)
            dist = np.linalg.norm(q - s[:, None] * seg, axis=1)
        else:
            dist = np.linalg.norm(q, axis=1)
        k = int(np.argmax(dist))
        if dist[k] <= tol:
            dropped[run[i + 1:j]] = True
        else:
            stack.append((i, i + 1 + k))
            stack.append((i + 1 + k, j))


def _chain_loops(hu, hregion, twin, boundary, n_regions):
    """Chain the boundary half-edges of each region (planar face) into loops.

    The successor of a boundary half-edge u -> v is found by turning about v
    inside the region (next half-edge of the triangle, across its twin, ...)
    until the region's boundary is met again. That stays right where a face
    touches itself at a vertex (a hole touching the outer loop), where "the
    boundary half-edge leaving v" is ambiguous.

    Parameters
    ----------
    hu : (3T,) int, the vertex each half-edge 3t+s leaves
    hregion : (3T,) int, the region of each half-edge's triangle
    twin : (3T,) int, the opposite half-edge
    boundary : (3T,) bool, half-edges whose twin is in another region

    Returns
    -------
    flat : (H,) int
        The vertices of every loop, loop after loop: region by region, a
        region's loops in the order of their first half-edge (by tail vertex),
        each from that half-edge on.
    sizes : (L,) int, the length of each loop
    owner : (L,) int, the region of each loop
    """
    def nxt(h):
        return 3 * (h // 3) + (h % 3 + 1) % 3

    hb = np.flatnonzero(boundary)
    # visit boundary half-edges by region, then by tail vertex (a stable order for loop starts)
    hb = hb[np.lexsort((hu[hb], hregion[hb]))]
    where = np.full(len(hu), -1, dtype=np.int64)
    where[hb] = np.arange(len(hb))
    c = nxt(hb)
    active = np.flatnonzero(~boundary[c])
    while len(active):  # turn about the head vertex until the region's boundary
        c[active] = nxt(twin[c[active]])
        active = active[~boundary[c[active]]]
    succ = where[c]
    order, sizes = _cycles(succ)
    owner = hregion[hb[order[np.cumsum(sizes) - sizes]]] if len(sizes) else np.zeros(0, dtype=np.int64)
    return hu[hb[order]].astype(np.int64), sizes, owner


def _split(flat: np.ndarray, sizes: np.ndarray) -> list:
    """Views of ``flat`` in consecutive pieces of ``sizes`` (``np.split`` costs several
    microseconds a piece; a slice a fraction of one)."""
    ends = np.cumsum(sizes).tolist()
    return [flat[a:b] for a, b in zip([0] + ends[:-1], ends)]


def _per_face(loops: list, owner: np.ndarray, n_regions: int) -> list:
    """The loops of each face: ``loops`` (in face order) grouped by ``owner``."""
    loops_of = [[] for _ in range(n_regions)]
    for r, lp in zip(owner.tolist(), loops):
        loops_of[r].append(lp)
    return loops_of


def _cycles(succ):
    """The cycles of a permutation, each from its smallest element.

    Parameters
    ----------
    succ : (n,) int, a permutation of ``0 .. n-1`` (the successor of each element)

    Returns
    -------
    order : (n,) int
        The elements cycle by cycle, the cycles in order of their smallest
        element, each cycle from its smallest element on along ``succ`` (the
        order of walking the elements in turn and following each unseen one's
        cycle).
    sizes : (k,) int
        The length of each cycle, in that order.

    The position of each element along its cycle comes from list ranking by
    pointer jumping (``log2`` of the longest cycle passes over the arrays), not
    from a walk per element.
    """
    n = len(succ)
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    ids = np.arange(n)
    n_cycles, cycle = connected_components(coo_matrix((np.ones(n), (ids, succ)), shape=(n, n)), directed=False)
    start = np.full(n_cycles, n, dtype=np.int64)
    np.minimum.at(start, cycle, ids)
    size = np.bincount(cycle, minlength=n_cycles)
    # cut each cycle before its start: the element whose successor is the start ends the list
    jump = np.where(succ == start[cycle][succ], -1, succ)
    dist = (jump >= 0).astype(np.int64)  # steps to the end of the list, once the jumps reach it
    while True:
        live = np.flatnonzero(jump >= 0)
        if len(live) == 0:
            break
        ahead = jump[live]
        dist[live] += dist[ahead]  # reads the values of before this pass: live and ahead never
        jump[live] = jump[ahead]   # collide within one fancy assignment's source
    position = size[cycle] - 1 - dist
    order = np.argsort(start[cycle] * n + position, kind="stable")
    return order, size[np.argsort(start, kind="stable")]
