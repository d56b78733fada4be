"""A self-contained HTML viewer: the BIP (or an assembly of BIPs) evaluated on the GPU with raw WebGL.

One file, no network request, no external script: it opens from
``file://``. Per corner (vertices are unshared per face, so that the constant
face normals give flat shading) it holds the ``K`` referenced control points
as ``K`` vertex attributes; the page computes the weights of ``t`` in
JavaScript (Bernstein, or Cox-de Boor for a B-spline) and passes them as
uniforms, and the vertex shader computes ``position = sum_k w_k p_k`` (the
paper's section 3).

Drag to orbit, the wheel zooms, double-click resets the camera; a ``t``
slider and a play button. For tests and scripts the page exposes
``window.bipcad``: ``ready``, ``setT(t)`` (draws at once, returns the
weights), ``getT()``, ``weights(t)``, ``matrices()`` (the view and projection
matrices, row-major, and the canvas size), ``setCamera({...})``,
``resetCamera()``, ``play()``, ``pause()``, ``info``.

An :class:`~bipcad.exact.assembly.Assembly` (several BIPs on one clock) embeds a
``parts`` list, one entry per component (name, window, basis, domain,
controls, pieces); every frame draws each part at its own ``t``, the
component's local time of the shared ``tau`` that the slider and the play
button run over [0, 1]. The camera's box holds every part at every ``tau``.
There ``weights(tau)`` and ``setT(tau)`` return one array per part (all its
controls' weights), and ``info`` also gives the ``parts`` (names) and their
``windows``.
"""
from __future__ import annotations

import base64
import html
import json
import os

import numpy as np

from bipcad.core.bases import Bernstein, BSpline
from bipcad.core.errors import InvalidParameter
from bipcad.io.files import write_atomically
from bipcad.export._common import bounds_of, default_camera, domain_of, flat_piece, pieces_of

__all__ = ["to_html", "write_html", "MAX_CONTROLS"]

#: active controls per piece the shader takes (WebGL guarantees 8 vertex attributes; one is the normal,
#: and the page checks the device's limit, which is 16 on common hardware and SwiftShader)
MAX_CONTROLS = 15


