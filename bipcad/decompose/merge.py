"""Merging neighbouring convex pieces whose union is convex.

Cuts run through the whole piece they split, so they also split regions that
were convex already (a star's cut through one reflex edge crosses faces far
from it); star cones are one per face. :func:`merge_convex` joins neighbours
back into larger convex pieces without moving a vertex: the union of the
pieces stays the control.
"""
from __future__ import annotations

import heapq

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.core.manifold import from_manifold, to_manifold
from bipcad.decompose.piece import is_convex_piece, piece_of
from bipcad.polyhedron.base import Polyhedron

__all__ = ["merge_convex"]


def merge_convex(pieces: list[Polyhedron], poly: Polyhedron, stats: dict | None = None) -> list[Polyhedron]:
    """Merge neighbouring convex pieces whose union is convex, greedily.

    Two convex pieces with disjoint interiors whose union is convex are the two
    halves of that union cut by a plane, so they share a whole face and every
    corner of it: only pairs that share three vertices are candidates. A pair is
    merged when the convex hull of its vertices has no more volume than the two
    pieces (within what :attr:`Polyhedron.is_convex` allows), and the merged
    piece is the exact union of the two meshes (manifold3d), kept only if it is
    convex by :attr:`Polyhedron.is_convex` and its cleaned mesh has the pair's
    volume to 1e-12: no vertex moves, and the union of the pieces stays the
    control.

    The pairs go largest shared face first (the pair that is most nearly one
    piece), ties by piece index: the result is deterministic.

    Parameters
    ----------
    pieces : list of Polyhedron
        Convex, with disjoint interiors, vertices shared by neighbours welded
        (equal coordinates), as :func:`bipcad.decompose.cuts.cut_convex` leaves them.
    poly : Polyhedron
        The control (its name and tolerance).
    stats : dict, optional
        ``merges`` (merges made) and ``merge_tests`` (pairs tested) are added.

    Returns
    -------
    pieces : list of Polyhedron
    """
    stats = stats if stats is not None else {}
    stats.setdefault("merges", 0)
    stats.setdefault("merge_tests", 0)
    if len(pieces) < 2:
        return pieces
    return _Merger(pieces, poly).run(stats)


class _Merger:
    """The pieces, which corners (vertex ids) each has, which pieces have each corner,
    and the queue of neighbouring pairs, largest shared face first."""

    def __init__(self, pieces: list[Polyhedron], poly: Polyhedron):
        self.poly = poly
        self.pieces = list(pieces)
        allv = np.concatenate([p.vertices for p in self.pieces])
        # neighbours share corners exactly (welded), so equal coordinates are one vertex
        _, ids = np.unique(allv, axis=0, return_inverse=True)
        ids = ids.ravel()
        starts = np.cumsum([0] + [len(p.vertices) for p in self.pieces])
        self.corners = [frozenset(ids[starts[i]:starts[i + 1]].tolist()) for i in range(len(self.pieces))]
        self.at: dict[int, set] = {}  # vertex id -> pieces that have it
        for i, c in enumerate(self.corners):
            for x in c:
                self.at.setdefault(x, set()).add(i)
        self.alive = [True] * len(self.pieces)
        self.volumes = [abs(p.volume) for p in self.pieces]
        self.heap: list = []
        self.first_new = len(self.pieces)  # pieces from here on are merged ones, queued with every neighbour
        self.coords: dict[int, np.ndarray] = {}
        for k in range(len(allv)):
            self.coords.setdefault(int(ids[k]), allv[k])

    def push(self, i: int) -> None:
        """Queue the pairs of piece ``i`` with the living pieces it shares a face with."""
        counts: dict[int, int] = {}
        for x in self.corners[i]:
            for j in self.at[x]:
                if j != i and self.alive[j]:
                    counts[j] = counts.get(j, 0) + 1
        for j, n in counts.items():
            if n >= 3 and (j > i or i >= self.first_new):  # each pair once
                area = _shared_area(self.corners[i] & self.corners[j], self.coords)
                if area > 0:
                    heapq.heappush(self.heap, (-area, min(i, j), max(i, j)))

    def run(self, stats: dict) -> list[Polyhedron]:
        """Merge pairs off the queue until none is left; the living pieces."""
        for i in range(len(self.pieces)):
            self.push(i)
        while self.heap:
            _, i, j = heapq.heappop(self.heap)
            if not (self.alive[i] and self.alive[j]):
                continue
            stats["merge_tests"] += 1
            merged = _merged(self.pieces[i], self.pieces[j], self.volumes[i] + self.volumes[j], self.poly)
            if merged is None:
                continue
            stats["merges"] += 1
            self._replace(i, j, merged)
        return [p for p, a in zip(self.pieces, self.alive) if a]

    def _replace(self, i: int, j: int, merged: Polyhedron) -> None:
        """Pieces ``i`` and ``j`` give way to their union, queued with its neighbours."""
        self.alive[i] = self.alive[j] = False
        k = len(self.pieces)
        self.pieces.append(merged)
        self.alive.append(True)
        self.volumes.append(self.volumes[i] + self.volumes[j])
        self.corners.append(self.corners[i] | self.corners[j])
        for x in self.corners[k]:
            self.at[x].add(k)
        self.push(k)


def _shared_area(shared, coords) -> float:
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
    try:
        union = to_manifold(a.vertices, a.triangles) + to_manifold(b.vertices, b.triangles)
    except BipcadError:
        # a piece cleaned at a coarse floor (a file said accurate to 1e-6) that manifold3d
        # refuses as an operand (far-out-ring.3mf: Error.NotManifold): the pair stays two
        return None
    if abs(abs(union.volume()) - volume) > allowed:  # the pieces overlap or lost volume: not a merge
        return None
    v, t = from_manifold(union)
    piece = piece_of(v, t, poly)
    # the cleaning welds points closer than the tolerance and drops corners that lie
    # within it of a straight line: a merge that moves the surface past rounding is
    # not made (the union of the pieces stays the union of the cuts, to 1e-12)
    if piece is None or abs(piece.volume - volume) > 1e-12 * volume or not is_convex_piece(piece):
        return None
    return piece
