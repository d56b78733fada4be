"""Unit-sum polynomial bases: Bernstein (Bezier) and B-splines.

The paper's footnote 1: every technique applies to "Bezier curves of other
degrees and to other parametric polynomial curves, such as non-uniform
B-splines, that are unit-sum linear combinations of control points". A basis
here gives, for ``n`` controls, the weights ``w_i(t)`` (non-negative, summing
to one on the domain) and the *spans*: parameter intervals on which the same
controls are active (all weights of those controls positive inside the span),
so that one fixed BIP structure serves the whole span.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from functools import lru_cache
from math import comb
from typing import Protocol, runtime_checkable

import numpy as np

from bipcad.core.errors import InvalidParameter

__all__ = ["bernstein", "bspline_basis", "Bernstein", "BSpline", "Span", "resolve_basis"]


def _as_t(t) -> tuple[np.ndarray, bool]:
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InvalidParameter(f"t must be finite, got {_numbers(arr)}")
    return np.atleast_1d(arr).ravel(), arr.ndim == 0


def _numbers(values) -> str:
    """Numbers as a user wrote them (``[0, 0.5, nan]``), not numpy's reprs (``np.float64(0.5)``)."""
    arr = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    text = ", ".join(f"{x:g}" for x in arr)
    return text if np.ndim(values) == 0 else f"[{text}]"


def bernstein(t, degree: int) -> np.ndarray:
    """Bernstein polynomials ``B_{i,n}(t) = C(n,i) t^i (1-t)^(n-i)``.

    Parameters
    ----------
    t : float or (T,) float
    degree : int
        ``n >= 0``.

    Returns
    -------
    weights : (n + 1,) float for scalar ``t``, else (T, n + 1) float
    """
    if int(degree) != degree or degree < 0:
        raise InvalidParameter(f"degree must be a non-negative integer, got {degree!r}")
    n = int(degree)
    if isinstance(t, (float, int)) and not isinstance(t, bool):  # one frame: plain floats are faster
        if not np.isfinite(t):
            raise InvalidParameter(f"t must be finite, got {_numbers(t)}")
        coeff, i, rest = _binomials(n)
        tt = np.array([float(t)])  # the same ufuncs as below, so one t and many agree bit for bit
        return (coeff * tt[:, None] ** i * (1.0 - tt[:, None]) ** rest)[0]
    tt, scalar = _as_t(t)
    coeff, i, rest = _binomials(n)
    w = coeff * tt[:, None] ** i * (1.0 - tt[:, None]) ** rest
    return w[0] if scalar else w


