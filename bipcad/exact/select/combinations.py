"""Which piece combinations can carry the boundary of ``S(t)``, and what the
union of those misses.

docs/design.md, section 5: every face point ``x`` of the boundary of
``S(t) = sum_i w_i P_i`` has an outward normal ``n`` and is a sum
``sum_i w_i y_i`` of points ``y_i`` of the controls at which each ``P_i`` is
locally extreme in direction ``n`` (``P_i`` lies, near ``y_i``, below the
plane through ``y_i`` normal to ``n``). Each ``y_i`` lies in some convex
piece of ``P_i`` that touches that locally extreme feature, and the
combination of those pieces contains ``x``. So for every candidate normal
``n`` of the sum (the controls' face normals and the crossings of their
Gaussian maps) and every control ``i``, let ``Q_i(n)`` be the pieces of
``P_i`` that touch (in positive measure) a feature of ``P_i`` locally extreme
at ``n``; the combinations in ``prod_i Q_i(n)``, over all ``n``, cover the
boundary. A cut face is never locally extreme (the control continues past
it), so pieces deep inside a control never appear.

Two refinements keep the count down and the result exact:

* **Plateaus.** Where parallel faces or rings of parallel edges meet one
  normal (the top of two coaxial tori, the caps of two prisms), ``prod_i
  Q_i(n)`` is every pair of pieces. Such a normal is left out of the
  enumeration; the boundary of ``S(t)`` at it lies in the planar region
  ``R(t) = sum_i w_i G_i`` (``G_i`` the features of ``P_i`` extreme at
  ``n``, all in one plane), a 2D union of small convex polygons, cheap per
  frame. Below ``R(t)`` each touching piece holds the vertical "curtain" of
  its top feature down to a depth (:func:`curtain_depth`), so the slab
  ``R(t) x [c - sum_i w_i depth_i, c]`` lies in ``S(t)``
  (:meth:`Plateau.slab`): a frame adds it to the union. The slab covers the
  region with volume, so the union never meets the plane along edges only.
* **Cells.** The union ``U`` of the kept combinations and the slabs lies in
  ``S(t)``, and the boundary of ``S(t)`` lies in the boundary of ``U``. So
  every cavity of ``U`` (a connected cell of its complement that does not
  reach the frame's box) is wholly inside ``S(t)`` or wholly outside: one
  membership test each decides (:mod:`bipcad.exact.union.membership`), and the
  cells inside are added (:mod:`bipcad.exact.union.cells`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bipcad.core.errors import InvalidParameter
from bipcad.core.polygons import diag_of
from bipcad.minkowski.construct import candidate_normals
from bipcad.minkowski.gauss import GaussMap, local_features
from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["Touching", "touching", "face_room", "Plateau", "Selection", "boundary_combinations", "halfspaces"]


# --------------------------------------------------------------- pieces as half-spaces
def halfspaces(piece) -> tuple[np.ndarray, np.ndarray]:
    """(normals (F, 3), offsets (F,)) of a convex piece: ``x`` is in it when ``N x <= d``."""
    return piece.face_normals, piece.face_offsets


@dataclass
class Touching:
    """For one control: which of its convex pieces touch each of its features.

    Attributes
    ----------
    faces, edges, vertices : list of (k,) int arrays
        ``faces[f]``: the pieces that hold a piece of face ``f`` of positive area
        (or may: a superset); ``edges[e]``: the pieces that hold a segment of
        edge ``e`` of positive length; ``vertices[v]``: the pieces that contain
        vertex ``v``.
    """

    faces: list
    edges: list
    vertices: list


def touching(poly, pieces, tol: Tolerance | None = None) -> Touching:
    """Which pieces touch which features of ``poly`` (see :class:`Touching`).

    A piece holds a positive-area part of face ``f`` only if it has a face in
    the plane of ``f`` facing the same way (it lies in ``poly``, below that
    plane there); that, with overlapping bounding boxes, is the face test (a
    superset: enough for covering, never too few). Edges and vertices are then
    tested exactly (within the tolerance) against the half-spaces of the pieces
    that hold one of their faces.

    Parameters
    ----------
    poly : Polyhedron
    pieces : list of convex Polyhedron, the pieces of ``poly``
    tol : Tolerance, optional
        Default: ``poly.tolerance``.
    """
    tol = tol or poly.tolerance
    lin = 16.0 * tol.linear(poly.vertices)
    lin_face = face_room(poly, tol)
    if len(pieces) == 1:
        one = np.zeros(1, dtype=np.int64)
        return Touching([one] * len(poly.face_loops), [one] * len(poly.edges), [one] * len(poly.vertices))
    faces = _face_touching(poly, pieces, tol, lin, lin_face)
    planes = [halfspaces(p) for p in pieces]
    return Touching(faces, _edge_touching(poly, faces, planes, lin, lin_face),
                    _vertex_touching(poly, faces, planes, lin_face))


def face_room(poly, tol: Tolerance) -> float:
    """How far a piece's face may stand off a face of ``poly`` and still be in it: the
    face test is a superset test, so generous (a face's plane is its vertices' average, a
    piece's the one its cut left, both far from the origin in CAD coordinates)."""
    return max(16.0 * tol.linear(poly.vertices), 1e-7 * diag_of(poly.vertices),
               1e-8 * float(np.abs(poly.vertices).max()))


def _face_touching(poly, pieces, tol: Tolerance, lin: float, lin_face: float) -> list:
    """Per face of ``poly``: the pieces with a face in its plane, facing the same way,
    whose bounding box meets the face's.

    A piece face is in the plane when its normal is that of the face to within the
    angle rounding gives, or (a sliver, whose normal is rounding itself: 1e-4 degrees
    off on idler_riser.STL) when its corners all lie within ``lin_face`` of the plane
    and it faces the same way; the test only ever adds pieces."""
    cos_eps = np.cos(max(16.0 * tol.angle, 1e-6))  # normals of two triangulations differ by rounding
    # every piece face: normal, offset, piece, bounding box of the piece
    pn = np.concatenate([p.face_normals for p in pieces])
    pd = np.concatenate([p.face_offsets for p in pieces])
    owner = np.repeat(np.arange(len(pieces)), [len(p.face_normals) for p in pieces])
    corners, start = _face_corners(pieces)
    plo = np.stack([p.vertices.min(axis=0) for p in pieces]) - lin
    phi = np.stack([p.vertices.max(axis=0) for p in pieces]) + lin
    # faces of the control: normal, offset, bounding box
    fn, fd = poly.face_normals, poly.face_offsets
    flo = np.stack([poly.vertices[lp[0]].min(axis=0) for lp in poly.face_loops])
    fhi = np.stack([poly.vertices[lp[0]].max(axis=0) for lp in poly.face_loops])
    faces = []
    for f in range(len(fn)):
        cos = pn @ fn[f]
        same = (cos >= cos_eps) & (np.abs(pd - fd[f]) <= lin_face)
        loose = np.flatnonzero((cos > 0.5) & ~same)
        if len(loose):
            far = np.maximum.reduceat(np.abs(corners @ fn[f] - fd[f]), start)[loose]
            same[loose[far <= lin_face]] = True
        cand = np.unique(owner[same])
        if len(cand):
            box = np.all(plo[cand] <= fhi[f], axis=1) & np.all(phi[cand] >= flo[f], axis=1)
            cand = cand[box]
        faces.append(cand.astype(np.int64))
    return faces


def _face_corners(pieces) -> tuple[np.ndarray, np.ndarray]:
    """(corners (C, 3) float, start (F,) int): the outer-loop corners of every face of
    every piece, face after face, and where each face's corners start."""
    rows = [p.vertices[lp[0]] for p in pieces for lp in p.face_loops]
    start = np.cumsum([0] + [len(r) for r in rows[:-1]])
    return np.concatenate(rows), start


def _vertex_touching(poly, faces, planes, lin_face: float) -> list:
    """Per vertex of ``poly``: the pieces of an incident face that contain it."""
    inc = [[] for _ in range(len(poly.vertices))]
    for f, loops in enumerate(poly.face_loops):
        for lp in loops:
            for v in lp:
                inc[v].append(f)
    vertices = []
    for v in range(len(poly.vertices)):
        cand = np.unique(np.concatenate([faces[f] for f in inc[v]])) if inc[v] else np.zeros(0, np.int64)
        keep = [c for c in cand if np.max(planes[c][0] @ poly.vertices[v] - planes[c][1]) <= lin_face]
        vertices.append(np.array(keep, dtype=np.int64))
    return vertices


def _edge_touching(poly, faces, planes, lin: float, lin_face: float) -> list:
    """Per edge of ``poly``: the pieces of either face that hold a segment of it longer
    than ``lin``."""
    a = poly.vertices[poly.edges[:, 0]]
    b = poly.vertices[poly.edges[:, 1]]
    edges = []
    for e in range(len(poly.edges)):
        f1, f2 = poly.edge_faces[e]
        cand = np.union1d(faces[f1], faces[f2])
        d = b[e] - a[e]
        length = float(np.linalg.norm(d))
        keep = [c for c in cand if _held_length(planes[c], a[e], d, lin_face) * length > lin]
        edges.append(np.array(keep, dtype=np.int64))
    return edges


def _held_length(plane, a: np.ndarray, d: np.ndarray, lin_face: float) -> float:
    """The part (of 1) of the segment ``a + s d``, ``s`` in [0, 1], that lies in the
    piece's half-spaces ``N x <= off + lin_face``; at most 0 where it misses them."""
    N, off = plane
    slope = N @ d
    room = off + lin_face - N @ a
    lo, hi = 0.0, 1.0
    pos, neg = slope > 1e-300, slope < -1e-300
    if np.any(~pos & ~neg & (room < 0)):
        return 0.0
    if pos.any():
        hi = min(hi, float(np.min(room[pos] / slope[pos])))
    if neg.any():
        lo = max(lo, float(np.max(room[neg] / slope[neg])))
    return hi - lo


def curtain_depth(piece, top: np.ndarray, normal: np.ndarray) -> float:
    """How far the piece's top feature (its points ``top`` in the plane normal to
    ``normal``) can move down, along ``-normal``, inside the convex piece: the
    smallest ``(d_f - N_f . v) / (-N_f . normal)`` over the top points ``v`` and the
    faces ``f`` that face down (a face that faces up or sideways never stops it).

    So ``top - [0, depth] normal`` lies in the piece, and for a plateau the slab
    ``R(t) x [c - sum_i w_i depth_i, c]`` lies in ``S(t)``.
    """
    N, d = halfspaces(piece)
    down = N @ normal < -1e-12
    if not down.any():
        return diag_of(piece.vertices)
    room = (d[down][None, :] - top @ N[down].T) / (-(N[down] @ normal))[None, :]
    return float(max(0.0, room.min()))


# --------------------------------------------------------------- combinations
@dataclass
class Plateau:
    """A normal left out of the enumeration: the boundary of ``S(t)`` at it lies in
    the region ``R(t) = sum_i w_i G_i`` of the plane ``normal . x = sum_i w_i heights[i]``,
    ``G_i`` the features of control ``i`` extreme there, held as the polygons
    (2D, in the frame ``e1, e2``) that each touching piece has in that plane."""

    normal: np.ndarray
    heights: np.ndarray  # (K,) float: the one height of each control's locally extreme features
    product: int  # how many combinations the normal alone would have given
    e1: np.ndarray = None
    e2: np.ndarray = None
    polygons: list = None  # per control: list of (m, 2) float, one per touching piece
    depths: np.ndarray = None  # (K,) float: per control, the curtain depth every touching piece has (curtain_depth)

    def slab_depth(self, weights) -> float:
        """How far below ``R(t)`` the slab ``R(t) x [c - depth, c]`` stays inside ``S(t)``:
        ``sum_i w_i depths[i]`` (a sum of curtains, each inside its piece)."""
        return float(np.asarray(weights, dtype=float) @ self.depths)

    def slab(self, weights, origin):
        """The slab ``R(t) x [c - depth, c]`` about ``origin`` as one manifold3d solid (None
        where the region has no area or no depth).

        The region is a 2D union of the convex polygons ``sum_i w_i G_i`` (manifold3d's
        ``CrossSection``). That works on an integer grid of 1e-8, so the polygons go in
        scaled up by a power of two (the grid is then about 1e-14 of the region's size)
        and the extruded slab comes back scaled down by it, exactly."""
        import manifold3d as m3d

        w = np.asarray(weights, dtype=float)
        depth = self.slab_depth(w)
        sums = self._sums(w, origin)
        if not depth > 0 or not sums:
            return None
        size = max(float(np.abs(np.concatenate(sums)).max()), depth, 1e-300)
        scale = 2.0 ** round(np.log2(2.0 ** 22 / size))
        hulls = [m3d.CrossSection.hull_points(np.ascontiguousarray(p * scale)) for p in sums if len(p) >= 3]
        hulls = [h for h in hulls if not h.is_empty()]
        if not hulls:
            return None
        region = m3d.CrossSection.batch_boolean(hulls, m3d.OpType.Add)
        if region.is_empty():
            return None
        c = float(w @ self.heights - self.normal @ origin)
        frame = np.column_stack([self.e1 / scale, self.e2 / scale, self.normal / scale, self.normal * (c - depth)])
        return m3d.Manifold.extrude(region, depth * scale).transform(frame)

    def _sums(self, w, origin) -> list:
        """The points of each convex polygon ``sum_i w_i G_i`` (2D, about ``origin``)."""
        o2 = np.array([self.e1 @ origin, self.e2 @ origin])
        sums = [np.zeros((1, 2)) - o2]
        for k in range(len(w)):
            if w[k] == 0:
                continue
            polys = [w[k] * p for p in self.polygons[k]]
            sums = [(a[:, None, :] + b[None, :, :]).reshape(-1, 2) for a in sums for b in polys]
        return sums


@dataclass
class Selection:
    """The combinations that can carry boundary, and the plateaus left to their regions.

    Attributes
    ----------
    combinations : (C, K) int
    plateaus : list of Plateau
    full : int
        The size of the full product of the piece counts.
    normals : int
        Candidate normals examined.
    directions : (N, 3) float or None
        Those normals.
    touched : list of _Touched
        The normals whose combinations the frames need faces of: all but those of the
        plateaus kept (their slabs cover them); :mod:`bipcad.exact.select.carriers`.
    """

    combinations: np.ndarray
    plateaus: list = field(default_factory=list)
    full: int = 0
    normals: int = 0
    directions: np.ndarray | None = None
    touched: list = field(default_factory=list)


def _feature_heights(g: GaussMap, n: np.ndarray, faces, edges, verts, lin: float) -> np.ndarray:
    pts = [g.vertices[g.face_loops[f][0]] @ n for f in faces]
    pts += [g.vertices[g.edges[e, 0]] @ n for e in edges]
    pts += [g.vertices[v] @ n for v in verts]
    h = np.sort(np.array(pts, dtype=float))
    if len(h) == 0:
        return h
    keep = np.r_[True, np.diff(h) > lin]
    return h[keep]


def boundary_combinations(controls, pieces, tol: Tolerance = TOL, plateau_product: int | None = None,
                          max_plateaus: int = 8, max_region_polygons: int = 20000,
                          max_kept: int | None = None) -> Selection:
    """The piece combinations that can carry the boundary of ``S(t)`` for any ``t``.

    Parameters
    ----------
    controls : list of Polyhedron
    pieces : list of list of convex Polyhedron, the pieces of each control
    plateau_product : int, optional
        A normal whose own product of touching pieces is larger than this is a
        plateau (left to its region, :class:`Plateau`); default: the largest
        piece count; ``numpy.inf``: none (``ExactBIP.build``'s default: plateau
        frames are exact in volume but can keep walls of no thickness where the
        region's polygons meet).
    max_plateaus : int
        At most this many plateaus (the largest products); the rest are enumerated.
    max_region_polygons : int
        A normal whose region would take more polygons than this is enumerated.
    max_kept : int, optional
        Refuse (:class:`~bipcad.core.errors.InvalidParameter`) as soon as more than this
        many distinct combinations are kept. They are counted while the normals are
        enumerated, so memory stays bounded. A normal whose own product is past the limit
        is refused before its combinations are made: they are all distinct.
    """
    K = len(controls)
    counts = [len(p) for p in pieces]
    full = int(np.prod([float(c) for c in counts]))
    if full == 1:
        return Selection(np.zeros((1, K), dtype=np.int64), [], 1, 0)
    tol = Tolerance.loosest(tol, *(c.tolerance for c in controls))
    maps = [GaussMap.of(c) for c in controls]
    normals = candidate_normals(maps, tol)
    per_normal = _touched_per_normal(controls, pieces, maps, normals, tol)
    if plateau_product is None:
        plateau_product = max(max(counts), 4)
    lins = [tol.linear(c.vertices) for c in controls]
    plateaus = []  # (Plateau, its entry of per_normal)
    for j in sorted(range(len(per_normal)), key=lambda j: -per_normal[j].product):
        if per_normal[j].product <= plateau_product or len(plateaus) >= max_plateaus:
            break
        if per_normal[j].product > max_region_polygons:
            continue
        plateau = _plateau(per_normal[j], normals[per_normal[j].normal], controls, pieces, lins)
        if plateau is not None:
            plateaus.append((plateau, j))
    plateau_idx = {j for _, j in plateaus}
    radix = np.cumprod([1] + counts[:-1]).astype(np.int64)
    code = _distinct_codes([per_normal[j] for j in range(len(per_normal)) if j not in plateau_idx], radix,
                           max_kept, (len(normals), counts, full))
    combos = (code[:, None] // radix[None, :]) % np.array(counts)[None, :]
    # a plateau whose combinations the other normals keep anyway needs no slab
    needed = [(p, j) for p, j in plateaus if not np.isin(_codes(per_normal[j], radix), code).all()]
    slabbed = {j for _, j in needed}
    return Selection(combos.astype(np.int64), [p for p, _ in needed], full, len(normals), normals,
                     [e for j, e in enumerate(per_normal) if j not in slabbed])


def _distinct_codes(entries, radix: np.ndarray, max_kept: int | None, context) -> np.ndarray:
    """The sorted distinct codes (:func:`_codes`) of the entries' combinations, refused
    (:func:`_refuse`) once more than ``max_kept`` are distinct. The codes are merged in
    batches, so memory holds the distinct ones and one batch, not the sum of the products
    (a sum that counts a combination once per normal it touches)."""
    seen = np.zeros(0, dtype=np.int64)
    batch, size = [], 0
    for k, entry in enumerate(entries):
        if max_kept is not None and entry.product > max_kept:
            _refuse(entry.product, *context, max_kept)
        batch.append(_codes(entry, radix))
        size += len(batch[-1])
        if size > max(len(seen), 1 << 20) or k == len(entries) - 1:
            seen = np.unique(np.concatenate([seen, *batch]))
            batch, size = [], 0
            if max_kept is not None and len(seen) > max_kept:
                _refuse(len(seen), *context, max_kept)
    return seen


class TooManyCombinations(InvalidParameter):
    """More than the limit of distinct combinations would be kept; ``at_least`` of them
    were found before the count stopped."""

    def __init__(self, message: str, at_least: int):
        super().__init__(message)
        self.at_least = at_least


def _refuse(at_least: int, normals: int, counts, full: int, limit: int):
    """Raise TooManyCombinations: more than ``limit`` distinct combinations would be kept."""
    raise TooManyCombinations(f"the boundary of S(t) touches at least {at_least:,} distinct piece combinations "
                           f"(found over {normals:,} candidate normals; {' x '.join(map(str, counts))} convex "
                           f"pieces, {full:,} combinations), past max_combinations={limit:,}; pass a larger "
                           f"max_combinations (or None), coarser controls, or a decomposition of your own with "
                           f"fewer pieces", at_least)


@dataclass(frozen=True)
class _Touched:
    """For one candidate normal: per control the pieces ``Q_k`` that touch a feature
    locally extreme there, and those features (GaussMap, faces, edges, vertices; None
    for a control of one piece)."""

    product: int  # prod_k len(Q_k)
    normal: int  # its index among the candidate normals
    pieces: list  # per control, (q,) int
    features: list


def _touched_per_normal(controls, pieces, maps, normals, tol: Tolerance) -> list[_Touched]:
    """The :class:`_Touched` of every candidate normal that any combination touches."""
    K = len(controls)
    counts = [len(p) for p in pieces]
    touch = {k: touching(controls[k], pieces[k], tol) for k in range(K) if counts[k] > 1}
    out = []
    for i, n in enumerate(normals):
        qs, hs = [], []
        for k in range(K):
            if counts[k] == 1:
                qs.append(np.zeros(1, dtype=np.int64))
                hs.append(None)
                continue
            f, e, v = local_features(maps[k], n, tol)
            tk = touch[k]
            parts = [tk.faces[x] for x in f] + [tk.edges[x] for x in e] + [tk.vertices[x] for x in v]
            qs.append(np.unique(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64))
            hs.append((maps[k], f, e, v))
        prod = int(np.prod([float(len(q)) for q in qs]))
        if prod:
            out.append(_Touched(prod, i, qs, hs))
    return out


def _plateau(entry: _Touched, n: np.ndarray, controls, pieces, lins) -> Plateau | None:
    """The plateau at normal ``n``, or None where it is to be enumerated: features of a
    control on several planes, or no slab of room under the region."""
    K = len(controls)
    heights = []
    for k in range(K):
        if entry.features[k] is None:
            heights.append(np.array([float(np.max(controls[k].vertices @ n))]))
        else:
            g, f, e, v = entry.features[k]
            heights.append(_feature_heights(g, n, f, e, v, lins[k]))
    if any(len(h) != 1 for h in heights):  # features on several planes: enumerated instead
        return None
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    polygons, depths = [], []
    for k in range(K):
        polys, depth = [], np.inf
        for q in entry.pieces[k]:
            pv = pieces[k][q].vertices
            top = pv[pv @ n >= heights[k][0] - lins[k]]
            polys.append(np.stack([top @ e1, top @ e2], axis=1))
            depth = min(depth, curtain_depth(pieces[k][q], top, n))
        polygons.append(polys)
        depths.append(depth)
    size = [diag_of(c.vertices) for c in controls]
    if any(d < 1e-6 * s for d, s in zip(depths, size)):  # no slab of room under the region: enumerated
        return None
    return Plateau(n.copy(), np.array([h[0] for h in heights]), entry.product, e1, e2, polygons,
                   np.array(depths))


def _codes(entry: _Touched, radix: np.ndarray, live=None) -> np.ndarray:
    """Every combination in ``prod_k Q_k`` (``k`` in ``live``, default all) as one integer
    (mixed radix of those controls' piece counts)."""
    qs = entry.pieces if live is None else [entry.pieces[k] for k in live]
    return np.stack(np.meshgrid(*qs, indexing="ij"), axis=-1).reshape(-1, len(qs)) @ radix
