"""Planar polygon faces (an outer loop and holes, as vertex indices) as
triangles: fans for convex loops, manifold3d's triangulator for the rest."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from bipcad.core.errors import InvalidPolyhedron

__all__ = ["unit", "plane_frame", "fan_triangles", "triangulate_face", "triangulate_faces", "triangles_from_faces",
           "diag_of"]


def unit(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectors scaled to unit length, and their lengths.

    Parameters
    ----------
    vectors : (..., 3) float

    Returns
    -------
    units : (..., 3) float, zero where a vector is zero
    norms : (...,) float
    """
    norms = np.linalg.norm(vectors, axis=-1)
    safe = np.where(norms > 0, norms, 1.0)
    return vectors / safe[..., None], norms


def plane_frame(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (e1, e2) with e1 x e2 = normal."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return e1, e2


def fan_triangles(loops: np.ndarray) -> np.ndarray:
    """The fan from the first corner of convex loops: exact for a convex polygon.

    Parameters
    ----------
    loops : (k,) int or (m, k) int
        One loop, or ``m`` loops of ``k`` corners each (``k >= 3``).

    Returns
    -------
    triangles : (k - 2, 3) int or (m, k - 2, 3) int
        ``(loop[0], loop[i], loop[i + 1])`` for ``i = 1 .. k - 2``.
    """
    k = loops.shape[-1]
    return np.stack([np.repeat(loops[..., :1], k - 2, axis=-1), loops[..., 1:-1], loops[..., 2:]], axis=-1)


def triangulate_face(points: np.ndarray, loops: Sequence[np.ndarray], normal: np.ndarray) -> np.ndarray:
    """Triangles (k, 3) of vertex indices covering a planar face with holes."""
    outer = loops[0]
    if len(loops) == 1:
        if len(outer) == 3:
            return outer[None, :].copy()
        e1, e2 = plane_frame(normal)
        p = points[outer]
        d = np.roll(p, -1, axis=0) - p
        turn = np.cross(d, np.roll(d, -1, axis=0)) @ normal
        if np.all(turn >= 0):  # convex: a fan is exact
            return fan_triangles(outer)
    import manifold3d

    # manifold3d's triangulator, not earcut: it always returns triangles that use every
    # loop edge once in its own direction, also where holes touch each other or the outer
    # loop along collinear edges (text cut into a face), where earcut leaves gaps
    e1, e2 = plane_frame(normal)
    ring = np.concatenate(loops)
    rings = [np.stack([points[lp] @ e1, points[lp] @ e2], axis=1) for lp in loops]
    tri = np.asarray(manifold3d.triangulate(rings), dtype=np.int64).reshape(-1, 3)
    tri = ring[tri]
    # earcut's winding follows the input ring; make it agree with the normal
    if len(tri):
        a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
        flip = np.cross(b - a, c - a) @ normal < 0
        tri[flip] = tri[flip][:, ::-1]
    return tri


def triangulate_faces(points: np.ndarray, face_loops: Sequence[tuple], normals: np.ndarray):
    """Triangles of every face, in face order: ``(triangles (T, 3) int, face of each (T,) int)``.

    Faces of one convex loop (most faces of a tessellated curved solid) are fanned
    in batches of equal loop length; the rest go through :func:`triangulate_face`."""
    out_tris, out_faces = [], []
    simple = np.array([len(loops) == 1 for loops in face_loops], dtype=bool)
    sizes = np.array([len(loops[0]) for loops in face_loops], dtype=np.int64)
    rest = ~simple
    for k in np.unique(sizes[simple]):
        faces = np.flatnonzero(simple & (sizes == k))
        ring = np.stack([face_loops[f][0] for f in faces])  # (m, k)
        if k == 3:
            convex = np.ones(len(faces), dtype=bool)
        else:
            p = points[ring]
            d = np.roll(p, -1, axis=1) - p
            turn = np.einsum("mkj,mj->mk", np.cross(d, np.roll(d, -1, axis=1)), normals[faces])
            convex = np.all(turn >= 0, axis=1)
            rest[faces[~convex]] = True
        out_tris.append(fan_triangles(ring[convex]).reshape(-1, 3))
        out_faces.append(np.repeat(faces[convex], k - 2))
    for f in np.flatnonzero(rest):
        ft = triangulate_face(points, face_loops[f], normals[f])
        out_tris.append(ft)
        out_faces.append(np.full(len(ft), f, dtype=np.int64))
    tris = np.concatenate(out_tris).astype(np.int64) if out_tris else np.zeros((0, 3), dtype=np.int64)
    faces = np.concatenate(out_faces).astype(np.int64) if out_faces else np.zeros(0, dtype=np.int64)
    tris = _untangle_shared_ears(tris, faces)
    order = np.argsort(faces, kind="stable")  # face order, as one face after another
    return tris[order], faces[order]


def _untangle_shared_ears(tris: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Two faces that meet along a slightly bent chain u - w - x may both cut the ear
    (u, w, x): each face is triangulated right, but together the diagonal u - x is
    used four times and the triangle mesh is not manifold (manifold3d refuses it).
    Flip that diagonal inside one of the faces: its two triangles (u, w, x) and
    (u, x, y) become (u, w, y) and (w, x, y), which cover the same quadrilateral.

    Parameters
    ----------
    tris : (T, 3) int
    faces : (T,) int, the face of each triangle

    Returns
    -------
    tris : (T, 3) int, with the same faces
    """
    if len(tris) == 0:
        return tris
    n = int(tris.max()) + 1
    lo = np.minimum(tris, np.roll(tris, -1, axis=1)).ravel()
    hi = np.maximum(tris, np.roll(tris, -1, axis=1)).ravel()
    key = lo * n + hi
    uniq, counts = np.unique(key, return_counts=True)
    crowded = uniq[counts > 2]
    if len(crowded) == 0:
        return tris
    tris = tris.copy()
    for k in crowded:
        owners = np.flatnonzero(key == k) // 3
        u_, x_ = int(k // n), int(k % n)
        for f in np.unique(faces[owners]):
            mine = owners[faces[owners] == f]
            if len(mine) != 2:
                continue
            t1, t2 = (int(t) for t in mine)
            a = list(tris[t1])
            # name the corners so that t1 = (u, w, x) runs x -> u and t2 = (u, x, y) runs u -> x
            i = [j for j in range(3) if a[j] in (u_, x_) and a[(j + 2) % 3] in (u_, x_)]
            if len(i) != 1:
                continue
            u, w, x = a[i[0]], a[(i[0] + 1) % 3], a[(i[0] + 2) % 3]
            b = list(tris[t2])
            j = [m for m in range(3) if b[m] == u][0]
            if b[(j + 1) % 3] != x:
                continue
            y = b[(j + 2) % 3]
            tris[t1] = (u, w, y)
            tris[t2] = (w, x, y)
            break  # one face flipped is enough for this diagonal
    return tris


def diag_of(points: np.ndarray) -> float:
    """Bounding-box diagonal of a point set."""
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) if len(points) else 0.0


def triangles_from_faces(v: np.ndarray, faces, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) int triangles from triangles or polygons, and the face each came from."""
    try:
        arr = np.asarray(faces)
        if arr.dtype != object and arr.ndim == 2 and arr.shape[1] == 3:
            if not np.issubdtype(arr.dtype, np.integer):
                if not np.all(np.equal(np.mod(arr, 1), 0)):
                    raise InvalidPolyhedron(f"{where}face indices must be integers")
            return arr.astype(np.int64), np.arange(len(arr))
        if arr.dtype != object and arr.ndim == 2 and arr.shape[0] == 0:
            return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    except ValueError:
        pass  # ragged: polygons of several sizes
    out, source = [], []
    for i, poly in enumerate(faces):
        poly = np.asarray(poly, dtype=np.int64).ravel()
        if len(poly) < 3:
            raise InvalidPolyhedron(f"{where}face {i} has {len(poly)} vertices; a face needs at least 3")
        if poly.min() < 0 or poly.max() >= len(v):
            raise InvalidPolyhedron(f"{where}face {i} refers to a vertex outside 0..{len(v) - 1}")
        if len(poly) == 3:
            out.append(poly[None])
            source.append([i])
            continue
        p = v[poly]
        newell = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
        norm = np.linalg.norm(newell)
        if norm == 0:
            raise InvalidPolyhedron(f"{where}face {i} has zero area")
        out.append(triangulate_face(v, [poly], newell / norm))
        source.append([i] * len(out[-1]))
    if not out:
        return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(out), np.concatenate(source).astype(np.int64)
