"""What a BIP's structure must satisfy, checked where it is built and where it is read.

* :func:`frame_triangles` is a frame's triangles at weights ``w`` (the
  structure's triangles, with the vertices that differ only in controls of
  weight zero joined, and the triangles that collapse dropped);
  :func:`frames_close` says whether those close at a few weights. The loops of
  a structure can pair their edges while its triangles do not: a control planar
  only to its tolerance (a cube's corners moved by 1e-9) gave two faces at two
  normals 4e-9 apart that both hold a near-collinear corner, whose fans put two
  slivers on one diagonal (an edge of four triangles at every t).
  :meth:`~bipcad.minkowski.bip.BIP.build` takes the hull route for such a one.
* :func:`piece_problem` is what a saved BIP's piece must satisfy on load
  (docs/design.md, section 1), whatever wrote it: a closed structure whose
  triangles close, faces that hold their corners in the plane of their stored
  normals and face out, a positive volume, and at a generic ``t`` the support
  of the frame in each of a sample of directions ``u`` equal to
  ``sum_i w_i h_{P_i}(u)``.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.triangles import edges_pair
from bipcad.minkowski.construct import Structure, is_closed, open_edges
from bipcad.polyhedron.soundness import face_problem, plane_allowance
from bipcad.polyhedron.validate import signed_volume

__all__ = ["frame_triangles", "frames_close", "piece_problem", "sphere_directions"]


def frame_triangles(tuples: np.ndarray, triangles: np.ndarray, w: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
    """A frame's triangles at the active controls' weights ``w``.

    Parameters
    ----------
    tuples : (V, K) int
    triangles : (T, 3) int
        The structure's triangles (:meth:`Structure.triangles`).
    w : (K,) float

    Returns
    -------
    first : (V',) int or None
        The vertex kept for each joined one (None: no weight is zero, every vertex kept).
    triangles : (T', 3) int
        Into the kept vertices.
    """
    zero = np.asarray(w) == 0
    if not zero.any():
        return None, triangles
    # collapse vertices that differ only in zero-weight controls
    live = tuples[:, ~zero]
    _, first, inverse = np.unique(live, axis=0, return_index=True, return_inverse=True)
    tri = inverse.reshape(-1)[triangles]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    return first, tri


def frames_close(s: Structure, weights) -> bool:
    """True when the structure's loops close and so do its frames' triangles at each of
    ``weights`` (rows of the active controls' weights): every edge of a frame shared by
    exactly two triangles running it opposite ways."""
    if not s.closed:
        return False
    tri = s.triangles()[0]
    return all(edges_pair(frame_triangles(s.tuples, tri, np.asarray(w))[1]) for w in weights)


def sphere_directions(n: int = 64) -> np.ndarray:
    """(n, 3) unit vectors spread over the sphere (a Fibonacci spiral), none along an axis."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(1.0 - z * z)
    phi = k * np.pi * (3.0 - np.sqrt(5.0)) + 0.1
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def piece_problem(s: Structure, controls: list, w: np.ndarray, exact: bool) -> str | None:
    """What is wrong with a BIP piece read from a file, or None.

    Parameters
    ----------
    s : Structure
        As read, ``closed`` as the file says.
    controls : list of Polyhedron
        The piece's active controls (each already sound:
        :func:`~bipcad.polyhedron.soundness.brep_problem`).
    w : (K,) float
        Their weights at a generic ``t`` of the piece's span, all positive.
    exact : bool
        The file says the controls are convex: the frames are closed solids.

    Returns
    -------
    str or None : what is wrong ("face 12's normal points inward")
    """
    convex = all(c.is_convex for c in controls)
    if exact != convex:
        return ("it is marked exact (convex controls) and a control is not convex" if exact else
                "its controls are convex and it is not marked exact")
    closed = is_closed(s)
    if exact and not closed:
        return f"its faces do not close: {_open_edge(s)}"
    if closed != s.closed:
        marked = "closed and its faces do not close" if s.closed else "not closed and its faces close"
        return f"it is marked {marked}"
    v = sum(wj * c.vertices[s.tuples[:, j]] for j, (wj, c) in enumerate(zip(w, controls)))
    tri = s.triangles()[0]
    if exact and not edges_pair(tri):
        return "its faces' triangles do not close (an edge of more than two triangles)"
    linear = sum(wj * c.tolerance.linear(c.vertices) for wj, c in zip(w, controls))
    allowance = plane_allowance(v, linear)
    problem = face_problem(v, s.loops, s.offsets, np.arange(s.n_faces), s.normals, allowance)
    if problem:
        return problem
    if exact and not signed_volume(v, tri) > 0:
        return f"its frames are inside out (volume {signed_volume(v, tri):.3g} at a generic t)"
    return _support_problem(v, controls, w, allowance)


def _open_edge(s: Structure) -> str:
    """An edge of a structure's loops without one partner running it the other way, in words:
    one of the face with most such edges (a loop reversed has all of them; its neighbours one each)."""
    nv = max(len(s.tuples), 1)
    bad = open_edges(s)
    nxt = np.arange(1, len(s.loops) + 1)
    nxt[s.offsets[1:] - 1] = s.offsets[:-1]
    at = np.flatnonzero(np.isin(s.loops * nv + s.loops[nxt], bad[:, 0] * nv + bad[:, 1]))
    face = np.searchsorted(s.offsets, at, side="right") - 1
    worst = int(np.argmax(np.bincount(face)))
    k = at[face == worst][0]
    return (f"face {worst}'s edge {int(s.loops[k])} -> {int(s.loops[nxt[k]])} has no partner running the other "
            f"way (its loop reversed?)")


def _support_problem(v: np.ndarray, controls: list, w: np.ndarray, allowance: float) -> str | None:
    """The frame's vertices ``v`` reach ``sum_i w_i h_{P_i}(u)`` in every sampled direction ``u``."""
    u = sphere_directions()
    reached = (v @ u.T).max(axis=0)
    expected = sum(wj * c.support(u) for wj, c in zip(w, controls))
    gap = np.abs(reached - expected)
    k = int(np.argmax(gap))
    if gap[k] > allowance:
        return (f"its frame's support in direction {np.round(u[k], 3).tolist()} is {reached[k]:.6g}, not the "
                f"controls' weighted sum {expected[k]:.6g}")
    return None
