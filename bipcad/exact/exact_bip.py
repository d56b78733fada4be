"""The exact, printable ``S(t)`` of any controls.

Convex controls: the convex BIP is already the closed boundary of ``S(t)``.

Non-convex controls: split each control into convex pieces
(:func:`bipcad.decompose.convex.convex_pieces`, or a decomposition the caller gives),
build one convex BIP per combination of pieces once, and per frame evaluate
them all and take one manifold3d batch union (docs/design.md, section 1):

    S(t) = U over (p_0, ..., p_n) of  w_0 p_0 + ... + w_n p_n

Everything that does not depend on ``t`` (pieces, combination BIPs, their
triangulations) is built once in :meth:`ExactBIP.build` (its steps:
:mod:`bipcad.exact.build_steps`); a frame costs the evaluations and the union.

Extrusions along one axis: the 2D sum of the sections, extruded
(:mod:`bipcad.exact.extrusion`); the convex BIPs then wait for first use.

One non-convex control among convex ones (a part and a tool, the paper's Fig. 4):
no decomposition; one small convex operand per triangle of the part, each its
triangle plus the convex controls' sum near its normals
(:mod:`bipcad.exact.convolution.one_part`); the convex BIPs then wait for first use too.
"""
from __future__ import annotations

import logging
import time
import weakref

import numpy as np

from bipcad.core import display
from bipcad.core.bases import resolve_basis
from bipcad.minkowski.bip import _GENERIC_FRACTIONS, BIP, PiecewiseBIP
from bipcad.exact.build_steps import (carriers_of, check_limit, control_poly, convex_bips, loaded, pieces_of,
                                      selected_combinations, whole_of)
from bipcad.exact.select.carriers import covered, planes_of
from bipcad.exact.routes import without_pieces
from bipcad.exact.union.frame import union_and_cells, with_cells
from bipcad.exact.faces.operands import Operands, Topology
from bipcad.exact.faces.boundary import boundary_of, faces_pay
from bipcad.exact.select.estimate import BYTES_PER_FACE, describe, faces_estimate, too_many
from bipcad.core.manifold import union_arrays
from bipcad.core.errors import InvalidParameter
from bipcad.polyhedron.base import Polyhedron
from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["ExactBIP", "solid"]


DEFAULT_MAX_COMBINATIONS = 20000
_COVER_TRIAL_FROM = 64  # operands from which a build tries whether frames gain by leaving out those inside others
_log = logging.getLogger("bipcad.exact.exact_bip")