@lru_cache(maxsize=64)
def _binomials(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Binomial coefficients C(n, i) and the exponents i and n - i."""
    i = np.arange(n + 1)
    return np.array([comb(n, k) for k in i], dtype=float), i, n - i


def bspline_basis(t, degree: int, knots) -> np.ndarray:
    """B-spline basis functions by the Cox-de Boor recursion.

    Parameters
    ----------
    t : float or (T,) float
        Inside ``[knots[degree], knots[-degree-1]]``; the right end belongs to
        the last non-empty span.
    degree : int
    knots : (m,) float
        Non-decreasing; ``m - degree - 1`` basis functions.

    Returns
    -------
    weights : (m - degree - 1,) float for scalar ``t``, else (T, m - degree - 1)
    """
    p = int(degree)
    k = np.asarray(knots, dtype=float)
    tt, scalar = _as_t(t)
    n = len(k) - p - 1
    lo, hi = k[p], k[n]
    # span index: last s with k[s] <= t < k[s+1], clamped to the domain's last span
    s = np.searchsorted(k, tt, side="right") - 1
    last = np.flatnonzero(k[:-1] < k[1:])
    last = last[last <= n - 1].max()
    s = np.where(tt >= hi, last, np.clip(s, p, n - 1))
    # de Boor's triangular scheme, vectorised over t
    N = np.zeros((len(tt), p + 1))
    N[:, 0] = 1.0
    left = np.zeros((len(tt), p + 1))
    right = np.zeros((len(tt), p + 1))
    for j in range(1, p + 1):
        left[:, j] = tt - k[s + 1 - j]
        right[:, j] = k[s + j] - tt
        saved = np.zeros(len(tt))
        for r in range(j):
            denom = right[:, r + 1] + left[:, j - r]
            temp = np.divide(N[:, r], denom, out=np.zeros(len(tt)), where=denom != 0)
            N[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        N[:, j] = saved
    out = np.zeros((len(tt), n))
    cols = s[:, None] - p + np.arange(p + 1)
    np.put_along_axis(out, cols, N, axis=1)
    out[(tt < lo) | (tt > hi)] = 0.0
    return out[0] if scalar else out


@dataclass(frozen=True)
class Span:
    """A parameter interval with a fixed set of active controls.

    Attributes
    ----------
    start, stop : float
        The interval ``[start, stop]``.
    controls : tuple of int
        Indices of the controls whose weights are positive inside it.
    """

    start: float
    stop: float
    controls: tuple


@runtime_checkable
class Basis(Protocol):
    """What a time basis provides; :class:`Bernstein` and :class:`BSpline`
    implement it, and so can a user's own (every exporter takes any).

    ``weights(t, n_controls)`` : (n_controls,) float for a scalar ``t``,
        (len(t), n_controls) for an array; non-negative, summing to one.
    ``spans(n_controls)`` : list of :class:`Span`, the intervals on which
        the weights are each one polynomial (one span for Bezier).
    ``domain(n_controls)`` : (start, stop), the parameter interval.
    ``degree_on(span)`` : int, the polynomial degree of the weights on a
        span, or None when they are not polynomials (exporters then sample
        them as keyframes).
    ``describe()`` : dict, what a saved BIP stores to rebuild the basis.
    """

    def weights(self, t, n_controls: int) -> np.ndarray:
        """(n_controls,) float at a scalar ``t``, (len(t), n_controls) for an array."""

    def spans(self, n_controls: int) -> list[Span]:
        """The intervals on which the weights are each one polynomial."""

    def domain(self, n_controls: int) -> tuple[float, float]:
        """(start, stop): the parameter interval."""

    def degree_on(self, span: Span) -> int | None:
        """The polynomial degree of the weights on ``span``; None when they are not polynomials."""

    def describe(self) -> dict:
        """What a saved BIP stores to rebuild this basis (:func:`resolve_basis` reads it)."""


class Bernstein:
    """The Bezier basis: with ``n`` controls, Bernstein polynomials of degree ``n - 1``."""

    name = "bezier"

    def weights(self, t, n_controls: int) -> np.ndarray:
        """Bernstein polynomials of degree ``n_controls - 1`` at ``t`` in [0, 1]:
        (n_controls,) float for a scalar, (len(t), n_controls) for an array."""
        if isinstance(t, (float, int)) and 0.0 <= t <= 1.0:
            return bernstein(float(t), n_controls - 1)
        tt, scalar = _as_t(t)
        if np.any((tt < 0) | (tt > 1)):
            bad = tt[(tt < 0) | (tt > 1)][0]
            raise InvalidParameter(f"t = {float(bad)!r} is outside the Bezier domain [0, 1]")
        w = bernstein(tt, n_controls - 1)
        return w[0] if scalar else w

    def spans(self, n_controls: int) -> list[Span]:
        """One span, [0, 1], with every control active."""
        return [Span(0.0, 1.0, tuple(range(n_controls)))]

    def domain(self, n_controls: int) -> tuple[float, float]:
        """(0.0, 1.0)."""
        return 0.0, 1.0

    def degree_on(self, span: Span) -> int:
        """The number of controls minus one."""
        return len(span.controls) - 1

    def describe(self) -> dict:
        """``{"name": "bezier"}``."""
        return {"name": self.name}

    def __repr__(self) -> str:
        return "Bernstein()"

    def __eq__(self, other) -> bool:
        return isinstance(other, Bernstein)


class BSpline:
    """B-spline basis of a given degree, uniform clamped knots unless given.

    Parameters
    ----------
    degree : int
        1 gives the piecewise linear metamorphosis through the controls (the
        PIPs of Kaul & Rossignac 1991); 3 a cubic spline.
    knots : sequence of float, optional
        ``n_controls + degree + 1`` non-decreasing values. Default: clamped
        and uniform on [0, 1].
    """

    name = "bspline"

    def __init__(self, degree: int = 3, knots=None):
        if int(degree) != degree or degree < 1:
            raise InvalidParameter(f"B-spline degree must be an integer >= 1, got {degree!r}")
        self.degree = int(degree)
        self.knots = None if knots is None else tuple(float(k) for k in knots)

    def knot_vector(self, n_controls: int) -> np.ndarray:
        """(n_controls + degree + 1,) float: the given knots, checked, or clamped uniform ones on [0, 1]."""
        p = self.degree
        if n_controls < p + 1:
            raise InvalidParameter(f"a degree-{p} B-spline needs at least {p + 1} controls, got {n_controls}")
        if self.knots is None:
            inner = np.linspace(0.0, 1.0, n_controls - p + 1)
            return np.concatenate([np.zeros(p), inner, np.ones(p)])
        k = np.asarray(self.knots, dtype=float)
        if len(k) != n_controls + p + 1:
            raise InvalidParameter(f"{n_controls} controls of degree {p} need {n_controls + p + 1} knots, "
                                   f"got {len(k)}")
        if not np.all(np.isfinite(k)) or np.any(np.diff(k) < 0):
            raise InvalidParameter(f"knots must be finite and non-decreasing, got {_numbers(k)}")
        if k[p] >= k[n_controls]:
            raise InvalidParameter("the knots leave an empty parameter domain")
        return k

    def domain(self, n_controls: int) -> tuple[float, float]:
        """(knots[degree], knots[n_controls]): where the weights sum to one."""
        k = self.knot_vector(n_controls)
        return float(k[self.degree]), float(k[n_controls])

    def weights(self, t, n_controls: int) -> np.ndarray:
        """B-spline basis functions at ``t`` (Cox-de Boor): (n_controls,) float for a
        scalar, (len(t), n_controls) for an array."""
        k = self.knot_vector(n_controls)
        lo, hi = float(k[self.degree]), float(k[n_controls])
        tt, scalar = _as_t(t)
        if np.any((tt < lo) | (tt > hi)):
            bad = tt[(tt < lo) | (tt > hi)][0]
            raise InvalidParameter(f"t = {float(bad)!r} is outside the B-spline domain [{lo:g}, {hi:g}]")
        w = bspline_basis(tt, self.degree, k)
        return w[0] if scalar else w

    def spans(self, n_controls: int) -> list[Span]:
        """The non-empty knot spans, each with its ``degree + 1`` active controls."""
        k = self.knot_vector(n_controls)
        p = self.degree
        out = []
        for s in range(p, n_controls):
            if k[s] < k[s + 1]:
                out.append(Span(float(k[s]), float(k[s + 1]), tuple(range(s - p, s + 1))))
        return out

    def degree_on(self, span: Span) -> int:
        """The B-spline's degree, on every span."""
        return self.degree

    def describe(self) -> dict:
        """``{"name": "bspline", "degree": p, "knots": [...] or None}``."""
        return {"name": self.name, "degree": self.degree, "knots": list(self.knots) if self.knots else None}

    def __repr__(self) -> str:
        return f"BSpline(degree={self.degree}{', knots=' + repr(list(self.knots)) if self.knots else ''})"

    def __eq__(self, other) -> bool:
        return isinstance(other, BSpline) and (self.degree, self.knots) == (other.degree, other.knots)


_NAMES = {"bezier": Bernstein, "bernstein": Bernstein, "bspline": BSpline, "b-spline": BSpline,
          "linear": lambda: BSpline(1), "cubic-bspline": lambda: BSpline(3)}


def resolve_basis(spec=None, degree: int | None = None, knots=None):
    """Turn a name or an object into a basis.

    Parameters
    ----------
    spec : None, str or basis object
        ``None`` or ``"bezier"``: Bernstein; ``"bspline"`` (with ``degree``,
        ``knots``); ``"linear"``: degree-1 B-spline.
    """
    if spec is None:
        spec = "bezier"
    if isinstance(spec, Basis):  # Bernstein, BSpline or a user's own
        return spec
    if isinstance(spec, dict):
        return resolve_basis(spec["name"], spec.get("degree"), spec.get("knots"))
    if not isinstance(spec, str):
        raise InvalidParameter(f"basis must be a name or a basis object, got {type(spec).__name__}")
    key = spec.strip().lower()
    if key not in _NAMES:
        guess = difflib.get_close_matches(key, list(_NAMES), n=1)
        hint = f"; did you mean {guess[0]!r}?" if guess else f"; choose one of {', '.join(sorted(_NAMES))}"
        raise InvalidParameter(f"unknown basis {spec!r}{hint}")
    if key in ("bspline", "b-spline"):
        return BSpline(3 if degree is None else degree, knots)
    if key == "linear":
        return BSpline(1, knots)
    if degree is not None or knots is not None:
        raise InvalidParameter("the Bezier basis takes no degree or knots (its degree is the number of "
                               "controls minus one); use basis='bspline' for those")
    return _NAMES[key]()
