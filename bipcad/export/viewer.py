"""A self-contained HTML viewer: the BIP (or an assembly of BIPs) evaluated on the GPU with raw WebGL.

One file, no network request, no external script: it opens from
``file://``. Per corner (vertices are unshared per face, so that the constant
face normals give flat shading) it holds the ``K`` referenced control points
as ``K`` vertex attributes; the page computes the weights of ``t`` in
JavaScript (Bernstein, or Cox-de Boor for a B-spline; any other basis, a
user's own, as cubic Hermite keys per span, sampled within ``fit_error`` with
a :class:`~bipcad.export._common.SampledWeightsWarning` where they are not
exact) and passes them as uniforms, and the vertex shader computes ``position = sum_k w_k p_k`` (the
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

Two optional keys of the data serve :mod:`bipcad.export.notebook`: ``start``, the
``t`` the page opens at (a morph part's own), and ``still``, a mesh drawn without
the play button and the slider (an exact frame).
"""
from __future__ import annotations

import base64
import html
import json
import os
import warnings

import numpy as np

from bipcad.core.bases import resolve_basis
from bipcad.core.errors import InvalidParameter
from bipcad.io.transactions import write_atomically
from bipcad.export._common import (SampledWeightsWarning, bounds_of, default_camera, domain_of, flat_piece,
                                   has_parts, pieces_of, weight_keys)

__all__ = ["to_html", "write_html", "MAX_CONTROLS"]

#: active controls per piece the shader takes (WebGL guarantees 8 vertex attributes; one is the normal,
#: and the page checks the device's limit, which is 16 on common hardware and SwiftShader)
MAX_CONTROLS = 15


