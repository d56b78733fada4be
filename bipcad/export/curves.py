"""What a user looks at before printing: a morph's volume and bounding size over ``t``.

* **Bounding box, exact for every t and any controls.** Support functions add
  (docs/design.md, section 1), so the box of ``S(t) = sum_i w_i(t) P_i`` is the
  weighted sum of the controls' boxes (a negative weight takes the other
  corner). A part of an assembly that moves by a rigid motion: the box of its
  display surface, moved (that surface holds the boundary of ``S(t)``); the
  assembly's box is the union of its parts'.
* **Volume, exact for every t where the controls are convex.** The volume of a
  sum of convex bodies with weights ``w_i >= 0`` is a cubic form in the weights
  (mixed volumes), so on a span where the weights are polynomials of degree
  ``d`` it is a polynomial of degree ``3 d`` in ``t``. :func:`volume_polynomial`
  evaluates the exact volume of the frame at ``3 d + 1`` Chebyshev points of
  each span and solves for its Bernstein coefficients (checked at points
  between them). Elsewhere (non-convex controls, an assembly whose parts
  overlap, a basis that is not polynomial) the volume is known exactly only
  at the exact frames computed: those are the curve's points, joined.

:func:`curves` gives both, sampled where they are drawn; the keyframe sheet
(:mod:`bipcad.export.sheet`) draws them and the frames' manifest
(:mod:`bipcad.export.frames`) carries the same numbers (:meth:`Curves.record`).
"""
from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from bipcad.polyhedron.validate import signed_volume
from bipcad.export._common import has_parts

__all__ = ["Curves", "curves", "bounds_at", "volume_polynomial", "bernstein_values", "frame_volumes"]

#: how far (relative to the largest volume) the polynomial may miss an exact volume between its nodes
FIT_TOLERANCE = 1e-9


@dataclass
class Curves:
    """A morph's volume and bounding size over ``t``.

    Attributes
    ----------
    t : (S,) float
        Where the curves are sampled (the domain, its span ends and the frames' ``t``).
    size : (S, 3) float
        The bounding box's extent along x, y, z: exact at every sample.
    volume : (S,) float or None
        The volume: exact at every sample when ``volume_exact``; else joined between the
        exact frames' volumes (None where no frame's volume is known).
    volume_exact : bool
    polynomial : list of dict or None
        Per span ``start``, ``stop``, ``degree`` and ``bernstein`` (the coefficients of the
        volume in the Bernstein basis of that degree on the span), when ``volume_exact``.
    frame_t, frame_volume : (F,) float
        The exact frames' ``t`` and volumes (the sheet marks them).
    """

    t: np.ndarray
    size: np.ndarray
    volume: np.ndarray | None
    volume_exact: bool
    polynomial: list | None
    frame_t: np.ndarray
    frame_volume: np.ndarray

    def record(self) -> dict:
        """The curves as the manifest lists them (strict JSON): ``t``, ``size``, and where the volume
        is exact everywhere its samples ``volume`` and ``volume_polynomial``; else those are null and
        the exact volumes are the frames' own (the sheet joins them)."""
        exact = self.volume_exact and self.volume is not None
        return {"t": self.t.tolist(), "size": self.size.tolist(),
                "volume": self.volume.tolist() if exact else None, "volume_exact": bool(exact),
                "volume_polynomial": self.polynomial if exact else None}


# --------------------------------------------------------------- boxes
def _box(control) -> np.ndarray | None:
    """(2, 3) float: a control's bounding box (a Polyhedron's ``bounds``; a list of pieces: their union)."""
    if isinstance(control, (list, tuple)):
        boxes = [_box(p) for p in control]
        if not boxes or any(b is None for b in boxes):
            return None
        return np.stack([np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)])
    b = getattr(control, "bounds", None)
    return None if b is None else np.asarray(b, dtype=float).reshape(2, 3)


