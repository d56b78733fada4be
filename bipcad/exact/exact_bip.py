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

from bipcad.minkowski.bip import _GENERIC_FRACTIONS, BIP, PiecewiseBIP, as_controls
from bipcad.exact.boundary import TooManyCombinations, boundary_combinations
from bipcad.exact.carriers import carrying, covered, piece_slack, planes_of
from bipcad.exact.extrusion import Extrusion
from bipcad.exact.frame_union import union_and_cells
from bipcad.exact.decompose import convex_pieces
from bipcad.core.manifold import from_manifold, to_manifold, union_arrays
from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.polyhedron.base import Polyhedron
from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["ExactBIP", "solid"]


def _whole_of(control) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a control as given: a Polyhedron's own mesh, or the
    union of a caller's decomposition."""
    if isinstance(control, (list, tuple)):
        import manifold3d as m3d

        parts = [to_manifold(p.vertices, p.triangles) for p in as_controls(control)]
        return from_manifold(m3d.Manifold.batch_boolean(parts, m3d.OpType.Add))
    (poly,) = as_controls([control])
    return poly.vertices, poly.triangles


def _pieces_of(control, index: int) -> list[Polyhedron]:
    """Convex pieces of one control: a Polyhedron is decomposed; a list or tuple
    is a decomposition given by the caller, used as is (a non-convex piece in it
    is decomposed further)."""
    if isinstance(control, (list, tuple)):
        if not control:
            raise InvalidParameter(f"control {index} is an empty list of pieces")
        given = as_controls(control)
        return [q for p in given for q in convex_pieces(p)]
    (poly,) = as_controls([control])
    return convex_pieces(poly)