def _b64(array: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def _named_basis(bip, n: int):
    """The Bernstein or B-spline basis the page's JavaScript would evaluate for ``bip.basis``
    (rebuilt from its ``describe()``), when its weights are that basis's; else None."""
    try:
        named = resolve_basis(bip.basis.describe())
    except (InvalidParameter, KeyError, TypeError, AttributeError):  # a name the page does not know
        return None
    lo, hi = domain_of(bip)
    t = np.linspace(lo, hi, 17)
    try:
        same = np.allclose(bip.basis.weights(t, n), named.weights(t, n), rtol=0.0, atol=1e-12)
    except InvalidParameter:  # a domain of its own
        return None
    return named if same else None


def _basis(bip, fit_error: float = 1e-6) -> dict:
    """The basis as the page takes it: Bernstein or B-spline (evaluated by the page), else
    sampled Hermite keys per span (``name`` "keys", with ``sampled`` and ``maxError``)."""
    n = len(bip.controls)
    named = _named_basis(bip, n)
    if named is not None and named.name == "bezier":
        return {"name": "bezier", "n": n}
    if named is not None:
        return {"name": "bspline", "n": n, "degree": named.degree,
                "knots": [float(k) for k in named.knot_vector(n)]}
    spans, sampled, worst = [], False, 0.0
    for piece in pieces_of(bip):
        keys = weight_keys(piece, fit_error)
        sampled, worst = sampled or not keys.exact, max(worst, keys.max_error)
        spans.append({"start": piece.span.start, "stop": piece.span.stop, "controls": list(piece.span.controls),
                      "times": keys.times.tolist(), "values": keys.values.tolist(), "slopes": keys.slopes.tolist()})
    return {"name": "keys", "n": n, "spans": spans, "sampled": sampled, "maxError": worst}


def _warn_sampled(bases: dict) -> None:
    """SampledWeightsWarning naming the parts whose weights the page samples."""
    sampled = [f"{label} ({basis})" for label, (basis, d) in bases.items() if d.get("sampled")]
    if sampled:
        worst = max(d["maxError"] for _, d in bases.values() if d.get("sampled"))
        warnings.warn(f"the weight curves of {', '.join(sampled)} are not piecewise cubic: the viewer samples "
                      f"them (largest weight error {worst:.1e})", SampledWeightsWarning, stacklevel=4)


def _pieces(bip, label: str = "this BIP") -> list[dict]:
    """Each knot span's arrays (base64) as the page takes them."""
    pieces = []
    for piece in pieces_of(bip):
        k = len(piece.span.controls)
        if k > MAX_CONTROLS:
            raise InvalidParameter(f"the viewer's shader takes at most {MAX_CONTROLS} active controls per span, "
                                   f"{label} has {k}; use a B-spline basis of lower degree "
                                   f"(--basis bspline --degree 3, or basis='bspline')")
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


def _part_data(name: str, comp, part, fit_error: float) -> dict:
    """One component of an assembly as the page takes it."""
    lo, hi = domain_of(part)
    motion = comp.motion
    return {"name": name, "window": [float(comp.start), float(comp.end)], "basis": _basis(part, fit_error),
            "domain": [lo, hi], "controls": _controls(part),
            "kind": "exact convex" if part.exact else "AGREL surface",
            "closed": all(p.structure.closed for p in pieces_of(part)),
            "motion": None if motion is None else {
                "times": motion.times.tolist(), "translations": motion.translations.tolist(),
                "rotations": motion.rotations.tolist(), "pivot": motion.pivot.tolist()},
            "pieces": _pieces(part, f"component {name!r}")}


def _assembly_data(asm, title: str, duration: float, fit_error: float) -> dict:
    parts = [_part_data(name, comp, part, fit_error) for name, comp, part in zip(asm.names, asm.components, asm.bips)]
    _warn_sampled({p["name"]: (part.basis, p["basis"]) for p, part in zip(parts, asm.bips)})
    boxes = np.stack([_moved_bounds(bounds_of(part), comp.motion) for part, comp in zip(asm.bips, asm.components)])
    bounds = np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
    return {"title": title, "domain": [0.0, 1.0], "duration": duration, "kind": "assembly",
            "closed": all(p["closed"] for p in parts), "bounds": bounds.tolist(),
            "camera": default_camera(asm, bounds=bounds).to_dict(), "parts": parts}


def _bip_data(bip, title: str, duration: float, offsets, fit_error: float) -> dict:
    pieces = _pieces(bip)
    basis = _basis(bip, fit_error)
    _warn_sampled({title: (bip.basis, basis)})
    lo, hi = domain_of(bip)
    return {"title": title, "basis": basis, "domain": [lo, hi], "duration": duration,
            "kind": "exact convex" if bip.exact else "AGREL surface",
            "closed": all(p.structure.closed for p in pieces_of(bip)),
            "controls": _controls(bip), "controlMeshes": _control_meshes(bip),
            "controlBounds": [[c.vertices.min(axis=0).tolist(), c.vertices.max(axis=0).tolist()]
                              for c in bip.controls],
            "offsets": None if offsets is None else np.asarray(offsets, dtype=float).tolist(),
            "bounds": bounds_of(bip).tolist(), "camera": default_camera(bip).to_dict(), "pieces": pieces}


def viewer_data(bip, title: str = "bipcad", duration: float = 4.0, offsets=None, fit_error: float = 1e-6) -> dict:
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
    fit_error : float
        Largest weight error of the keys sent for a basis the page does not evaluate
        (not Bernstein or B-spline: a user's own); a :class:`SampledWeightsWarning` when
        they are sampled (weights that are not polynomials of degree <= 3).
    """
    if has_parts(bip):
        return _assembly_data(bip, title, duration, fit_error)
    return _bip_data(bip, title, duration, offsets, fit_error)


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


def to_html(bip, title: str = "bipcad", duration: float = 4.0, offsets=None, *, fit_error: float = 1e-6) -> str:
    """The viewer page of a BIP, PiecewiseBIP or Assembly, as one string (``fit_error``: :func:`viewer_data`)."""
    return page_html(viewer_data(bip, title, duration, offsets, fit_error), title)


def write_html(bip, path, title: str | None = None, duration: float = 4.0, *, fit_error: float = 1e-6) -> str:
    """Write :func:`to_html` of a BIP, PiecewiseBIP or Assembly to ``path`` atomically; returns the path."""
    path = os.fspath(path)
    text = to_html(bip, title or os.path.splitext(os.path.basename(path))[0] or "bipcad", duration,
                   fit_error=fit_error)
    write_atomically(path, text)
    return path


