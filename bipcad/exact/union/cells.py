"""The cells a union of convex BIPs leaves out of ``S(t)``, found and classified.

A pruned :class:`~bipcad.exact.exact_bip.ExactBIP` unions only the piece combinations
that can carry the boundary, and the plateaus' slabs (:mod:`bipcad.exact.select.combinations`).
That union ``U`` lies in ``S(t)`` and the boundary of ``S(t)`` lies in the
boundary of ``U``, so each connected cell of the complement of ``U`` (inside
a box around ``S(t)``) meets no boundary point of ``S(t)``: it lies wholly
inside ``S(t)`` or wholly outside. A cell that reaches the box is outside;
any other is decided by one exact membership test at one point well inside
it, and the cells inside are added to ``U``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.polygons import diag_of
from bipcad.core.manifold import from_manifold, to_manifold

__all__ = ["Cell", "complement_cells", "shells", "cell_point", "fill_cells"]


@dataclass
class Cell:
    """One cell of the complement: its outer shell and its holes, as one closed mesh.

    Attributes
    ----------
    vertices : (V, 3) float
    triangles : (T, 3) int
        The outer shell (outward: into the cell) and the shells of the holes in it.
    outer : (T,) bool
        Which triangles are the outer shell's.
    volume : float
    """

    vertices: np.ndarray
    triangles: np.ndarray
    outer: np.ndarray
    volume: float


def shells(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(shell of each triangle (T,) int, signed volume of each shell (S,) float) of a
    closed mesh (shells: :func:`bipcad.polyhedron.intersect.shells`, connected through edges)."""
    from bipcad.polyhedron.intersect import shells as shell_labels

    shell = shell_labels(triangles, len(vertices))
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    return shell, np.bincount(shell, weights=vol, minlength=int(shell.max()) + 1 if len(shell) else 0)


def complement_cells(union, lo: np.ndarray, hi: np.ndarray, tiny: float) -> tuple[list, int]:
    """The cells of the complement of ``union`` inside the box ``[lo, hi]`` that do not
    reach the box.

    Parameters
    ----------
    union : manifold3d.Manifold
    lo, hi : (3,) float
        The box; it holds ``union`` and ``S(t)`` with a margin.
    tiny : float
        Cells of less volume are rounding (dropped).

    Returns
    -------
    cells : list of Cell
    reaching : int
        How many cells reach the box (outside ``S(t)``).
    """
    import manifold3d as m3d

    box = m3d.Manifold.cube(tuple(hi - lo), False).translate(tuple(lo))
    v, t = from_manifold(box - union)
    if len(t) == 0:
        return [], 0
    edge_lo, edge_hi = lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo)
    shell, vol = shells(v, t)
    touches = np.zeros(len(vol), dtype=bool)
    far = np.any((v[t] <= edge_lo) | (v[t] >= edge_hi), axis=(1, 2))
    np.logical_or.at(touches, shell, far)
    outer = np.flatnonzero(vol > tiny)
    owner = _hole_owners(v, t, shell, vol, outer)
    cells = []
    for c in outer[~touches[outer]]:
        holes = [h for h, o in owner.items() if o == c]
        mine = np.isin(shell, [c] + holes)
        cells.append(Cell(v, t[mine], shell[mine] == c, float(vol[c] + sum(vol[h] for h in holes))))
    reaching = int(np.count_nonzero(touches[outer]))
    return [_compact(c) for c in cells], reaching


def _hole_owners(v, t, shell, vol, outer) -> dict:
    """{hole shell: the smallest outer shell around it} (a hole: a shell of negative volume)."""
    from bipcad.core.triangles import winding_numbers as winding_number

    holes = np.flatnonzero(vol < 0)
    owner = {}
    by_size = outer[np.argsort(vol[outer])]
    for h in holes:
        x = v[t[np.flatnonzero(shell == h)[0], 0]]
        for c in by_size:
            if abs(winding_number(v, t[shell == c], x[None])[0] - 1.0) < 0.5:
                owner[int(h)] = int(c)
                break
    return owner


def _compact(cell: Cell) -> Cell:
    used = np.unique(cell.triangles)
    remap = np.full(len(cell.vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return Cell(cell.vertices[used], remap[cell.triangles], cell.outer, cell.volume)


def cell_point(cell: Cell, min_depth: float):
    """A point inside the cell, at least about ``min_depth`` behind its outer shell:
    just behind one of the outer shell's largest triangles, at 1e-2, 1e-3, 1e-4 of the
    cell's size (not less than ``min_depth``), checked by winding number against the
    whole cell (so it is in no hole); else halfway to the cell's far side behind one of
    them (a thin cell: a sheet between two parts' operands 0.06 mm thick and 100 mm
    across took no point at those depths and was left out); None where none is found."""
    from bipcad.core.triangles import winding_numbers as winding_number

    v, t = cell.vertices, cell.triangles
    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    nrm = cross / np.where(area > 0, area, 1.0)[:, None]
    score = np.where(cell.outer, area, 0.0)
    best = np.argsort(score)[::-1][:8]
    best = best[score[best] > 0]
    size = diag_of(v)
    centre = v[t[best]].mean(axis=1)
    for d in sorted({max(f * size, min_depth) for f in (1e-2, 1e-3, 1e-4)}, reverse=True):
        cand = centre - d * nrm[best]  # triangles face out of the cell
        good = np.flatnonzero(np.abs(winding_number(v, t, cand) - 1.0) < 1e-6)
        if len(good):
            return cand[good[0]]
    depth = _far_side(v, t, centre, -nrm[best]) / 2
    ok = np.isfinite(depth) & (depth >= min_depth)
    if not ok.any():
        return None
    cand = centre[ok] - depth[ok, None] * nrm[best][ok]
    good = np.flatnonzero(np.abs(winding_number(v, t, cand) - 1.0) < 1e-6)
    return cand[good[0]] if len(good) else None


def _far_side(v: np.ndarray, t: np.ndarray, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(k,) float: how far each ray (unit ``directions``) runs from its origin to the
    nearest triangle it crosses beyond the first 1e-9 of the mesh's size (inf where none)."""
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    e1, e2 = b - a, c - a
    out = np.full(len(origins), np.inf)
    skip = 1e-9 * diag_of(v)
    for i, (o, d) in enumerate(zip(origins, directions)):  # Moller-Trumbore, all triangles at once
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-300
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        w = (q @ d) * inv
        dist = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (dist > skip)
        if hit.any():
            out[i] = dist[hit].min()
    return out


def fill_cells(union, cells, member, min_depth: float):
    """``union`` with the cells that lie in ``S(t)`` added.

    Parameters
    ----------
    union : manifold3d.Manifold
    cells : list of Cell
    member : callable, (m, 3) float -> (m,) bool
        Exact membership in ``S(t)``.
    min_depth : float
        Test points lie at least this far inside their cells.

    Returns
    -------
    solid : manifold3d.Manifold
    filled : int
        Cells added.
    unsure : int
        Cells where no test point was found (left out; they are thinner than
        ``min_depth`` everywhere near their largest faces).
    """
    import manifold3d as m3d

    pts, which, unsure = [], [], 0
    for c in cells:
        x = cell_point(c, min_depth)
        if x is None:
            unsure += 1
            continue
        pts.append(x)
        which.append(c)
    if not pts:
        return union, 0, unsure
    inside = member(np.array(pts))
    fills = [to_manifold(c.vertices, c.triangles) for c, yes in zip(which, inside) if yes]
    if not fills:
        return union, 0, unsure
    return m3d.Manifold.batch_boolean([union] + fills, m3d.OpType.Add), len(fills), unsure