DEFAULT_MAX_COMBINATIONS = 20000
_BUILD_CHUNK = 1000  # convex BIPs whose structures are found in one pass
_COVER_TRIAL_FROM = 64  # operands from which a build tries whether frames gain by leaving out those inside others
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
    last_frame_seconds, last_frame_cells, last_frame_unsure : float, int, int
        Of the last frame: its time, the cavities of the kept combinations' union that
        it filled (they lie in ``S(t)``), and those it left out unsure (too thin for a
        membership test point, about 1e-6 of the diagonal).
    last_frame_operands : int
        The convex BIPs the last frame unioned: the kept combinations less those that
        cannot carry its boundary (:mod:`bipcad.exact.carriers`).
    carriers : dict or None
        Per knot span (a Bezier morph: one), the combinations a frame inside it unions
        and the triangles of each that can carry the boundary
        (:func:`bipcad.exact.carriers.carrying`); None where they are not told apart.
    extrusion : bipcad.exact.extrusion.Extrusion or None
        Where every control is an extrusion along one axis (and one is not convex):
        their sections and levels. Frames are then the 2D union of the sections'
        convex sums, extruded (:mod:`bipcad.exact.extrusion`).
    """

    def __init__(self, pieces, combinations, bips, basis, build_seconds, wholes=None, selection=None,
                 estimate=None, controls=None, carriers=None, slack=None, extrusion=None):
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
        # per span's live controls: the combinations a frame unions, with their triangles that can
        # carry the boundary (bipcad.exact.carriers.carrying), or None
        self.carriers = carriers
        self._slack = slack  # (K,) float with carrying: how far pieces may stand off their controls
        self.extrusion = extrusion
        # the spans (live controls) whose frames test which operands lie inside others
        self._cover = self._cover_pays() if carriers is not None and extrusion is None else set()
        self.estimate = estimate or {}
        self.last_frame_seconds = 0.0
        self.last_frame_cells = 0
        self.last_frame_unsure = 0
        self.last_frame_operands = 0

    @property
    def complete(self) -> bool:
        """True when the union of :attr:`bips` alone is ``S(t)`` (nothing was pruned),
        as a writer that only unions them (an OpenSCAD library) needs."""
        return self.selection is None or len(self.combinations) == self.selection.full

    @classmethod
    def build(cls, controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None,
              max_combinations: int | None = DEFAULT_MAX_COMBINATIONS, prune: bool = True,
              progress: bool | None = None, plateaus: bool = True, extrusions: bool = True) -> "ExactBIP":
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
        extrusions : bool
            Where every control is an extrusion along one common axis (its vertices on
            two levels, its other faces walls along the axis, within its linear
            tolerance) and one is not convex, make frames as the extrusion of the
            sections' 2D sum (:mod:`bipcad.exact.extrusion`). False: the union of
            solids, as for any controls.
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
        decompose_s = time.perf_counter() - start
        polys = [_control_poly(c, p) for c, p in zip(controls, pieces)] if prune else None
        selection, combos = _selected(polys, pieces, tolerance, prune, plateaus, max_combinations)
        full = int(np.prod([float(len(p)) for p in pieces]))
        faces = _faces_estimate(pieces, combos, full)
        estimate = {"pieces": [len(p) for p in pieces], "combinations": full, "kept": len(combos), "faces": faces,
                    "bytes": faces * _BYTES_PER_FACE, "decompose_seconds": decompose_s,
                    "plateaus": len(selection.plateaus) if selection is not None else 0}
        _log.info("ExactBIP: %s", _describe(estimate))
        if max_combinations is not None and len(combos) > max_combinations:
            raise InvalidParameter(_too_many(estimate["pieces"], full, len(combos), faces, max_combinations))
        bips = _convex_bips(combos, pieces, estimate, progress, basis, tolerance, degree, knots)
        carry, slack = _carriers_of(selection, polys, estimate["pieces"], combos, bips, tolerance)
        extrusion = None
        if extrusions and any(len(p) > 1 for p in pieces):
            extrusion = Extrusion.of(polys or [_control_poly(c, p) for c, p in zip(controls, pieces)])
        return cls(pieces, combos, bips, bips[0].basis, time.perf_counter() - start, wholes, selection, estimate,
                   controls, carry, slack, extrusion)

    @property
    def n_controls(self) -> int:
        """How many controls the morph has."""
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
        """The interval of ``t``: the basis's domain for this many controls."""
        return self.basis.domain(self.n_controls)

    def weights(self, t) -> np.ndarray:
        """(n_controls,) float: the basis weights at ``t``."""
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
        self.last_frame_cells = self.last_frame_unsure = 0
        self.last_frame_operands = 1
        if len(live) == 1 and self.wholes is not None:
            k = int(live[0])
            v, tri = self.wholes[k]
            self.last_frame_seconds = time.perf_counter() - start
            return np.asarray(v) * w[k], np.asarray(tri)
        if self.extrusion is not None:
            v, tri, self.last_frame_operands = self.extrusion.frame_arrays(w)
            self.last_frame_seconds = time.perf_counter() - start
            return v, tri
        chosen, meshes = self._operands(live, t)
        self.last_frame_operands = len(meshes)
        plateaus = self.selection.plateaus if self.selection is not None else []
        if len(chosen) == 1 and chosen[0].exact and not plateaus:
            v, tri = meshes[0]
            self.last_frame_seconds = time.perf_counter() - start
            return v, tri
        if self.selection is None:
            v, tri = union_arrays(meshes)
        else:
            v, tri, self.last_frame_cells, self.last_frame_unsure = union_and_cells(meshes, plateaus, self.pieces,
                                                                                    self.wholes, w)
        self.last_frame_seconds = time.perf_counter() - start
        return v, tri

    @property
    def carrying(self) -> list | None:
        """Per kept combination, the triangles of its frames that can carry the boundary
        where every weight is nonzero (a Bezier morph inside its domain); else None."""
        entry = (self.carriers or {}).get(tuple(range(self.n_controls)))
        if entry is None or len(entry[0]) != len(self.bips):
            return None
        return entry[1]

    def _operands(self, live: np.ndarray, t: float) -> tuple[list, list]:
        """(convex BIPs, their frames at ``t``) that the frame unions, its weights nonzero
        at ``live``: one per combination of the live controls' pieces (a control of weight
        zero shrinks to a point, whichever its piece), and of those, where the build
        told them apart (inside a knot span), only those with a face that can carry the
        boundary and (where the build found it pays) not all of those faces inside other
        operands (:mod:`bipcad.exact.carriers`)."""
        key = tuple(int(k) for k in live)
        pick = self._carrying_pick(key)
        if pick is not None:
            chosen = [self.bips[c] for c, _ in pick]
            meshes = [b.frame_arrays(t) for b in chosen]
            if key in self._cover and len(pick) > 1:
                inside = self._covered(t, chosen, meshes, [tris for _, tris in pick])
                if not inside.all():
                    keep = np.flatnonzero(~inside)
                    chosen, meshes = [chosen[k] for k in keep], [meshes[k] for k in keep]
            if chosen:
                return chosen, meshes
        seen, chosen = set(), []
        for combo, bip in zip(self.combinations, self.bips):
            key = tuple(combo[k] for k in live)
            if key not in seen:
                seen.add(key)
                chosen.append(bip)
        return chosen, [b.frame_arrays(t) for b in chosen]

    def _carrying_pick(self, live: tuple) -> list | None:
        """[(combination, its carrying triangles)] of the combinations with any, for the
        span whose live controls are ``live``; None where the build told none apart."""
        entry = (self.carriers or {}).get(live)
        if entry is None:
            return None
        return [(int(c), tris) for c, tris in zip(*entry) if len(tris)]

    def _covered(self, t: float, chosen, meshes, carrying_tris) -> np.ndarray:
        """:func:`~bipcad.exact.carriers.covered` of the operands ``chosen``, their frames
        ``meshes`` at ``t``: inside by more than the pieces may stand off their controls,
        so a left-out operand's other faces, out by rounding, stay under the operand that
        holds its carrying ones."""
        pieces = [b.piece(t) if isinstance(b, PiecewiseBIP) else b for b in chosen]
        planes = [planes_of(b, v) for b, (v, _) in zip(pieces, meshes)]
        margin = 4.0 * float(np.abs(self.weights(t)) @ self._slack)
        return covered(meshes, planes, carrying_tris, margin)

    def _cover_pays(self) -> set:
        """The spans (their live controls) whose frames should test which operands lie
        inside others: tried once per span, at a generic ``t`` in it, the test must leave
        out a tenth of the operands (it costs about 5% of a union; real parts seldom have
        any inside: 0 of 360 on offset2's 45 bodies with a torus, 78 of 1,632 on example004
        with one; 72 of 450 on the bench's stars, 7,465 of 10,861 on its 320-triangle
        stars). Decided by the build, so a frame at ``t`` is the same whatever frames came
        before."""
        first = self.bips[0]
        spans = [p.span for p in first.pieces] if isinstance(first, PiecewiseBIP) else [first.span]
        pays = set()
        for span in spans:
            live = tuple(int(k) for k in span.controls)
            pick = self._carrying_pick(live) or []
            if len(pick) < _COVER_TRIAL_FROM:
                continue
            t = span.start + _GENERIC_FRACTIONS[0] * (span.stop - span.start)
            chosen = [self.bips[c] for c, _ in pick]
            inside = self._covered(t, chosen, [b.frame_arrays(t) for b in chosen], [tris for _, tris in pick])
            if inside.sum() >= 0.1 * len(pick):
                pays.add(live)
        return pays

    def __repr__(self) -> str:
        counts = " x ".join(str(len(p)) for p in self.pieces)
        full = self.selection.full if self.selection is not None else len(self.bips)
        return (f"<ExactBIP: {self.n_controls} controls in {counts} convex pieces, {len(self.bips)} convex BIPs "
                f"(of {full} combinations)>")


