"""A keyframe sheet: one PNG row of flat-shaded frames along ``t``, as in the
paper's Fig. 4, and under them a chart of the volume and the bounding size over
``t`` (:mod:`bipcad.export.chart`, the numbers of :mod:`bipcad.export.curves`:
exact everywhere for convex controls, the exact frames' volumes otherwise).

Rendered headless by the numpy z-buffer of :mod:`bipcad.export.raster`
(supersampled), so it needs no display, GPU or plotting library. Every panel
uses the same camera direction and the same scale (the largest frame fits),
each centred on its own frame, and is labelled with its ``t``.
"""
from __future__ import annotations

import os

import numpy as np

from bipcad.core.triangles import triangle_normals
from bipcad.io.transactions import write_atomically
from bipcad.export._common import Camera, domain_of, fit_distance, flat_piece, has_parts, project
from bipcad.export.raster import png_bytes, rasterize, shade, text_mask
from bipcad.export.chart import CHART_HEIGHT, chart_image
from bipcad.export.curves import curves as morph_curves

__all__ = ["render_frame", "render_mesh", "render_sheet", "write_sheet"]


def _piece_at(bip, t: float):
    return bip.piece(t) if hasattr(bip, "piece") else bip


def _frame_arrays(bip, t: float):
    """(positions (L, 3), triangles (T, 3), normals (T, 3), closed) of the flat pieces drawn at ``t``;
    a morph of parts: every part at its own ``t``. The weights are the BIP's basis's, whichever it is."""
    if has_parts(bip):  # every part at its own t, drawn together
        parts = [_frame_arrays(b, float(lt)) for b, lt in zip(bip.bips, bip.local_times(t))]
        offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] + o for p, o in zip(parts, offsets)]),
                np.concatenate([p[2] for p in parts]), all(p[3] for p in parts))
    if not _has_structure(bip):  # any other Morph (an ExactBIP, a user's own): what it shows at t
        v, tri = bip.surface_arrays(t)
        v, tri = np.asarray(v, dtype=float), np.asarray(tri, dtype=np.int64)
        normals, _ = triangle_normals(v, tri)
        return v, tri, normals, False
    piece = _piece_at(bip, t)
    flat = flat_piece(piece)
    pos = flat.positions(piece.weights(t))
    face_normal = piece.structure.normals[flat.face[flat.triangles[:, 0]]]
    return pos, flat.triangles, face_normal, piece.structure.closed


def _has_structure(morph) -> bool:
    """A BIP or PiecewiseBIP: drawn from its flat faces (constant normals, as the viewer draws them)."""
    if hasattr(morph, "structure"):
        return True
    pieces = getattr(morph, "pieces", None)  # a PiecewiseBIP's spans (an ExactBIP's pieces are Polyhedra)
    return bool(pieces) and all(hasattr(p, "structure") for p in pieces)


def _domain(bip) -> tuple[float, float]:
    if has_parts(bip):
        return 0.0, 1.0
    return domain_of(bip) if _has_structure(bip) else tuple(float(x) for x in bip.domain)


def render_frame(bip, t: float, camera: Camera, width: int = 320, height: int = 320, supersample: int = 2,
                 color=(0.80, 0.52, 0.28), background=(1.0, 1.0, 1.0)) -> np.ndarray:
    """(height, width, 3) float image of the morph at ``t``, flat shaded: a BIP's faces, an
    :class:`~bipcad.exact.assembly.Assembly`'s parts, any other Morph's ``surface_arrays(t)``."""
    pos, tri, normals, closed = _frame_arrays(bip, float(t))
    return render_mesh(pos, tri, normals, camera, width, height, supersample, color, background)


