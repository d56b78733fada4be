"""The exact, printable ``S(t)`` of any controls.

Convex controls: the convex BIP is already the closed boundary of ``S(t)``.

Non-convex controls: split each control into convex pieces
(:func:`bipcad.decompose.convex_pieces`, or a decomposition the caller gives),
build one convex BIP per combination of pieces once, and per frame evaluate
them all and take one manifold3d batch union (DESIGN section 1):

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

import numpy as np

from .bip import BIP, PiecewiseBIP, _as_controls
from .boundary import boundary_combinations, contains
from .decompose import convex_pieces, from_manifold, to_manifold, union_arrays
from .errors import InvalidParameter
from .polyhedron import Polyhedron
from .tolerance import TOL, Tolerance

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
_log = logging.getLogger("bipcad.solid")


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
    selection : bipcad.boundary.Selection or None
        The plateaus (normals left to their planes) of a pruned build.
    estimate : dict
        The work measured before the build: pieces, combinations (all and kept),
        faces and memory of the convex BIPs (an estimate).
    build_seconds : float
        One-off cost: decomposition and every convex BIP.
    """

    def __init__(self, pieces, combinations, bips, basis, build_seconds, wholes=None, selection=None,
                 estimate=None):
        self.pieces = pieces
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
              progress: bool | None = None, plateaus: bool = False) -> "ExactBIP":
        """Decompose the controls and build the convex BIP of every combination of
        pieces that can carry the boundary.

        Parameters
        ----------
        controls : sequence of Polyhedron, mesh path, trimesh, or a list of convex
            Polyhedra (a decomposition of that control)
        basis, degree, knots : as for :meth:`BIP.build`
        max_combinations : int or None
            Refuse (:class:`~bipcad.errors.InvalidParameter`, with the estimate)
            to build more convex BIPs than this; None: no limit.
        prune : bool
            Build only the combinations that can reach the boundary (frames then
            classify what their union leaves out). False: every combination, whose
            union alone is ``S(t)``.
        progress : bool or None
            A progress bar on stderr; None: when stderr is a terminal and the build is long.
        plateaus : bool
            Also leave plateau normals (coaxial rings, parallel faces: every pair of
            pieces) to their planar regions (:mod:`bipcad.boundary`). Experimental:
            the frames' volume is exact, but where the region's polygons meet they can
            keep walls of no thickness.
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
        return cls(pieces, combos, bips, bips[0].basis, time.perf_counter() - start, wholes, selection, estimate)

    @property
    def n_controls(self) -> int:
        return len(self.pieces)

    def weights(self, t) -> np.ndarray:
        return self.basis.weights(t, self.n_controls)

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
            v, tri = _mesh_arrays(chosen[0], t)
            self.last_frame_seconds = time.perf_counter() - start
            return v, tri
        meshes = [_mesh_arrays(b, t) for b in chosen]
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


def _manifold_about(meshes, centre):
    import manifold3d as m3d

    return m3d.Manifold.batch_boolean([to_manifold(np.asarray(v) - centre, t) for v, t in meshes], m3d.OpType.Add)


def _shells(v: np.ndarray, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(shell of each triangle, signed volume of each shell) of a closed mesh."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(v)
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]]])
    _, label = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)),
                                    directed=False)
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    shell = label[tri[:, 0]]
    return shell, np.bincount(shell, weights=vol)


def _cavity_points(v: np.ndarray, tri: np.ndarray, shell: np.ndarray, cavities: np.ndarray, step: float):
    """A point inside each cavity, just across one of its shell's largest triangles
    (the union's outward normal points into the cavity), checked by winding number
    against that shell; None where none is found."""
    from .reference import winding_number

    cross = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    nrm = cross / np.where(area > 0, area, 1.0)[:, None]
    centre = v[tri].mean(axis=1)
    out = []
    for c in cavities:
        mine = np.flatnonzero(shell == c)
        t = tri[mine]
        size = float(np.linalg.norm(v[t].reshape(-1, 3).max(axis=0) - v[t].reshape(-1, 3).min(axis=0)))
        order = mine[np.argsort(area[mine])[::-1][:8]]
        found = None
        for d in (1e-2 * size, 1e-3 * size, step):
            cand = centre[order] + d * nrm[order]
            # the shell, seen from the cavity, winds -1 round its points
            good = np.flatnonzero(np.abs(winding_number(v, t, cand) + 1.0) < 1e-6)
            if len(good):
                found = cand[good[0]]
                break
        out.append(found)
    return out


def _union_and_cells(meshes, plateaus, pieces, wholes, w):
    """The union of the kept combinations, with the cells it leaves out that lie in
    ``S(t)`` added (:mod:`bipcad.boundary`). Returns (vertices, triangles, cells added)."""
    import manifold3d as m3d

    lo = np.min([np.asarray(v).min(axis=0) for v, _ in meshes], axis=0)
    hi = np.max([np.asarray(v).max(axis=0) for v, _ in meshes], axis=0)
    # S(t)'s own box, from the supports (a plateau's far side may be missing from the union)
    slo = sum(wk * np.min([p.vertices.min(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    shi = sum(wk * np.max([p.vertices.max(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    lo, hi = np.minimum(lo, slo), np.maximum(hi, shi)
    centre = 0.5 * (lo + hi)
    diag = float(np.linalg.norm(hi - lo))
    union = _manifold_about(meshes, centre)
    uv, ut = from_manifold(union)
    shell, volumes = _shells(uv, ut)
    cavities = np.flatnonzero(volumes < 0)
    if not plateaus and len(cavities) == 0:
        return uv + centre, ut, 0
    delta = _SLAB * diag
    member = _Membership(pieces, wholes, w, centre, 1e-3 * delta)
    n_filled = 0
    if len(cavities):
        # the union's cavities first (one exact test each), so that the cells left to
        # cut by the slabs are few
        pts = _cavity_points(uv, ut, shell, cavities, 10 * delta)
        ok = [c for c, x in zip(cavities, pts) if x is not None]
        inside = member(np.array([x for x in pts if x is not None])) if ok else []
        fill = [c for c, yes in zip(ok, inside) if yes]
        if fill:
            keep = np.isin(shell, fill)
            cv, ct = uv, ut[keep][:, ::-1]
            used = np.unique(ct)
            remap = np.full(len(cv), -1, dtype=np.int64)
            remap[used] = np.arange(len(used))
            union = m3d.Manifold.batch_boolean([union, to_manifold(cv[used], remap[ct])], m3d.OpType.Add)
            n_filled = len(fill)
            if not plateaus:
                v, tri = from_manifold(union)
                return v + centre, tri, n_filled
    slabs = []
    for p in plateaus:
        region, c = p.region(w, centre)
        if region is None or region.is_empty():
            continue
        frame = np.column_stack([p.e1, p.e2, p.normal, p.normal * (c - delta)])
        slabs.append((m3d.Manifold.extrude(region, delta).transform(frame), p.normal))
    margin = 0.02 * diag
    box = m3d.Manifold.cube(tuple(hi - lo + 2 * margin), True)
    outside = box - union
    if slabs:
        outside = outside - m3d.Manifold.batch_boolean([s for s, _ in slabs], m3d.OpType.Add)
    edge = 0.5 * (hi - lo) + margin - 1e-6 * diag
    tiny = 1e-12 * diag ** 3
    groups = []  # (vertices, triangles, shells to test, points)
    ov, ot = from_manifold(outside)
    outside_mesh = len(ot) > 0
    if len(ot):
        shell, vol = _shells(ov, ot)
        # a cell that reaches the box is outside S(t); a shell of negative volume is a hole in a cell
        cand = np.flatnonzero((vol > tiny) & _inside_box(ov, ot, shell, edge))
        groups.append((ov, ot, shell, cand, _shell_points(ov, ot, shell, cand, None, None)))
    for slab, n in slabs:  # the slabs' own pieces outside U: a point halfway through each
        sv, st = from_manifold(slab - union)
        if len(st) == 0:
            continue
        shell, vol = _shells(sv, st)
        cand = np.flatnonzero(vol > tiny)
        groups.append((sv, st, shell, cand, _shell_points(sv, st, shell, cand, 0.5 * delta, n)))
    tests = [(g, c, x) for g in groups for c, x in zip(g[3], g[4]) if x is not None]
    filled = []
    if tests:
        inside = member(np.array([x for _, _, x in tests]))
        for (g, c, _), yes in zip(tests, inside):
            if yes:
                filled.append((g, c))
    if not filled and not n_filled:
        return uv + centre, ut, 0
    fills, outs = [], []
    for g in groups:
        mine = [c for gg, c in filled if gg is g]
        if mine:
            fills.append(_shells_solid(g, mine))
        if outside_mesh and g is not groups[0]:  # slab pieces not filled: outside S(t)
            _, vol = _shells(g[0], g[1])
            rest = np.setdiff1d(np.flatnonzero(vol > 0), mine)
            if len(rest):
                outs.append(_shells_solid(g, rest))
    if _COMPLEMENT and slabs and outside_mesh:
        # S(t) as the box less what lies outside: the filled cells' faces against the
        # slabs (the same planes, reached by two roundings) then never reach the result
        cells = [c for g, c in filled if g is groups[0]]
        away = outside if not cells else _shells_solid(groups[0], _unfilled(groups[0], cells))
        out = box - m3d.Manifold.batch_boolean([away] + outs, m3d.OpType.Add)
    else:
        out = m3d.Manifold.batch_boolean([union] + fills, m3d.OpType.Add) if fills else union
    # cells that met each other or the box along a face leave sheets of no volume: dropped
    v, tri = from_manifold(out)
    shell, vol = _shells(v, tri)
    tri = _drop_double_walls(tri[np.isin(shell, np.flatnonzero(np.abs(vol) > tiny))])
    used = np.unique(tri)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used] + centre, remap[tri], n_filled + len(filled)


def _drop_double_walls(tri: np.ndarray) -> np.ndarray:
    """The triangles less every pair of one triangle and its reverse (a wall of no
    thickness between two cells that both ended up on one side)."""
    key = np.sort(tri, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    return tri[counts[inverse] == 1]


def _unfilled(group, filled) -> np.ndarray:
    """The shells of a group's mesh that do not belong to a filled cell: the cells of
    positive volume not filled, and the holes (shells of negative volume) of those."""
    from .reference import winding_number

    v, tri, shell = group[0], group[1], group[2]
    _, vol = _shells(v, tri)
    pos = np.flatnonzero(vol > 0)
    keep = set(np.setdiff1d(pos, filled).tolist())
    filled_tris = tri[np.isin(shell, filled)]
    for h in np.flatnonzero(vol < 0):  # a hole of a filled cell goes with it
        x = v[tri[np.flatnonzero(shell == h)[0], 0]]
        inside_filled = len(filled_tris) and winding_number(v, filled_tris, x[None])[0] > 0.5
        if not inside_filled:
            keep.add(int(h))
    return np.array(sorted(keep), dtype=np.int64)


def _shells_solid(group, which):
    """The closed shells ``which`` of a group's mesh as one manifold3d solid."""
    v, tri, shell = group[0], group[1], group[2]
    t = tri[np.isin(shell, which)]
    used = np.unique(t)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return to_manifold(v[used], remap[t])


def _inside_box(v, t, shell, edge) -> np.ndarray:
    """(shells,) bool: every vertex of the shell strictly inside the box of half-sizes ``edge``."""
    far = np.zeros(shell.max() + 1, dtype=bool)
    out = np.any(np.abs(v[t]) >= edge, axis=2).any(axis=1)
    np.logical_or.at(far, shell, out)
    return ~far


def _shell_points(v, t, shell, which, depth, normal):
    """A point inside each closed shell ``which``, just behind one of its largest
    triangles (facing ``normal``, when given; at ``depth``, else at 1e-2, 1e-3, 1e-4
    of the shell's size), checked by winding number against that shell; None where
    none is found."""
    from .reference import winding_number

    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    nrm = cross / np.where(area > 0, area, 1.0)[:, None]
    score = area if normal is None else area * (nrm @ normal > 1 - 1e-6)
    centre = v[t].mean(axis=1)
    order = np.argsort(shell, kind="stable")
    starts = np.searchsorted(shell[order], np.arange(shell.max() + 2))
    out = []
    for c in which:
        mine = order[starts[c]:starts[c + 1]]
        best = mine[np.argsort(score[mine])[::-1][:8]]
        best = best[score[best] > 0]
        tt = t[mine]
        pts = v[tt].reshape(-1, 3)
        size = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
        found = None
        for d in ([depth] if depth is not None else [1e-2 * size, 1e-3 * size, 1e-4 * size]):
            cand = centre[best] - d * nrm[best]
            good = np.flatnonzero(np.abs(winding_number(v, tt, cand) - 1.0) < 1e-6)
            if len(good):
                found = cand[good[0]]
                break
        out.append(found)
    return out


_COMPLEMENT = True  # S(t) as the box less what lies outside (experimental: leaves zero-thickness fins)
_SLAB = 1e-5  # thickness of a plateau's slab, times the frame's diagonal


class _Membership:
    """Membership in ``S(t)`` of points given about ``origin``: for two live controls,
    whether ``x - w_0 P_0`` and ``w_1 P_1`` overlap (one exact manifold3d intersection,
    the reflected control built once and moved to each point); otherwise the
    mixed-integer test over the pieces (:func:`bipcad.boundary.contains`). The points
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


def _mesh_arrays(bip, t: float):
    piece = bip.piece(t) if isinstance(bip, PiecewiseBIP) else bip
    return piece._mesh_arrays(t)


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
        exact = getattr(bip, "_exact_solid", None)
        if exact is None:
            exact = ExactBIP.build(bip.controls, bip.basis, tolerance)
            bip._exact_solid = exact
        return exact.solid(t)
    if basis is None and isinstance(controls_or_bip, (str, bytes)):
        raise InvalidParameter("give a sequence of controls, a BIP or an ExactBIP")
    return ExactBIP.build(controls_or_bip, basis, tolerance).solid(t)
