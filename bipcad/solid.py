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
import time

import numpy as np

from .bip import BIP, PiecewiseBIP, _as_controls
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


class ExactBIP:
    """``S(t)`` as a closed solid, for convex and non-convex controls alike.

    Attributes
    ----------
    pieces : list of list of Polyhedron
        The convex pieces of each control.
    combinations : list of tuple of int
        One piece index per control for each convex BIP.
    bips : list of BIP or PiecewiseBIP
        The convex BIP of each combination.
    build_seconds : float
        One-off cost: decomposition and every convex BIP.
    """

    def __init__(self, pieces, combinations, bips, basis, build_seconds, wholes=None):
        self.pieces = pieces
        # each control as one mesh: a frame where it alone has weight is that mesh,
        # not the union of its pieces (pieces only touch there, and a union of
        # touching pieces keeps their common faces as walls)
        self.wholes = wholes
        self.combinations = combinations
        self.bips = bips
        self.basis = basis
        self.build_seconds = build_seconds
        self.last_frame_seconds = 0.0

    @classmethod
    def build(cls, controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None) -> "ExactBIP":
        """Decompose the controls and build every combination's convex BIP.

        Parameters
        ----------
        controls : sequence of Polyhedron, mesh path, trimesh, or a list of convex
            Polyhedra (a decomposition of that control)
        basis, degree, knots : as for :meth:`BIP.build`
        """
        start = time.perf_counter()
        controls = list(controls)
        if not controls:
            raise InvalidParameter("a BIP needs at least one control polyhedron")
        pieces = [_pieces_of(c, i) for i, c in enumerate(controls)]
        wholes = [_whole_of(c) for c in controls]
        combos = list(itertools.product(*(range(len(p)) for p in pieces)))
        bips = [BIP.build([pieces[k][j] for k, j in enumerate(combo)], basis, tolerance, degree, knots)
                for combo in combos]
        return cls(pieces, combos, bips, bips[0].basis, time.perf_counter() - start, wholes)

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
        if len(chosen) == 1 and chosen[0].exact:
            v, tri = _mesh_arrays(chosen[0], t)
        else:
            v, tri = union_arrays([_mesh_arrays(b, t) for b in chosen])
        self.last_frame_seconds = time.perf_counter() - start
        return v, tri

    def __repr__(self) -> str:
        counts = " x ".join(str(len(p)) for p in self.pieces)
        return f"<ExactBIP: {self.n_controls} controls in {counts} convex pieces, {len(self.bips)} convex BIPs>"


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
