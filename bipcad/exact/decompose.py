"""Exact convex decomposition by cuts through reflex edges.

Minkowski sums distribute over unions (docs/design.md, section 1), so the exact
``S(t)`` of non-convex controls is the union of the convex BIPs of every
combination of their convex pieces. The pieces come from cutting: while a
piece has a reflex edge, split it by the plane through that edge that
bisects its dihedral angle. Both halves are convex at that edge, and the new
edges a plane makes across a face are convex, so the number of reflex edges
falls with every cut and the loop ends. A ring of reflex edges in one plane
(the inner side of a torus's cross-section) goes in one cut.

Where a reflex cut cannot be made or makes no progress, the piece is cut by the
plane of one of its own faces instead (a binary space partition by face planes
always ends in convex cells). Pieces are internal data: they are built with
``Polyhedron.from_internal`` (cleaned, never judged as user input), and a
rounding sliver that cleaning leaves without volume is dropped.

Of the reflex edges, the one cut first is the one whose plane holds the most
reflex edges (optionally, less those it crosses: a crossed reflex edge becomes
two). Cuts run
through the whole piece they split, so they also split regions that were convex
already: afterwards neighbouring pieces whose union is convex are merged again
(:func:`merge_convex`). A star-shaped polyhedron can instead be split into cones
from a point of its kernel, merged the same way (``star=True``).

The cuts are done by manifold3d (an exact-predicate Boolean kernel); nothing
here approximates: the union of the pieces is the input solid.
"""
from __future__ import annotations

import time

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.core.manifold import from_manifold, to_manifold
from bipcad.polyhedron.base import Polyhedron

__all__ = ["convex_pieces", "merge_convex"]


def _reflex_cut(poly: Polyhedron, crossings: bool = False) -> tuple[np.ndarray, float] | None:
    """The bisecting plane (normal, offset) of the reflex edge that takes the most
    reflex edges with it (``crossings``: the most, less those it crosses), or None
    when the polyhedron is convex.

    Any plane that contains a reflex edge resolves it (the solid's wedge there is
    wider than a half-turn, so each side of the plane keeps less than one). A plane
    that crosses another reflex edge splits it into two, one on each side, each to
    be cut again: with ``crossings`` the score is the reflex edges in the plane
    less those it crosses, else the edges in the plane alone; the first best edge
    is taken. On a star with random radii (80 triangles) the crossings give 47
    pieces instead of 70; the 20 mm calibration cube 106 instead of 146 (before
    merging).

    (The planes of the edge's two faces resolve it too; as candidates they made
    the cuts of some parts run away, so only bisectors are taken.)
    """
    conv = poly.edge_convexity
    reflex = np.flatnonzero(conv < -poly.tolerance.angle)
    if len(reflex) == 0:
        return None
    nl = poly.face_normals[poly.edge_faces[reflex, 0]]
    nr = poly.face_normals[poly.edge_faces[reflex, 1]]
    m = nl - nr  # the bisector that runs into the solid
    m /= np.linalg.norm(m, axis=1)[:, None]
    a = poly.vertices[poly.edges[reflex, 0]]
    b = poly.vertices[poly.edges[reflex, 1]]
    off = np.einsum("ij,ij->i", m, a)
    lin = poly.tolerance.linear(poly.vertices)
    sample = reflex if len(reflex) <= 400 else reflex[np.linspace(0, len(reflex) - 1, 400).astype(int)]
    idx = np.searchsorted(reflex, sample)
    # signed distances of every reflex edge's ends from each candidate plane
    sa = m[idx] @ a.T - off[idx, None]
    sb = m[idx] @ b.T - off[idx, None]
    inside = (np.abs(sa) <= lin) & (np.abs(sb) <= lin)
    crossed = ((sa > lin) & (sb < -lin)) | ((sa < -lin) & (sb > lin))
    score = inside.sum(axis=1) - (crossed.sum(axis=1) if crossings else 0)
    best = idx[int(np.argmax(score))]
    return m[best], float(off[best])


