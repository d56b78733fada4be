"""The boundary of a union of convex polytopes, built face by face in 2D.

A point ``x`` of a face ``F`` of one operand (outward normal ``n``) lies on the
boundary of the union exactly when no operand covers the side of ``F`` that ``n``
points to, near ``x``. In ``F``'s plane, the points some operand ``K`` covers that
way are a closed convex polygon: the section of ``K`` by the plane where ``K``
straddles it, or ``K``'s own face in the plane where ``K`` lies on the outer side,
touching it (an operand on the inner side covers nothing there). So the part of the
faces of one oriented plane that is on the boundary is the 2D union of those faces
less the 2D union of those polygons: one Boolean of polygons per plane, and all the
planes' Booleans are one Clipper2 call (manifold3d's ``CrossSection``), each plane
placed in a band of its own on one canvas.

Only the faces that can carry the boundary of ``S(t)`` are given
(:mod:`bipcad.exact.select.carriers`), so the work grows with them and with the operands
that overlap them, not with the operands' product. Which operands overlap a face is
found in two passes: each face's nearest operands first (they cover most of it);
then, for what is left, every operand whose box meets its box and none of whose
face planes has its box (in its plane) outside. Sections are cut to the box of what
they may cut before the 2D union (outside it they only cost crossings); they and the
second pass's candidates are computed by :mod:`bipcad.exact.faces.kernels`. The planes'
regions are then joined into one closed mesh by :func:`bipcad.exact.faces.regions.closed_mesh`,
which says None where they do not close (the caller then unions the operands instead).
Every operand that may cover a region cuts it, so a mesh that closes is the boundary of
the union of the operands, in as many shells as it has (bodies, cavities).

Measured (``bench/bench_solid.py --scaling``, docs/design.md section 1): the
80-triangle stars' frames 18 ms (manifold3d's Minkowski sum 1.7 s), the
320-triangle stars' 0.4 s (30 s).
"""
from __future__ import annotations

import numpy as np

from bipcad.exact.faces import kernels
from bipcad.exact.faces.operands import Operands, Topology, ragged

__all__ = ["union_boundary", "boundary_of", "faces_pay", "Planes"]

_NEAREST = 6  # operands a face is first cut by: those with the nearest centres
_BAND = 2.5  # a plane's band on the canvas, in diagonals (every point is within half a diagonal of the centre)
_CHUNK = 8192  # (plane, operand) pairs whose sections are found at once
_CANVAS = 1e10  # the canvas's height at most, in its units: Clipper2 keeps 8 decimals in an int64 and refuses
# coordinates past INT64_MAX / 4 (2.3e10 units, "Values exceed permitted range": 3e10 was past it with 8,173 planes)
# sections a frame may take per operand and still beat the union of its operands (about 1.3 us a
# section against 0.5-1 ms an operand: the 20 mm xyz cube with a sphere, at 271-286 before covered
# triangles were left out, was 1.2-1.4 times faster from faces), and below which a try that fails
# costs little (Cray's hollow box, 27-30, before cavities were taken: a failed try added 10-15% to
# its union's frame, one that closed was 11 times faster)
PAIRS_PER_OPERAND = 300
CHEAP_PAIRS = 60


def union_boundary(meshes, carrying, faces=None, weld_tol: float = 1e-9, several: bool = False):
    """The boundary of the union of convex operands, from the faces that can carry it.

    Parameters
    ----------
    meshes : list of ((V, 3) float, (T, 3) int)
        Convex, closed, outward-oriented operands.
    carrying : list of (k,) int
        Per operand, the triangles that may lie on the boundary (the others never do).
    faces : list of ((F, 3) float, (L,) int, (F + 1,) int), optional
        Per operand, its faces: outward normals, loops (into its vertices, concatenated)
        and where each loop starts; default: each triangle a face.
    weld_tol : float
        Points closer than this fraction of the diagonal are one vertex.
    several : bool
        Take a union of several shells (bodies, cavities) too.

    Returns
    -------
    (vertices (V, 3) float, triangles (T, 3) int) or None
        A closed, oriented, edge-manifold mesh of one shell of positive volume (or of
        several, with ``several``), or None where the regions do not join into one
        (rounding, or a union with cavities or in several bodies).
    """
    topology = Topology.of_meshes(meshes, faces)
    ops = Operands(topology, np.concatenate([np.asarray(v, dtype=float) for v, _ in meshes]))
    tri = np.concatenate([topology.tstart[k] + np.asarray(c, dtype=np.int64) for k, c in enumerate(carrying)])
    return boundary_of(ops, tri, weld_tol, several=several)