def _weighted(boxes: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(2, 3): the box of ``sum_i w_i P_i`` from the boxes (K, 2, 3) of the ``P_i``."""
    w = np.asarray(w, dtype=float).ravel()[:, None]
    lo = np.where(w >= 0, w * boxes[:, 0], w * boxes[:, 1]).sum(axis=0)
    hi = np.where(w >= 0, w * boxes[:, 1], w * boxes[:, 0]).sum(axis=0)
    return np.stack([lo, hi])


def _morph_box(morph, t: float) -> np.ndarray:
    """The box of one morph's ``S(t)``: its controls' boxes weighted; else its surface's box."""
    boxes = [_box(c) for c in morph.controls]
    if all(b is not None for b in boxes):
        return _weighted(np.array(boxes), morph.weights(float(t)))
    v = np.asarray(morph.surface_arrays(float(t))[0], dtype=float)
    return np.stack([v.min(axis=0), v.max(axis=0)])


def bounds_at(morph, t: float) -> np.ndarray:
    """(2, 3) float: the exact bounding box of the morph's frame at ``t`` (the module's docstring).

    Parameters
    ----------
    morph : Morph
        A BIP, PiecewiseBIP, ExactBIP, Assembly (each part at its own ``t``) or any Morph.
    t : float
    """
    if not has_parts(morph):
        return _morph_box(morph, t)
    boxes = []
    for comp, bip, lt in zip(morph.components, morph.bips, morph.local_times(float(t))):
        if getattr(comp, "motion", None) is None:
            boxes.append(_morph_box(bip, lt))
        else:  # a rigid motion turns the box: the moved display surface's box
            v = comp.motion.apply(np.asarray(bip.surface_arrays(float(lt))[0], dtype=float), float(t))
            boxes.append(np.stack([v.min(axis=0), v.max(axis=0)]))
    return np.stack([np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)])


# -------------------------------------------------------------- volume
def bernstein_values(coefficients, start: float, stop: float, t) -> np.ndarray:
    """The polynomial of Bernstein ``coefficients`` (degree ``len - 1``) on ``[start, stop]`` at ``t``."""
    c = np.asarray(coefficients, dtype=float)
    n = len(c) - 1
    u = (np.atleast_1d(np.asarray(t, dtype=float)) - start) / (stop - start)
    j = np.arange(n + 1)
    basis = np.array([comb(n, k) for k in j]) * u[:, None] ** j * (1 - u[:, None]) ** (n - j)
    return basis @ c


def _convex_sum(morph) -> bool:
    """The morph's frame is the sum of convex controls with non-negative polynomial weights."""
    if has_parts(morph) or getattr(morph, "exact", True) is False:
        return False
    controls = morph.controls
    return all(getattr(c, "is_convex", False) is True for c in controls)


def _is_bip(morph) -> bool:
    """A BIP or PiecewiseBIP (its own faces), not an ExactBIP (whose pieces are Polyhedra)."""
    if hasattr(morph, "structure"):
        return True
    pieces = getattr(morph, "pieces", None)
    return bool(pieces) and all(hasattr(p, "structure") for p in pieces)


def _frame_volume(morph, t: float) -> float:
    """The exact volume of the frame at ``t``. A BIP of convex controls: from its own surface,
    which is then the closed S(t) (a matrix product: the frames themselves stay the workers')."""
    if getattr(morph, "exact", None) is True and _is_bip(morph):
        v, tri = morph.surface_arrays(float(t))
    else:
        v, tri = morph.frame_arrays(float(t))
    return signed_volume(np.asarray(v, dtype=float), np.asarray(tri, dtype=np.int64))