def convex_pieces(poly: Polyhedron, max_pieces: int = 10000, stats: dict | None = None,
                  merge: bool = True, star: bool = False, crossings: bool = False) -> list[Polyhedron]:
    """Split a polyhedron into convex polyhedra whose union is exactly it.

    Parameters
    ----------
    poly : Polyhedron
    max_pieces : int
        Give up (with an error) past this many pieces.
    stats : dict, optional
        Filled with the number of cuts of each kind (``reflex_cuts``, ``face_cuts``),
        the number of pieces the cuts made (``cut_pieces``), the merges of
        neighbouring pieces whose union is convex (``merges``) and ``seconds``.
    merge : bool
        Merge neighbouring pieces whose union is convex (:func:`merge_convex`);
        False: the pieces as the cuts leave them.
    star : bool
        Also try the cones of a star-shaped polyhedron from one point of its
        kernel, merged (:func:`_star_pieces`), and keep them when they are fewer
        than the merged cuts. Off by default: two stars with random radii (80
        triangles) then give 42 x 40 pieces instead of 61 x 50 and frames of
        0.30 s instead of 0.47 s (630 faces instead of 1,264; same run), but
        every cone carries a face of the control, so ``bipcad.exact.boundary`` keeps
        648 of the 1,680 combinations (500 of 3,050 by cuts: test_solid_real
        asks for under a quarter), and its count for two 320-triangle stars
        grows (1.30M normal-combinations against 1.01M, both past its limit).
    crossings : bool
        Choose each reflex cut by the reflex edges in its plane less the reflex
        edges it crosses (:func:`_reflex_cut`), instead of by those in its plane
        alone. Fewer pieces (stars of 80 triangles 70 -> 47, 320 triangles 385 ->
        263 with merging, the calibration cube 146 -> 89), off by default for now:
        ``bipcad.exact.boundary`` then keeps a larger share of the (fewer) combinations.

    Returns
    -------
    pieces : list of Polyhedron, each convex
    """
    if poly.is_convex:
        return [poly]
    start = time.perf_counter()
    # cut in coordinates about the part itself: far from the origin (CAD coordinates in
    # the thousands) the cuts' rounding and manifold3d's tolerance grow with the distance
    origin = 0.5 * (poly.vertices.min(axis=0) + poly.vertices.max(axis=0))
    stats = stats if stats is not None else {}
    local = poly.translated(-origin)
    cones = _star_pieces(local, stats) if merge and star else None
    if cones is not None:
        cones = merge_convex(cones, local, stats)
        stats["star_pieces"] = len(cones)
    # cuts may still give fewer pieces (an L-prism: 2 by one cut, its cones need more);
    # they are given up once past the merged cones' count: the cuts' own count (what
    # they gave before merging) is then no better, so neither choice gives more pieces
    cap = max_pieces if cones is None else min(max_pieces, len(cones))
    try:
        pieces = _cut_convex(local, cap, stats, crossings)
    except _TooMany:
        if cones is None:
            raise BipcadError(f"{poly.name or 'polyhedron'}: more than {max_pieces} convex pieces; "
                              f"give a decomposition of your own") from None
        pieces = None
    if pieces is not None:
        stats["cut_pieces"] = len(pieces)
        if merge:
            pieces = merge_convex(pieces, local, stats)
    if pieces is None or (cones is not None and len(cones) < len(pieces)):
        pieces = cones
        stats["method"] = "star"
    else:
        stats["method"] = "cuts"
    stats["seconds"] = time.perf_counter() - start
    stats["pieces"] = len(pieces)
    return [p.translated(origin) for p in pieces]


def _face_plane_cut(piece: Polyhedron) -> tuple[np.ndarray, float] | None:
    """The plane of the face that the most of the piece lies beyond (a non-convex
    piece has one), or None when every vertex lies below every face plane."""
    lin = piece.tolerance.linear(piece.vertices)
    over = piece.vertices @ piece.face_normals.T - piece.face_offsets[None, :]
    worst = over.max(axis=0)
    f = int(np.argmax(worst))
    if worst[f] <= lin:
        return None
    return piece.face_normals[f], float(piece.face_offsets[f])