class _Built:
    """An attribute of the convex BIPs' build (pieces, combinations, BIPs, selection,
    carriers). Where frames need none of it (extrusions, :meth:`ExactBIP.build`), the
    build waits for the first use."""

    def __set_name__(self, owner, name):
        self.slot = "_" + name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        if obj._pending is not None:
            obj._build_solids()
        return obj.__dict__[self.slot]

    def __set__(self, obj, value):
        obj.__dict__[self.slot] = value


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
    selection : bipcad.exact.select.combinations.Selection or None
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
        cannot carry its boundary (:mod:`bipcad.exact.select.carriers`).
    last_frame_method : str
        How the last frame was made: ``"faces"`` (the boundary built from the operands'
        carrying faces, :mod:`bipcad.exact.faces.boundary`), ``"union"`` (manifold3d's
        union of the operands, cavities filled), ``"extrusion"``, or ``"control"`` (one
        control alone has weight).
    face_union : bool
        Whether frames try the boundary from carrying faces before a union (default True;
        a frame whose faces do not close into one shell is unioned anyway).
    carriers : dict or None
        Per knot span (a Bezier morph: one), the combinations a frame inside it unions
        and the triangles of each that can carry the boundary
        (:func:`bipcad.exact.select.carriers.carrying`); None where they are not told apart.
    extrusion : bipcad.exact.extrusion.Extrusion or None
        Where every control is an extrusion along one axis (and one is not convex):
        their sections and levels. Frames are then the 2D union of the sections'
        convex sums, extruded (:mod:`bipcad.exact.extrusion`).
    convolution : bipcad.exact.convolution.one_part.Convolution, bipcad.exact.convolution.two_parts.PairConvolution or None
        Where one control alone is not convex: frames from its triangles' operands
        (:mod:`bipcad.exact.convolution.one_part`; ``last_frame_method`` ``"convolution"`` or ``"convolution-union"``);
        where two are, from their reduced convolution (:mod:`bipcad.exact.convolution.two_parts`;
        ``"pair-faces"`` or ``"pair-union"``).
    """

    pieces = _Built()
    combinations = _Built()
    bips = _Built()
    selection = _Built()
    carriers = _Built()

    def __init__(self, pieces, combinations, bips, basis, build_seconds, wholes=None, selection=None,
                 estimate=None, controls=None, carriers=None, slack=None, extrusion=None, convolution=None):
        self._pending = None  # the options of a convex-BIP build left for first use (extrusions)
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
        # carry the boundary (bipcad.exact.select.carriers.carrying), or None
        self.carriers = carriers
        self._slack = slack  # (K,) float with carrying: how far pieces may stand off their controls
        self.extrusion = extrusion
        self.convolution = convolution
        # the spans (live controls) whose frames test which operands lie inside others
        self._cover = self._cover_pays() if carriers is not None and extrusion is convolution is None else set()
        self.estimate = estimate or {}
        self.last_frame_seconds = 0.0
        self.last_frame_cells = 0
        self.last_frame_unsure = 0
        self.last_frame_operands = 0
        self.last_frame_method = ""
        self.face_union = True

    @property
    def complete(self) -> bool:
        """True when the union of :attr:`bips` alone is ``S(t)`` (nothing was pruned),
        as a writer that only unions them (an OpenSCAD library) needs."""
        return self.selection is None or len(self.combinations) == self.selection.full

    @classmethod
    def build(cls, controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None,
              max_combinations: int | None = DEFAULT_MAX_COMBINATIONS, prune: bool = True,
              progress: bool | None = None, plateaus: bool = True, extrusions: bool = True,
              convolution: bool = True) -> "ExactBIP":
        """Decompose the controls and build the convex BIP of every combination of pieces that can carry the boundary.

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
            pieces touches them) to their planar regions (:mod:`bipcad.exact.select.combinations`):
            a frame adds each region's slab, which lies in ``S(t)``, to the union
            of the kept combinations instead of building every pair. False: such
            normals are enumerated like the others.
        extrusions, convolution : bool
            Routes whose frames need no convex pieces (:mod:`bipcad.exact.routes`; the
            convex BIPs, :attr:`pieces`, :attr:`bips`, ..., then wait for first use): where
            every control is a Polyhedron, one not convex, and all extrusions along one axis,
            the extrusion of the sections' 2D sum; where exactly one is not convex, one
            operand per triangle of it. False: the union of the convex pieces' sums.
        """
        start = time.perf_counter()
        controls = loaded(list(controls))  # mesh files read once
        if not controls:
            raise InvalidParameter("a BIP needs at least one control polyhedron")
        check_limit(max_combinations)
        routed = without_pieces(cls, controls, start, dict(basis=basis, tolerance=tolerance, degree=degree, knots=knots,
                                max_combinations=max_combinations, prune=prune, progress=progress, plateaus=plateaus),
                                extrusions, convolution)
        if routed is not None:
            return routed
        pieces = [pieces_of(c, i) for i, c in enumerate(controls)]
        wholes = [whole_of(c) for c in controls]
        decompose_s = time.perf_counter() - start
        polys = [control_poly(c, p) for c, p in zip(controls, pieces)] if prune else None
        selection, combos = selected_combinations(polys, pieces, tolerance, prune, plateaus, max_combinations)
        full = int(np.prod([float(len(p)) for p in pieces]))
        faces = faces_estimate(pieces, combos, full)
        estimate = {"pieces": [len(p) for p in pieces], "combinations": full, "kept": len(combos), "faces": faces,
                    "bytes": faces * BYTES_PER_FACE, "decompose_seconds": decompose_s,
                    "plateaus": len(selection.plateaus) if selection is not None else 0}
        _log.info("ExactBIP: %s", describe(estimate))
        if max_combinations is not None and len(combos) > max_combinations:
            raise InvalidParameter(too_many(estimate["pieces"], full, len(combos), faces, max_combinations))
        bips = convex_bips(combos, pieces, estimate, progress, basis, tolerance, degree, knots)
        carry, slack = carriers_of(selection, polys, estimate["pieces"], combos, bips, tolerance)
        return cls(pieces, combos, bips, bips[0].basis, time.perf_counter() - start, wholes, selection, estimate,
                   controls, carry, slack)

    def _build_solids(self) -> None:
        """The convex BIPs' build that an extrusion's frames did not need, on first use of
        :attr:`pieces`, :attr:`bips` and the rest (a refusal, past ``max_combinations``,
        comes then)."""
        full = ExactBIP.build(**self._pending, extrusions=False, convolution=False)
        self._pending = None
        for name in ("pieces", "combinations", "bips", "selection", "carriers"):
            setattr(self, name, getattr(full, name))
        self._slack, self._cover = full._slack, full._cover
        route = "extrusion" if self.extrusion is not None else "convolution"
        self.estimate = {**full.estimate, route: self.estimate}

    @property
    def n_controls(self) -> int:
        """How many controls the morph has."""
        return len(self.wholes)

    @property
    def controls(self) -> list[Polyhedron]:
        """Each control as one Polyhedron (a caller's decomposition: the union of its pieces)."""
        if self._controls is None:
            given = self._given if self._given is not None else [[*p] for p in self.pieces]
            self._controls = [control_poly(c, p) for c, p in zip(given, self.pieces)]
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
        self.last_frame_method = "control"
        if len(live) == 1 and self.wholes is not None:
            k = int(live[0])
            v, tri = self.wholes[k]
            self.last_frame_seconds = time.perf_counter() - start
            return np.asarray(v) * w[k], np.asarray(tri)
        if self.extrusion is not None:
            v, tri, self.last_frame_operands = self.extrusion.frame_arrays(w)
            self.last_frame_method = "extrusion"
            self.last_frame_seconds = time.perf_counter() - start
            return v, tri
        if self.convolution is not None:
            frame = self.convolution.frame_arrays(w)
            self.last_frame_method, self.last_frame_operands = frame.method, frame.operands
            self.last_frame_cells, self.last_frame_unsure = frame.filled, frame.unsure
            self.last_frame_seconds = time.perf_counter() - start
            return frame.vertices, frame.triangles
        plateaus = self.selection.plateaus if self.selection is not None else []
        if self.selection is not None and not plateaus and self.face_union:
            # (with plateaus, their slabs' prisms measured slower than the union: tori 24 x 16 2x)
            out = self._faces_frame(live, t)
            if out is not None:
                self.last_frame_method = "faces"
                self.last_frame_seconds = time.perf_counter() - start
                return out
        chosen, meshes = self._operands(live, t)
        self.last_frame_operands = len(meshes)
        self.last_frame_method = "union"
        if len(chosen) == 1 and chosen[0].exact and not plateaus:
            v, tri = meshes[0]
        elif self.selection is None:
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

    def _faces_frame(self, live: np.ndarray, t: float):
        """``S(t)`` built from the carrying faces of every combination that has one in
        this span (:mod:`bipcad.exact.faces.boundary`), or None: where the build told none
        apart, a weight of the span is zero, the faces do not close into one shell, or
        :func:`~bipcad.exact.faces.boundary.faces_pay` found, on the span's first frame
        at its generic ``t``, that they would cost more than the union (decided by the span
        alone, whatever frames came before: a part whose frames need the union, one of
        several bodies or with a cavity, pays for a try or two, not one a frame)."""
        key = tuple(int(k) for k in live)
        pick = self._carrying_pick(key)
        if pick is None or len(pick) < 2:
            return None
        cache = self.__dict__.setdefault("_topologies", {})  # per span: fixed for its frames
        if key not in cache:
            spans = [b.piece(t) if isinstance(b, PiecewiseBIP) else b for b in (self.bips[c] for c, _ in pick)]
            topology = Topology.of_bips(spans)
            tris = np.concatenate([topology.tstart[i] + np.asarray(c, dtype=np.int64) for i, (_, c) in enumerate(pick)])
            first = spans[0]

            def attempt(fraction):
                stats, at = {}, first.span.start + fraction * (first.span.stop - first.span.start)
                out = boundary_of(Operands(topology, topology.vertices(first.weights(at))), tris, stats=stats,
                                  several=True)
                return out is not None, stats.get("pairs", 0) / len(topology)

            cache[key] = (topology, tris, first, faces_pay(attempt, _GENERIC_FRACTIONS))
        topology, tris, first, pays = cache[key]
        w = first.weights(t)
        if not pays or np.any(w == 0):
            return None
        self.last_frame_operands = len(topology)
        out = boundary_of(Operands(topology, topology.vertices(w)), tris, several=True)
        if out is not None:  # its cavities tested, as the union's are
            out = with_cells(*out, self.pieces, self.wholes, self.weights(t))
        if out is None:
            return None
        v, tri, self.last_frame_cells, self.last_frame_unsure = out
        return v, tri

    def _operands(self, live: np.ndarray, t: float) -> tuple[list, list]:
        """(convex BIPs, their frames at ``t``) that the frame unions, its weights nonzero
        at ``live``: one per combination of the live controls' pieces (a control of weight
        zero shrinks to a point, whichever its piece), and of those, where the build
        told them apart (inside a knot span), only those with a face that can carry the
        boundary and (where the build found it pays) not all of those faces inside other
        operands (:mod:`bipcad.exact.select.carriers`)."""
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

    def _covered(self, t: float, chosen, meshes, carrying_tris, enough: int | None = None) -> np.ndarray:
        """:func:`~bipcad.exact.select.carriers.covered` of the operands ``chosen``, their frames
        ``meshes`` at ``t``: inside by more than the pieces may stand off their controls,
        so a left-out operand's other faces, out by rounding, stay under the operand that
        holds its carrying ones."""
        pieces = [b.piece(t) if isinstance(b, PiecewiseBIP) else b for b in chosen]
        planes = [planes_of(b, v) for b, (v, _) in zip(pieces, meshes)]
        margin = 4.0 * float(np.abs(self.weights(t)) @ self._slack)
        return covered(meshes, planes, carrying_tris, margin, enough)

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
            need = int(np.ceil(0.1 * len(pick)))
            inside = self._covered(t, chosen, [b.frame_arrays(t) for b in chosen], [tris for _, tris in pick], need)
            if inside.sum() >= need:
                pays.add(live)
        return pays

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_topologies", None)  # the faces' arrays of frames so far: rebuilt on use
        return state

    def __repr__(self) -> str:
        if self._pending is not None and self.convolution is not None:
            return f"<ExactBIP: {self.n_controls} controls, {self.convolution}; convex BIPs not built yet>"
        if self._pending is not None:
            parts = " x ".join(str(len(p)) for p in self.extrusion.parts)
            return (f"<ExactBIP: {self.n_controls} extrusions along {np.round(self.extrusion.frame[2], 6).tolist()}, "
                    f"their sections in {parts} convex parts; convex BIPs not built yet>")
        counts = " x ".join(str(len(p)) for p in self.pieces)
        full = self.selection.full if self.selection is not None else len(self.bips)
        return (f"<ExactBIP: {self.n_controls} controls in {counts} convex pieces, {len(self.bips)} convex BIPs "
                f"(of {full} combinations)>")

    def _repr_html_(self):
        """The morph inline in a notebook: the viewer with its ``t`` slider (:mod:`bipcad.core.display`)."""
        return display.html(self)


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