def boundary_of(ops: Operands, carrying: np.ndarray, weld_tol: float = 1e-9, stats: dict | None = None,
                several: bool = False, keep=None, defects: list | None = None):
    """:func:`union_boundary` of operands already flat: ``carrying`` (n,) int, the
    carrying triangles as rows of ``ops.topology.triangles``. ``stats``, where given,
    gets ``pairs``: the (plane, operand) sections both passes took. ``several``: a
    closed mesh of several shells (bodies, cavities) is returned too, not None. ``keep``,
    where given, ``keep(planes, region) -> region``: what of the regions to weld (the two
    parts' route takes out those inside ``S(t)``). ``defects``, where given, gets the
    edges that did not pair up where the regions do not close (about ``ops.centre``).

    Every operand that may cover a region cuts it, so the regions are exactly the
    boundary of the union of the operands (within the carrying faces); a region some
    operand covers but no pass cut would keep a piece of surface inside the union,
    whose edges do not pair up: the check of :func:`~bipcad.exact.faces.regions.closed_mesh`
    refuses it."""
    from bipcad.exact.faces.regions import closed_mesh

    planes = Planes(ops, carrying)
    if planes.count == 0:
        return None
    nearest = planes.nearest(ops)
    covered = planes.covered(ops, nearest)
    if covered.any():
        planes, nearest = planes.without(covered, ops.diag), nearest[~covered]
        if planes.count == 0:
            return None
    region = planes.subject()
    near = planes.pairs(nearest, len(ops))
    region = region - planes.cuts(ops, *near, planes.boxes[near[0]])
    loops = [np.asarray(p) for p in region.to_polygons()]
    if not loops:
        return None
    rest = planes.box_pairs(ops, loops, near)
    if stats is not None:
        stats["pairs"] = len(near[0]) + len(rest[0])
    if len(rest[0]):
        region = region - planes.cuts(ops, *rest)
        loops = [np.asarray(p) for p in region.to_polygons()]
    if keep is not None:
        region = keep(planes, region)
        loops = [np.asarray(p) for p in region.to_polygons()]
    out = closed_mesh(planes, loops, weld_tol * ops.diag, several, defects) if loops else None
    if out is None:
        return None
    v, tri = out
    return v + ops.centre, tri


def faces_pay(attempt, fractions) -> bool:
    """Whether a knot span's frames should be built from faces, from one or two tries.

    ``attempt(fraction)`` builds the frame at that fraction of the span and says
    (whether it closed, sections per operand). Faces pay where the first try closes
    cheaply; where it costs more, only if a second try closes too (a span whose frames
    sometimes fail, such as offset2's 45 bodies, then takes the union: each failed try
    would cost 60% more than its union); where the first fails, only if both are cheap
    (a failed try then costs little next to the frames that close)."""
    closed, pairs = attempt(fractions[0])
    if closed and pairs <= CHEAP_PAIRS:
        return True
    if pairs > PAIRS_PER_OPERAND or (not closed and pairs > CHEAP_PAIRS):
        return False
    again, pairs2 = attempt(fractions[1])
    return again and pairs2 <= (PAIRS_PER_OPERAND if closed else CHEAP_PAIRS)