def _triangle_planes(v: np.ndarray, t: np.ndarray, lin: float, limit: int = 24) -> list:
    """Planes of the mesh's own triangles that it reaches beyond by more than ``lin``,
    the farthest first (a non-convex closed mesh has one): (normal, offset) pairs.
    Triangles too thin to carry a trustworthy normal are skipped."""
    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    longest = np.max([np.linalg.norm(v[t[:, i]] - v[t[:, (i + 1) % 3]], axis=1) for i in range(3)], axis=0)
    ok = np.flatnonzero(area > 1e-6 * longest ** 2)
    n = cross[ok] / area[ok, None]
    d = np.einsum("ij,ij->i", n, v[t[ok, 0]])
    worst = (v @ n.T - d[None, :]).max(axis=0)
    order = np.argsort(worst)[::-1][:limit]
    return [(n[f], float(d[f])) for f in order if worst[f] > lin]


def _piece_of(v: np.ndarray, t: np.ndarray, poly: Polyhedron) -> Polyhedron | None:
    """A cut piece as a Polyhedron: internal data, cleaned by ``from_internal``; a piece
    that cleaning leaves without volume (a sliver of rounding) is None."""
    try:
        return Polyhedron.from_internal(v, t, poly.tolerance, name=poly.name)
    except BipcadError:
        return None


def _is_convex(piece: Polyhedron) -> bool:
    """``piece.is_convex``; a piece too thin for qhull's hull counts as not convex (it
    is then cut, or proved convex by its face planes)."""
    try:
        return piece.is_convex
    except Exception:
        piece._convex = None
        return False


def _hull_piece(solid, v: np.ndarray, poly: Polyhedron) -> Polyhedron | None:
    """A piece that is its own convex hull (within 1e-9 of its volume), as that hull."""
    from scipy.spatial import ConvexHull

    try:
        hull = ConvexHull(v)
    except Exception:
        return None
    if abs(hull.volume - abs(solid.volume())) > 1e-9 * hull.volume:
        return None
    tri = hull.simplices.copy()
    centre = v[hull.vertices].mean(axis=0)
    flip = np.einsum("ij,ij->i", np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]),
                     v[tri[:, 0]] - centre) < 0
    tri[flip] = tri[flip][:, ::-1]
    return _piece_of(v, tri, poly)


def _plane_split(solid, planes, volume: float, negligible: float):
    """The parts of the first of ``planes`` that really cuts the solid, or None."""
    for normal, offset in planes:
        halves = _split(solid, normal, offset)
        if not all(abs(h.volume()) > volume - negligible for h in halves):
            return halves
    return None


def _split(solid, normal, offset) -> list:
    out = []
    for half in solid.split_by_plane(tuple(normal), offset):
        if not half.is_empty():
            out.extend(half.decompose())
    return out


_DUST = 1e-6  # a sliver that neither cleans into a solid nor cuts, up to this part of the volume, is dropped


def _face_cut(solid, planes, volume: float, negligible: float, poly: Polyhedron, stats: dict, failure: str) -> list:
    """The fallback cut: the halves of the first of ``planes`` that really cuts ``solid``;
    none for a sliver of rounding that neither cleans into a solid nor cuts (its volume
    is measured in ``stats["dropped_volume"]``); an error naming ``failure`` otherwise."""
    halves = _plane_split(solid, planes, volume, negligible)
    if halves is None and volume <= _DUST * abs(poly.volume):
        stats["dropped_volume"] = stats.get("dropped_volume", 0.0) + volume
        return []
    if halves is None:
        raise BipcadError(f"{poly.name or 'polyhedron'}: internal: {failure}; please report this with the mesh")
    stats["face_cuts"] += 1
    return halves


class _TooMany(Exception):
    """The cuts passed their cap of pieces."""


