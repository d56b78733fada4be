"""The operands of :mod:`bipcad.exact.convolution.one_part`, one per triangle of the non-convex
control: caps of normals, the vertices of the convex sum near a triangle's normals,
their hulls with the triangle (qhull), and what their faces share."""
from __future__ import annotations

import numpy as np

from bipcad.core.triangles import hull_triangles

__all__ = ["caps", "near", "first_copies", "newell", "supports", "hulls", "sum_hulls"]


def caps(normals: np.ndarray, owner: np.ndarray, n_owner: int) -> tuple[np.ndarray, np.ndarray]:
    """(centres (n, 3), radii (n,)) of caps holding each owner's unit ``normals``."""
    total = np.zeros((n_owner, 3))
    np.add.at(total, owner, normals)
    length = np.linalg.norm(total, axis=1)
    centre = total / np.where(length > 1e-12, length, 1.0)[:, None]
    cos = np.einsum("ij,ij->i", normals, centre[owner])
    worst = np.full(n_owner, 1.0)
    np.minimum.at(worst, owner, cos)
    radius = np.arccos(np.clip(worst, -1.0, 1.0))
    radius[length <= 1e-12] = np.pi  # normals that cancel: any direction
    return centre, radius


def near(centre, radius, kc, kr, far) -> list:
    """Per triangle, the vertices of K whose normal cones (caps ``kc``, ``kr``) meet its cap
    (``centre``, ``radius``), and ``far[f]``, K's vertex extreme at ``-n_f`` (so that the
    operand has volume)."""
    chunk = max(1, 4_000_000 // max(len(kc), 1))
    rows = []
    for s in range(0, len(centre), chunk):
        cos = np.clip(centre[s:s + chunk] @ kc.T, -1, 1)
        ok = np.arccos(cos) <= radius[s:s + chunk, None] + kr[None, :] + 1e-9
        rows += [np.union1d(np.flatnonzero(r), [far[s + i]]) for i, r in enumerate(ok)]
    return rows


def first_copies(face, code: np.ndarray) -> np.ndarray:
    """(P,) bool: False for a face that an earlier face repeats, corner for corner (the same
    point of ``A`` and of K at each: ``code`` of each operand vertex). A vertex of ``A``
    plus a face of K is a face of every operand round that vertex; one copy carries it (the
    2D union of the copies is the copy)."""
    sizes = np.diff(face.offsets)
    width = int(sizes.max()) if len(sizes) else 0
    rows = np.full((len(sizes), width + 1), -1, dtype=np.int64)
    rows[:, 0] = sizes
    col = np.arange(len(face.loops)) - np.repeat(face.offsets[:-1], sizes)
    rows[np.repeat(np.arange(len(sizes)), sizes), col + 1] = code[face.loops]
    first = np.zeros(len(sizes), dtype=bool)
    first[np.unique(rows, axis=0, return_index=True)[1]] = True
    return first


def newell(points: np.ndarray, loops: np.ndarray, offsets: np.ndarray, unit: bool = True) -> np.ndarray:
    """(F, 3) float: each loop's unit normal by Newell's sum over its corners (with
    ``unit`` False, the sum itself: twice the loop's area along its normal). qhull's
    planes of one face differ from one operand's hull to the next in their last digits;
    the same loop (each starts at its smallest point) gives the same normal in every
    operand that has it, so their copies fall in one plane."""
    sizes = np.diff(offsets)
    nxt = np.arange(len(loops)) + 1
    nxt[offsets[1:] - 1] = offsets[:-1]
    p, q = points[loops], points[loops[nxt]]
    c = np.repeat(np.add.reduceat(p, offsets[:-1], axis=0) / sizes[:, None], sizes, axis=0)
    terms = np.cross(p - c, q - c)
    n = np.add.reduceat(terms, offsets[:-1], axis=0)
    return n / np.linalg.norm(n, axis=1)[:, None] if unit else n


def supports(normals: np.ndarray, points: np.ndarray, chunk: int = 2_000_000) -> np.ndarray:
    """(P,) float: the support of ``points`` (n, 3) in each of ``normals`` (P, 3)."""
    out = np.empty(len(normals))
    step = max(1, chunk // max(len(points), 1))
    for s in range(0, len(normals), step):
        out[s:s + step] = (normals[s:s + step] @ points.T).max(axis=1)
    return out


def hulls(corners: np.ndarray, kp: np.ndarray, sel_rows: list):
    """qhull's hull of each triangle ``corners[f]`` (3, 3) plus the points ``kp[sel_rows[f]]``
    (:func:`sum_hulls` at unit weights; each has volume: it holds ``kp``'s point extreme
    at ``-n_f``).

    Returns
    -------
    tags : (V, 2) int
        Each hull vertex's corner of its triangle and point of ``kp``.
    points : (V, 3) float
    triangles : (T, 3) int, outward, into ``points``
    equations : (T, 4) float
    owner : (T,) int
    counts : (F,) int, the vertices of each hull
    """
    from bipcad.core.errors import BipcadError

    tags, points, tri, eqs, owner, counts, flat = sum_hulls(list(corners), [kp[sel] for sel in sel_rows], 1.0, 1.0)
    if flat.any():
        raise BipcadError("internal error: an operand of a triangle and the convex controls has no volume")
    sel = np.concatenate([np.asarray(r, dtype=np.int64) for r in sel_rows])
    first = np.concatenate([[0], np.cumsum([len(r) for r in sel_rows])])[:-1]
    tags[:, 1] = sel[np.repeat(first, counts) + tags[:, 1]]  # into kp, not into each row's selection
    return tags, points, tri, eqs, owner, counts


def sum_hulls(pa: list, pb: list, wa: float, wb: float):
    """qhull's hull of each ``wa * pa[k] + wb * pb[k]`` (every point of one plus every
    point of the other), as :func:`hulls` returns them:
    (tags (V, 2) int: each vertex's point of ``pa[k]`` and of ``pb[k]``, points (V, 3),
    triangles (T, 3) outward, equations (T, 4), owner (T,) among the sums kept, counts
    (K',), flat (K,) bool: the sums left out, of no volume)."""
    from scipy.spatial import ConvexHull, QhullError

    tags_all, pts_all, tri_all, eq_all, owner_all, counts = [], [], [], [], [], []
    base = 0
    flat = np.zeros(len(pa), dtype=bool)
    for k, (p, q) in enumerate(zip(pa, pb)):
        pts = (wa * p[:, None, :] + wb * q[None, :, :]).reshape(-1, 3)
        tg = np.stack([np.repeat(np.arange(len(p)), len(q)), np.tile(np.arange(len(q)), len(p))], axis=1)
        try:
            hull = ConvexHull(pts)
        except QhullError:  # a sum with no volume (a triangle of no area in a file): it covers no face
            flat[k] = True
            continue
        keep = hull.vertices
        remap = np.full(len(pts), -1, dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        tri = remap[hull_triangles(pts, hull)]
        tags_all.append(tg[keep])
        pts_all.append(pts[keep])
        tri_all.append(tri + base)
        eq_all.append(hull.equations)
        owner_all.append(np.full(len(tri), len(counts)))  # numbered among the sums kept
        counts.append(len(keep))
        base += len(keep)
    return (np.concatenate(tags_all), np.concatenate(pts_all), np.concatenate(tri_all).astype(np.int64),
            np.concatenate(eq_all), np.concatenate(owner_all), np.array(counts, dtype=np.int64), flat)
