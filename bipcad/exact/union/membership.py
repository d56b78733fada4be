"""Whether points lie in ``S(t)``: the one test that decides each cell a pruned
union leaves out (:mod:`bipcad.exact.union.cells`).

For two live controls the test is one exact manifold3d intersection (does
``x - w_0 P_0`` meet ``w_1 P_1`` in volume?); for more, a mixed-integer
feasibility problem over the convex pieces (:func:`contains`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.polygons import diag_of
from bipcad.core.manifold import to_manifold
from bipcad.exact.select.combinations import halfspaces

__all__ = ["Membership", "contains"]


def contains(pieces, weights, points, tol: float = 1e-9) -> np.ndarray:
    """Whether each point lies in ``sum_i w_i P_i``, each ``P_i`` the union of its convex pieces.

    For each point one mixed-integer feasibility problem (HiGHS through
    ``scipy.optimize.milp``): choose one piece ``j`` of each control
    (binary ``l_ij``, ``sum_j l_ij = 1``) and a point ``u_ij`` of
    ``w_i p_ij`` (``N_ij u_ij <= w_i d_ij l_ij``: zero unless chosen) with
    ``sum_ij u_ij = x``. Exact up to HiGHS's feasibility tolerance, in
    coordinates scaled to the controls' size; ask only about points well away
    from the boundary.

    Parameters
    ----------
    pieces : list of list of convex Polyhedron
    weights : (K,) float
    points : (m, 3) float

    Returns
    -------
    inside : (m,) bool
    """
    from scipy.optimize import Bounds, LinearConstraint, milp

    w = np.asarray(weights, dtype=float)
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    problem = _choice_problem(pieces, w)
    out = np.zeros(len(pts), dtype=bool)
    cons_fixed = [LinearConstraint(problem.pieces, -np.inf, problem.bound),
                  LinearConstraint(problem.one_each, 1.0, 1.0)]
    bounds = Bounds(problem.lower, problem.upper)
    for i, x in enumerate(pts):
        target = (x - problem.shift) / problem.scale
        res = milp(np.zeros(len(problem.integer)),
                   constraints=cons_fixed + [LinearConstraint(problem.total, target, target)],
                   integrality=problem.integer, bounds=bounds)
        out[i] = res.status == 0
    return out


@dataclass(frozen=True)
class _ChoiceProblem:
    """The constraints of :func:`contains` that do not depend on the point: per piece
    four variables (``u_ij`` (3,) and ``l_ij``), about each control's own centre (a
    translation of ``w_i p_ij`` by ``w_i c_i``, summed in ``shift``), in units of ``scale``.

    Attributes
    ----------
    pieces : sparse (C, V) float
        ``N_ij u_ij - w_i d_ij l_ij <= bound`` (zero).
    bound : (C,) float
    one_each : sparse (K, V) float
        ``sum_j l_ij = 1`` per live control.
    total : sparse (3, V) float
        ``sum_ij u_ij``, to equal the point.
    integer : (V,) int
        1 for the ``l_ij``.
    lower, upper : (V,) float
    shift : (3,) float
    scale : float
    """

    pieces: object
    bound: np.ndarray
    one_each: object
    total: object
    integer: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    shift: np.ndarray
    scale: float


def _choice_problem(pieces, w: np.ndarray) -> _ChoiceProblem:
    """The point-independent part of the mixed-integer problem of :func:`contains`."""
    from scipy.sparse import coo_matrix

    live = [k for k in range(len(pieces)) if w[k] != 0]
    allv = np.concatenate([p.vertices for k in live for p in pieces[k]])
    scale = diag_of(allv) or 1.0
    rows, cols, vals, ub = [], [], [], []
    n_var = n_con = 0
    shift = np.zeros(3)
    integer, one_rows = [], []
    for k in live:
        vk = np.concatenate([p.vertices for p in pieces[k]])
        ck = 0.5 * (vk.min(axis=0) + vk.max(axis=0))
        shift += w[k] * ck
        group = []
        for p in pieces[k]:
            N, d = halfspaces(p)
            d = (d - N @ ck) / scale * w[k]
            m = len(N)
            r = np.arange(n_con, n_con + m)
            rows += [r] * 4
            cols += [np.full(m, n_var + j) for j in range(4)]
            vals += [N[:, 0], N[:, 1], N[:, 2], -d]
            ub.append(np.zeros(m))
            n_con += m
            group.append(n_var + 3)
            integer += [0, 0, 0, 1]
            n_var += 4
        one_rows.append(group)
    A = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_con, n_var))
    u = np.flatnonzero(np.array(integer) == 0)  # the u_ij, three per piece in order x, y, z
    E = coo_matrix((np.ones(len(u)), (np.arange(len(u)) % 3, u)), shape=(3, n_var)).tocsr()
    G_rows = np.repeat(np.arange(len(one_rows)), [len(g) for g in one_rows])
    G = coo_matrix((np.ones(len(G_rows)), (G_rows, np.concatenate(one_rows))), shape=(len(one_rows), n_var))
    integer = np.array(integer)
    lower = np.where(integer == 1, 0.0, -np.inf)
    upper = np.where(integer == 1, 1.0, np.inf)
    return _ChoiceProblem(A, np.concatenate(ub), G, E, integer, lower, upper, shift, scale)


class Membership:
    """Membership in ``S(t)`` of points given about ``origin``: for two live controls,
    whether ``x - w_0 P_0`` and ``w_1 P_1`` overlap (one exact manifold3d intersection,
    the reflected control built once and moved to each point); otherwise the
    mixed-integer test over the pieces (:func:`contains`). The points lie at least
    ``1000 * overlap`` from the boundary of ``S(t)``: an overlap thinner than
    ``overlap`` is rounding, not volume.

    Parameters
    ----------
    pieces : list of list of convex Polyhedron
    wholes : list of ((V, 3) float, (T, 3) int) or None
        Each control as one mesh.
    w : (K,) float
    origin : (3,) float
    overlap : float
    """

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
        """(m,) bool: whether each of ``points`` (m, 3) (about ``origin``) lies in ``S(t)``."""
        pts = np.atleast_2d(np.asarray(points, dtype=float)) + self.origin
        if self.pair is None:
            return contains(self.pieces, self.w, pts)
        out = np.zeros(len(pts), dtype=bool)
        for i, x in enumerate(pts):
            ma = self.neg_a.translate(tuple(x - self.ref))
            out[i] = (ma ^ self.mb).volume() > self.overlap ** 3
        return out
