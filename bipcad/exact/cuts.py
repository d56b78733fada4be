"""Cutting a polyhedron into convex pieces: by the planes through reflex edges,
and by face planes where those fail.

While a piece has a reflex edge, it is split by the plane through that edge
that bisects its dihedral angle (:func:`reflex_cut`). Both halves are convex at
that edge, and the new edges a plane makes across a face are convex, so the
number of reflex edges falls with every cut and the loop ends. A ring of reflex
edges in one plane (the inner side of a torus's cross-section) goes in one cut.

Where a reflex cut cannot be made or makes no progress, the piece is cut by the
plane of one of its own faces instead (a binary space partition by face planes
always ends in convex cells). Pieces are internal data: they are built with
``Polyhedron.from_internal`` (cleaned, never judged as user input), and a
rounding sliver that cleaning leaves without volume is dropped. The cuts are
done by manifold3d (an exact-predicate Boolean kernel).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.polygons import diag_of
from bipcad.core.errors import BipcadError
from bipcad.core.manifold import from_manifold, to_manifold
from bipcad.polyhedron.base import Polyhedron

__all__ = ["TooManyPieces", "cut_convex", "is_convex_piece", "piece_of", "reflex_cut", "split"]


def reflex_cut(poly: Polyhedron, crossings: bool = False) -> tuple[np.ndarray, float] | None:
    """The bisecting plane of the reflex edge that takes the most reflex edges with it
    (``crossings``: the most, less those it crosses), or None when the polyhedron is convex.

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

    Returns
    -------
    (normal (3,) float, offset float) or None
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
    # in blocks: a cut part of Prusa.stl (17k corners, 34k triangles) asked for 4.5 GB
    step = max(1, 2_000_000 // max(len(v), 1))
    worst = np.concatenate([(v @ n[i:i + step].T - d[None, i:i + step]).max(axis=0)
                            for i in range(0, len(n), step)]) if len(n) else np.zeros(0)
    order = np.argsort(worst)[::-1][:limit]
    return [(n[f], float(d[f])) for f in order if worst[f] > lin]


def piece_of(v: np.ndarray, t: np.ndarray, poly: Polyhedron) -> Polyhedron | None:
    """A cut piece as a Polyhedron: internal data, cleaned by ``from_internal``; a piece
    that cleaning leaves without volume (a sliver of rounding) is None.

    Parameters
    ----------
    v : (n, 3) float
    t : (m, 3) int
    poly : Polyhedron
        The control (its tolerance and name).
    """
    try:
        piece = Polyhedron.from_internal(v, t, poly.tolerance, name=poly.name)
    except BipcadError:
        return None
    # the cleaning of a loop a few tolerances wide can triangulate it the wrong way round
    # (a sliver of example005.scad at 4 units: one edge twice in one direction)
    edges = np.concatenate([piece.triangles[:, [0, 1]], piece.triangles[:, [1, 2]], piece.triangles[:, [2, 0]]])
    if len(np.unique(edges, axis=0)) != len(edges):
        return None
    return piece


def is_convex_piece(piece: Polyhedron) -> bool:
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
    return piece_of(v, _outward(v, hull.simplices.copy()), poly)


def _outward(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """A convex hull's triangles, each turned to face away from the hull's centre."""
    centre = v[np.unique(tri)].mean(axis=0)
    flip = np.einsum("ij,ij->i", np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]),
                     v[tri[:, 0]] - centre) < 0
    tri[flip] = tri[flip][:, ::-1]
    return tri