def _cut_convex(poly: Polyhedron, max_pieces: int, stats: dict | None = None,
                crossings: bool = False) -> list[Polyhedron]:
    """Cut until every piece is convex.

    Each piece is cut by the bisecting plane of a reflex edge (the number of reflex
    edges falls with every cut). Where that cut is not possible or makes no progress
    (a piece locally convex everywhere within the tolerance, but not convex; a cut
    that leaves the piece whole), the piece is cut by the plane of one of its own
    faces that it reaches beyond: a piece never meets a plane again once cut by it,
    and there are finitely many face planes, so that always terminates (the cells
    of a binary space partition by face planes are convex).
    """
    todo = [(to_manifold(poly.vertices, poly.triangles), False)]
    done: list[Polyhedron] = []
    stats = stats if stats is not None else {}
    stats.setdefault("reflex_cuts", 0)
    stats.setdefault("face_cuts", 0)
    # a cut through vertices that sit a rounding error off its plane leaves slivers
    # of no volume; they add nothing to the union (the other pieces' closure holds them)
    negligible = 1e-14 * abs(poly.volume)
    while todo:
        solid, by_faces = todo.pop()
        volume = abs(solid.volume())
        if volume <= negligible:
            continue
        v, t = from_manifold(solid)
        piece = _piece_of(v, t, poly)
        if piece is None:
            piece = _hull_piece(solid, v, poly)
        if piece is None:
            # not a clean solid as it stands (parts pinched together along an edge, say):
            # cut it by one of its own triangles' planes, read off the raw mesh
            halves = _face_cut(solid, _triangle_planes(v, t, poly.tolerance.linear(v)), volume, negligible, poly,
                               stats, f"a cut piece of volume {volume:.6g} could not be cleaned into a solid nor cut")
            todo.extend((h, True) for h in halves)
            continue
        if _is_convex(piece):
            done.append(piece)
            continue
        halves = None
        if not by_faces:
            cut = _reflex_cut(piece, crossings)
            if cut is None:  # locally convex everywhere but not one convex shell: split the shells
                parts = solid.decompose()
                if len(parts) >= 2:
                    todo.extend((p, False) for p in parts)
                    continue
            else:
                normal, offset = cut
                # snap vertices within tolerance onto the plane first, so that the other reflex
                # edges of a ring (a rounding error off the plane) go with this cut instead of
                # leaving slivers behind
                dist = v @ normal - offset
                # only rounding is snapped: a file's own precision floor (32-bit STL) would
                # move real vertices
                near = np.abs(dist) <= 1e-9 * float(np.linalg.norm(np.ptp(v, axis=0)))
                snapped = solid
                if near.any():
                    v2 = v.copy()
                    v2[near] -= dist[near, None] * normal
                    try:
                        snapped = to_manifold(v2, t)
                    except BipcadError:
                        snapped = solid
                halves = _split(snapped, normal, offset)
                if all(abs(h.volume()) > volume - negligible for h in halves):
                    halves = None  # the cut left the piece whole
                else:
                    stats["reflex_cuts"] += 1
        if halves is None:
            cut = _face_plane_cut(piece)
            if cut is None:  # every vertex below every face plane: convex within the tolerance
                piece._convex = True
                done.append(piece)
                continue
            planes = [cut] + _triangle_planes(v, t, piece.tolerance.linear(v))
            halves = _face_cut(solid, planes, volume, negligible, poly, stats,
                               "no plane of a piece's own faces cuts it")
            todo.extend((h, True) for h in halves)
        else:
            todo.extend((h, False) for h in halves)
        if len(done) + len(todo) > max_pieces:
            raise _TooMany()
    return _weld(done, poly)