def _selected(polys, pieces, tolerance, prune: bool, plateaus: bool, max_combinations):
    """(selection or None, combinations to build): those that can carry the boundary
    (``prune``; ``polys``: each control as one Polyhedron), else all of them (refused
    past ``max_combinations``)."""
    counts = [len(p) for p in pieces]
    full = int(np.prod([float(c) for c in counts]))
    if prune and full > 1:
        try:
            selection = boundary_combinations(polys, pieces, tolerance, max_kept=max_combinations,
                                              plateau_product=None if plateaus else np.inf)
        except TooManyCombinations as exc:  # the estimate of what the count found so far
            faces = _faces_estimate(pieces, None, exc.at_least)
            raise InvalidParameter(_too_many(counts, full, exc.at_least, faces, max_combinations, "at least ")) \
                from None
        return selection, [tuple(int(x) for x in row) for row in selection.combinations]
    if max_combinations is not None and full > max_combinations:
        raise InvalidParameter(_too_many(counts, full, full, _faces_estimate(pieces, None, full), max_combinations))
    return None, list(itertools.product(*(range(c) for c in counts)))


def _convex_bips(combos, pieces, estimate, progress, basis, tolerance, degree, knots) -> list:
    """The convex BIP of each combination, with a progress bar on stderr where asked
    (None: when stderr is a terminal and the build is long)."""
    long = len(combos) > 2000 or estimate["faces"] > 2_000_000
    show = progress if progress is not None else (long and sys.stderr.isatty())
    if show:
        print(f"bipcad: {_describe(estimate)}", file=sys.stderr, flush=True)
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=len(combos), desc="convex BIPs", unit="BIP", file=sys.stderr, mininterval=0.5)
    bips = []
    for s in range(0, len(combos), _BUILD_CHUNK):  # built together, chunk by chunk (memory, the bar)
        chunk = combos[s:s + _BUILD_CHUNK]
        bips += BIP.build_many([[pieces[k][j] for k, j in enumerate(combo)] for combo in chunk], basis, tolerance,
                               degree, knots)
        if bar is not None:
            bar.update(len(chunk))
    if bar is not None:
        bar.close()
    for combo, bip in zip(combos, bips):
        if not bip.exact:  # a piece taken for non-convex would give an open AGREL surface, not a solid
            raise BipcadError(f"internal: piece {combo} of the decomposition is not convex; please report this "
                              f"with the mesh")
    return bips


