"""A star-shaped polyhedron split into cones from one point of its kernel.

A point ``c`` strictly behind every face plane sees every face from inside:
the cones from ``c`` over the faces (a pyramid over a convex face, a
tetrahedron over each triangle of another) are then all positively oriented,
and for a closed surface that bounds a solid (winding number 0 or 1 about
every point) positively oriented cones cover each point of the solid once and
nothing else. So they tile the polyhedron exactly: every vertex is one of its
own, plus ``c``. The cones are merged back into larger convex pieces by
:func:`bipcad.decompose.merge.merge_convex`.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.polygons import diag_of
from bipcad.decompose.piece import piece_of
from bipcad.polyhedron.base import Polyhedron

__all__ = ["star_pieces"]


def star_pieces(poly: Polyhedron, stats: dict) -> list[Polyhedron] | None:
    """Cones from one point over the faces, or None when the polyhedron is not
    clearly star-shaped.

    ``c`` is the point farthest behind the nearest face plane (a linear
    programme), taken only when that distance is more than 1e-4 of the diagonal
    (thinner cones would be slivers). A star with random radii (80 triangles)
    gives 42 pieces this way (merged) against 70 by cuts; its cuts through one
    reflex edge each run through the whole piece.

    Parameters
    ----------
    poly : Polyhedron
    stats : dict
        ``cones`` (the number of cones, before merging) is set.

    Returns
    -------
    cones : list of convex Polyhedron, or None
        They share the polyhedron's own vertices and ``c``, coordinate for coordinate.
    """
    c = _kernel_point(poly)
    if c is None:
        return None
    pieces = []
    for f, loops in enumerate(poly.face_loops):
        cones = _face_cones(poly, f, loops, c)
        if cones is None:
            return None
        pieces.extend(cones)
    total = sum(p.volume for p in pieces)
    if abs(total - poly.volume) > 1e-9 * abs(poly.volume):
        return None
    stats["cones"] = len(pieces)
    return pieces


def _kernel_point(poly: Polyhedron) -> np.ndarray | None:
    """The point farthest behind the nearest face plane, when it lies more than 1e-4
    of the diagonal behind every triangle; else None."""
    from scipy.optimize import linprog

    n, d = poly.face_normals, poly.face_offsets
    diag = diag_of(poly.vertices)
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
    return c


def _face_cones(poly: Polyhedron, f: int, loops, c: np.ndarray) -> list[Polyhedron] | None:
    """The cones from ``c`` over face ``f``: one pyramid over a strictly convex face,
    one cone over a convex one, else one per triangle; None where one fails."""
    n = poly.face_normals
    tri = poly.triangles[poly.triangle_faces == f]
    shape = _loop_shape(poly.vertices[loops[0]], n[f]) if len(loops) == 1 else "other"
    if shape == "strict":  # a pyramid over the whole face, its faces known
        piece = _pyramid(poly, loops[0], n[f], c)
        if piece is not None:
            return [piece]
    out = []
    for g in [tri] if shape == "convex" else [t[None] for t in tri]:
        piece = _pyramid(poly, g[0], n[f], c) if len(g) == 1 else None
        if piece is None:
            piece = _cone(poly, g, c)
        if piece is None:
            return None
        out.append(piece)
    return out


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
    return piece_of(v, np.concatenate([local, sides]), poly)