def _weld(pieces: list[Polyhedron], poly: Polyhedron) -> list[Polyhedron]:
    """Give the vertices that neighbouring pieces share one position.

    Cuts made at different times round a shared corner differently (by about
    1e-15); a union of the pieces would then keep their common faces as thin
    walls. Points closer than 1e-12 of the model's size become the same point.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if len(pieces) < 2:
        return pieces
    allv = np.concatenate([p.vertices for p in pieces])
    size = float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0)))
    pairs = cKDTree(allv).query_pairs(1e-12 * size, output_type="ndarray")
    if len(pairs) == 0:
        return pieces
    n = len(allv)
    _, label = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)),
                                    directed=False)
    _, first = np.unique(label, return_index=True)
    welded = allv[first[label]]
    out, start = [], 0
    for p in pieces:
        v = welded[start:start + len(p.vertices)]
        start += len(p.vertices)
        if np.array_equal(v, p.vertices):
            out.append(p)
            continue
        q = _piece_of(v, p.triangles, poly)
        out.append(q if q is not None and _is_convex(q) else p)
    return out


def merge_convex(pieces: list[Polyhedron], poly: Polyhedron, stats: dict | None = None) -> list[Polyhedron]:
    """Merge neighbouring convex pieces whose union is convex, greedily.

    Cuts run through the whole piece they split, so they also split regions that
    were convex already (a star's cut through one reflex edge crosses faces far
    from it). Two convex pieces with disjoint interiors whose union is convex are
    the two halves of that union cut by a plane, so they share a whole face and
    every corner of it: only pairs that share three vertices are candidates. A
    pair is merged when the convex hull of its vertices has no more volume than
    the two pieces (within what :attr:`Polyhedron.is_convex` allows), and the
    merged piece is the exact union of the two meshes (manifold3d), kept only if
    it is convex by :attr:`Polyhedron.is_convex` and its cleaned mesh has the
    pair's volume to 1e-12: no vertex moves, and the union of the pieces stays
    the control.

    The pairs go largest shared face first (the pair that is most nearly one
    piece), ties by piece index: the result is deterministic.

    Parameters
    ----------
    pieces : list of Polyhedron
        Convex, with disjoint interiors, vertices shared by neighbours welded
        (equal coordinates), as :func:`_cut_convex` leaves them.
    poly : Polyhedron
        The control (its name and tolerance).
    stats : dict, optional
        ``merges`` (merges made) and ``merge_tests`` (pairs tested) are added.

    Returns
    -------
    pieces : list of Polyhedron
    """
    import heapq

    stats = stats if stats is not None else {}
    stats.setdefault("merges", 0)
    stats.setdefault("merge_tests", 0)
    if len(pieces) < 2:
        return pieces
    pieces = list(pieces)
    allv = np.concatenate([p.vertices for p in pieces])
    # neighbours share corners exactly (welded), so equal coordinates are one vertex
    _, ids = np.unique(allv, axis=0, return_inverse=True)
    ids = ids.ravel()
    starts = np.cumsum([0] + [len(p.vertices) for p in pieces])
    corners = [frozenset(ids[starts[i]:starts[i + 1]].tolist()) for i in range(len(pieces))]
    at: dict[int, set] = {}  # vertex id -> pieces that have it
    for i, c in enumerate(corners):
        for x in c:
            at.setdefault(x, set()).add(i)
    alive = [True] * len(pieces)
    volumes = [abs(p.volume) for p in pieces]
    heap: list = []

    def push(i: int) -> None:
        """Queue the pairs of piece ``i`` with the living pieces it shares a face with."""
        counts: dict[int, int] = {}
        for x in corners[i]:
            for j in at[x]:
                if j != i and alive[j]:
                    counts[j] = counts.get(j, 0) + 1
        for j, n in counts.items():
            if n >= 3 and (j > i or i >= first_new):  # each pair once
                shared = corners[i] & corners[j]
                area = _shared_area(pieces[i], pieces[j], shared, allv_of)
                if area > 0:
                    heapq.heappush(heap, (-area, min(i, j), max(i, j)))

    first_new = len(pieces)  # pieces from here on are merged ones, queued with every neighbour
    allv_of: dict[int, np.ndarray] = {}
    for k in range(len(allv)):
        allv_of.setdefault(int(ids[k]), allv[k])
    for i in range(len(pieces)):
        push(i)
    while heap:
        _, i, j = heapq.heappop(heap)
        if not (alive[i] and alive[j]):
            continue
        stats["merge_tests"] += 1
        merged = _merged(pieces[i], pieces[j], volumes[i] + volumes[j], poly)
        if merged is None:
            continue
        stats["merges"] += 1
        alive[i] = alive[j] = False
        k = len(pieces)
        pieces.append(merged)
        alive.append(True)
        volumes.append(volumes[i] + volumes[j])
        corners.append(corners[i] | corners[j])
        for x in corners[k]:
            at[x].add(k)
        push(k)
    return [p for p, a in zip(pieces, alive) if a]


def _shared_area(a: Polyhedron, b: Polyhedron, shared, coords) -> float:
    """The area of the face two pieces share (0 when their shared corners span no
    face): the hull of the shared corners in the plane they lie in."""
    from scipy.spatial import ConvexHull

    p = np.array([coords[x] for x in sorted(shared)])
    centre = p.mean(axis=0)
    _, s, vt = np.linalg.svd(p - centre)
    scale = s[0] if s[0] > 0 else 1.0
    if s[1] <= 1e-9 * scale or s[2] > 1e-6 * scale:  # collinear, or not on one plane: no shared face
        return 0.0
    q = (p - centre) @ vt[:2].T
    try:
        return float(ConvexHull(q).volume)  # in 2-D, "volume" is the area
    except Exception:
        return 0.0


def _merged(a: Polyhedron, b: Polyhedron, volume: float, poly: Polyhedron) -> Polyhedron | None:
    """The union of two convex pieces as one convex piece, or None when it is not convex."""
    from scipy.spatial import ConvexHull

    pts = np.concatenate([a.vertices, b.vertices])
    # what is_convex allows the union (its area is at most the two areas together)
    allowed = 4.0 * poly.tolerance.linear(pts) * (a.area + b.area)
    try:
        hull = ConvexHull(pts)
    except Exception:
        return None
    if hull.volume - volume > allowed:
        return None
    union = to_manifold(a.vertices, a.triangles) + to_manifold(b.vertices, b.triangles)
    if abs(abs(union.volume()) - volume) > allowed:  # the pieces overlap or lost volume: not a merge
        return None
    v, t = from_manifold(union)
    piece = _piece_of(v, t, poly)
    # the cleaning welds points closer than the tolerance and drops corners that lie
    # within it of a straight line: a merge that moves the surface past rounding is
    # not made (the union of the pieces stays the union of the cuts, to 1e-12)
    if piece is None or abs(piece.volume - volume) > 1e-12 * volume or not _is_convex(piece):
        return None
    return piece


def _star_pieces(poly: Polyhedron, stats: dict) -> list[Polyhedron] | None:
    """Cones from one point over the faces, or None when the polyhedron is not
    clearly star-shaped.

    A point ``c`` strictly behind every face plane sees every face from inside:
    the cones from ``c`` over the faces (a pyramid over a convex face, a
    tetrahedron over each triangle of another) are then all positively oriented,
    and for a closed surface that bounds a solid (winding number 0 or 1 about
    every point) positively oriented cones cover each point of the solid once and
    nothing else. So they tile the polyhedron exactly: every vertex is one of
    its own, plus ``c``. ``c`` is the point farthest behind the nearest face plane
    (a linear programme), taken only when that distance is more than 1e-4 of the
    diagonal (thinner cones would be slivers). The cones are merged back into
    larger convex pieces by :func:`merge_convex`.

    A star with random radii (80 triangles) gives 42 pieces this way against 70
    by cuts; its cuts through one reflex edge each run through the whole piece.
    """
    from scipy.optimize import linprog

    n, d = poly.face_normals, poly.face_offsets
    diag = float(np.linalg.norm(np.ptp(poly.vertices, axis=0)))
    try:
        res = linprog(np.array([0.0, 0.0, 0.0, -1.0]), A_ub=np.c_[n, np.ones(len(n))], b_ub=d,
                      bounds=[(None, None)] * 3 + [(None, diag)], method="highs")
    except Exception:
        return None
    if res.status != 0 or res.x[3] <= 1e-4 * diag:
        return None
    c = res.x[:3]
    # the cones' sides are checked against the triangles themselves, not the face planes
    # (a face is planar within the tolerance only)
    tv = poly.vertices[poly.triangles]
    cross = np.cross(tv[:, 1] - tv[:, 0], tv[:, 2] - tv[:, 0])
    if np.any(np.einsum("ij,ij->i", cross, tv[:, 0] - c) <= 1e-4 * diag * np.linalg.norm(cross, axis=1)):
        return None
    pieces = []
    for f, loops in enumerate(poly.face_loops):
        tri = poly.triangles[poly.triangle_faces == f]
        shape = _loop_shape(poly.vertices[loops[0]], n[f]) if len(loops) == 1 else "other"
        if shape == "strict":  # a pyramid over the whole face, its faces known
            piece = _pyramid(poly, loops[0], n[f], c)
            if piece is not None:
                pieces.append(piece)
                continue
        groups = [tri] if shape == "convex" else [t[None] for t in tri]
        for g in groups:
            piece = _pyramid(poly, g[0], n[f], c) if len(g) == 1 else None
            if piece is None:
                piece = _cone(poly, g, c)
            if piece is None:
                return None
            pieces.append(piece)
    total = sum(p.volume for p in pieces)
    if abs(total - poly.volume) > 1e-9 * abs(poly.volume):
        return None
    stats["cones"] = len(pieces)
    # the cones share the polyhedron's own vertices and c, coordinate for coordinate: no weld
    return pieces


def _loop_shape(p: np.ndarray, normal: np.ndarray) -> str:
    """"strict" when a planar loop (counter-clockwise about ``normal``) turns left at
    every corner, "convex" when it turns left or goes straight (collinear corners of
    a CAD face are kept), "other" otherwise."""
    e = np.roll(p, -1, axis=0) - p
    turn = np.cross(np.roll(e, 1, axis=0), e) @ normal
    scale = np.linalg.norm(e, axis=1)
    scale = scale * np.roll(scale, 1)
    if np.all(turn > 1e-9 * scale):
        return "strict"
    return "convex" if np.all(turn >= -1e-12 * scale) else "other"


def _pyramid(poly: Polyhedron, loop: np.ndarray, normal: np.ndarray, c: np.ndarray) -> Polyhedron | None:
    """The pyramid from ``c`` over a strictly convex face loop (or one triangle) of the
    polyhedron, built directly: its base is that face, each side the plane through
    ``c`` and one edge (no two sides are coplanar: the loop turns at every corner, and
    ``c`` lies strictly behind the base)."""
    k = len(loop)
    v = np.concatenate([poly.vertices[loop], c[None]])
    a = np.arange(k)
    b = np.roll(a, -1)
    # the loop runs counter-clockwise seen from outside; the side over edge a -> b runs b, a, apex
    sides = np.stack([b, a, np.full(k, k)], axis=1)
    sn = np.cross(v[a] - v[b], v[k] - v[b])
    length = np.linalg.norm(sn, axis=1)
    if np.any(length <= 1e-12 * float(np.abs(v).max()) ** 2):  # a sliver side: let the cleaning judge it
        return None
    sn /= length[:, None]
    base = np.stack([np.zeros(k - 2, dtype=np.int64), np.arange(1, k - 1), np.arange(2, k)], axis=1)
    normals = np.concatenate([np.asarray(normal, dtype=float)[None], sn])
    loops = [(np.arange(k),)] + [(side,) for side in sides]
    triangles = np.concatenate([base, sides])
    faces = np.concatenate([np.zeros(k - 2, dtype=np.int64), np.arange(1, k + 1)])
    return Polyhedron(v, normals, loops, triangles, faces, poly.tolerance, poly.name)


def _cone(poly: Polyhedron, tri: np.ndarray, c: np.ndarray) -> Polyhedron | None:
    """The cone from ``c`` over a set of the polyhedron's triangles (one face or part
    of one): the triangles, and one side triangle per edge of their boundary."""
    used, local = np.unique(tri, return_inverse=True)
    local = local.reshape(-1, 3)
    v = np.concatenate([poly.vertices[used], c[None]])
    apex = len(used)
    directed = np.concatenate([local[:, [0, 1]], local[:, [1, 2]], local[:, [2, 0]]])
    key = {tuple(e) for e in directed.tolist()}
    # an edge the set's triangles do not share is on its boundary; the side faces it
    boundary = [e for e in directed.tolist() if (e[1], e[0]) not in key]
    sides = np.array([[b, a, apex] for a, b in boundary], dtype=np.int64)
    return _piece_of(v, np.concatenate([local, sides]), poly)