def _rounded_hull(solid, v: np.ndarray, t: np.ndarray, poly: Polyhedron, loose: bool = False) -> Polyhedron | None:
    """A piece convex within the tolerance that neither cleans nor is its own hull to
    1e-9, as the hull of its corners less those within the tolerance of a kept one; None
    when it is not convex within the tolerance.

    A cut through a corner where several cuts met before leaves a cluster of corners a
    rounding error apart (example005.scad: five within 1e-4 at one apex, the file's
    float precision 7.6e-5): the cleaning welds some of them and the mesh pinches
    into an edge of four faces, while no triangle plane cuts the piece (it is convex
    within the tolerance). No corner moves: a dropped one lies within the tolerance
    of a kept one, so the hull lies within the tolerance of the piece; its volume may
    differ from the piece's by what ``is_convex`` allows (4 x tolerance x area),
    measured in ``stats["hull_excess"]`` by the caller. ``loose``: without the test that
    no triangle plane of the piece has a vertex beyond it (for a piece no plane cuts).
    """
    from scipy.spatial import ConvexHull, cKDTree

    lin = poly.tolerance.linear(v)
    if not loose and _triangle_planes(v, t, lin, limit=1):
        return None
    try:
        corners = v[ConvexHull(v).vertices]
    except Exception:
        return None
    keep = np.ones(len(corners), dtype=bool)
    tree = cKDTree(corners)
    for i in range(len(corners)):
        if keep[i]:
            near = np.asarray(tree.query_ball_point(corners[i], lin), dtype=np.int64)
            keep[near[near > i]] = False
    w = corners[keep]
    try:
        hull = ConvexHull(w)
    except Exception:
        return None
    area = 0.5 * np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1).sum()
    if abs(hull.volume - abs(solid.volume())) > 4.0 * lin * area:
        return None
    piece = piece_of(w, _outward(w, hull.simplices.copy()), poly)
    if piece is None or not is_convex_piece(piece):
        # too thin for the cleaning's face planes (a wedge a few tolerances thick whose
        # merged faces meet at a reflex angle): the hull's own facets, convex by qhull
        piece = _facet_polyhedron(w, hull, poly)
    return piece


def _facet_polyhedron(w: np.ndarray, hull, poly: Polyhedron) -> Polyhedron | None:
    """The convex hull of ``w`` as a polyhedron whose faces are qhull's facets (its
    triangles with one plane equation make one face), built directly, not cleaned."""
    tri = _outward(w, hull.simplices.copy())
    eq, group = np.unique(hull.equations, axis=0, return_inverse=True)
    group = group.ravel()
    used = np.unique(tri)
    remap = np.full(len(w), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    tri = remap[tri]
    loops = []
    for f in range(len(eq)):
        loop = _boundary_loop(tri[group == f])
        if loop is None:
            return None
        loops.append((loop,))
    piece = Polyhedron(w[used], eq[:, :3] / np.linalg.norm(eq[:, :3], axis=1)[:, None], loops, tri, group,
                       poly.tolerance, poly.name)
    return piece if is_convex_piece(piece) else None


def _boundary_loop(tri: np.ndarray) -> np.ndarray | None:
    """The one boundary loop of a fan of consistently oriented triangles, in their
    direction; None where it is not one loop."""
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]).tolist()
    key = {tuple(e) for e in directed}
    nxt = {a: b for a, b in directed if (b, a) not in key}
    if not nxt:
        return None
    start = next(iter(nxt))
    loop = [start]
    while len(loop) <= len(nxt):
        b = nxt[loop[-1]]
        if b == start:
            break
        loop.append(b)
    return np.array(loop, dtype=np.int64) if len(loop) == len(nxt) else None


def _plane_split(solid, planes, volume: float, negligible: float):
    """The parts of the first of ``planes`` that really cuts the solid, or None."""
    for normal, offset in planes:
        halves = split(solid, normal, offset)
        if not all(abs(h.volume()) > volume - negligible for h in halves):
            return halves
    return None


def split(solid, normal, offset) -> list:
    """The connected parts of a manifold3d solid on either side of the plane
    ``normal . x = offset`` (``normal`` (3,) float): a list of manifold3d solids."""
    out = []
    for half in solid.split_by_plane(tuple(normal), offset):
        if not half.is_empty():
            out.extend(half.decompose())
    return out


_DUST = 1e-6  # a sliver that neither cleans into a solid nor cuts, up to this part of the volume, is dropped


@dataclass(frozen=True)
class _Cutting:
    """What every step of one decomposition shares: the control, the volume below which
    a part is rounding (``negligible``), the choice of reflex cut, and the counts."""

    poly: Polyhedron
    negligible: float
    crossings: bool
    stats: dict


