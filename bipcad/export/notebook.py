"""Morphs inline in notebooks (Jupyter, VS Code): what ``_repr_html_`` shows.

A ``BIP``, ``PiecewiseBIP``, ``Assembly`` or ``ExactBIP`` displays as the
self-contained viewer of :mod:`bipcad.export.viewer` with its ``t`` slider and
play button; an ``ExactBIP`` draws the AGREL surface of its controls (the BIP
that looks like its solids: every frame's boundary lies on it and its surplus
faces inside), and an exact frame (``ExactBIP.solid(t)``, a
``trimesh.Trimesh``) or a ``Polyhedron`` displays as a solid, still (no slider).

The page goes in an ``<iframe srcdoc>``: its own document (outputs do not share
element ids or ``window.bipcad``), sandboxed to scripts (and downloads: the
"Save offsets" button), with the viewer's content security policy, so it loads
nothing from anywhere. Behind it a line says what to do where the frontend shows
no iframe (an untrusted notebook).

Notebook outputs are stored in the ``.ipynb`` file and sent over the kernel's
socket: a morph whose page would pass :data:`MAX_INLINE_BYTES` (estimated from
its arrays before anything is built) shows a note with its size and the line
that writes the viewer to a file instead.
"""
from __future__ import annotations

import base64
import html
import weakref

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.export._common import default_camera, has_parts, pieces_of

__all__ = ["inline_html", "morph_html", "solid_html", "part_html", "estimated_bytes", "MAX_INLINE_BYTES", "HEIGHT"]

#: The largest page embedded in a notebook output (bytes; some 10 MB). Raise it to embed larger morphs.
MAX_INLINE_BYTES = 10 << 20
#: The height of the inline viewer (CSS pixels); its width is the output's.
HEIGHT = 480

# the AGREL BIP an ExactBIP is drawn as, built on its first display and kept while the ExactBIP lives
_SURFACE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_PAGE_OVERHEAD = 48 << 10  # the page's script, style and markup


def inline_html(obj) -> str:
    """The HTML a notebook shows for ``obj`` (:func:`bipcad.core.display.html`).

    Parameters
    ----------
    obj : BIP, PiecewiseBIP, Assembly, ExactBIP, Polyhedron or trimesh.Trimesh

    Returns
    -------
    str
        The viewer in an iframe, or one paragraph that says why it is not shown
        (too big to embed, or a morph the viewer cannot draw) and what to do.
    """
    from bipcad.exact.exact_bip import ExactBIP
    from bipcad.polyhedron.base import Polyhedron

    name = type(obj).__name__
    try:
        if isinstance(obj, ExactBIP):
            return morph_html(_surface(obj), title="ExactBIP (its AGREL surface; exact frames: .solid(t))")
        if isinstance(obj, Polyhedron):
            return solid_html(obj.vertices, obj.triangles, title=obj.name or "Polyhedron")
        if not hasattr(obj, "controls") and hasattr(obj, "vertices") and hasattr(obj, "faces"):
            return solid_html(obj.vertices, obj.faces, title="solid")  # an exact frame: a trimesh.Trimesh
        return morph_html(obj, title=name)
    except BipcadError as exc:
        return _note(f"bipcad cannot show this {name} inline: {exc}")


def _surface(exact):
    """The AGREL BIP of an ExactBIP's controls (built once)."""
    from bipcad.minkowski.bip import BIP

    bip = _SURFACE.get(exact)
    if bip is None:
        bip = _SURFACE[exact] = BIP.build(exact.controls, exact.basis)
    return bip


def part_html(controls, t: float, title: str = "Morph") -> str:
    """A CAD plugin's morph part (build123d's ``Morph``): the viewer of its controls' BIP,
    opened at the part's ``t``.

    Parameters
    ----------
    controls : callable
        Returns the controls as Polyhedra (a control in pieces: a list of them); called
        here, so that a mistake in them is a note, not a traceback.
    t : float
    title : str
    """
    from bipcad.exact.exact_bip import ExactBIP
    from bipcad.minkowski.bip import BIP
    from bipcad.polyhedron.base import Polyhedron

    try:
        polys = list(controls())
        if all(isinstance(p, Polyhedron) for p in polys):
            bip = BIP.build(polys)
        else:  # a control in pieces: the ExactBIP's controls are their unions
            bip = _surface(ExactBIP.build(polys))
        return morph_html(bip, title=title, start=t)
    except BipcadError as exc:
        return _note(f"bipcad cannot show this {title} inline: {exc}")


def estimated_bytes(morph) -> int:
    """About the size of the viewer page of a BIP, PiecewiseBIP or Assembly, from
    its arrays' sizes (each piece's corners times its controls, its triangles, the
    controls' meshes), without building the page."""
    parts = morph.bips if has_parts(morph) else [morph]
    raw = 0
    for part in parts:
        for piece in pieces_of(part):
            s = piece.structure
            corners, k = len(s.loops), len(piece.span.controls)
            triangles = int(np.maximum(np.diff(s.offsets) - 2, 0).sum())
            raw += 4 * (3 * corners * (k + 1) + 3 * triangles)
    if not has_parts(morph):
        raw += sum(4 * (c.vertices.size + c.triangles.size) for c in morph.controls)
    return raw * 4 // 3 + _PAGE_OVERHEAD