def render_mesh(vertices: np.ndarray, triangles: np.ndarray, normals: np.ndarray, camera: Camera, width: int = 320,
                height: int = 320, supersample: int = 2, color=(0.80, 0.52, 0.28),
                background=(1.0, 1.0, 1.0)) -> np.ndarray:
    """(height, width, 3) float image of any triangle mesh, drawn as :func:`render_frame` draws a BIP.

    The same camera, light and supersampling, so that a frame and another mesh
    of the same shape (the exact solid of :class:`~bipcad.exact.exact_bip.ExactBIP`) can
    be compared pixel by pixel.

    Parameters
    ----------
    vertices : (N, 3) float
    triangles : (T, 3) int
    normals : (T, 3) float
        One normal per triangle (flat shading); triangles whose normal is not
        finite (a degenerate triangle of a mesh file) are not drawn.
    """
    normals = np.asarray(normals, dtype=float)
    ok = np.isfinite(normals).all(axis=1) & (np.linalg.norm(normals, axis=1) > 0)
    W, H = width * supersample, height * supersample
    screen = project(camera, np.asarray(vertices, dtype=float), W, H)
    colors = shade(normals[ok], camera.eye - np.asarray(camera.target), color, two_sided=True)
    img, _ = rasterize(screen, np.asarray(triangles)[ok], colors, W, H, background)
    return img.reshape(height, supersample, width, supersample, 3).mean(axis=(1, 3))


def render_sheet(bip, times=None, width: int = 320, height: int = 320, azimuth: float = -60.0,
                 elevation: float = 25.0, fov: float = 30.0, labels: bool = True, supersample: int = 2,
                 curves: bool = True, volumes=None) -> np.ndarray:
    """(height [+ label band] [+ chart], len(times) * width, 3) float: the frames side by side.

    ``times`` default: five values evenly over the domain (0, 0.25, 0.5, 0.75, 1 for Bezier).
    ``curves``: the chart of the volume and bounding size over ``t`` under them
    (:data:`~bipcad.export.chart.CHART_HEIGHT` rows); ``volumes``: ``(t, volume)`` of exact
    frames already computed (a BIP of non-convex controls draws its surface, whose volume is not
    the solid's: without them its chart has no volume).
    """
    lo, hi = _domain(bip)
    times = np.linspace(lo, hi, 5) if times is None else np.asarray(times, dtype=float).ravel()
    boxes = []
    for t in times:
        pos = _frame_arrays(bip, float(t))[0]
        boxes.append(np.stack([pos.min(axis=0), pos.max(axis=0)]))
    # one scale for all panels: the distance that fits the largest frame
    distance = max(fit_distance(b, azimuth, elevation, fov, width / height, margin=1.12) for b in boxes)
    band = 24 if labels else 0
    sheet = np.ones((height + band, width * len(times), 3))
    for i, (t, box) in enumerate(zip(times, boxes)):
        cam = Camera(tuple((box[0] + box[1]) / 2), distance, azimuth, elevation, fov, distance / 50, distance * 10)
        sheet[:height, i * width:(i + 1) * width] = render_frame(bip, t, cam, width, height, supersample)
        if labels:
            # the largest glyphs that fit the panel (a narrow panel gets smaller ones, or none)
            mask = next((m for m in (text_mask(f"t = {t:.2f}", k) for k in (3, 2, 1)) if m.shape[1] <= width),
                        np.zeros((0, 0), dtype=bool))
            y0 = height + (band - mask.shape[0]) // 2
            x0 = i * width + (width - mask.shape[1]) // 2
            sheet[y0:y0 + mask.shape[0], x0:x0 + mask.shape[1]][mask] = (0.2, 0.2, 0.2)
    if len(times) > 1:  # thin separators between panels
        for i in range(1, len(times)):
            sheet[:height, i * width - 1] = (0.85, 0.85, 0.85)
    if curves:
        sheet = np.concatenate([sheet, _chart(bip, times, width * len(times), volumes)])
    return sheet


def _chart(morph, times: np.ndarray, width: int, volumes=None) -> np.ndarray:
    """The chart under the panels: :func:`~bipcad.export.curves.curves` sampled once per column."""
    at, values = (times, None) if volumes is None else (np.asarray(volumes[0], dtype=float), volumes[1])
    c = morph_curves(morph, at, values, samples=max(129, width))
    return chart_image(c, _domain(morph), width, times, len(times), CHART_HEIGHT)


def write_sheet(bip, path, times=None, width: int = 320, height: int = 320, **kwargs) -> str:
    """Write :func:`render_sheet` as a PNG to ``path`` (atomically); returns the path
    (``kwargs``: :func:`render_sheet`'s, ``curves`` and ``volumes`` among them)."""
    path = os.fspath(path)
    data = png_bytes(render_sheet(bip, times, width, height, **kwargs))
    write_atomically(path, data)
    return path