def _face_cut(solid, v: np.ndarray, t: np.ndarray, planes, run: _Cutting, failure: str, counted: bool):
    """The fallback cut: a step to the halves of the first of ``planes`` that really cuts
    ``solid``; where none does, nothing for a sliver of rounding (up to ``_DUST`` of the
    volume, measured in ``stats["dropped_volume"]``), else the piece's rounded hull where
    that is within the tolerance of it by volume (no plane cuts off more than rounding:
    what is not convex is a rounding error); an error naming ``failure`` otherwise."""
    poly, stats = run.poly, run.stats
    volume = abs(solid.volume())
    halves = _plane_split(solid, planes, volume, run.negligible)
    if halves is not None:
        stats["face_cuts"] += 1
        return _Step(parts=tuple((h, True) for h in halves), counted=counted)
    if volume <= _DUST * abs(poly.volume):
        stats["dropped_volume"] = stats.get("dropped_volume", 0.0) + volume
        return _Step()
    piece = _rounded_hull(solid, v, t, poly, loose=True)
    if piece is not None:
        return _hull_step(piece, volume, stats)
    halves = _middle_split(solid, v, volume, run.negligible)
    if halves is None:
        raise BipcadError(f"{poly.name or 'polyhedron'}: internal: {failure}; please report this with the mesh")
    stats["middle_cuts"] = stats.get("middle_cuts", 0) + 1
    return _Step(parts=tuple((h, False) for h in halves), counted=True)


def _middle_split(solid, v: np.ndarray, volume: float, negligible: float):
    """The last resort: the solid cut across the middle of its longest extent, or None
    when that leaves it whole.

    It always ends: each such cut halves that extent, the other cuts between two of
    them are finitely many (reflex edges fall, face planes run out), and a part
    whose bounding box holds no more than ``_DUST`` of the control's volume is
    dropped (by volume) or cleaned: the boxes shrink until one of those happens.
    """
    lo, hi = v.min(axis=0), v.max(axis=0)
    axis = int(np.argmax(hi - lo))
    normal = np.zeros(3)
    normal[axis] = 1.0
    return _plane_split(solid, [(normal, 0.5 * float(lo[axis] + hi[axis]))], volume, negligible)


def _hull_step(piece: Polyhedron, volume: float, stats: dict):
    """A rounded hull taken as a done piece, counted in ``rounded_hulls`` and ``hull_excess``."""
    stats["rounded_hulls"] = stats.get("rounded_hulls", 0) + 1
    stats["hull_excess"] = stats.get("hull_excess", 0.0) + abs(piece.volume) - volume
    return _Step(done=piece)


class TooManyPieces(Exception):
    """The cuts passed their cap of pieces."""


@dataclass(frozen=True)
class _Step:
    """What one part taken from the queue became: a convex piece (``done``), or
    ``parts`` to cut again, each with whether a face-plane cut made it; ``counted``:
    the cap of pieces is checked after it (as after every cut of a non-convex piece)."""

    done: Polyhedron | None = None
    parts: tuple = ()
    counted: bool = False


def cut_convex(poly: Polyhedron, max_pieces: int, stats: dict | None = None,
               crossings: bool = False) -> list[Polyhedron]:
    """Cut until every piece is convex.

    Each piece is cut by the bisecting plane of a reflex edge (the number of reflex
    edges falls with every cut). Where that cut is not possible or makes no progress
    (a piece locally convex everywhere within the tolerance, but not convex; a cut
    that leaves the piece whole), the piece is cut by the plane of one of its own
    faces that it reaches beyond: a piece never meets a plane again once cut by it,
    and there are finitely many face planes, so that always terminates (the cells
    of a binary space partition by face planes are convex).

    Parameters
    ----------
    poly : Polyhedron
    max_pieces : int
        Raise :class:`TooManyPieces` past this many pieces.
    stats : dict, optional
        ``reflex_cuts`` and ``face_cuts`` are added (and ``dropped_volume`` where a
        sliver of rounding was dropped).
    crossings : bool
        As for :func:`reflex_cut`.

    Returns
    -------
    pieces : list of Polyhedron, each convex, shared corners welded
    """
    todo = [(to_manifold(poly.vertices, poly.triangles), False)]
    done: list[Polyhedron] = []
    stats = stats if stats is not None else {}
    stats.setdefault("reflex_cuts", 0)
    stats.setdefault("face_cuts", 0)
    # a cut through vertices that sit a rounding error off its plane leaves slivers
    # of no volume; they add nothing to the union (the other pieces' closure holds them)
    run = _Cutting(poly, 1e-14 * abs(poly.volume), crossings, stats)
    while todo:
        step = _cut_step(*todo.pop(), run)
        if step.done is not None:
            done.append(step.done)
        todo.extend(step.parts)
        if step.counted and len(done) + len(todo) > max_pieces:
            raise TooManyPieces()
    return _weld(done, poly)