def volume_polynomial(morph) -> list[dict] | None:
    """The exact volume of a morph of convex controls as a polynomial per span (the module's docstring).

    Parameters
    ----------
    morph : BIP, PiecewiseBIP, ExactBIP or any Morph with ``basis``

    Returns
    -------
    list of dict or None
        Per span ``start``, ``stop``, ``degree`` (3 times the weights') and ``bernstein``; None where
        the volume is not such a polynomial (non-convex controls, parts, weights of no known degree)
        or its fit misses an exact volume between the nodes by more than :data:`FIT_TOLERANCE`.
    """
    basis = getattr(morph, "basis", None)
    if not _convex_sum(morph) or not hasattr(basis, "spans"):
        return None
    spans = []
    for span in basis.spans(len(morph.controls)):
        d = basis.degree_on(span)
        if d is None:
            return None
        n, a, b = 3 * int(d), float(span.start), float(span.stop)
        nodes = (a + b) / 2 - (b - a) / 2 * np.cos(np.pi * (np.arange(n + 1) + 0.5) / (n + 1))
        j = np.arange(n + 1)
        u = (nodes - a) / (b - a)
        matrix = np.array([comb(n, k) for k in j]) * u[:, None] ** j * (1 - u[:, None]) ** (n - j)
        coef = np.linalg.solve(matrix, [_frame_volume(morph, x) for x in nodes])
        between = np.array([a + (b - a) * 0.37, (nodes[0] + nodes[1]) / 2, b])
        exact = np.array([_frame_volume(morph, x) for x in between])
        scale = max(float(np.abs(coef).max()), float(np.abs(exact).max()), 1e-300)
        if np.abs(bernstein_values(coef, a, b, between) - exact).max() > FIT_TOLERANCE * scale:
            return None
        spans.append({"start": a, "stop": b, "degree": n, "bernstein": coef.tolist()})
    return spans


def _polynomial_at(spans: list[dict], t: np.ndarray) -> np.ndarray:
    out = np.empty(len(t))
    for k, s in enumerate(spans):
        inside = (t >= s["start"]) & ((t <= s["stop"]) if k == len(spans) - 1 else (t < s["stop"]))
        if k == 0:
            inside |= t < s["start"]
        out[inside] = bernstein_values(s["bernstein"], s["start"], s["stop"], t[inside])
    return out


def frame_volumes(morph, times) -> np.ndarray | None:
    """(T,) float: the exact volumes of the morph's frames at ``times``; None where its frames
    are not solids (a BIP of non-convex controls: its frames are the AGREL surface)."""
    if getattr(morph, "exact", True) is False and not has_parts(morph):
        return None
    return np.array([_frame_volume(morph, float(t)) for t in np.atleast_1d(times)])


def _samples(morph, times, samples: int) -> np.ndarray:
    lo, hi = (float(x) for x in morph.domain)
    basis = getattr(morph, "basis", None)
    ends = []
    if hasattr(basis, "spans") and not has_parts(morph):
        ends = [x for s in basis.spans(len(morph.controls)) for x in (s.start, s.stop)]
    return np.unique(np.concatenate([np.linspace(lo, hi, samples), ends, np.atleast_1d(times)]).astype(float))


def curves(morph, times=(), volumes=None, samples: int = 129) -> Curves:
    """The volume and bounding size of ``morph`` over its domain (the module's docstring).

    Parameters
    ----------
    morph : Morph
    times : (F,) float
        The exact frames' ``t`` (the points of a volume that is not a polynomial; marked on the sheet).
    volumes : (F,) float, optional
        Their exact volumes, where already computed (the frames written); by default computed
        here from the morph's frames, unless the volume is a polynomial (then its values).
    samples : int
        Evenly spaced samples over the domain (with the span ends and ``times`` added).

    Returns
    -------
    Curves
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    t = _samples(morph, times, samples)
    size = np.array([np.ptp(bounds_at(morph, float(x)), axis=0) for x in t])
    spans = volume_polynomial(morph)
    if spans is not None:
        at_frames = _polynomial_at(spans, times) if volumes is None else np.asarray(volumes, dtype=float)
        return Curves(t, size, _polynomial_at(spans, t), True, spans, times, at_frames)
    known = frame_volumes(morph, times) if volumes is None else np.asarray(volumes, dtype=float)
    if known is None or len(times) == 0 or any(v is None for v in known):
        return Curves(t, size, None, False, None, times, np.zeros(0))
    known = np.asarray(known, dtype=float)
    order = np.argsort(times)
    inside = (t >= times.min()) & (t <= times.max())
    volume = np.full(len(t), np.nan)
    volume[inside] = np.interp(t[inside], times[order], known[order])
    return Curves(t, size, volume, False, None, times, known)
