"""Bezier Interpolating Polyhedra: build once, animate by weighted sums.

A :class:`BIP` stores, per vertex, one reference into each control's vertex
array (paper section 2, footnote 2), and per face a constant normal and a
loop. Animation is the paper's section 3: (a) the weights for ``t``, (b) the
control points scaled by them, (c) per vertex the sum of its referenced
scaled points. The gather of (c) does not depend on ``t``, so it is done once
at build time; a frame is then one small matrix product.

A B-spline basis with several knot spans gives a :class:`PiecewiseBIP`: one
BIP per span over the controls active there, chosen by ``t``.
"""
from __future__ import annotations

import os
import time

import numpy as np

from bipcad.core import display
from bipcad.core.bases import Span, resolve_basis
from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.core.tolerance import TOL, Tolerance
from bipcad.minkowski.bipfile import read_bip, write_bip
from bipcad.minkowski.budget import check_build_size
from bipcad.minkowski.construct import Structure, agrel_structure, convex_structure
from bipcad.minkowski.hull import checked_hull_structure, checked_hull_structures, hull_structure
from bipcad.minkowski.gauss import GaussMap
from bipcad.minkowski.soundness import frame_triangles, frames_close
from bipcad.polyhedron.base import Polyhedron

__all__ = ["BIP", "PiecewiseBIP", "build", "as_controls"]


def as_controls(controls) -> list[Polyhedron]:
    """The controls as Polyhedra: a Polyhedron as it is, a path read by
    :meth:`Polyhedron.load`, a ``trimesh.Trimesh`` by :meth:`Polyhedron.from_mesh`;
    anything else (or none at all) is an :class:`InvalidParameter` naming the control."""
    controls = list(controls)
    if len(controls) < 1:
        raise InvalidParameter("a BIP needs at least one control polyhedron")
    out = []
    for i, c in enumerate(controls):
        if isinstance(c, Polyhedron):
            out.append(c)
        elif isinstance(c, (str, os.PathLike)):
            out.append(Polyhedron.load(c))
        elif hasattr(c, "vertices") and hasattr(c, "faces"):  # a trimesh.Trimesh
            out.append(Polyhedron.from_mesh(np.asarray(c.vertices), np.asarray(c.faces), name=f"control {i}"))
        else:
            raise InvalidParameter(f"control {i} is a {type(c).__name__}; give a Polyhedron, a mesh file path "
                                   f"or a trimesh.Trimesh")
    return out


_GENERIC_FRACTIONS = (0.5 + 1 / (7 * np.pi), 0.5 - 1 / (3 * np.e))  # where a hull structure is taken, and checked


def _generic_weights(basis, span: Span, n_controls: int) -> list[np.ndarray]:
    """The active controls' weights at the span's two generic fractions: a symmetric
    weight (1/2) could meet a coincidence of symmetric controls that holds there only."""
    return [basis.weights(span.start + f * (span.stop - span.start), n_controls)[list(span.controls)]
            for f in _GENERIC_FRACTIONS]


