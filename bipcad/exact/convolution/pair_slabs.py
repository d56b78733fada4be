"""Operands for the sum of two parallel flat faces, one of each part.

Where a flat face ``F`` of ``A`` and a flat face ``G`` of ``B`` share their outward
normal ``n``, ``F + G`` is one planar face of ``A + B`` (a box on a plate: most of the
reduced convolution's face-vertex pairs, ``bench/bench_pairs.py``). The sum of two
triangles in parallel planes is flat, so it cannot be an operand; instead each convex
piece ``P`` of ``F`` (Hertel-Mehlhorn) is summed with a pyramid ``Y`` under a convex
piece ``Q`` of ``G``: ``Q`` and an apex below it, deep enough to have volume and shallow
enough that no triangle of ``B`` enters it (a separating-axis test), so ``Y`` lies in
``B`` and ``P + Y`` in the sum, with ``P + Q`` its face at ``n``.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.polygons import plane_frame
from bipcad.exact.extrusion import convex_cycles
from bipcad.exact.convolution.pair_features import Side

__all__ = ["face_pieces", "pyramid_under", "slab_operands"]

_HALVINGS = 40  # an apex this many halvings above the first try is given up (then the route is not taken)


def _face_triangles(side: Side) -> tuple[np.ndarray, np.ndarray]:
    """(order, start): the triangles of each face of ``side`` (CSR)."""
    tf = side.poly.triangle_faces
    order = np.argsort(tf, kind="stable")
    return order, np.searchsorted(tf[order], np.arange(len(side.poly.face_normals) + 1))


def face_pieces(side: Side, tris: np.ndarray, normal: np.ndarray) -> list[np.ndarray]:
    """The convex pieces of one flat face (its triangles ``tris``), as vertex index cycles
    of ``side`` counter-clockwise about ``normal``."""
    T = side.T[tris]
    ids, local = np.unique(T, return_inverse=True)
    local = local.reshape(-1, 3)
    e1, e2 = plane_frame(normal)
    xy = np.stack([side.X[ids] @ e1, side.X[ids] @ e2], axis=1)
    return [ids[c] for c in convex_cycles(xy, local)]


def _meets_inside(top: np.ndarray, apex: np.ndarray, tris: np.ndarray, eps: float) -> np.ndarray:
    """(m,) bool: whether each triangle ``tris`` (m, 3, 3) meets the inside of the pyramid
    of the convex polygon ``top`` (k, 3) and ``apex`` deeper than ``eps`` (no axis of
    the separating-axis test separates them by ``eps``)."""
    k = len(top)
    verts = np.vstack([top, apex[None]])
    centre = verts.mean(axis=0)
    nxt = np.roll(top, -1, axis=0)
    side_n = np.cross(nxt - top, apex[None] - top)
    side_n *= np.sign(np.einsum("ij,ij->i", side_n, top - centre))[:, None]
    top_n = np.cross(top[1] - top[0], top[2] - top[0]) if k >= 3 else side_n[0]
    top_n *= np.sign(np.dot(top_n, top[0] - centre))
    p_edges = np.vstack([nxt - top, apex[None] - top])  # (2k, 3)
    t_edges = np.stack([tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 1], tris[:, 0] - tris[:, 2]], axis=1)
    m = len(tris)
    axes = np.concatenate([
        np.broadcast_to(np.vstack([side_n, top_n[None]])[None], (m, k + 1, 3)),
        np.cross(t_edges[:, 0], t_edges[:, 1])[:, None, :],
        np.cross(p_edges[None, :, None, :], t_edges[:, None, :, :]).reshape(m, -1, 3)], axis=1)
    length = np.linalg.norm(axes, axis=2)
    valid = length > 1e-12 * np.max(length, axis=1, initial=0.0)[:, None]
    axes = axes / np.where(valid, length, 1.0)[..., None]
    pt = np.einsum("mjk,mak->maj", tris, axes)
    pp = np.einsum("jk,mak->maj", verts, axes)
    apart = (pt.min(axis=2) >= pp.max(axis=2) - eps) | (pt.max(axis=2) <= pp.min(axis=2) + eps)
    return ~np.any(apart & valid, axis=1)


def pyramid_under(side: Side, cycle: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """(k + 1, 3) float: the piece ``cycle`` of a flat face with outward ``normal`` and an
    apex below its centre that no triangle of ``side`` enters, or None where none is
    found (a face with no room under it)."""
    top = side.X[cycle]
    c = top.mean(axis=0)
    nxt = np.roll(top, -1, axis=0)
    d = nxt - top
    dist = np.linalg.norm(np.cross(d, c - top), axis=1) / np.maximum(np.linalg.norm(d, axis=1), 1e-300)
    depth = float(dist.min())
    P = side.X[side.T]
    lo_t, hi_t = P.min(axis=1), P.max(axis=1)
    eps = side.lin
    for _ in range(_HALVINGS):
        apex = c - depth * normal
        box_lo = np.minimum(top.min(axis=0), apex) - eps
        box_hi = np.maximum(top.max(axis=0), apex) + eps
        cand = np.flatnonzero(np.all(hi_t >= box_lo, axis=1) & np.all(lo_t <= box_hi, axis=1))
        if not np.any(_meets_inside(top, apex, P[cand], eps)):
            return np.vstack([top, apex[None]])
        depth *= 0.5
    return None


def slab_operands(a: Side, b: Side, faces: np.ndarray) -> tuple[list, list, np.ndarray] | None:
    """(A's points, B's points, the top's normal (k, 3)) of each operand ``P + Y`` for the parallel face pairs
    ``faces`` (k, 2) (:func:`bipcad.exact.convolution.pair_features.parallel_faces`), or None where
    some face of ``B`` has no pyramid."""
    if not len(faces):
        return [], [], np.zeros((0, 3))
    order_a, start_a = _face_triangles(a)
    order_b, start_b = _face_triangles(b)
    na = a.poly.face_normals
    pieces_a: dict = {}
    pyramids_b: dict = {}
    out_a, out_b, normals = [], [], []
    for fa, fb in faces:
        if fa not in pieces_a:
            pieces_a[fa] = face_pieces(a, order_a[start_a[fa]:start_a[fa + 1]], na[fa])
        if fb not in pyramids_b:
            nb = b.poly.face_normals[fb]
            ys = [pyramid_under(b, c, nb) for c in face_pieces(b, order_b[start_b[fb]:start_b[fb + 1]], nb)]
            if any(y is None for y in ys):
                return None
            pyramids_b[fb] = ys
        for p in pieces_a[fa]:
            for y in pyramids_b[fb]:
                out_a.append(a.X[p])
                out_b.append(y)
                normals.append(na[fa])
    return out_a, out_b, np.array(normals).reshape(-1, 3)
