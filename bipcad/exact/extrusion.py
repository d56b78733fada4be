"""Controls that are all extrusions along one axis (a planar section swept straight,
as ``extrude`` and ``linear_extrude`` make them): their BIP is an extrusion too,

    sum_k w_k (C_k x [a_k, b_k]) = (sum_k w_k C_k) x [sum_k w_k a_k, sum_k w_k b_k],

since a Minkowski sum of products is the product of the sums. The section's sum is a
union of convex polygons, one per combination of the sections' convex parts, which
a 2D Boolean (Clipper2, through manifold3d's ``CrossSection``) unions in far less
time than a union of solids. The sections come from the controls' own caps; a
control is read as an extrusion only where, within its linear tolerance, each face
lies in its lowest or its highest level (a cap) or projects to a segment (a wall),
and its caps' areas and its volume agree.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.polygons import plane_frame
from bipcad.core.triangles import triangle_normals

__all__ = ["Extrusion", "extrusion_axes", "convex_parts", "prism_arrays"]

_GRID = 2.0 ** 20  # the sections' size for Clipper2, whose grid is 1e-8 (in its units): 5e-15 of the size


@dataclass(frozen=True, eq=False)
class Extrusion:
    """Every control as a section and a height interval along one axis.

    Attributes
    ----------
    frame : (3, 3) float
        Rows ``u, v, d``: the section's plane axes and the extrusion axis
        (right-handed, orthonormal).
    low, high : (K,) float
        Each control's levels along ``d``.
    centres : (K, 2) float
        Each section's box centre in ``(u, v)``.
    parts : list of list of (n, 2) float
        Each control's section as convex polygons (counter-clockwise), about its centre.
    """

    frame: np.ndarray
    low: np.ndarray
    high: np.ndarray
    centres: np.ndarray
    parts: list

    @classmethod
    def of(cls, polys) -> "Extrusion | None":
        """The controls as extrusions along a common axis, or None where one is not.

        Parameters
        ----------
        polys : list of Polyhedron
        """
        for d in extrusion_axes(polys):
            frame = _frame_of(d)
            sections = [_section(p, frame) for p in polys]
            if all(tri is not None for *_, tri in sections):
                return cls._of(frame, sections)
        return None

    @classmethod
    def _of(cls, frame: np.ndarray, sections) -> "Extrusion":
        low, high, centres, parts = [], [], [], []
        for lo, hi, xy, tri in sections:
            used = xy[np.unique(tri)]
            c = 0.5 * (used.min(axis=0) + used.max(axis=0))
            low.append(lo)
            high.append(hi)
            centres.append(c)
            parts.append([q - c for q in convex_parts(xy, tri)])
        return cls(frame, np.array(low), np.array(high), np.array(centres), parts)

    def frame_arrays(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(vertices (V, 3), triangles (T, 3), convex polygons unioned) of the BIP at
        weights ``w``: the section's sum extruded between the summed levels.

        Parameters
        ----------
        w : (K,) float
            Weights, at least one nonzero.
        """
        import manifold3d as m3d

        live = np.flatnonzero(w != 0)
        centre = w[live] @ self.centres[live]
        reach = sum(abs(w[k]) * max(np.abs(q).max() for q in self.parts[k]) for k in live)
        scale = 2.0 ** np.round(np.log2(_GRID / reach)) if reach > 0 else 1.0  # a power of two: exact
        acc = [scale * w[live[0]] * q for q in self.parts[live[0]]]
        operands = 0
        if len(live) == 1:
            section = m3d.CrossSection.batch_boolean([m3d.CrossSection.hull_points(a) for a in acc], m3d.OpType.Add)
        for i, k in enumerate(live[1:]):
            add = [scale * w[k] * q for q in self.parts[k]]
            hulls = [m3d.CrossSection.hull_points((a[:, None, :] + b[None, :, :]).reshape(-1, 2))
                     for a in acc for b in add]
            operands += len(hulls)
            section = m3d.CrossSection.batch_boolean(hulls, m3d.OpType.Add)
            if i + 2 < len(live):  # more controls to add: the sum so far, as convex parts again
                acc = _parts_of_section(section)
        scaled = [np.asarray(lp, dtype=float) for lp in section.to_polygons()]
        cap = np.asarray(m3d.triangulate(scaled), dtype=np.int64).reshape(-1, 3)  # about the centre, to scale
        loops = [lp / scale + centre for lp in scaled]
        v, tri = prism_arrays(loops, float(w[live] @ self.low[live]), float(w[live] @ self.high[live]), self.frame,
                              cap)
        return v, tri, operands