def _b64(array: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _basis(bip) -> dict:
    n = len(bip.controls)
    if isinstance(bip.basis, Bernstein):
        return {"name": "bezier", "n": n}
    if isinstance(bip.basis, BSpline):
        return {"name": "bspline", "n": n, "degree": bip.basis.degree,
                "knots": [float(k) for k in bip.basis.knot_vector(n)]}
    raise InvalidParameter(f"the viewer knows Bernstein and B-spline bases, not {bip.basis!r}")


def _pieces(bip, label: str = "this BIP") -> list[dict]:
    """Each knot span's arrays (base64) as the page takes them."""
    pieces = []
    for piece in pieces_of(bip):
        k = len(piece.span.controls)
        if k > MAX_CONTROLS:
            raise InvalidParameter(f"the viewer's shader takes at most {MAX_CONTROLS} active controls per span, "
                                   f"{label} has {k}; use a B-spline basis of lower degree (--basis bspline --degree 3, "
                                   f"or basis='bspline')")
        flat = flat_piece(piece)
        n = flat.normals / np.linalg.norm(flat.normals, axis=1, keepdims=True)
        pieces.append({"start": piece.span.start, "stop": piece.span.stop, "controls": list(piece.span.controls),
                       "corners": int(flat.points.shape[1]), "indices": int(flat.triangles.size),
                       "points": _b64(flat.points, "<f4"), "normals": _b64(n, "<f4"),
                       "triangles": _b64(flat.triangles.reshape(-1), "<u4")})
    return pieces


def _controls(bip) -> list[str]:
    return [c.name or f"control {i}" for i, c in enumerate(bip.controls)]


def _control_meshes(bip) -> list[dict]:
    """Each control's own mesh (base64 float32 vertices, uint32 triangles): the page shows, picks and drags them."""
    out = []
    for name, c in zip(_controls(bip), bip.controls):
        v, t = c.vertices, c.triangles
        out.append({"name": name, "vertices": _b64(v.reshape(-1), "<f4"), "triangles": _b64(t.reshape(-1), "<u4")})
    return out


def _moved_bounds(box: np.ndarray, motion, samples: int = 65) -> np.ndarray:
    """(2, 3) float: a part's box, and where its motion takes the box's corners (sampled over
    the shared time and at every key), enveloped."""
    if motion is None:
        return box
    corners = np.array([[box[(i >> a) & 1][a] for a in range(3)] for i in range(8)])
    taus = np.union1d(np.linspace(0.0, 1.0, samples), motion.times)
    pts = np.concatenate([motion.apply(corners, tau) for tau in taus])
    return np.stack([pts.min(axis=0), pts.max(axis=0)])


def viewer_data(bip, title: str = "bipcad", duration: float = 4.0, offsets=None) -> dict:
    """The JSON the page embeds.

    Parameters
    ----------
    bip : BIP, PiecewiseBIP or Assembly
        An :class:`~bipcad.exact.assembly.Assembly` gives ``domain`` [0, 1] (the
        shared time) and a ``parts`` list, per component its ``name``,
        ``window``, ``basis``, ``domain``, ``controls``, ``kind``, ``closed``
        and ``pieces``; ``bounds`` and ``camera`` cover every part at every
        time. A single BIP gives ``basis``, ``controls`` and ``pieces`` at the
        top level instead.
    title : str
    duration : float
        Seconds the play button takes over the whole domain.
    offsets : (K, 3) float, optional
        A single BIP's starting control offsets (the page's edits start from them).
    """
    from bipcad.exact.assembly import Assembly

    if isinstance(bip, Assembly):
        parts = []
        for name, comp, part in zip(bip.names, bip.components, bip.bips):
            lo, hi = domain_of(part)
            parts.append({"name": name, "window": [float(comp.start), float(comp.end)], "basis": _basis(part),
                          "domain": [lo, hi], "controls": _controls(part),
                          "kind": "exact convex" if part.exact else "AGREL surface",
                          "closed": all(p.structure.closed for p in pieces_of(part)),
                          "motion": None if comp.motion is None else {
                              "times": comp.motion.times.tolist(), "translations": comp.motion.translations.tolist(),
                              "rotations": comp.motion.rotations.tolist(), "pivot": comp.motion.pivot.tolist()},
                          "pieces": _pieces(part, f"component {name!r}")})
        boxes = np.stack([_moved_bounds(bounds_of(part), comp.motion) for part, comp in zip(bip.bips, bip.components)])
        bounds = np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
        return {"title": title, "domain": [0.0, 1.0], "duration": duration, "kind": "assembly",
                "closed": all(p["closed"] for p in parts), "bounds": bounds.tolist(),
                "camera": default_camera(bip, bounds=bounds).to_dict(), "parts": parts}
    pieces = _pieces(bip)
    lo, hi = domain_of(bip)
    return {"title": title, "basis": _basis(bip), "domain": [lo, hi], "duration": duration,
            "kind": "exact convex" if bip.exact else "AGREL surface",
            "closed": all(p.structure.closed for p in pieces_of(bip)),
            "controls": _controls(bip), "controlMeshes": _control_meshes(bip),
            "controlBounds": [[c.vertices.min(axis=0).tolist(), c.vertices.max(axis=0).tolist()]
                              for c in bip.controls],
            "offsets": None if offsets is None else np.asarray(offsets, dtype=float).tolist(),
            "bounds": bounds_of(bip).tolist(), "camera": default_camera(bip).to_dict(), "pieces": pieces}


def _asset(name: str) -> str:
    """A file of the page (viewer.html, viewer.js), shipped as package data."""
    from importlib.resources import files

    return files("bipcad.export").joinpath(name).read_text(encoding="utf-8")


def page_html(data: dict, title: str, live: dict | None = None) -> str:
    """The page around viewer data (:func:`viewer_data`); ``live``: the settings of a page
    served by ``bipcad edit`` (it then talks to its server over a WebSocket)."""
    if live is not None:
        data = dict(data, live=live)
    text = json.dumps(data, separators=(",", ":"))
    text = text.replace("</", "<\\/")  # nothing in the JSON may close the script element
    connect = "; connect-src 'self' ws://127.0.0.1:* ws://localhost:*" if live is not None else ""
    return (_asset("viewer.html").replace("%%TITLE%%", html.escape(title)).replace("%%CONNECT%%", connect)
            .replace("%%DATA%%", text).replace("%%SCRIPT%%", _asset("viewer.js")))


def to_html(bip, title: str = "bipcad", duration: float = 4.0, offsets=None) -> str:
    """The viewer page of a BIP, PiecewiseBIP or Assembly, as one string."""
    return page_html(viewer_data(bip, title, duration, offsets), title)


def write_html(bip, path, title: str | None = None, duration: float = 4.0) -> str:
    """Write :func:`to_html` of a BIP, PiecewiseBIP or Assembly to ``path`` atomically; returns the path."""
    path = os.fspath(path)
    text = to_html(bip, title or os.path.splitext(os.path.basename(path))[0] or "bipcad", duration)
    write_atomically(path, text)
    return path