def _cut_step(solid, by_faces: bool, run: _Cutting) -> _Step:
    """One part of the queue: dropped (no volume), done (convex), or cut in two or more."""
    volume = abs(solid.volume())
    if volume <= run.negligible:
        return _Step()
    v, t = from_manifold(solid)
    piece = piece_of(v, t, run.poly)
    if piece is None:
        piece = _hull_piece(solid, v, run.poly)
    if piece is None:
        return _uncleaned_step(solid, v, t, volume, run)
    if is_convex_piece(piece):
        return _Step(done=piece)
    step = None if by_faces else _reflex_step(solid, v, t, piece, volume, run)
    if step is not None:
        return step
    cut = _face_plane_cut(piece)
    if cut is None:  # every vertex below every face plane: convex within the tolerance
        piece._convex = True
        return _Step(done=piece)
    planes = [cut] + _triangle_planes(v, t, piece.tolerance.linear(v))
    return _face_cut(solid, v, t, planes, run, "no plane of a piece's own faces cuts it", True)


def _uncleaned_step(solid, v: np.ndarray, t: np.ndarray, volume: float, run: _Cutting) -> _Step:
    """A part that does not clean into a solid and is not its own hull: dropped when it is
    thinner than twice the tolerance (a sliver of rounding, counted in
    ``stats["dropped_volume"]``), else its rounded hull where it is convex within the
    tolerance, else cut by one of its own triangles' planes."""
    stats, lin = run.stats, run.poly.tolerance.linear(v)
    area = 0.5 * np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1).sum()
    # a slab of thickness h has volume h x area / 2: 2 V / A is its thickness (a needle's
    # is its radius); example005.scad leaves ~300 of them (1.6e-7 of its volume), each
    # one made into a piece of its own they made 692 pieces instead of 421
    if 2.0 * volume <= 2.0 * lin * area:
        stats["dropped_volume"] = stats.get("dropped_volume", 0.0) + volume
        stats["slivers"] = stats.get("slivers", 0) + 1
        return _Step()
    piece = _rounded_hull(solid, v, t, run.poly)
    if piece is not None:
        return _hull_step(piece, volume, stats)
    # not a clean solid as it stands (parts pinched together along an edge, say):
    # cut it by one of its own triangles' planes, read off the raw mesh
    return _face_cut(solid, v, t, _triangle_planes(v, t, lin), run,
                     f"a cut piece of volume {volume:.6g} could not be cleaned into a solid nor cut", False)


def _reflex_step(solid, v: np.ndarray, t: np.ndarray, piece: Polyhedron, volume: float,
                 run: _Cutting) -> _Step | None:
    """The piece cut through a reflex edge (or split into its shells where it is locally
    convex everywhere), or None where that makes no progress."""
    cut = reflex_cut(piece, run.crossings)
    if cut is None:  # locally convex everywhere but not one convex shell: split the shells
        parts = solid.decompose()
        return _Step(parts=tuple((p, False) for p in parts)) if len(parts) >= 2 else None
    normal, offset = cut
    halves = split(_snapped(solid, v, t, normal, offset, run.poly.tolerance), normal, offset)
    if all(abs(h.volume()) > volume - run.negligible for h in halves):
        return None  # the cut left the piece whole
    run.stats["reflex_cuts"] += 1
    return _Step(parts=tuple((h, False) for h in halves), counted=True)


def _snapped(solid, v: np.ndarray, t: np.ndarray, normal: np.ndarray, offset: float, tolerance):
    """The solid with the vertices within half the tolerance of the plane moved onto it, so that
    the other reflex edges of a ring (a rounding error off the plane) go with this cut
    instead of leaving slivers behind."""
    dist = v @ normal - offset
    # within half the tolerance (which moves no vertex past it): snapping only rounding
    # (1e-9 of the diagonal), example005.scad's float32 floor left a sliver at every vertex
    # of a ring, ~1,200 of 2,600 cut parts did not clean, and scaled to 4 units it failed
    near = np.abs(dist) <= 0.5 * tolerance.linear(v)
    if not near.any():
        return solid
    v2 = v.copy()
    v2[near] -= dist[near, None] * normal
    try:
        return to_manifold(v2, t)
    except BipcadError:
        return solid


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
    size = diag_of(allv)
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
        q = piece_of(v, p.triangles, poly)
        out.append(q if q is not None and is_convex_piece(q) else p)
    return out