class Planes:
    """The carrying triangles, grouped by oriented plane, each plane with a 2D frame and
    a band on the canvas.

    Attributes
    ----------
    points : (F, 3, 3) float
        The carrying triangles' corners (about the operands' centre).
    owner : (F,) int
        The operand of each.
    group : (F,) int
        The plane of each.
    normals, offsets : (G, 3) float, (G,) float
        Each plane: ``normals[g] . x = offsets[g]``, the normal outward.
    u, v : (G, 3) float
        Each plane's 2D frame, ``u x v = normal`` (so outward faces run counter-clockwise).
    scale : float
        Canvas units per model unit.
    band : float
        The height of a plane's band, in model units.
    canvas : (F, 3, 2) float
        The carrying triangles on the canvas.
    triangle_boxes, boxes : (F, 4) float, (G, 4) float
        The canvas boxes (lower, upper corner) of each triangle and of each plane's triangles.
    eps : float
        Points this near a plane lie in it (1e-10 of the diagonal).
    """

    def __init__(self, ops: Operands, carrying: np.ndarray):
        tstart = ops.topology.tstart
        carrying = np.asarray(carrying, dtype=np.int64)
        owner = np.searchsorted(tstart, carrying, side="right") - 1
        p = ops.vertices[ops.topology.triangles[carrying]]
        cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        length = np.linalg.norm(cross, axis=1)
        keep = length > 1e-14 * ops.diag ** 2  # a face of no area carries nothing
        self.points, self.owner, length, cross = p[keep], owner[keep], length[keep], cross[keep]
        n = cross / length[:, None] if len(length) else np.zeros((0, 3))
        declared = ops.topology.triangle_face
        if declared is not None:  # the faces' own planes (their corners' cross products round apart)
            n = ops.topology.declared[declared[carrying[keep]]]
        d = np.einsum("ij,ij->i", n, self.points.mean(axis=1))
        self.group, first = _plane_groups(np.c_[n, d / ops.diag])
        self.count = len(first)
        self.n_ops = len(ops)
        self.owned = np.unique(self.group * self.n_ops + self.owner)
        self.normals = n[first]
        self.offsets = np.bincount(self.group, weights=d, minlength=self.count) / np.bincount(self.group,
                                                                                                minlength=self.count)
        helper = np.where(np.abs(self.normals[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        u = np.cross(self.normals, helper)
        self.u = u / np.linalg.norm(u, axis=1)[:, None]
        self.v = np.cross(self.normals, self.u)
        self._lay_out(ops.diag)

    def _lay_out(self, diag: float) -> None:
        """The planes' bands on the canvas, the triangles on it and their boxes."""
        self.band = _BAND * diag
        self.scale = min(2.0 ** 20, _CANVAS / (_BAND * max(self.count, 1))) / diag
        self.eps = 1e-10 * diag
        self.canvas = self.to_canvas(np.repeat(self.group, 3), self.points.reshape(-1, 3)).reshape(-1, 3, 2)
        self.triangle_boxes = np.concatenate([self.canvas.min(axis=1), self.canvas.max(axis=1)], axis=1)
        self.boxes = np.concatenate([np.full((self.count, 2), np.inf), np.full((self.count, 2), -np.inf)], axis=1)
        np.minimum.at(self.boxes[:, :2], self.group, self.triangle_boxes[:, :2])
        np.maximum.at(self.boxes[:, 2:], self.group, self.triangle_boxes[:, 2:])

    def to_canvas(self, g: np.ndarray, x: np.ndarray) -> np.ndarray:
        """(n, 2) canvas points of model points ``x`` (n, 3) in planes ``g`` (n,)."""
        xy = np.stack([np.einsum("ij,ij->i", x, self.u[g]), np.einsum("ij,ij->i", x, self.v[g])], axis=1)
        xy[:, 1] += g * self.band
        return xy * self.scale

    def from_canvas(self, xy: np.ndarray, g: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(planes (n,) int, model points (n, 3)) of canvas points ``xy`` (n, 2), in planes
        ``g`` (default: the band each lies in)."""
        xy = np.asarray(xy, dtype=float) / self.scale
        if g is None:
            g = np.clip(np.round(xy[:, 1] / self.band).astype(np.int64), 0, self.count - 1)
        y = xy[:, 1] - g * self.band
        x = self.normals[g] * self.offsets[g][:, None] + xy[:, [0]] * self.u[g] + y[:, None] * self.v[g]
        return g, x

    def subject(self):
        """The carrying triangles' union, plane by plane, on the canvas (a CrossSection)."""
        import manifold3d as m3d

        return m3d.CrossSection(list(self.canvas), m3d.FillRule.Positive)

    def without(self, drop: np.ndarray, diag: float) -> "Planes":
        """These planes less the triangles ``drop`` ((F,) bool), and less the planes left
        with none (the planes were grouped with every triangle: a plane is not split where
        a dropped triangle joined two of its parts)."""
        out = object.__new__(Planes)
        keep = ~drop
        out.points, out.owner = self.points[keep], self.owner[keep]
        used, out.group = np.unique(self.group[keep], return_inverse=True)
        out.group = out.group.ravel()
        out.count = len(used)
        out.normals, out.offsets, out.u, out.v = self.normals[used], self.offsets[used], self.u[used], self.v[used]
        out.n_ops = self.n_ops
        out.owned = np.unique(out.group * out.n_ops + out.owner)
        out._lay_out(diag)
        return out

    def nearest(self, ops: Operands) -> np.ndarray:
        """(F, k) int: each triangle's operands with the nearest centres (its own among
        them, mostly)."""
        from scipy.spatial import cKDTree

        k = min(_NEAREST + 1, len(ops))
        _, idx = cKDTree(ops.centres).query(self.points.mean(axis=1), k=k)
        return np.asarray(idx).reshape(len(self.points), k)

    def covered(self, ops: Operands, near: np.ndarray) -> np.ndarray:
        """(F,) bool: the triangles that one of their ``near`` operands covers whole from
        outside (their corners inside it, without a tolerance, and it has points beyond
        their plane and some on it or behind, as a section that cuts is defined): erased by that section
        anyway, so left out before the 2D union (on the 320-triangle stars at t = 0.5,
        12,159 of 20,844, and every triangle of 2,425 of 5,428 planes)."""
        near = np.where(self.owns(np.repeat(self.group, near.shape[1]), near.ravel()).reshape(near.shape),
                        self.owner[:, None], near)  # an operand with a face in the plane covers nothing of it
        args = (self.points, self.owner, self.group, np.ascontiguousarray(near, dtype=np.int64), ops.vertices,
                ops.vstart, ops.normals, ops.offsets, ops.pstart, self.normals, self.offsets, self.eps)
        if kernels.engine() == "numba":
            return kernels.covered(*args)
        return _covered(*args)

    def pairs(self, near: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(planes, operands): the triangles' ``near`` operands (each its own left out), as
        distinct pairs sorted by plane, then operand."""
        k = near.shape[1]
        g = np.repeat(self.group, k)
        o = near.ravel()
        mine = (o == np.repeat(self.owner, k)) | self.owns(g, o)
        return _distinct(g[~mine], o[~mine], n)

    def owns(self, g: np.ndarray, o: np.ndarray) -> np.ndarray:
        """(n,) bool: whether operand ``o[i]`` has a carrying triangle in plane ``g[i]``. Such
        an operand (convex, with a face in the plane facing out) lies on the plane's inner
        side: it covers nothing of the outer side, however its corners round, so it never
        cuts that plane (its corners' rounding would otherwise cut slivers of its own face)."""
        code = np.asarray(g, dtype=np.int64) * self.n_ops + np.asarray(o, dtype=np.int64)
        at = np.minimum(np.searchsorted(self.owned, code), max(len(self.owned) - 1, 0))
        return self.owned[at] == code if len(self.owned) else np.zeros(len(code), dtype=bool)

    def box_pairs(self, ops: Operands, loops, done) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(planes, operands, canvas boxes (n, 4)): the operands that may meet a
        region left after the first cut (their boxes meet its, and none of their face
        planes has its box in its plane outside), less the pairs ``done`` (sorted by
        plane, then operand); with each, the region's box on the canvas."""
        sizes = np.array([len(p) for p in loops])
        flat = np.concatenate(loops)
        g, x = self.from_canvas(flat)
        first = np.cumsum(sizes) - sizes
        lg = g[first]
        lo = np.minimum.reduceat(x, first, axis=0)
        hi = np.maximum.reduceat(x, first, axis=0)
        box = np.concatenate([np.minimum.reduceat(flat, first, axis=0), np.maximum.reduceat(flat, first, axis=0)], axis=1)
        # the region's box in its plane, its corners: an operand with all four outside one
        # of its face planes misses it
        corner = box[:, [0, 1, 2, 1, 2, 3, 0, 3]].reshape(-1, 2)
        corners = self.from_canvas(corner, np.repeat(lg, 4))[1].reshape(-1, 4, 3)
        live = np.arange(len(ops))
        olo, ohi = ops.lo - self.eps, ops.hi + self.eps
        if kernels.engine() == "numba":
            done_start = np.searchsorted(done[0], np.arange(self.count + 1))
            li, po = kernels.meeting_pairs(lo, hi, lg, corners, live, olo, ohi, ops.normals, ops.offsets,
                                           ops.pstart, done_start, done[1], self.eps)
        else:
            li, po = _meeting_pairs(ops, lo, hi, lg, corners, live, olo, ohi, done, self.eps)
        keep = ~self.owns(lg[li], po)
        return lg[li][keep], po[keep], box[li][keep]

    def cuts(self, ops: Operands, pg: np.ndarray, po: np.ndarray, boxes: np.ndarray | None = None):
        """The union of the polygons that operands ``po`` cover in planes ``pg`` (the
        section where an operand straddles its plane, its face where it lies on the
        outer side, touching), on the canvas (a CrossSection); with ``boxes`` ((n, 4):
        lower and upper corners on the canvas), only the polygons that meet their pair's
        box."""
        import manifold3d as m3d

        polys = []
        for a in range(0, len(pg), _CHUNK):  # in chunks: arrays that stay in cache
            part = slice(a, a + _CHUNK)
            polys += self._sections(ops, pg[part], po[part], None if boxes is None else boxes[part])
        return m3d.CrossSection(polys, m3d.FillRule.Positive)

    def _sections(self, ops: Operands, pg: np.ndarray, po: np.ndarray, boxes) -> list:
        """:meth:`cuts`'s polygons, as a list of (k, 2) canvas arrays."""
        if len(pg) == 0:
            return []
        if kernels.engine() == "numba":
            if boxes is None:
                boxes = np.tile([-np.inf, -np.inf, np.inf, np.inf], (len(pg), 1))
            xy, start = kernels.sections(pg, po, boxes, ops.vertices, ops.vstart, ops.edges, ops.estart,
                                         self.normals, self.offsets, self.u, self.v, self.band, self.scale, self.eps)
            return [xy[a:b] for a, b in zip(start[:-1].tolist(), start[1:].tolist())]
        nv = ops.vstart[po + 1] - ops.vstart[po]
        pair, local = ragged(nv)
        vid = ops.vstart[po][pair] + local
        gp = pg[pair]
        h = np.einsum("ij,ij->i", ops.vertices[vid], self.normals[gp]) - self.offsets[gp]
        first = np.cumsum(nv) - nv  # each pair's vertices are one run (every operand has some)
        low, high = np.minimum.reduceat(h, first), np.maximum.reduceat(h, first)
        eps = self.eps
        cut = (high > eps) & (low <= eps)
        if not cut.any():
            return []
        hstart = np.concatenate([[0], np.cumsum(nv)])
        on = cut[pair] & (np.abs(h) <= eps)
        ne = (ops.estart[po + 1] - ops.estart[po]) * cut
        epair, elocal = ragged(ne)
        ev = ops.edges[ops.estart[po][epair] + elocal]
        base = hstart[epair] - ops.vstart[po][epair]
        h0, h1 = h[base + ev[:, 0]], h[base + ev[:, 1]]
        x = ((h0 < -eps) & (h1 > eps)) | ((h1 < -eps) & (h0 > eps))
        s = (h0[x] / (h0[x] - h1[x]))[:, None]
        a, b = ops.vertices[ev[x, 0]], ops.vertices[ev[x, 1]]
        qp = np.concatenate([pair[on], epair[x]])
        xy = self.to_canvas(pg[qp], np.concatenate([ops.vertices[vid[on]], a + s * (b - a)]))
        # the section of a convex body is convex, every point on its outline: ordered by angle
        count = np.bincount(qp, minlength=len(pg))
        mean = np.stack([np.bincount(qp, weights=xy[:, k], minlength=len(pg)) for k in (0, 1)], axis=1)
        mean /= np.maximum(count, 1)[:, None]
        angle = np.arctan2(xy[:, 1] - mean[qp, 1], xy[:, 0] - mean[qp, 0])
        order = np.argsort(qp + (angle + np.pi) * (0.99 / (2 * np.pi)))  # by pair, then by angle
        qp, xy = qp[order], xy[order]
        if boxes is not None and len(qp):
            qp, xy = _clipped(qp, xy, boxes)
        start = np.flatnonzero(np.r_[True, qp[1:] != qp[:-1]]) if len(qp) else np.zeros(0, dtype=np.int64)
        stop = np.r_[start[1:], len(qp)]
        return [xy[a:b] for a, b in zip(start[stop - start >= 3].tolist(), stop[stop - start >= 3].tolist())]


def _covered(points, owner, group, near, vertices, vstart, normals, offsets, pstart, plane_normals,
             plane_offsets, eps) -> np.ndarray:
    """:meth:`Planes.covered` in numpy (the reference of :func:`bipcad.exact.faces.kernels.covered`):
    the (triangle, operand) pairs operand by operand, one product each."""
    k = near.shape[1]
    f = np.repeat(np.arange(len(points)), k)
    o = near.ravel()
    other = o != owner[f]
    f, o = f[other], o[other]
    hit = np.zeros(len(f), dtype=bool)
    order = np.argsort(o, kind="stable")
    for grp in np.split(order, np.flatnonzero(np.diff(o[order])) + 1) if len(order) else []:
        q = o[grp[0]]
        faces = slice(pstart[q], pstart[q + 1])
        inside = np.all(points[f[grp]] @ normals[faces].T - offsets[faces] <= 0.0, axis=(1, 2))
        g = group[f[grp]]
        h = vertices[vstart[q]:vstart[q + 1]] @ plane_normals[g].T - plane_offsets[g]  # (V, pairs)
        hit[grp] = inside & (h.max(axis=0) > eps) & (h.min(axis=0) <= eps)
    out = np.zeros(len(points), dtype=bool)
    out[f[hit]] = True
    return out


def _meeting_pairs(ops, lo, hi, lg, corners, live, olo, ohi, done, eps) -> tuple[np.ndarray, np.ndarray]:
    """:func:`bipcad.exact.faces.kernels.meeting_pairs` in numpy (the reference): the boxes
    that meet, every pair at once, less ``done``, then :meth:`Operands.meets`."""
    li, po = [], []
    step = max(1, 4_000_000 // max(len(live), 1))
    for a in range(0, len(lo), step):
        meet = np.ones((len(lo[a:a + step]), len(live)), dtype=bool)
        for k in range(3):
            meet &= lo[a:a + step, None, k] <= ohi[None, :, k]
            meet &= hi[a:a + step, None, k] >= olo[None, :, k]
        i, j = np.nonzero(meet)
        li.append(a + i)
        po.append(live[j])
    li, po = np.concatenate(li), np.concatenate(po)
    seen = np.isin(lg[li] * len(ops) + po, done[0] * len(ops) + done[1])
    li, po = li[~seen], po[~seen]
    ok = ops.meets(po, corners[li], eps)
    return li[ok], po[ok]


def _clipped(qp: np.ndarray, xy: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygons (points ``xy`` in order, polygon ``qp`` of each, polygons one after
    another) cut to their boxes ``boxes[qp]`` ((n, 4): lower, upper corner): what lies
    outside its pair's region cannot cut it, and only costs the 2D union crossings.
    Sutherland-Hodgman, one side of the box at a time, every polygon at once."""
    for axis, side in ((0, 0), (1, 0), (0, 1), (1, 1)):
        if len(qp) == 0:
            break
        bound = boxes[qp, axis + 2 * side]
        d = (xy[:, axis] - bound) * (1.0 if side == 0 else -1.0)
        start = np.flatnonzero(np.r_[True, qp[1:] != qp[:-1]])
        nxt = np.arange(len(qp)) + 1
        end = np.r_[start[1:], len(qp)] - 1
        nxt[end] = start
        inside = d >= 0
        cross = inside != inside[nxt]
        s = np.where(cross, d / np.where(cross, d - d[nxt], 1.0), 0.0)[:, None]
        keep = np.empty(2 * len(qp), dtype=bool)  # per point: itself if inside, then the crossing
        keep[0::2], keep[1::2] = inside, cross
        both = np.empty((2 * len(qp), 2))
        both[0::2], both[1::2] = xy, xy + s * (xy[nxt] - xy)
        qp, xy = np.repeat(qp, 2)[keep], both[keep]
    return qp, xy


def _plane_groups(planes: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """(group of each plane, a member of each group): planes ``(normal, offset / diagonal)``
    ((n, 4)) within ``tol`` of each other, chained, are one (a plane split in two would
    keep both its halves' faces where they overlap)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    key = np.round(planes * 1e12).astype(np.int64)  # the same to rounding: one point for the tree
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    pairs = cKDTree(planes[first]).query_pairs(tol, output_type="ndarray")
    m = len(first)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    n, label = connected_components(graph, directed=False)
    group = label[inverse.ravel()]
    rep = np.zeros(n, dtype=np.int64)
    rep[group[::-1]] = np.arange(len(group))[::-1]  # the first member of each group
    return group, rep


def _distinct(g: np.ndarray, o: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    code = np.unique(np.asarray(g, dtype=np.int64) * n + np.asarray(o, dtype=np.int64))
    return code // n, code % n
