"""The exact, printable ``S(t)`` of any controls.

Convex controls: the convex BIP is already the closed boundary of ``S(t)``.

Non-convex controls: split each control into convex pieces
(:func:`bipcad.exact.decompose.convex_pieces`, or a decomposition the caller gives),
build one convex BIP per combination of pieces once, and per frame evaluate
them all and take one manifold3d batch union (docs/design.md, section 1):

    S(t) = U over (p_0, ..., p_n) of  w_0 p_0 + ... + w_n p_n

Everything that does not depend on ``t`` (pieces, combination BIPs, their
triangulations) is built once in :meth:`ExactBIP.build`; a frame costs the
evaluations and the union.
"""
from __future__ import annotations

import itertools
import logging
import sys
import time
import weakref

import numpy as np

from bipcad.minkowski.bip import BIP, PiecewiseBIP, _as_controls
from bipcad.exact.boundary import boundary_combinations, contains
from bipcad.exact.cells import complement_cells, fill_cells, shells
from bipcad.exact.decompose import convex_pieces
from bipcad.core.manifold import from_manifold, to_manifold, union_arrays
from bipcad.core.errors import InvalidParameter
from bipcad.polyhedron.base import Polyhedron
from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["ExactBIP", "solid"]


def _whole_of(control) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a control as given: a Polyhedron's own mesh, or the
    union of a caller's decomposition."""
    if isinstance(control, (list, tuple)):
        import manifold3d as m3d

        parts = [to_manifold(p.vertices, p.triangles) for p in _as_controls(control)]
        return from_manifold(m3d.Manifold.batch_boolean(parts, m3d.OpType.Add))
    (poly,) = _as_controls([control])
    return poly.vertices, poly.triangles


def _pieces_of(control, index: int) -> list[Polyhedron]:
    """Convex pieces of one control: a Polyhedron is decomposed; a list or tuple
    is a decomposition given by the caller, used as is (a non-convex piece in it
    is decomposed further)."""
    if isinstance(control, (list, tuple)):
        if not control:
            raise InvalidParameter(f"control {index} is an empty list of pieces")
        given = _as_controls(control)
        return [q for p in given for q in convex_pieces(p)]
    (poly,) = _as_controls([control])
    return convex_pieces(poly)


DEFAULT_MAX_COMBINATIONS = 20000
_BYTES_PER_FACE = 600  # measured: structure, points and triangles of a convex BIP, per face
_log = logging.getLogger("bipcad.exact.exact_bip")


