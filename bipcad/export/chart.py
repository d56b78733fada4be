"""The keyframe sheet's chart: the volume and the bounding size over ``t`` under the frames.

Two plots, drawn with numpy like the rest of the sheet: the volume (the exact
polynomial of a morph of convex controls, or the exact frames' volumes joined,
each frame a dot), and the bounding box's extent along x, y and z (red, green,
blue; exact at every ``t``). The ``t`` axis runs under the panels: where the
frames are evenly spaced over the whole domain, each frame's ``t`` lies under
its panel's centre.
"""
from __future__ import annotations

import numpy as np

from bipcad.export.curves import Curves
from bipcad.export.raster import text_mask

__all__ = ["CHART_HEIGHT", "chart_image", "t_axis"]

#: the chart's height in pixels (two plots and their labels)
CHART_HEIGHT = 216
_PLOT = 70  # a plot's height
_TITLE = 14  # the title row above each plot, in the small font (panels under 200 pixels wide)
_INK = np.array([0.2, 0.2, 0.2])
_AXIS = np.array([0.75, 0.75, 0.75])
_VOLUME = np.array([0.80, 0.52, 0.28])  # the frames' colour
_XYZ = np.array([[0.85, 0.15, 0.15], [0.15, 0.6, 0.15], [0.2, 0.3, 0.9]])


def t_axis(times, domain, width: int, panels: int) -> tuple[float, float]:
    """The pixel columns of the domain's ends: under the first and last panels' centres when the
    frames are evenly spaced from one end of the domain to the other, else a small margin in."""
    lo, hi = domain
    t = np.asarray(times, dtype=float)
    if panels >= 2 and len(t) == panels and np.allclose(t, np.linspace(lo, hi, panels), rtol=0,
                                                          atol=1e-9 * max(1.0, hi - lo)):
        half = width / panels / 2
        return half, width - half
    return 10.0, width - 10.0


def _text(img, text: str, x: int, y: int, color=_INK, scale: int = 2) -> int:
    """Draw ``text`` with its top-left at (x, y), clipped to the image; returns its width."""
    mask = text_mask(text, scale)
    h, w = mask.shape
    H, W = img.shape[:2]
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, W), min(y + h, H)
    if x1 > x0 and y1 > y0:
        img[y0:y1, x0:x1][mask[y0 - y:y1 - y, x0 - x:x1 - x]] = color
    return w


def _line(img, xs: np.ndarray, ys: np.ndarray, color, thick: int = 2) -> None:
    """A polyline through (xs, ys) (pixel columns and rows; NaN rows break it), ``thick`` pixels."""
    H, W = img.shape[:2]
    for i in range(len(xs) - 1):
        a, b = ys[i], ys[i + 1]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        lo, hi = int(np.floor(min(a, b))), int(np.ceil(max(a, b)))
        c0, c1 = int(round(xs[i])), max(int(round(xs[i + 1])), int(round(xs[i])) + 1)
        r0, r1 = max(lo - thick // 2, 0), min(hi + (thick + 1) // 2, H)
        if r1 > r0 and c0 < W:
            img[r0:r1, max(c0, 0):min(c1, W)] = color


def _plot(img, top: int, x0: float, x1: float, t: np.ndarray, domain, series, colors, scale: float) -> None:
    """Curves ``series`` (each (S,) over ``t``) in the plot whose box starts at row ``top``, 0 at its foot."""
    lo, hi = domain
    cols = np.arange(int(np.ceil(x0)), int(np.floor(x1)) + 1)
    at = lo + (cols - x0) / max(x1 - x0, 1e-12) * (hi - lo)
    foot = top + _PLOT - 1
    img[foot, int(x0):int(x1) + 1] = _AXIS
    img[top:foot + 1, int(x0)] = _AXIS
    for values, color in zip(series, colors):
        v = np.asarray(values, dtype=float)
        good = np.isfinite(v)
        if not good.any():
            continue
        col = np.interp(at, t[good], v[good])
        col[(at < t[good].min()) | (at > t[good].max())] = np.nan
        _line(img, cols, foot - col / scale * (_PLOT - 4), color)


def _dots(img, top: int, x0: float, x1: float, domain, times, values, scale: float) -> None:
    """A dot on the volume curve at each exact frame."""
    lo, hi = domain
    for t, v in zip(times, values):
        if not np.isfinite(v):
            continue
        x = int(round(x0 + (t - lo) / max(hi - lo, 1e-300) * (x1 - x0)))
        y = int(round(top + _PLOT - 1 - v / scale * (_PLOT - 4)))
        img[max(y - 2, 0):y + 3, max(x - 2, 0):x + 3] = _INK


def _volume_title(c: Curves) -> str:
    if c.volume is None:
        return "volume: no solid frames"
    return "volume, exact" if c.volume_exact else "volume of the exact frames"


def chart_image(c: Curves, domain, width: int, times=(), panels: int = 0, height: int = CHART_HEIGHT) -> np.ndarray:
    """(height, width, 3) float: the chart of :class:`~bipcad.export.curves.Curves` ``c``.

    Parameters
    ----------
    c : Curves
        The volume and size over ``t``.
    domain : (float, float)
        The ``t`` axis.
    width : int
    times : (F,) float
        The sheet's panels' ``t`` (:func:`t_axis` aligns the axis under them).
    panels : int
        How many panels the sheet has (panels 200 pixels wide or more get the larger font).
    height : int
    """
    img = np.ones((height, width, 3))
    x0, x1 = t_axis(times, domain, width, panels)
    lo, hi = (float(x) for x in domain)
    k = 3 if panels and width / panels >= 200 else 2  # the font's scale
    title, below = 5 * k + 4, 5 * k + 2
    _title(img, _volume_title(c), None if c.volume is None else float(np.nanmax(np.abs(c.volume))), 2, k)
    if c.volume is not None:
        vmax = float(np.nanmax(np.abs(c.volume))) or 1.0
        _plot(img, title, x0, x1, c.t, (lo, hi), [c.volume], [_VOLUME], vmax * 1.05)
        _dots(img, title, x0, x1, (lo, hi), c.frame_t, c.frame_volume, vmax * 1.05)
    _axis_labels(img, title + _PLOT + 2, x0, x1, lo, hi, k)
    top2 = 2 * title + _PLOT + below
    _title(img, "size", float(np.max(c.size)), top2 - title + 2, k, legend=True)
    _plot(img, top2, x0, x1, c.t, (lo, hi), c.size.T, _XYZ, (float(np.max(c.size)) or 1.0) * 1.05)
    _axis_labels(img, top2 + _PLOT + 2, x0, x1, lo, hi, k)
    return img


def _title(img, text: str, most, row: int, k: int, legend: bool = False) -> None:
    """A plot's title at the left (the size's with its x, y, z legend) and its largest value at the right."""
    x = 6 + _text(img, text + " ", 6, row, scale=k)
    if legend:
        for name, color in zip("xyz", _XYZ):
            x += _text(img, name + " ", x, row, color, k)
    if most is not None:
        label = f"max {most:.4g}"
        _text(img, label, img.shape[1] - 6 - text_mask(label, k).shape[1], row, scale=k)


def _axis_labels(img, row: int, x0: float, x1: float, lo: float, hi: float, k: int = 2) -> None:
    """``t = lo`` under the axis's start, ``t = hi`` under its end."""
    left, right = f"t = {lo:g}", f"t = {hi:g}"
    _text(img, left, int(x0), row, scale=k)
    _text(img, right, int(x1) - text_mask(right, k).shape[1], row, scale=k)
