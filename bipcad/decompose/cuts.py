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
from bipcad.decompose.piece import face_plane_cut, hull_piece, is_convex_piece, piece_of, tolerance_hull
from bipcad.polyhedron.base import Polyhedron

__all__ = ["CutsRanAway", "NoCut", "PART_FLOOR", "TooManyPieces", "cut_convex", "is_convex_piece", "piece_of",
           "reflex_cut", "split"]


_RING = 6  # reflex edges a face plane must take before it is chosen over the bisectors


def reflex_cut(poly: Polyhedron, crossings: bool = False, rings: bool = False) -> tuple[np.ndarray, float] | None:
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

    The planes of the edge's two faces resolve it too. Taken on ties they made the
    cuts of some parts run away, so (with ``rings``) a face plane is taken only where
    it scores at least ``_RING`` and twice the best bisector: the floor under a ring
    of walls (offset.scad's tube on its foot) takes the whole ring in one cut, where
    the 45-degree bisectors of its edges cross each other into slivers without end.

    Returns
    -------
    (normal (3,) float, offset float) or None
        With a third element, True, where the plane is a face plane through a ring.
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
    score = _plane_scores(m[idx], off[idx], a, b, lin, crossings)
    best = int(np.argmax(score))
    if not rings:
        return m[idx[best]], float(off[idx[best]])
    # a face's own plane resolves its reflex edges too (the wedge on one side becomes
    # flat): taken only where it takes a ring of them, at least _RING and twice what
    # the best bisector takes (the floor under a ring of walls, which bisectors cut
    # into crossing slivers); a face plane through a few edges of rounded numbers
    # (a tube's facet, 6 decimals) shaves slivers off the piece instead
    nf = np.concatenate([nl[idx], nr[idx]])
    face = _plane_scores(nf, np.einsum("ij,ij->i", nf, np.concatenate([a[idx], a[idx]])), a, b, lin, crossings)
    f = int(np.argmax(face))
    if face[f] >= max(_RING, 2 * score[best]):
        return nf[f], float(nf[f] @ a[idx[f % len(idx)]]), True
    return m[idx[best]], float(off[idx[best]])


def _plane_scores(normals: np.ndarray, offsets: np.ndarray, a: np.ndarray, b: np.ndarray, lin: float,
                  crossings: bool) -> np.ndarray:
    """Per candidate plane (``normals`` (p, 3), ``offsets`` (p,)), the reflex edges (ends
    ``a``, ``b`` (r, 3)) within ``lin`` of it, less (with ``crossings``) those it crosses."""
    sa = normals @ a.T - offsets[:, None]
    sb = normals @ b.T - offsets[:, None]
    inside = (np.abs(sa) <= lin) & (np.abs(sb) <= lin)
    crossed = ((sa > lin) & (sb < -lin)) | ((sa < -lin) & (sb > lin))
    return inside.sum(axis=1) - (crossed.sum(axis=1) if crossings else 0)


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


def _plane_split(solid, planes, volume: float, run: "_Cutting"):
    """The parts of the first of ``planes`` that really cuts the solid, or None."""
    for normal, offset in planes:
        halves = split(solid, normal, offset, run.rings)
        if _really_cut(halves, volume, run.negligible, run.rings):
            return halves
    return None


def _really_cut(parts, volume: float, negligible: float, rings: bool) -> bool:
    """Whether a cut of a part of ``volume`` made progress: with ``rings``, two parts or
    more of more than ``negligible`` volume (a cut that only shaves slivers of rounding
    off a piece leaves it as it was); else any part smaller than the whole."""
    if rings:
        return sum(abs(p.volume()) > negligible for p in parts) >= 2
    return not all(abs(p.volume()) > volume - negligible for p in parts)


def split(solid, normal, offset, faces: bool = False) -> list:
    """The connected parts of a manifold3d solid on either side of the plane
    ``normal . x = offset`` (``normal`` (3,) float): a list of manifold3d solids.

    Where the plane holds a face of the solid, manifold3d's ``split_by_plane`` can leave
    that face behind on the other side as a flap of no thickness, which no later cut
    takes away (offset.scad's foot under its tube, cut at the foot's top: both sides of
    the foot's top stayed with the tube). With ``faces``, each side is then the solid
    less the other side (a difference of the solid and its trim), which leaves none.
    """
    normal = np.asarray(normal, dtype=float)
    halves = None
    if faces:
        v, t = from_manifold(solid)
        on = np.abs(v @ normal - offset) <= 1e-9 * diag_of(v)
        if on[t].all(axis=1).any():
            halves = (solid - solid.trim_by_plane(tuple(-normal), -offset),
                      solid - solid.trim_by_plane(tuple(normal), offset))
    if halves is None:
        halves = solid.split_by_plane(tuple(normal), offset)
    out = []
    for half in halves:
        if not half.is_empty():
            out.extend(half.decompose())
    return out


PART_FLOOR = 8000  # triangles a part of the bisectors' cuts may have whatever the control's size (_cut_step)
_DUST = 1e-6  # a sliver that neither cleans into a solid nor cuts, up to this part of the volume, is dropped


@dataclass(frozen=True)
class _Cutting:
    """What every step of one decomposition shares: the control, the volume below which
    a part is rounding (``negligible``), the choice of reflex cut (``crossings``,
    ``rings``), the cap of cuts, and the counts."""

    poly: Polyhedron
    negligible: float
    crossings: bool
    stats: dict
    rings: bool = False
    max_cuts: int | None = None
    part_floor: int = 0


def _face_cut(solid, planes, volume: float, run: _Cutting, failure: str) -> list:
    """The fallback cut: the halves of the first of ``planes`` that really cuts ``solid``;
    none for a sliver of rounding that neither cleans into a solid nor cuts (its volume
    is measured in ``stats["dropped_volume"]``); an error naming ``failure`` otherwise.
    A sliver that small is offered only its first two planes: a Boolean on one takes up
    to a second (far-out-ring.off's, 1e-14 of the ring's volume, tried 25 planes each)."""
    poly, stats = run.poly, run.stats
    dust = volume <= _DUST * abs(poly.volume)
    halves = _plane_split(solid, planes[:2] if dust else planes, volume, run)
    if halves is None and dust:
        stats["dropped_volume"] = stats.get("dropped_volume", 0.0) + volume
        return []
    if halves is None:
        raise NoCut(f"{poly.name or 'polyhedron'}", failure)
    stats["face_cuts"] += 1
    return halves


class NoCut(BipcadError):
    """(internal) No plane cuts a piece that is neither convex nor a sliver to drop;
    ``reason`` says why, without the part's name."""

    def __init__(self, name: str, reason: str):
        super().__init__(f"{name}: internal: {reason}; please report this with the mesh")
        self.reason = reason


class TooManyPieces(Exception):
    """The cuts passed their cap of pieces."""


class CutsRanAway(Exception):
    """The cuts passed their cap of cuts, or made a part of more than twice the control's
    triangles + 1,000 (and at least the floor given) (slivers cut off and cut again
    without end)."""


@dataclass(frozen=True)
class _Step:
    """What one part taken from the queue became: a convex piece (``done``), or
    ``parts`` to cut again, each with whether a face-plane cut made it; ``counted``:
    the cap of pieces is checked after it (as after every cut of a non-convex piece)."""

    done: Polyhedron | None = None
    parts: tuple = ()
    counted: bool = False


def cut_convex(poly: Polyhedron, max_pieces: int, stats: dict | None = None,
               crossings: bool = False, rings: bool = False, max_cuts: int | None = None,
               part_floor: int = 0) -> list[Polyhedron]:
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
        ``reflex_cuts``, ``face_cuts``, ``ring_cuts`` (with ``rings``) are added, and
        ``dropped_volume`` where a sliver of rounding was dropped.
    crossings : bool
        As for :func:`reflex_cut`.
    rings : bool
        Cut a ring of reflex edges by a face plane that holds them all
        (:func:`reflex_cut`), split along a plane that holds a face without leaving a
        flap (:func:`split`), and count a cut that only shaves slivers off a piece as
        no cut: offset.scad 41 pieces in 0.4 s, where the bisectors run away;
        example005.scad 36 against 421. They fail on others (the 20 mm calibration
        cube), so :func:`~bipcad.decompose.convex.convex_pieces` tries both ways.
    max_cuts : int, optional
        Raise :class:`CutsRanAway` past this many cuts.
    part_floor : int
        Raise :class:`CutsRanAway` on a part of more triangles than this and than twice
        the control's + 1,000 (:data:`PART_FLOOR` for the bisectors: angle_block.STL's
        654 grow a part of 5,196; with rings, idler_riser's grew past 57,000 in 2 min).

    Returns
    -------
    pieces : list of Polyhedron, each convex, shared corners welded
    """
    todo = [(to_manifold(poly.vertices, poly.triangles), False)]
    done: list[Polyhedron] = []
    stats = stats if stats is not None else {}
    stats.setdefault("reflex_cuts", 0)
    stats.setdefault("face_cuts", 0)
    stats.setdefault("ring_cuts", 0)
    # a cut through vertices that sit a rounding error off its plane leaves slivers
    # of no volume; they add nothing to the union (the other pieces' closure holds them)
    run = _Cutting(poly, 1e-14 * abs(poly.volume), crossings, stats, rings, max_cuts, part_floor)
    while todo:
        step = _cut_step(*todo.pop(), run)
        if step.done is not None:
            done.append(step.done)
        todo.extend(step.parts)
        if step.counted and len(done) + len(todo) > max_pieces:
            raise TooManyPieces()
        if max_cuts is not None and stats["reflex_cuts"] + stats["face_cuts"] > max_cuts:
            raise CutsRanAway(f"more than {max_cuts:,} cuts")
    return _weld(done, poly)


def _cut_step(solid, by_faces: bool, run: _Cutting) -> _Step:
    """One part of the queue: dropped (no volume), done (convex), or cut in two or more."""
    volume = abs(solid.volume())
    if volume <= run.negligible:
        return _Step()
    v, t = from_manifold(solid)
    if len(t) > max(2 * len(run.poly.triangles) + 1000, run.part_floor):
        # slivers cut again and again pile up corners (far-out-ring.off, 3,072 triangles:
        # a part of 33,930 on which a manifold3d Boolean crashed the process); a small
        # control's parts may grow far past twice its size before they fall apart
        # (angle_block.STL, 654 triangles: a part of 5,196 on the way to 400 pieces)
        raise CutsRanAway(f"a part of {len(t):,} triangles, from a control of {len(run.poly.triangles):,}")
    piece = piece_of(v, t, run.poly)
    if piece is None:
        piece = hull_piece(solid, v, run.poly)
    if piece is None:
        # not a clean solid as it stands (parts pinched together along an edge, say):
        # cut it by one of its own triangles' planes, read off the raw mesh; where none
        # reaches past the tolerance it is convex within it: its hull, where that lies
        # within the tolerance of the piece
        planes = _triangle_planes(v, t, run.poly.tolerance.linear(v))
        thick = volume > _DUST * abs(run.poly.volume)  # not a sliver of rounding, which is dropped
        hull = None if planes else tolerance_hull(solid, v, t, run.poly, slab=thick)
        if hull is not None:
            run.stats["tolerance_hulls"] = run.stats.get("tolerance_hulls", 0) + 1
            return _Step(done=hull)
        halves = _face_cut(solid, planes, volume, run,
                           f"a cut piece of volume {volume:.6g} could not be cleaned into a solid nor cut")
        return _Step(parts=tuple((h, True) for h in halves))
    if is_convex_piece(piece):
        return _Step(done=piece)
    step = None if by_faces else _reflex_step(solid, v, t, piece, volume, run)
    if step is not None:
        return step
    cut = face_plane_cut(piece)
    if cut is None:  # every vertex below every face plane: convex within the tolerance
        piece._convex = True
        return _Step(done=piece)
    planes = [cut] + _triangle_planes(v, t, piece.tolerance.linear(v))
    halves = _face_cut(solid, planes, volume, run, "no plane of a piece's own faces cuts it")
    return _Step(parts=tuple((h, True) for h in halves), counted=True)


def _reflex_step(solid, v: np.ndarray, t: np.ndarray, piece: Polyhedron, volume: float,
                 run: _Cutting) -> _Step | None:
    """The piece cut through a reflex edge (or split into its shells where it is locally
    convex everywhere), or None where that makes no progress."""
    cut = reflex_cut(piece, run.crossings, run.rings)
    if cut is None:  # locally convex everywhere but not one convex shell: split the shells
        parts = solid.decompose()
        return _Step(parts=tuple((p, False) for p in parts)) if len(parts) >= 2 else None
    normal, offset = cut[:2]
    halves = split(_snapped(solid, v, t, normal, offset), normal, offset, run.rings)
    if not _really_cut(halves, volume, run.negligible, run.rings):
        return None  # the cut left the piece whole (but for slivers of rounding)
    run.stats["reflex_cuts"] += 1
    run.stats["ring_cuts"] += len(cut) == 3
    return _Step(parts=tuple((h, False) for h in halves), counted=True)


def _snapped(solid, v: np.ndarray, t: np.ndarray, normal: np.ndarray, offset: float):
    """The solid with the vertices within rounding of the plane moved onto it, so that
    the other reflex edges of a ring (a rounding error off the plane) go with this cut
    instead of leaving slivers behind."""
    dist = v @ normal - offset
    # only rounding is snapped: a file's own precision floor (32-bit STL) would
    # move real vertices
    near = np.abs(dist) <= 1e-9 * diag_of(v)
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