def morph_html(morph, title: str = "bipcad", start: float | None = None, height: int | None = None) -> str:
    """The viewer of a BIP, PiecewiseBIP or Assembly with its ``t`` slider, in an iframe.

    Parameters
    ----------
    morph : BIP, PiecewiseBIP or Assembly
    title : str
    start : float, optional
        The ``t`` the page opens at (default: the start of the domain).
    height : int, optional
        CSS pixels (default :data:`HEIGHT`).

    Returns
    -------
    str
        The iframe, or the note that the page would pass :data:`MAX_INLINE_BYTES`.
    """
    from bipcad.export.viewer import page_html, viewer_data

    how = 'bipcad.export.viewer.write_html(morph, "morph.html")'
    size = estimated_bytes(morph)
    if size > MAX_INLINE_BYTES:
        return _too_big(title, size, how)
    data = viewer_data(morph, title)
    if start is not None:
        data["start"] = min(max(float(start), data["domain"][0]), data["domain"][1])
    page = page_html(data, title)
    if len(page) > MAX_INLINE_BYTES:
        return _too_big(title, len(page), how)
    return _frame(page, title, height or HEIGHT)


def _b64(array: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _solid_data(vertices: np.ndarray, triangles: np.ndarray, title: str) -> dict:
    """The viewer's data for one still mesh: a single piece of one control whose weight is 1."""
    corners = vertices[triangles]  # (T, 3, 3): unshared corners, flat shading
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.repeat(n / np.where(length > 0, length, 1.0), 3, axis=0)
    count = 3 * len(triangles)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    pad = 1e-3 * float(np.linalg.norm(hi - lo))
    bounds = np.stack([lo - pad, hi + pad])
    piece = {"start": 0.0, "stop": 1.0, "controls": [0], "corners": count, "indices": count,
             "points": _b64(corners.reshape(-1), "<f4"), "normals": _b64(n, "<f4"),
             "triangles": _b64(np.arange(count), "<u4")}
    return {"title": title, "basis": {"name": "bezier", "n": 1}, "domain": [0.0, 1.0], "duration": 4.0,
            "kind": "solid", "closed": True, "still": True, "controls": [title], "controlMeshes": [],
            "controlBounds": None, "offsets": None, "bounds": bounds.tolist(),
            "camera": default_camera(None, bounds=bounds).to_dict(), "pieces": [piece]}


def solid_html(vertices, triangles, title: str = "solid", height: int | None = None) -> str:
    """A mesh (an exact frame, a control) in the viewer, still: no ``t`` slider.

    Parameters
    ----------
    vertices : (V, 3) float
    triangles : (T, 3) int
    title : str
    height : int, optional
        CSS pixels (default :data:`HEIGHT`).

    Returns
    -------
    str
        The iframe, or the note that the page would pass :data:`MAX_INLINE_BYTES`.
    """
    from bipcad.export.viewer import page_html

    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(tri) == 0 or not np.isfinite(v).all():
        return _note(f"{title}: no triangles to show" if len(tri) == 0 else f"{title}: a coordinate is not finite")
    size = 4 * 21 * len(tri) * 4 // 3 + _PAGE_OVERHEAD
    if size > MAX_INLINE_BYTES:
        return _too_big(title, size, 'mesh.export("frame.stl") (a file to open in a viewer of your own)')
    return _frame(page_html(_solid_data(v, tri, title), title), title, height or HEIGHT)


def _frame(page: str, title: str, height: int) -> str:
    """The page in a sandboxed iframe, over a line for frontends that show no iframe."""
    label = html.escape(title)
    return (f'<div class="bipcad-inline" style="position:relative;width:100%;height:{int(height)}px">'
            f'<p style="position:absolute;left:8px;top:8px;margin:0;color:#555">{label}: the bipcad viewer '
            'shows here once the notebook is trusted (Jupyter: File, Trust Notebook); or write it to a file '
            'with bipcad.export.viewer.write_html and open that.</p>'
            f'<iframe srcdoc="{html.escape(page, quote=True)}" title="{label} - bipcad viewer" '
            'sandbox="allow-scripts allow-downloads" style="position:absolute;left:0;top:0;width:100%;'
            'height:100%;border:0;background:#fff"></iframe></div>')


def _mb(n: int) -> str:
    return f"{n / 1e6:.3g} MB"


def _too_big(title: str, size: int, how: str) -> str:
    return _note(f"{title}: too big to embed in a notebook: its viewer would be about {_mb(size)}, more than the "
                 f"{_mb(MAX_INLINE_BYTES)} bipcad embeds (bipcad.export.notebook.MAX_INLINE_BYTES). Write it "
                 f"to a file and open that: {how}")


def _note(text: str) -> str:
    return f'<p class="bipcad-note" style="color:#555">{html.escape(text)}</p>'