def extrusion_axes(polys) -> np.ndarray:
    """(m, 3) float: the unit axes along which every polyhedron may be an extrusion
    (sign: the largest component positive), in the order of the first one's faces;
    :func:`_section` decides.

    Candidates are the first polyhedron's face normals; an axis stays where each
    polyhedron's largest faces are all, loosely (1e-4), along it or across it."""
    n = polys[0].face_normals
    n = n * np.where(n[np.arange(len(n)), np.argmax(np.abs(n), axis=1)] < 0, -1.0, 1.0)[:, None]
    _, first_of = np.unique(np.round(n, 9), axis=0, return_index=True)  # one per direction
    cand = np.where(np.abs(n[np.sort(first_of)]) < 1e-15, 0.0, n[np.sort(first_of)])  # rounding off an axis
    cand = cand / np.linalg.norm(cand, axis=1, keepdims=True)
    for p in polys:
        big = np.argsort(-_face_areas(p))[:64]
        c = np.abs(p.face_normals[big] @ cand.T)
        cand = cand[np.all((c <= 1e-4) | (c >= 1.0 - 1e-4), axis=0)]
        if len(cand) == 0:
            break
    return cand


def _face_areas(p) -> np.ndarray:
    """(F,) float: each face's area."""
    _, twice = triangle_normals(p.vertices, p.triangles)
    return np.bincount(p.triangle_faces, weights=0.5 * twice, minlength=len(p.face_loops))


def _frame_of(d: np.ndarray) -> np.ndarray:
    """Rows ``u, v, d``, right-handed (a coordinate axis gives the other two, exactly)."""
    u, v = plane_frame(d)
    return np.array([u, v, d])


def _section(p, frame: np.ndarray):
    """(low, high, points (V, 2), triangles (T, 3) counter-clockwise) of a polyhedron
    read as an extrusion along ``frame[2]``: its bottom cap's triangles, projected.
    Triangles None where a face is neither a cap (in the lowest or the highest level)
    nor a wall (projecting to a segment), or the caps do not agree with each other and
    the volume. Walls may have vertices between the levels (a side split in bands)."""
    h = p.vertices @ frame[2]
    xy = p.vertices @ frame[:2].T
    lin = p.tolerance.linear(p.vertices)
    lo, hi = float(h.min()), float(h.max())
    if hi - lo <= 4 * lin:
        return lo, hi, xy, None
    bottom, top = np.abs(h - lo) <= lin, np.abs(hi - h) <= lin
    caps = []
    for f, loops in enumerate(p.face_loops):
        ids = np.concatenate(loops)
        if bottom[ids].all() or top[ids].all():
            caps.append(f)
            continue
        q = xy[ids]
        i = np.argmax(np.linalg.norm(q - q[0], axis=1))
        e = q[i] - q[0]
        length = np.linalg.norm(e)
        if length <= lin or np.abs(_cross2(e / length, q - q[0])).max() > lin:
            return lo, hi, xy, None
    caps = np.array(caps, dtype=np.int64)
    in_cap = np.isin(p.triangle_faces, caps)
    tri = p.triangles[in_cap]
    low_cap = bottom[tri].all(axis=1)
    area = _areas(xy, tri)
    a_bottom, a_top = -area[low_cap].sum(), area[~low_cap].sum()  # the bottom faces down: clockwise seen from d
    height = hi - lo
    room = 4 * lin * p.area / height  # the walls' length times the tolerance, four times over
    if abs(a_bottom - a_top) > room or abs(p.volume - a_bottom * height) > room * height + 4 * lin * a_bottom:
        return lo, hi, xy, None
    return lo, hi, xy, tri[low_cap][:, ::-1]