class BIP:
    """A BIP over one polynomial piece (a Bezier curve or one B-spline span).

    Attributes
    ----------
    controls : list of Polyhedron
    basis : Bernstein or BSpline
    span : Span
        The parameter interval and the controls active on it.
    structure : Structure
        Vertex tuples, face loops, constant normals.
    exact : bool
        True when every control is convex: then the BIP is exactly the
        boundary of ``S(t)``, a closed polyhedron. Otherwise it is the paper's
        AGREL surface (correct for display, not a solid).
    """

    def __init__(self, controls, basis, span: Span, structure: Structure, exact: bool, build_seconds: float = 0.0):
        self.controls = list(controls)
        self.basis = basis
        self.span = span
        self.structure = structure
        self.exact = exact
        self.build_seconds = build_seconds
        active = list(span.controls)
        # (K, V, 3): the referenced point of each active control, for every BIP vertex
        self._points = np.stack([self.controls[c].vertices[structure.tuples[:, j]] for j, c in enumerate(active)])
        self._triangles, self._triangle_face = structure.triangles()

    # ---------------------------------------------------------------- build
    @classmethod
    def build(cls, controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None,
              construction: str = "paper"):
        """Build the BIP of control polyhedra.

        Parameters
        ----------
        controls : sequence of Polyhedron (or mesh paths, or trimesh meshes)
        basis : None, "bezier", "bspline", "linear", or a basis object
            Default: Bezier of degree ``len(controls) - 1``.
        tolerance : Tolerance
        construction : "paper" or "hull"
            How the structure of convex controls is found: "paper" by grouping the
            controls' normals (the paper's section 2); "hull" from qhull's hull of the
            sum at one generic weight of each span, checked at another
            (:func:`~bipcad.minkowski.hull.checked_hull_structure`; "paper" where the
            check fails). The same structure, faster on small controls: the pairs of
            cones of two 320-triangle stars take 0.36 ms each this way against 0.62 ms,
            0.17 ms in a batch (:meth:`build_many`, what
            :class:`~bipcad.exact.exact_bip.ExactBIP` builds its pieces' sums with).
            Non-convex controls always get the AGRELs.

        Returns
        -------
        BIP, or PiecewiseBIP when the basis has several spans.
        """
        start = time.perf_counter()
        ctrl = as_controls(controls)
        b = resolve_basis(basis, degree, knots)
        # decisions about the sum are only as fine as the coarsest control's data
        tolerance = Tolerance.loosest(tolerance, *(c.tolerance for c in ctrl))
        spans = b.spans(len(ctrl))
        check_build_size(ctrl, spans)
        # every span asks each of its controls whether it is convex: ask first, and the
        # Gaussian maps of convex ones skip their per-edge convexity test
        maps = [GaussMap.of(c, known_convex=c.is_convex) for c in ctrl]
        if construction not in ("paper", "hull"):
            raise InvalidParameter(f"construction must be 'paper' or 'hull', got {construction!r}")
        pieces = [cls._build_span(ctrl, maps, b, s, tolerance, construction == "hull") for s in spans]
        total = time.perf_counter() - start  # Gaussian maps and all spans
        if len(pieces) == 1:
            pieces[0].build_seconds = total
            return pieces[0]
        out = PiecewiseBIP(pieces)
        out.build_seconds = total
        return out

    @classmethod
    def build_many(cls, control_sets, basis=None, tolerance: Tolerance = TOL, degree=None,
                   knots=None) -> list:
        """:meth:`build` with ``construction="hull"`` of each set of controls, the
        hulls' structures found for all sets in one pass
        (:func:`~bipcad.minkowski.hull.checked_hull_structures`, at the loosest of the
        sets' tolerances) where the sets have the first one's number of controls, all
        convex, and the basis one span; the other sets one by one, and each set whose
        check fails by the paper's construction.

        Parameters
        ----------
        control_sets : sequence of sequences of Polyhedron
        basis, tolerance, degree, knots : as for :meth:`build`

        Returns
        -------
        list of BIP or PiecewiseBIP, one per set
        """
        start = time.perf_counter()
        sets = [as_controls(c) for c in control_sets]
        b = resolve_basis(basis, degree, knots)
        out: list = [None] * len(sets)
        k = len(sets[0]) if sets else 0
        spans = b.spans(k) if k else []
        batch = [i for i, c in enumerate(sets) if len(c) == k and all(p.is_convex for p in c)]
        if len(spans) == 1 and batch:
            span = spans[0]
            w = _generic_weights(b, span, k)
            tol = Tolerance.loosest(tolerance, *(p.tolerance for i in batch for p in sets[i]))
            maps = [[GaussMap.of(p, known_convex=True) for p in sets[i]] for i in batch]
            found = checked_hull_structures(maps, w[0], w[1], tol)
            each = (time.perf_counter() - start) / len(batch)
            for i, s in zip(batch, found):
                out[i] = cls(sets[i], b, span, s, True, each) if s is not None else cls.build(sets[i], b, tolerance)
        return [bip if bip is not None else cls.build(c, b, tolerance, construction="hull")
                for bip, c in zip(out, sets)]

    @classmethod
    def _build_span(cls, ctrl, maps, basis, span: Span, tol: Tolerance, by_hull: bool = False) -> "BIP":
        start = time.perf_counter()
        sub = [maps[i] for i in span.controls]
        exact = all(ctrl[i].is_convex for i in span.controls)
        s = None
        if exact and by_hull:
            w = _generic_weights(basis, span, len(ctrl))
            s = checked_hull_structure(sub, w[0], w[1], tol)
        if s is None:
            s = convex_structure(sub, tol) if exact else \
                agrel_structure(sub, tol, [ctrl[i].is_convex for i in span.controls])
        # the ends of the span (weights of zero) and a generic t between
        check = [basis.weights(x, len(ctrl))[list(span.controls)]
                 for x in (span.start, span.start + _GENERIC_FRACTIONS[0] * (span.stop - span.start), span.stop)]
        if exact and not frames_close(s, check):
            # noisy input made the tolerance decisions disagree (loops that do not close, or
            # faces of a control planar only to the tolerance whose triangles do not): take
            # the hull route
            mid = 0.5 * (span.start + span.stop)
            s = hull_structure(sub, basis.weights(mid, len(ctrl))[list(span.controls)])
            if not frames_close(s, check):
                raise BipcadError("internal error: the BIP of convex controls is not closed; please report "
                                  "this with the control meshes")
        return cls(ctrl, basis, span, s, exact, time.perf_counter() - start)

    # ------------------------------------------------------------ evaluate
    @property
    def n_vertices(self) -> int:
        """Number of BIP vertices (vertex tuples)."""
        return len(self.structure.tuples)

    @property
    def n_faces(self) -> int:
        """Number of BIP faces."""
        return self.structure.n_faces

    @property
    def points(self) -> np.ndarray:
        """(K, V, 3) float, read-only: for every BIP vertex, the referenced control
        point of each of the K active controls (``points[j, v]`` is vertex
        ``structure.tuples[v, j]`` of control ``span.controls[j]``). A frame at
        weights ``w`` is ``sum_j w[j] * points[j]``."""
        view = self._points.view()
        view.flags.writeable = False
        return view

    @property
    def normals(self) -> np.ndarray:
        """(F, 3) float: the constant face normals (paper section 2)."""
        return self.structure.normals

    def weights(self, t) -> np.ndarray:
        """Weights of the active controls: (k,) for scalar ``t``, (T, k) for an array."""
        w = self.basis.weights(t, len(self.controls))
        if len(self.span.controls) == len(self.controls):
            return w
        return w[..., list(self.span.controls)]

    def _check_t(self, t) -> None:
        if isinstance(t, (float, int)) and self.span.start <= t <= self.span.stop:
            return
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if np.any((tt < self.span.start) | (tt > self.span.stop)):
            bad = tt[(tt < self.span.start) | (tt > self.span.stop)][0]
            raise InvalidParameter(f"t = {bad:g} is outside this BIP's span [{self.span.start:g}, "
                                   f"{self.span.stop:g}]")

    def evaluate(self, t) -> np.ndarray:
        """Vertex positions at ``t``.

        Parameters
        ----------
        t : float or (T,) float

        Returns
        -------
        positions : (V, 3) float for scalar ``t``, else (T, V, 3) float
        """
        self._check_t(t)
        return self._positions(self.weights(t))

    def _positions(self, w: np.ndarray) -> np.ndarray:
        K, V, _ = self._points.shape
        flat = self._points.reshape(K, V * 3)
        if np.ndim(w) == 1:
            # one frame: einsum beats a BLAS call whose threads fight over busy cores
            return np.einsum("k,kj->j", w, flat).reshape(V, 3)
        return (w @ flat).reshape(len(w), V, 3)

    def mesh(self, t):
        """The BIP at ``t`` as a ``trimesh.Trimesh``.

        Where a weight is zero (the ends of the span) the faces that collapse
        are dropped and coincident vertices merged, so ``mesh(0)`` of a convex
        BIP is the first control as a closed mesh.
        """
        import trimesh

        v, tri = self._mesh_arrays(float(t))
        return trimesh.Trimesh(v, tri, process=False)

    @property
    def domain(self) -> tuple[float, float]:
        """(start, stop): this piece's parameter interval."""
        return self.span.start, self.span.stop

    def frame(self, t):
        """:meth:`mesh` (the :class:`~bipcad.core.morph.Morph` name)."""
        return self.mesh(t)

    def frame_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3) float, triangles (T, 3) int) of :meth:`mesh`: the closed
        ``S(t)`` for convex controls, the AGREL surface otherwise."""
        return self._mesh_arrays(float(t))

    def surface_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """What a viewer draws at ``t``: the BIP itself, as :meth:`frame_arrays`."""
        return self._mesh_arrays(float(t))

    def _mesh_arrays(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        self._check_t(t)
        w = self.weights(t)
        v = self._positions(w)
        first, tri = frame_triangles(self.structure.tuples, self._triangles, w)
        return (v if first is None else v[first]), tri

    def support_faces(self) -> np.ndarray:
        """(F,) bool: the faces that lie in ``S(t)``'s supporting plane of their normal for every t.

        A face whose feature of every control is at that control's support height
        along the face normal, ``n . F_k = h_{P_k}(n)``, lies in the plane
        ``n . x = sum_k w_k h_{P_k}(n) = h_{S(t)}(n)`` (support functions add), and
        inside ``S(t)``: so it is on the boundary of ``S(t)`` at every t. Every face
        of a convex BIP is one; of an AGREL surface these are the faces a display
        can trust to be visible wherever nothing else of the shape is in front
        (the surplus faces beneath them touch them from inside; a viewer that pulls
        these faces forward by a polygon offset keeps surplus faces from winning
        samples along such contacts). Decided from the controls alone, once.
        """
        s = self.structure
        first = s.tuples[s.loops[s.offsets[:-1]]]  # one vertex tuple per face
        active = [self.controls[c] for c in self.span.controls]
        tol = Tolerance.loosest(TOL, *(c.tolerance for c in active))
        on = np.ones(s.n_faces, dtype=bool)
        for j, c in enumerate(active):
            height = np.einsum("ij,ij->i", s.normals, c.vertices[first[:, j]])
            on &= height >= c.support(s.normals) - tol.linear(c.vertices)
        return on

    def support(self, directions, t) -> np.ndarray:
        """Support function of the evaluated BIP vertices, ``max_v u . v(t)``."""
        return (np.asarray(directions, dtype=float) @ self.evaluate(t).T).max(axis=-1)

    def expected_support(self, directions, t) -> np.ndarray:
        """``sum_i w_i(t) h_{P_i}(u)``: the support function of ``S(t)`` (docs/design.md, section 1)."""
        w = self.weights(t)
        d = np.asarray(directions, dtype=float)
        return sum(wi * self.controls[c].support(d) for wi, c in zip(w, self.span.controls))

    def __repr__(self) -> str:
        kind = "exact convex" if self.exact else "AGREL surface"
        return (f"<BIP {kind}: {len(self.span.controls)} controls, {self.n_vertices} vertices, "
                f"{self.n_faces} faces, t in [{self.span.start:g}, {self.span.stop:g}]>")

    def _repr_html_(self):
        """The morph inline in a notebook: the viewer with its ``t`` slider (:mod:`bipcad.core.display`)."""
        return display.html(self)

    # ------------------------------------------------------------- storage
    def save(self, path) -> None:
        """Write this BIP (controls included) to one ``.npz`` file."""
        write_bip([self], path)

    @staticmethod
    def load(path):
        """Read a BIP or PiecewiseBIP written by :meth:`save`."""
        return _load(path)


class PiecewiseBIP:
    """A B-spline BIP: one :class:`BIP` per knot span, picked by ``t``."""

    def __init__(self, pieces: list[BIP]):
        self.pieces = list(pieces)
        self.controls = pieces[0].controls
        self.basis = pieces[0].basis
        self.exact = all(p.exact for p in pieces)
        self.build_seconds = sum(p.build_seconds for p in pieces)

    @property
    def domain(self) -> tuple[float, float]:
        """(start, stop): the B-spline's parameter interval, all spans together."""
        return self.pieces[0].span.start, self.pieces[-1].span.stop

    def piece(self, t: float) -> BIP:
        """The BIP of the span containing ``t`` (a knot belongs to the span on its right)."""
        t = float(t)
        lo, hi = self.domain
        if not lo <= t <= hi:
            raise InvalidParameter(f"t = {t:g} is outside the B-spline domain [{lo:g}, {hi:g}]")
        for p in self.pieces:
            if t < p.span.stop:
                return p
        return self.pieces[-1]

    def evaluate(self, t) -> np.ndarray:
        """Vertex positions; an array of ``t`` must lie in one span (vertex counts differ between spans)."""
        if np.ndim(t) == 0:
            return self.piece(t).evaluate(t)
        tt = np.asarray(t, dtype=float)
        owners = {id(self.piece(x)) for x in tt}
        if len(owners) > 1:
            raise InvalidParameter("these t values fall in different knot spans, whose BIPs have different "
                                   "vertices; evaluate them one at a time or use .mesh(t)")
        return self.piece(tt[0]).evaluate(tt)

    def mesh(self, t):
        """:meth:`BIP.mesh` of the span that holds ``t``."""
        return self.piece(t).mesh(t)

    def frame(self, t):
        """:meth:`mesh` (the :class:`~bipcad.core.morph.Morph` name)."""
        return self.piece(t).mesh(t)

    def frame_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`BIP.frame_arrays` of the span that holds ``t``."""
        return self.piece(t).frame_arrays(t)

    def surface_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`BIP.surface_arrays` of the span that holds ``t``."""
        return self.piece(t).surface_arrays(t)

    def weights(self, t):
        """Weights of all controls: (n,) for scalar ``t``, (T, n) for an array."""
        return self.basis.weights(t, len(self.controls))

    def support(self, directions, t):
        """:meth:`BIP.support` of the span that holds ``t``."""
        return self.piece(t).support(directions, t)

    def support_faces(self) -> list:
        """:meth:`BIP.support_faces` of every piece, in order."""
        return [p.support_faces() for p in self.pieces]

    def expected_support(self, directions, t):
        """:meth:`BIP.expected_support` of the span that holds ``t``."""
        return self.piece(t).expected_support(directions, t)

    @property
    def n_vertices(self) -> int:
        """Number of vertices of all pieces together."""
        return sum(p.n_vertices for p in self.pieces)

    @property
    def n_faces(self) -> int:
        """Number of faces of all pieces together."""
        return sum(p.n_faces for p in self.pieces)

    def __repr__(self) -> str:
        return f"<PiecewiseBIP {self.basis!r}: {len(self.pieces)} spans, {self.n_faces} faces in all>"

    def _repr_html_(self):
        """The morph inline in a notebook: the viewer with its ``t`` slider (:mod:`bipcad.core.display`)."""
        return display.html(self)

    def save(self, path) -> None:
        """Write every piece (controls included) to one ``.npz`` file; :meth:`BIP.load` reads it."""
        write_bip(self.pieces, path)

    load = staticmethod(BIP.load)


def build(controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None):
    """Shorthand for :meth:`BIP.build`."""
    return BIP.build(controls, basis, tolerance, degree, knots)


def _load(path):
    """Read a BIP or PiecewiseBIP written by :func:`~bipcad.minkowski.bipfile.write_bip`."""
    return read_bip(path, _assemble)


def _assemble(controls, basis, saved) -> BIP | PiecewiseBIP:
    pieces = [BIP(controls, basis, p.span, p.structure, p.exact) for p in saved]
    return pieces[0] if len(pieces) == 1 else PiecewiseBIP(pieces)
