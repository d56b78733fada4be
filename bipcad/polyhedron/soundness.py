"""Is a polyhedron made from arrays (not from a mesh bipcad validated) sound?

:class:`~bipcad.polyhedron.base.Polyhedron`'s constructor takes arrays as they
are: a saved BIP's controls read back from a file, or a model file's
``Polyhedron(...)`` built directly. Arrays that pair their edges but are
mirrored, moved or flipped make a polyhedron that builds, and frames that are
inside out or wrong. :func:`brep_problem` says what is wrong with one in words
(None when nothing is): its triangles and loops close, it encloses a positive
volume, and each face's stored normal is a unit vector, faces out and holds
every corner of the face in its plane. :func:`face_problem` is the test of the
faces alone, which a BIP's faces take too (:mod:`bipcad.minkowski.soundness`).
"""
from __future__ import annotations

import numpy as np

from bipcad.core.triangles import cross3, directed_edges_pair, edges_pair, triangle_normals
from bipcad.polyhedron.validate import signed_volume

__all__ = ["brep_problem", "face_problem", "plane_allowance"]

_UNIT = 1e-6  # a stored normal's length may differ from 1 by this much


def plane_allowance(points: np.ndarray, linear: float) -> float:
    """How far a corner of a sound face may lie off its plane: four times the linear
    tolerance ``linear`` the faces were grouped with (a face's corners lie within it of
    its plane, measured from its first corner: twice, and as much again for rounding),
    plus 64 units of rounding of the largest coordinate of ``points``."""
    reach = float(np.abs(points).max()) if len(points) else 0.0
    return 4.0 * linear + 64.0 * np.finfo(float).eps * reach


def face_problem(points: np.ndarray, corners: np.ndarray, starts: np.ndarray, loop_face: np.ndarray,
                 normals: np.ndarray, allowance: float) -> str | None:
    """What is wrong with planar faces given by loops and a stored normal each, or None.

    Parameters
    ----------
    points : (V, 3) float
    corners : (C,) int
        Every loop's corners, loop after loop, a face's loops one after another.
    starts : (L + 1,) int
        Loop ``k`` is ``corners[starts[k]:starts[k + 1]]`` (at least three corners).
    loop_face : (L,) int
        The face of each loop, non-decreasing, every face from 0 to F - 1 present.
    normals : (F, 3) float
        The stored outward unit normal of each face.
    allowance : float
        How far a corner may lie off its face's plane (:func:`plane_allowance`).

    Returns
    -------
    str or None : "face 12's normal points inward", and the like
    """
    length = np.linalg.norm(normals, axis=1)
    bad = np.flatnonzero(~(np.abs(length - 1.0) <= _UNIT))
    if len(bad):
        return f"face {int(bad[0])}'s normal {np.round(normals[bad[0]], 6).tolist()} is not a unit vector"
    size = np.diff(starts)
    face = np.repeat(loop_face, size)  # of each corner
    first = np.r_[0, np.flatnonzero(np.diff(face)) + 1]  # each face's first corner
    nxt = np.arange(1, len(corners) + 1)
    nxt[starts[1:] - 1] = starts[:-1]
    p = points[corners] - points[corners[first]][face]  # about the face's first corner: no cancellation
    height = np.abs(np.einsum("ij,ij->i", p, normals[face]))
    off = np.maximum.reduceat(height, first)
    bad = np.flatnonzero(off > allowance)
    if len(bad):
        return (f"face {int(bad[0])}'s corners lie up to {off[bad[0]]:.3g} off the plane of its normal (it "
                f"may lie only {allowance:.2g} off it)")
    area = np.add.reduceat(0.5 * cross3(p, p[nxt]), first)  # the Newell area vector of each face
    reach = np.maximum.reduceat(np.linalg.norm(p, axis=1), first)
    wide = np.linalg.norm(area, axis=1) > allowance * reach  # a face of some width: its loops say which way it faces
    bad = np.flatnonzero(wide & (np.einsum("ij,ij->i", area, normals) < 0))
    if len(bad):
        return f"face {int(bad[0])}'s normal points inward (against the way its loop runs round it)"
    return None


def brep_problem(poly) -> str | None:
    """What is wrong with a polyhedron's arrays, or None when they make a sound solid.

    Checked: finite coordinates; the triangles close (every edge shared by two triangles
    running it opposite ways), and so do the faces' loops; each triangle faces the way
    of its face; the volume is positive; and each face passes :func:`face_problem`.

    Parameters
    ----------
    poly : Polyhedron

    Returns
    -------
    str or None : what is wrong, in words ("its volume is -1: it is inside out")
    """
    v, tri, normals = poly.vertices, poly.triangles, poly.face_normals
    if not (np.isfinite(v).all() and np.isfinite(normals).all()):
        return "its vertices or normals hold NaN or infinite numbers"
    if len(tri) < 4 or not edges_pair(tri):
        return "its triangles do not close (an edge not shared by exactly two triangles running it opposite ways)"
    loops = [lp for face in poly.face_loops for lp in face]
    corners = np.concatenate(loops)
    starts = np.r_[0, np.cumsum([len(lp) for lp in loops])]
    nxt = np.arange(1, len(corners) + 1)
    nxt[starts[1:] - 1] = starts[:-1]
    if not directed_edges_pair(corners, corners[nxt]):
        return "its faces' loops do not close (an edge not run once each way: a loop reversed?)"
    volume = signed_volume(v, tri)
    if not volume > 0:
        return (f"its volume is {volume:.3g}: it is inside out (mirrored, or its faces turned inward)" if volume < 0
                else f"its volume is {volume:.3g}: it is flat")
    allowance = plane_allowance(v, poly.tolerance.linear(v))
    tn, twice = triangle_normals(v, tri)
    facing = np.einsum("ij,ij->i", tn, normals[poly.triangle_faces])
    edge = np.linalg.norm(v[tri] - v[np.roll(tri, 1, axis=1)], axis=2).max(axis=1)
    bad = np.flatnonzero((twice > 2.0 * allowance * edge) & (facing < 0))
    if len(bad):
        return f"its triangle {int(bad[0])} faces away from its face {int(poly.triangle_faces[bad[0]])}'s normal"
    loop_face = np.repeat(np.arange(len(poly.face_loops)), [len(face) for face in poly.face_loops])
    return face_problem(v, corners, starts, loop_face, normals, allowance)
