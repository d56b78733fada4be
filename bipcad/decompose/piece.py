"""A part that the cuts leave, as a convex piece: cleaned into a solid, its own hull,
or its hull within the tolerance (pinched along an edge, or a slab thinner than the
file's floor allows), and whether it is convex.

Pieces are internal data (:meth:`~bipcad.polyhedron.base.Polyhedron.from_internal`):
cleaned, never judged as user input.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.polyhedron.base import Polyhedron

__all__ = ["face_plane_cut", "hull_piece", "is_convex_piece", "piece_of", "tolerance_hull"]


def face_plane_cut(piece: Polyhedron) -> tuple[np.ndarray, float] | None:
    """The plane of the face that the most of the piece lies beyond (a non-convex
    piece has one), or None when every vertex lies below every face plane."""
    lin = piece.tolerance.linear(piece.vertices)
    over = piece.vertices @ piece.face_normals.T - piece.face_offsets[None, :]
    worst = over.max(axis=0)
    f = int(np.argmax(worst))
    if worst[f] <= lin:
        return None
    return piece.face_normals[f], float(piece.face_offsets[f])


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
        return Polyhedron.from_internal(v, t, poly.tolerance, name=poly.name)
    except BipcadError:
        return None


def is_convex_piece(piece: Polyhedron) -> bool:
    """``piece.is_convex``; a piece too thin for qhull's hull counts as not convex (it
    is then cut, or proved convex by its face planes)."""
    try:
        return piece.is_convex
    except Exception:
        piece._convex = None
        return False


def hull_piece(solid, v: np.ndarray, poly: Polyhedron) -> Polyhedron | None:
    """A piece that is its own convex hull (within 1e-9 of its volume), as that hull."""
    from scipy.spatial import ConvexHull

    try:
        hull = ConvexHull(v)
    except Exception:
        return None
    if abs(hull.volume - abs(solid.volume())) > 1e-9 * hull.volume:
        return None
    return piece_of(v, _outward(v, hull), poly)


def _outward(v: np.ndarray, hull) -> np.ndarray:
    """A qhull hull's triangles, each turned to face out."""
    tri = hull.simplices.copy()
    centre = v[hull.vertices].mean(axis=0)
    flip = np.einsum("ij,ij->i", np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]),
                     v[tri[:, 0]] - centre) < 0
    tri[flip] = tri[flip][:, ::-1]
    return tri


def tolerance_hull(solid, v: np.ndarray, t: np.ndarray, poly: Polyhedron, slab: bool = False) -> Polyhedron | None:
    """The hull of a piece that is convex within the tolerance but does not clean into
    a solid, where that hull lies within the linear tolerance ``lin`` of the piece's
    surface; else None.

    Such a piece is two parts pinched together along an edge with a crack between them
    thinner than the tolerance (a 32-bit file's vertices a few 1e-6 off the cut planes:
    example005.scad). Its corners are welded at ``lin`` (as cleaning welds them), and
    the hull of those is taken when the gap's volume is at most ``lin`` times the hull's
    area and points spread over every hull triangle (corners, edge midpoints, an
    interior grid) lie within ``lin`` of the piece's own triangles.

    With ``slab`` (a piece of more than dust's volume), a hull that is flat at the file's
    floor is taken as a solid of the relative tolerance alone (see below); slivers of
    rounding are left to be dropped (kept, idler_riser.STL's 114 made 800 pieces in 140 s
    instead of 686 in 7 s).
    """
    import trimesh
    from scipy.spatial import ConvexHull

    from bipcad.core.weld import weld_vertices

    lin = poly.tolerance.linear(v)
    corners = weld_vertices(v, lin)[0]
    try:
        hull = ConvexHull(corners)
    except Exception:
        return None
    if hull.volume - abs(solid.volume()) > lin * hull.area:
        return None
    tri = _outward(corners, hull)
    u = np.linspace(0.0, 1.0, 6)
    a, b = np.meshgrid(u, u)
    keep = a + b <= 1.0 + 1e-12
    bary = np.column_stack([a[keep], b[keep], 1.0 - a[keep] - b[keep]])
    points = np.einsum("kj,ijd->ikd", bary, corners[tri]).reshape(-1, 3)
    _, dist, _ = trimesh.proximity.closest_point(trimesh.Trimesh(v, t, process=False), points)
    if np.max(dist) > lin:
        return None
    piece = piece_of(corners, tri, poly)
    if piece is None and slab and poly.tolerance.absolute > 0:
        # a slab only a few times the file's floor thick is flat at that floor (Havocglass8
        # read as 32-bit floats: 0.012 thick, floor 0.0066): its hull is a solid of the
        # relative tolerance alone, and exactly convex
        try:
            piece = Polyhedron.from_internal(corners, tri, replace(poly.tolerance, absolute=0.0), name=poly.name)
        except BipcadError:
            return None
        if not is_convex_piece(piece) and face_plane_cut(piece) is None:
            # its faces, merged at the relative tolerance, meet at edges a rounding of the
            # angle reflex; every corner lies behind every face plane: convex (as _cut_step)
            piece._convex = True
    return piece if piece is not None and is_convex_piece(piece) else None