def _carriers_of(selection, polys, counts, combos, bips, tolerance) -> tuple:
    """(carriers, the pieces' slack) of a pruned build (:mod:`bipcad.exact.carriers`;
    ``counts``: pieces per control), or (None, None)."""
    if selection is None:
        return None, None
    tol = Tolerance.loosest(tolerance, *(p.tolerance for p in polys))
    carry = carrying(selection, polys, counts, combos, bips, tol)
    return carry, (piece_slack(polys, tol) if carry is not None else None)


def _control_poly(control, pieces) -> Polyhedron:
    """The control as one Polyhedron (a caller's decomposition: the union of its pieces)."""
    if isinstance(control, (list, tuple)):
        v, t = _whole_of(control)
        return Polyhedron.from_internal(v, t, pieces[0].tolerance, name=pieces[0].name)
    (poly,) = as_controls([control])
    return poly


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


def _too_many(counts, full, kept, faces, limit, bound: str = "") -> str:
    pcs = " x ".join(str(c) for c in counts)
    return (f"S(t) would need {bound}{kept:,} convex BIPs ({pcs} convex pieces, {full:,} combinations; about "
            f"{faces:,} faces, {faces * _BYTES_PER_FACE / 2 ** 30:.1f} GiB), more than max_combinations="
            f"{limit:,}; pass a larger max_combinations (or None), coarser controls, or a decomposition of "
            f"your own with fewer pieces")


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