def _areas(xy: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(T,) float: signed areas (counter-clockwise positive)."""
    a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
    return 0.5 * _cross2(b - a, c - a)


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The z of the cross product of 2D vectors (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def convex_parts(xy: np.ndarray, tri: np.ndarray) -> list[np.ndarray]:
    """A triangulated region as convex polygons (:func:`convex_cycles`).

    Returns
    -------
    list of (n, 2) float
        Counter-clockwise convex polygons whose union is the region.
    """
    return [xy[c] for c in convex_cycles(xy, tri)]


def convex_cycles(xy: np.ndarray, tri: np.ndarray) -> list[np.ndarray]:
    """A triangulated region as convex polygons (Hertel-Mehlhorn: a diagonal is taken
    out, longest first, where both its ends stay convex).

    Parameters
    ----------
    xy : (V, 2) float
    tri : (T, 3) int
        Counter-clockwise; triangles of no area are left out (they cover nothing).

    Returns
    -------
    list of (n,) int
        Counter-clockwise convex polygons (indices into ``xy``) whose union is the region.
    """
    size = float(np.ptp(xy[np.unique(tri)], axis=0).max()) if len(tri) else 0.0
    tri = tri[_areas(xy, tri) > 1e-13 * size * size]
    polys = [list(t) for t in tri]
    owner = list(range(len(tri)))  # polygon of each triangle (followed to its root)

    def root(i):
        while owner[i] != i:
            owner[i] = owner[owner[i]]
            i = owner[i]
        return i

    half = {}
    for t, (a, b, c) in enumerate(tri):
        for u, v in ((a, b), (b, c), (c, a)):
            half[(int(u), int(v))] = t
    inner = [(u, v, t, half[(v, u)]) for (u, v), t in half.items() if u < v and (v, u) in half]
    # longest first; lengths equal to 1e-9 of the size (a regular ring's diagonals) in the
    # order of their ends, so the pieces do not change where the part is moved or scaled
    inner.sort(key=lambda e: (-round(float(np.linalg.norm(xy[e[0]] - xy[e[1]])) / max(size, 1e-300) * 1e9),
                              e[0], e[1]))
    for u, v, s, t in inner:
        ps, pt = root(s), root(t)
        if ps == pt:
            continue
        merged = _joined(polys[ps], polys[pt], u, v)
        if merged is not None and _convex_at(xy, merged, u) and _convex_at(xy, merged, v):
            polys[ps], polys[pt] = merged, None
            owner[pt] = ps
    return [np.array(q, dtype=np.int64) for q in polys if q is not None]


def _joined(p: list, q: list, u: int, v: int) -> list | None:
    """The cycle of ``p`` (holding u -> v) and ``q`` (holding v -> u) joined across that
    edge, or None where the edge is not once in each."""
    try:
        i, j = p.index(u), q.index(v)
    except ValueError:
        return None
    if p[(i + 1) % len(p)] != v or q[(j + 1) % len(q)] != u:
        return None
    p_from_v = p[i + 1:] + p[:i + 1]  # v ... u
    q_from_u = q[j + 1:] + q[:j + 1]  # u ... v
    return p_from_v + q_from_u[1:-1]


def _convex_at(xy: np.ndarray, cycle: list, vertex: int) -> bool:
    """Whether the cycle turns left (or goes straight) at ``vertex``."""
    i = cycle.index(vertex)
    a, b, c = xy[cycle[i - 1]], xy[cycle[i]], xy[cycle[(i + 1) % len(cycle)]]
    return float(_cross2(b - a, c - b)) >= -1e-12 * float(np.linalg.norm(b - a) * np.linalg.norm(c - b))


def _parts_of_section(section) -> list[np.ndarray]:
    """A CrossSection as convex polygons (its triangulation, merged)."""
    import manifold3d as m3d

    loops = [np.asarray(lp, dtype=float) for lp in section.to_polygons()]
    xy = np.concatenate(loops)
    return convex_parts(xy, np.asarray(m3d.triangulate(loops), dtype=np.int64))


def prism_arrays(loops, low: float, high: float, frame: np.ndarray, cap=None) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), triangles (T, 3)) of a 2D region swept from ``low`` to
    ``high`` along ``frame[2]``: both caps triangulated (manifold3d), a wall of two
    triangles on each edge, outward.

    Parameters
    ----------
    loops : list of (n, 2) float
        The region's boundary in ``(u, v)``: outer loops counter-clockwise, holes clockwise.
    low, high : float
    frame : (3, 3) float
        Rows ``u, v, d``.
    cap : (T, 3) int, optional
        The region's triangles (indices into the loops' points, counter-clockwise), where
        the caller has them; else manifold3d's triangulation of the loops.
    """
    import manifold3d as m3d

    xy = np.concatenate(loops)
    n = len(xy)
    if cap is None:
        cap = np.asarray(m3d.triangulate(loops), dtype=np.int64).reshape(-1, 3)
    sizes = np.array([len(lp) for lp in loops])
    i = np.arange(n)
    start = np.repeat(np.cumsum(sizes) - sizes, sizes)
    j = start + (i - start + 1) % np.repeat(sizes, sizes)  # the next point round each loop
    walls = np.concatenate([np.c_[i, j, n + j], np.c_[i, n + j, n + i]])
    tri = np.concatenate([cap[:, ::-1], cap + n, walls])
    plane = xy @ frame[:2]
    v = np.concatenate([plane + low * frame[2], plane + high * frame[2]])
    return v, tri