class ExactBIP:
    """``S(t)`` as a closed solid, for convex and non-convex controls alike.

    Attributes
    ----------
    pieces : list of list of Polyhedron
        The convex pieces of each control.
    combinations : list of tuple of int
        One piece index per control for each convex BIP that is built: the
        combinations that can carry the boundary of ``S(t)`` (all of them with
        ``prune=False``).
    bips : list of BIP or PiecewiseBIP
        The convex BIP of each combination.
    selection : bipcad.exact.boundary.Selection or None
        The plateaus (normals left to their planes) of a pruned build.
    estimate : dict
        The work measured before the build: pieces, combinations (all and kept),
        faces and memory of the convex BIPs (an estimate).
    build_seconds : float
        One-off cost: decomposition and every convex BIP.
    """

    def __init__(self, pieces, combinations, bips, basis, build_seconds, wholes=None, selection=None,
                 estimate=None, controls=None):
        self.pieces = pieces
        self._given = controls  # the controls as the caller gave them (Polyhedra or lists of pieces)
        self._controls = None
        # each control as one mesh: a frame where it alone has weight is that mesh,
        # not the union of its pieces (pieces only touch there, and a union of
        # touching pieces keeps their common faces as walls)
        self.wholes = wholes
        self.combinations = combinations
        self.bips = bips
        self.basis = basis
        self.build_seconds = build_seconds
        self.selection = selection
        self.estimate = estimate or {}
        self.last_frame_seconds = 0.0
        self.last_frame_cells = 0

    @property
    def complete(self) -> bool:
        """True when the union of :attr:`bips` alone is ``S(t)`` (nothing was pruned),
        as a writer that only unions them (an OpenSCAD library) needs."""
        return self.selection is None or len(self.combinations) == self.selection.full

    @classmethod
    def build(cls, controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None,
              max_combinations: int | None = DEFAULT_MAX_COMBINATIONS, prune: bool = True,
              progress: bool | None = None, plateaus: bool = True) -> "ExactBIP":
        """Decompose the controls and build the convex BIP of every combination of
        pieces that can carry the boundary.

        Parameters
        ----------
        controls : sequence of Polyhedron, mesh path, trimesh, or a list of convex
            Polyhedra (a decomposition of that control)
        basis, degree, knots : as for :meth:`BIP.build`
        max_combinations : int or None
            Refuse (:class:`~bipcad.core.errors.InvalidParameter`, with the estimate)
            to build more convex BIPs than this; None: no limit.
        prune : bool
            Build only the combinations that can reach the boundary (frames then
            classify what their union leaves out). False: every combination, whose
            union alone is ``S(t)``.
        progress : bool or None
            A progress bar on stderr; None: when stderr is a terminal and the build is long.
        plateaus : bool
            Leave plateau normals (coaxial rings, parallel faces: every pair of
            pieces touches them) to their planar regions (:mod:`bipcad.exact.boundary`):
            a frame adds each region's slab, which lies in ``S(t)``, to the union
            of the kept combinations instead of building every pair. False: such
            normals are enumerated like the others.
        """
        start = time.perf_counter()
        controls = list(controls)
        if not controls:
            raise InvalidParameter("a BIP needs at least one control polyhedron")
        if max_combinations is not None and (not isinstance(max_combinations, (int, np.integer))
                                             or isinstance(max_combinations, bool) or max_combinations < 1):
            raise InvalidParameter(f"max_combinations must be a positive integer or None, got {max_combinations!r}")
        pieces = [_pieces_of(c, i) for i, c in enumerate(controls)]
        wholes = [_whole_of(c) for c in controls]
        counts = [len(p) for p in pieces]
        full = int(np.prod([float(c) for c in counts]))
        decompose_s = time.perf_counter() - start
        selection = None
        if prune and full > 1:
            selection = boundary_combinations([_control_poly(c, p) for c, p in zip(controls, pieces)], pieces,
                                              tolerance, max_enumerated=_enumeration_limit(max_combinations),
                                              plateau_product=None if plateaus else np.inf)
            combos = [tuple(int(x) for x in row) for row in selection.combinations]
        else:
            if max_combinations is not None and full > max_combinations:
                raise InvalidParameter(_too_many(counts, full, full, _faces_estimate(pieces, None, full),
                                                 max_combinations))
            combos = list(itertools.product(*(range(c) for c in counts)))
        faces = _faces_estimate(pieces, combos, full)
        estimate = {"pieces": counts, "combinations": full, "kept": len(combos), "faces": faces,
                    "bytes": faces * _BYTES_PER_FACE, "decompose_seconds": decompose_s,
                    "plateaus": len(selection.plateaus) if selection is not None else 0}
        _log.info("ExactBIP: %s", _describe(estimate))
        if max_combinations is not None and len(combos) > max_combinations:
            raise InvalidParameter(_too_many(counts, full, len(combos), faces, max_combinations))
        long = len(combos) > 2000 or faces > 2_000_000
        show = progress if progress is not None else (long and sys.stderr.isatty())
        if show:
            print(f"bipcad: {_describe(estimate)}", file=sys.stderr, flush=True)
        it = combos
        if show:
            from tqdm import tqdm

            it = tqdm(combos, desc="convex BIPs", unit="BIP", file=sys.stderr, mininterval=0.5)
        bips = [BIP.build([pieces[k][j] for k, j in enumerate(combo)], basis, tolerance, degree, knots)
                for combo in it]
        return cls(pieces, combos, bips, bips[0].basis, time.perf_counter() - start, wholes, selection, estimate,
                   controls)

    @property
    def n_controls(self) -> int:
        return len(self.pieces)

    @property
    def controls(self) -> list[Polyhedron]:
        """Each control as one Polyhedron (a caller's decomposition: the union of its pieces)."""
        if self._controls is None:
            given = self._given if self._given is not None else [[*p] for p in self.pieces]
            self._controls = [_control_poly(c, p) for c, p in zip(given, self.pieces)]
        return self._controls

    @property
    def domain(self) -> tuple[float, float]:
        return self.basis.domain(self.n_controls)

    def weights(self, t) -> np.ndarray:
        return self.basis.weights(t, self.n_controls)

    def frame(self, t):
        """:meth:`solid` (the :class:`~bipcad.core.morph.Morph` name)."""
        return self.solid(t)

    def frame_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solid_arrays` (the :class:`~bipcad.core.morph.Morph` name)."""
        return self.solid_arrays(t)

    def surface_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """What a viewer draws: the exact solid itself."""
        return self.solid_arrays(t)

    def solid(self, t):
        """The closed solid ``S(t)`` as a watertight ``trimesh.Trimesh``."""
        import trimesh

        v, tri = self.solid_arrays(t)
        return trimesh.Trimesh(v, tri, process=False)

    def solid_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3), triangles (T, 3)) of ``S(t)``."""
        start = time.perf_counter()
        t = float(t)
        w = self.weights(t)
        live = np.flatnonzero(w != 0)
        self.last_frame_cells = 0
        if len(live) == 1 and self.wholes is not None:
            k = int(live[0])
            v, tri = self.wholes[k]
            self.last_frame_seconds = time.perf_counter() - start
            return np.asarray(v) * w[k], np.asarray(tri)
        # pieces of a control with weight zero all shrink to one point: one combination each
        seen, chosen = set(), []
        for combo, bip in zip(self.combinations, self.bips):
            key = tuple(combo[k] for k in live)
            if key not in seen:
                seen.add(key)
                chosen.append(bip)
        plateaus = self.selection.plateaus if self.selection is not None else []
        if len(chosen) == 1 and chosen[0].exact and not plateaus:
            v, tri = chosen[0].frame_arrays(t)
            self.last_frame_seconds = time.perf_counter() - start
            return v, tri
        meshes = [b.frame_arrays(t) for b in chosen]
        if self.selection is None:
            v, tri = union_arrays(meshes)
        else:
            v, tri, self.last_frame_cells = _union_and_cells(meshes, plateaus, self.pieces, self.wholes, w)
        self.last_frame_seconds = time.perf_counter() - start
        return v, tri

    def __repr__(self) -> str:
        counts = " x ".join(str(len(p)) for p in self.pieces)
        full = self.selection.full if self.selection is not None else len(self.bips)
        return (f"<ExactBIP: {self.n_controls} controls in {counts} convex pieces, {len(self.bips)} convex BIPs "
                f"(of {full} combinations)>")


def _control_poly(control, pieces) -> Polyhedron:
    """The control as one Polyhedron (a caller's decomposition: the union of its pieces)."""
    if isinstance(control, (list, tuple)):
        v, t = _whole_of(control)
        return Polyhedron.from_internal(v, t, pieces[0].tolerance, name=pieces[0].name)
    (poly,) = _as_controls([control])
    return poly


def _enumeration_limit(max_combinations):
    return None if max_combinations is None else max(50 * max_combinations, 1_000_000)


def _faces_estimate(pieces, combos, full) -> int:
    """Faces of the convex BIPs to build: per combination the pieces' faces and, per
    pair of controls, about the geometric mean of their edges (arc crossings)."""
    f = [np.array([len(p.face_normals) for p in ps], dtype=float) for ps in pieces]
    e = [np.array([len(p.edges) for p in ps], dtype=float) for ps in pieces]
    if combos is None or len(combos) == 0:
        per = sum(x.mean() for x in f) + sum(np.sqrt(e[a].mean() * e[b].mean())
                                            for a in range(len(e)) for b in range(a + 1, len(e)))
        return int(per * (full if combos is None else 0))
    c = np.asarray(combos)
    per = sum(f[k][c[:, k]] for k in range(len(f)))
    for a in range(len(e)):
        for b in range(a + 1, len(e)):
            per = per + np.sqrt(e[a][c[:, a]] * e[b][c[:, b]])
    return int(per.sum())


def _describe(est) -> str:
    pcs = " x ".join(str(p) for p in est["pieces"])
    return (f"{pcs} convex pieces, {est['combinations']:,} combinations, {est['kept']:,} to build "
            f"(~{est['faces']:,} faces, ~{est['bytes'] / 2 ** 20:,.0f} MiB)")


def _too_many(counts, full, kept, faces, limit) -> str:
    pcs = " x ".join(str(c) for c in counts)
    return (f"S(t) would need {kept:,} convex BIPs ({pcs} convex pieces, {full:,} combinations; about "
            f"{faces:,} faces, {faces * _BYTES_PER_FACE / 2 ** 30:.1f} GiB), more than max_combinations="
            f"{limit:,}; pass a larger max_combinations (or None), coarser controls, or a decomposition of "
            f"your own with fewer pieces")


def _union_and_cells(meshes, plateaus, pieces, wholes, w):
    """The union of the kept combinations and of each plateau's slab, with the cells it
    leaves out that lie in ``S(t)`` added (:mod:`bipcad.exact.cells`). Returns (vertices,
    triangles, cells added)."""
    import manifold3d as m3d

    lo = np.min([np.asarray(v).min(axis=0) for v, _ in meshes], axis=0)
    hi = np.max([np.asarray(v).max(axis=0) for v, _ in meshes], axis=0)
    # S(t)'s own box, from the supports (a plateau's far side may be missing from the union)
    slo = sum(wk * np.min([p.vertices.min(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    shi = sum(wk * np.max([p.vertices.max(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    lo, hi = np.minimum(lo, slo), np.maximum(hi, shi)
    centre = 0.5 * (lo + hi)
    diag = float(np.linalg.norm(hi - lo))
    solids = [to_manifold(np.asarray(v) - centre, t) for v, t in meshes]
    solids += _slabs(plateaus, w, centre)
    union = m3d.Manifold.batch_boolean(solids, m3d.OpType.Add)
    tiny = 1e-12 * diag ** 3
    uv, ut = from_manifold(union)
    _, volumes = shells(uv, ut)
    filled = 0
    if np.any(volumes < -tiny):  # cavities: each is in S(t) or not, one test each
        margin = 0.02 * diag
        cells, _ = complement_cells(union, lo - centre - margin, hi - centre + margin, tiny)
        if cells:
            depth = _DEPTH * diag
            member = _Membership(pieces, wholes, w, centre, 1e-3 * depth)
            union, filled, _unsure = fill_cells(union, cells, member, depth)
            uv, ut = from_manifold(union)
    v, tri = _without_slivers(uv, ut, tiny, diag)
    return v + centre, tri, filled


def _without_slivers(v: np.ndarray, tri: np.ndarray, tiny: float, diag: float) -> tuple[np.ndarray, np.ndarray]:
    """The union less what rounding leaves of no volume: shells of less than ``tiny``
    (flat tetrahedra where bodies meet along a face or an edge) and pairs of a triangle
    and its reverse (walls of no thickness)."""
    shell, vol = shells(v, tri)
    keep = np.isin(shell, np.flatnonzero(np.abs(vol) > tiny))
    n = len(tri)
    tri = _drop_walls(v, tri[keep])
    tri = _drop_inner_walls(v, tri, diag)
    if len(tri) == n:
        return v, tri
    used = np.unique(tri)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[tri]


def _drop_inner_walls(v: np.ndarray, tri: np.ndarray, diag: float) -> np.ndarray:
    """The triangles less the walls inside the solid: where bodies that only touch along
    a face meet (two kept combinations side by side, with a slab over both), the Boolean
    can keep that face twice, triangulated two ways. Candidates are triangles whose plane
    also holds a triangle facing the other way; one is a wall when the solid lies on both
    of its sides (winding number at a point just off each side)."""
    from bipcad.core.triangles import winding_numbers as winding_number

    if len(tri) == 0:
        return tri
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    ok = area > 1e-12 * diag * diag  # a sliver's normal is rounding: it never makes a plane two-sided
    n = np.zeros_like(cross)
    n[ok] = cross[ok] / area[ok, None]
    # a plane without its side: the normal up to sign and the offset, rounded to the tolerance
    sign = np.where((n[:, 0] > 1e-9) | ((np.abs(n[:, 0]) <= 1e-9) & ((n[:, 1] > 1e-9) |
                    ((np.abs(n[:, 1]) <= 1e-9) & (n[:, 2] > 0)))), 1.0, -1.0)
    un = n * sign[:, None]
    off = np.einsum("ij,ij->i", un, a)
    key = np.column_stack([np.round(un * 1e7), np.round(off / (1e-7 * diag))]).astype(np.int64)
    _, plane, = np.unique(key, axis=0, return_inverse=True)[:2]
    plane = plane.reshape(-1)
    both = np.zeros(plane.max() + 1, dtype=np.int8)
    np.bitwise_or.at(both, plane[ok & (sign > 0)], 1)
    np.bitwise_or.at(both, plane[ok & (sign < 0)], 2)
    cand = np.flatnonzero(ok & (both[plane] == 3))
    if len(cand) == 0:
        return tri
    centre = (a[cand] + b[cand] + c[cand]) / 3.0
    step = 1e-6 * diag
    out = winding_number(v, tri, centre + step * n[cand])
    back = winding_number(v, tri, centre - step * n[cand])
    wall = np.zeros(len(tri), dtype=bool)
    wall[cand[(out > 0.5) & (back > 0.5)]] = True
    if not wall.any():
        return tri
    return _joined(v, tri, wall)


def _joined(v: np.ndarray, tri: np.ndarray, gone: np.ndarray) -> np.ndarray:
    """The triangles not ``gone``, the vertices of the gone ones joined to one index per
    point (the Boolean keeps a point twice where a surface touches itself), so the faces
    around them close again."""
    _, group = np.unique(v, axis=0, return_inverse=True)
    group = group.reshape(-1)
    first = np.empty(group.max() + 1, dtype=np.int64)
    first[group[::-1]] = np.arange(len(v))[::-1]  # the smallest index at each point
    rep = np.arange(len(v))
    moved = np.unique(tri[gone])
    rep[moved] = first[group[moved]]
    return rep[tri[~gone]]


def _drop_walls(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """The triangles less every pair of one triangle and its reverse, where the two may
    name different vertices at the same point (a wall's two sides: the Boolean keeps
    a vertex twice where a surface touches itself). The vertices of the walls taken
    away are joined to one index per point, so the faces around them close again."""
    _, group = np.unique(v, axis=0, return_inverse=True)
    group = group.reshape(-1)
    welded = group[tri]
    key = np.sort(welded, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    wall = counts[inverse.reshape(-1)] > 1
    return _joined(v, tri, wall) if wall.any() else tri


def _slabs(plateaus, w, centre) -> list:
    """Each plateau's slab ``R(t) x [c - depth, c]`` about ``centre``: the region (a 2D
    union of convex polygons) extruded down by the depth its curtains keep inside
    ``S(t)`` (:meth:`bipcad.exact.boundary.Plateau.slab_depth`), so the slab lies in ``S(t)``
    and covers the region with volume (a union that met the plane along edges only
    would leave cells touching there)."""
    slabs = [p.slab(w, centre) for p in plateaus]
    return [s for s in slabs if s is not None]


_DEPTH = 1e-6  # membership test points lie at least this far (times the frame's diagonal) inside a cell


class _Membership:
    """Membership in ``S(t)`` of points given about ``origin``: for two live controls,
    whether ``x - w_0 P_0`` and ``w_1 P_1`` overlap (one exact manifold3d intersection,
    the reflected control built once and moved to each point); otherwise the
    mixed-integer test over the pieces (:func:`bipcad.exact.boundary.contains`). The points
    lie at least ``1000 * overlap`` from the boundary of ``S(t)``: an overlap thinner
    than ``overlap`` is rounding, not volume."""

    def __init__(self, pieces, wholes, w, origin, overlap: float):
        self.pieces, self.w, self.origin, self.overlap = pieces, np.asarray(w, dtype=float), origin, overlap
        live = np.flatnonzero(self.w != 0)
        self.pair = None
        if len(live) == 2 and wholes is not None:
            a, b = (int(k) for k in live)
            va, ta = (np.asarray(x) for x in wholes[a])
            vb, tb = (np.asarray(x) for x in wholes[b])
            self.ref = self.w[b] * 0.5 * (vb.min(axis=0) + vb.max(axis=0)) - 0.0
            # -w_a P_a about the point (x - ref); a point reflection turns the triangles round
            self.neg_a = to_manifold(-self.w[a] * va, ta[:, ::-1])
            self.mb = to_manifold(self.w[b] * vb - self.ref, tb)
            self.pair = (a, b)

    def __call__(self, points) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points, dtype=float)) + self.origin
        if self.pair is None:
            return contains(self.pieces, self.w, pts)
        out = np.zeros(len(pts), dtype=bool)
        for i, x in enumerate(pts):
            ma = self.neg_a.translate(tuple(x - self.ref))
            out[i] = (ma ^ self.mb).volume() > self.overlap ** 3
        return out


# the ExactBIP that solid() built for a non-convex BIP, kept while that BIP lives
_EXACT_OF: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def solid(controls_or_bip, t, basis=None, tolerance: Tolerance = TOL):
    """The exact ``S(t)`` as a watertight ``trimesh.Trimesh``.

    Parameters
    ----------
    controls_or_bip : ExactBIP, BIP, PiecewiseBIP, or a sequence of controls
        A BIP of convex controls is used directly; for non-convex controls the
        decomposition is built once and kept on the BIP for later frames. Build
        an :class:`ExactBIP` yourself to reuse it across many frames.
    t : float
    """
    if isinstance(controls_or_bip, ExactBIP):
        return controls_or_bip.solid(t)
    if isinstance(controls_or_bip, (BIP, PiecewiseBIP)):
        bip = controls_or_bip
        if bip.exact:
            return bip.mesh(t)
        exact = _EXACT_OF.get(bip)
        if exact is None:
            exact = _EXACT_OF[bip] = ExactBIP.build(bip.controls, bip.basis, tolerance)
        return exact.solid(t)
    if basis is None and isinstance(controls_or_bip, (str, bytes)):
        raise InvalidParameter("give a sequence of controls, a BIP or an ExactBIP")
    return ExactBIP.build(controls_or_bip, basis, tolerance).solid(t)
