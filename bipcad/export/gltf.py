"""A BIP (or an assembly of BIPs) as glTF 2.0 binary (``.glb``) whose animation the GPU performs.

The paper's section 3 evaluates a frame as ``sum_k w_k(t) p_k`` per vertex,
with the referenced control points ``p_k`` fixed at build time. That is
exactly glTF's morph targets:

* one mesh (per knot span); base ``POSITION`` = the first active control's
  referenced points, one morph target per active control holding
  ``p_k - base`` (the first target is zero). The weights sum to one, so
  ``base + sum_k w_k (p_k - base) = sum_k w_k p_k``;
* ``NORMAL`` constant per face (paper section 2: they never change), so the
  vertices are unshared per face and no target carries normals;
* an animation of the node's ``weights`` with ``CUBICSPLINE`` interpolation:
  keys (in-tangent, value, out-tangent) at the ends of the span with the
  derivatives as tangents reproduce a polynomial of degree <= 3 exactly (the
  Hermite form of a cubic). Bezier curves of degree > 3, B-splines of
  degree > 3 and a user's basis whose weights are not polynomials
  (``degree_on`` None) are sampled with more keys (within ``fit_error``): a
  warning, and ``asset.extras.bipcad.sampled = true``.

A B-spline BIP has one BIP per knot span, with different vertices; each span
is its own node and mesh, shown while ``t`` is in its span by a ``STEP``
animation of the node's scale (1 inside, 0 outside).

The parameter domain (``[0, 1]`` for Bezier) maps to animation time
``[0, duration]`` seconds. Written with ``struct`` and ``json`` only.

An :class:`~bipcad.exact.assembly.Assembly` (several BIPs on one clock) gives one
node and mesh (per knot span) per component, named by the component. The
shared time ``tau`` in [0, 1] maps to ``[0, duration]``, so a component's
domain maps to its window ``[start * duration, end * duration]``; before it
its weights are held at their first values (the component is its first
control), after it at their last. CUBICSPLINE keys store separate in- and
out-tangents: keys at time 0 and ``duration`` with zero tangents, and at the
window's ends a zero tangent outside, the real slope (per second of the
window) inside, keep every curve exactly the component's basis at its own
``t`` and constant outside the window. A B-spline component's span
visibility (``STEP`` scale) is mapped the same way. ``asset.extras.bipcad``
lists the ``components`` (name, window, controls, basis, domain, spans, nodes).
"""
from __future__ import annotations

import json
import os
import struct
import warnings
from dataclasses import dataclass

import numpy as np

from bipcad.core.errors import InvalidParameter
from bipcad.io.transactions import write_atomically
from bipcad.export._common import (SampledWeightsWarning, domain_of, flat_piece, has_parts, piece_degree,
                                   pieces_of, weight_keys)

__all__ = ["to_glb", "write_glb", "read_glb", "accessor", "SampledWeightsWarning"]

_FLOAT, _UINT16, _UINT32 = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FIT_ERROR = 1e-6  # to_glb's default fit_error


class _Builder:
    def __init__(self):
        self.blob = bytearray()
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, kind: str, target: int | None = None, minmax: bool = False) -> int:
        """Append ``array`` (C order) as one bufferView and one accessor; returns the accessor index."""
        arr = np.ascontiguousarray(array)
        ctype = {np.dtype("<f4"): _FLOAT, np.dtype("<u2"): _UINT16, np.dtype("<u4"): _UINT32}[arr.dtype]
        while len(self.blob) % 4:
            self.blob.append(0)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": arr.nbytes}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        self.blob += arr.tobytes()
        count = arr.shape[0]
        acc = {"bufferView": len(self.views) - 1, "componentType": ctype, "count": int(count), "type": kind}
        if minmax:
            flat = arr.reshape(count, -1)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


@dataclass(frozen=True)
class _Clock:
    """Where a BIP's parameter ``t`` falls in animation seconds.

    ``window`` None: the domain ``(lo, hi)`` on ``[0, duration]``. Otherwise ``(start, end)``
    of an assembly's shared time: the domain maps to ``[start * duration, end * duration]``.
    """

    lo: float
    hi: float
    duration: float
    window: tuple | None = None

    @property
    def scale(self) -> float:
        """Seconds per unit of ``t``."""
        s, e = (0.0, 1.0) if self.window is None else self.window
        return self.duration * (e - s) / (self.hi - self.lo)

    def seconds(self, t) -> np.ndarray:
        if self.window is None:
            return (np.asarray(t, dtype=float) - self.lo) * self.scale
        s, e = self.window  # exactly start * duration and end * duration at the ends of the domain
        u = (np.asarray(t, dtype=float) - self.lo) / (self.hi - self.lo)
        return self.duration * ((1 - u) * s + u * e)


def _add_mesh(b: _Builder, piece, label: str, names: list, weights0) -> dict:
    """One piece's flat-shaded primitive: base positions (the first active control's
    points), constant normals, one morph target per active control."""
    flat = flat_piece(piece)
    base = flat.points[0]
    use16 = len(base) < 65536
    index = b.add(flat.triangles.astype("<u2" if use16 else "<u4").reshape(-1), "SCALAR", _ELEMENT_ARRAY_BUFFER)
    pos = b.add(base.astype("<f4"), "VEC3", _ARRAY_BUFFER, minmax=True)
    nrm = flat.normals / np.linalg.norm(flat.normals, axis=1, keepdims=True)
    nor = b.add(nrm.astype("<f4"), "VEC3", _ARRAY_BUFFER)
    targets = [{"POSITION": b.add((p - base).astype("<f4"), "VEC3", _ARRAY_BUFFER, minmax=True)}
               for p in flat.points]
    return {"name": label,
            "primitives": [{"attributes": {"POSITION": pos, "NORMAL": nor}, "indices": index, "material": 0,
                            "mode": 4, "targets": targets}],
            "weights": [float(w) for w in weights0],
            "extras": {"targetNames": [names[c] for c in piece.span.controls]}}


def _add_weights(b: _Builder, doc: dict, keys, clock: _Clock, node: int, label: str) -> None:
    """The node's ``weights`` as a CUBICSPLINE sampler: per key in-tangents (K), values (K),
    out-tangents (K), tangents per second; an assembly's part held constant outside its window."""
    times = clock.seconds(keys.times)
    tang = keys.slopes / clock.scale
    if clock.window is None:
        out = np.stack([tang, keys.values, tang], axis=1).reshape(-1)
    else:
        times, out = _held(times, keys.values, tang, clock.duration, label)
    t_acc = b.add(times.astype("<f4"), "SCALAR", minmax=True)
    doc["samplers"].append({"input": t_acc, "output": b.add(out.astype("<f4"), "SCALAR"),
                            "interpolation": "CUBICSPLINE"})
    doc["channels"].append({"sampler": len(doc["samplers"]) - 1, "target": {"node": node, "path": "weights"}})


def _add_visibility(b: _Builder, doc: dict, piece, j: int, last: bool, clock: _Clock, node: int) -> None:
    """A knot span's node shown while ``t`` is in its span (a STEP sampler of its scale): a knot
    belongs to the span on its right; the first span from time 0 on (an assembly's part is its
    first control before its window)."""
    start = 0.0 if j == 0 else float(clock.seconds(piece.span.start))
    stop = float(clock.seconds(piece.span.stop))
    vis_t, vis_v = ([0.0], [0.0]) if start > 0 else ([], [])
    vis_t.append(start), vis_v.append(1.0)
    if not last:
        vis_t.append(stop), vis_v.append(0.0)
    s_in = b.add(np.array(vis_t, dtype="<f4"), "SCALAR", minmax=True)
    s_out = b.add(np.repeat(np.array(vis_v, dtype="<f4"), 3).reshape(-1, 3), "VEC3")
    doc["samplers"].append({"input": s_in, "output": s_out, "interpolation": "STEP"})
    doc["channels"].append({"sampler": len(doc["samplers"]) - 1, "target": {"node": node, "path": "scale"}})


def _degree(pieces) -> int | None:
    """The highest degree of the pieces' weights; None when some are not polynomials."""
    degrees = [piece_degree(p) for p in pieces]
    return None if None in degrees else max(degrees)


def _add_bip(b: _Builder, doc: dict, bip, label: str, fit_error: float, duration: float, window=None) -> dict:
    """Append one BIP's nodes, meshes and animation samplers and channels to ``doc``.

    ``window`` None: the BIP alone, its domain on ``[0, duration]``. Otherwise
    ``(start, end)`` of an assembly's shared time: the domain maps to
    ``[start * duration, end * duration]``, and every curve is held constant
    from time 0 and up to ``duration`` outside its keys (keys there with zero
    tangents; the first and last real keys' outer tangents zero).

    Returns the BIP's ``spans`` and ``nodes`` (indices), whether its weights
    were sampled, the largest weight error, whether it is closed and its degree.
    """
    nodes = doc["nodes"]
    pieces = pieces_of(bip)
    clock = _Clock(*domain_of(bip), duration, None if window is None else tuple(float(x) for x in window))
    names = [c.name or f"control {i}" for i, c in enumerate(bip.controls)]
    sampled, worst, first = False, 0.0, len(nodes)
    for j, piece in enumerate(pieces):
        keys = weight_keys(piece, fit_error)
        sampled, worst = sampled or not keys.exact, max(worst, keys.max_error)
        doc["meshes"].append(_add_mesh(b, piece, f"{label} span {j}" if len(pieces) > 1 else label, names,
                                       keys.values[0]))
        node = {"name": doc["meshes"][-1]["name"], "mesh": len(doc["meshes"]) - 1}
        _add_weights(b, doc, keys, clock, len(nodes), label)
        if len(pieces) > 1:
            _add_visibility(b, doc, piece, j, j == len(pieces) - 1, clock, len(nodes))
            if j > 0:
                node["scale"] = [0.0, 0.0, 0.0]  # the static scene shows the first span
        nodes.append(node)
    return {"spans": [[p.span.start, p.span.stop, list(p.span.controls)] for p in pieces],
            "nodes": list(range(first, len(nodes))), "sampled": bool(sampled), "max_weight_error": worst,
            "closed": all(p.structure.closed for p in pieces), "degree": _degree(pieces)}


def _add_motion(b: _Builder, doc: dict, motion, label: str, children: list, duration: float) -> list:
    """A part's rigid motion as two nodes over its span nodes: a pivot node (translation
    ``-pivot``) and a motion node whose translation (``pivot + T``) and rotation are
    animated by LINEAR samplers (glTF slerps the rotations, as :class:`bipcad.Motion`
    does). Returns the part's root nodes (the span nodes themselves without a motion)."""
    if motion is None:
        return list(children)
    nodes, samplers, channels = doc["nodes"], doc["samplers"], doc["channels"]
    nodes.append({"name": f"{label} pivot", "translation": [float(-x) for x in motion.pivot],
                  "children": list(children)})
    moves = motion.translations + motion.pivot
    node = {"name": f"{label} motion", "translation": [float(x) for x in moves[0]],
            "rotation": [float(x) for x in motion.rotations[0]], "children": [len(nodes) - 1]}
    nodes.append(node)
    t_acc = b.add((motion.times * duration).astype("<f4"), "SCALAR", minmax=True)
    for path, values, kind in (("translation", moves, "VEC3"), ("rotation", motion.rotations, "VEC4")):
        samplers.append({"input": t_acc, "output": b.add(values.astype("<f4"), kind), "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": len(nodes) - 1, "path": path}})
    return [len(nodes) - 1]


def _held(times, values, tangents, duration: float, label: str) -> tuple[np.ndarray, np.ndarray]:
    """An assembly part's keys held constant outside them: a key at time 0 (and at
    ``duration``) with the first (last) values and zero tangents, and zero outer
    tangents on the first and last real keys. Returns (times, CUBICSPLINE output)."""
    tin, tout = tangents.copy(), tangents.copy()
    values = np.asarray(values, dtype=float)
    t32 = times.astype("<f4")
    zero = np.zeros((1, values.shape[1]))
    if t32[0] > 0:
        times, values = np.r_[0.0, times], np.r_[values[:1], values]
        tin[0] = 0.0
        tin, tout = np.r_[zero, tin], np.r_[zero, tout]
    if t32[-1] < np.float32(duration):
        times, values = np.r_[times, float(duration)], np.r_[values, values[-1:]]
        tout[-1] = 0.0
        tin, tout = np.r_[tin, zero], np.r_[tout, zero]
    if not (np.diff(times.astype("<f4")) > 0).all():
        raise InvalidParameter(f"the window of {label!r} is too narrow for its keyframes in float32 seconds "
                         f"(duration {duration:g}); widen its window (Component start and end), or lengthen "
                               f"the animation (write_glb(..., duration=...))")
    return times, np.stack([tin, values, tout], axis=1).reshape(-1)


def _sampled_note(basis, degree) -> str:
    return f"{basis!r}, degree {degree}" if degree is not None else f"{basis!r}, not polynomial"


def _assembly_scene(b: _Builder, doc: dict, asm, fit_error: float, duration: float) -> tuple[list, dict, bool]:
    """Every component's nodes (each on its window, moved by its motion); returns (roots,
    ``asset.extras.bipcad``, closed)."""
    parts, roots = [], []
    for label, comp, part in zip(asm.names, asm.components, asm.bips):
        added = _add_bip(b, doc, part, label, fit_error, duration, (comp.start, comp.end))
        parts.append((label, comp, part, added))
        roots += _add_motion(b, doc, comp.motion, label, added["nodes"], duration)
    sampled = [f"{label} ({_sampled_note(part.basis, added['degree'])})"
               for label, _, part, added in parts if added["sampled"]]
    worst = max(added["max_weight_error"] for *_, added in parts)
    extras = {
        "components": [{"name": label, "window": [float(comp.start), float(comp.end)],
                        "controls": [c.name or f"control {i}" for i, c in enumerate(part.controls)],
                        "basis": part.basis.describe(), "domain": list(domain_of(part)),
                        "kind": "exact convex" if part.exact else "AGREL surface",
                        "spans": added["spans"], "nodes": added["nodes"]} for label, comp, part, added in parts],
        "domain": [0.0, 1.0], "duration": duration, "kind": "assembly",
        "sampled": bool(sampled), "max_weight_error": worst,
        "time": "animation seconds = tau * duration; a component's t = domain[0] + clip((tau - window[0]) / "
                "(window[1] - window[0]), 0, 1) * (domain[1] - domain[0])"}
    if sampled:
        warnings.warn(f"the weight curves of {', '.join(sampled)} are not piecewise cubic: the glTF "
                      f"animation samples them (largest weight error {worst:.1e})", SampledWeightsWarning,
                      stacklevel=3)
    return roots, extras, all(added["closed"] for *_, added in parts)


def _bip_scene(b: _Builder, doc: dict, bip, name: str, fit_error: float, duration: float) -> tuple[list, dict, bool]:
    """One BIP's nodes; returns (roots, ``asset.extras.bipcad``, closed)."""
    added = _add_bip(b, doc, bip, name, fit_error, duration)
    worst = added["max_weight_error"]
    if added["sampled"]:
        warnings.warn(f"the weight curves are not piecewise cubic ({_sampled_note(bip.basis, added['degree'])}): "
                      f"the glTF animation samples them (largest weight error {worst:.1e})", SampledWeightsWarning,
                      stacklevel=3)
    lo, hi = domain_of(bip)
    extras = {"controls": [c.name or f"control {i}" for i, c in enumerate(bip.controls)],
              "basis": bip.basis.describe(), "domain": [lo, hi], "duration": duration,
              "kind": "exact convex" if bip.exact else "AGREL surface", "spans": added["spans"],
              "sampled": added["sampled"], "max_weight_error": worst,
              "time": "animation seconds = (t - domain[0]) / (domain[1] - domain[0]) * duration"}
    return added["nodes"], extras, added["closed"]


def _glb(b: _Builder, doc: dict, roots: list, extras: dict, closed: bool, name: str, color) -> bytes:
    """The glTF document around the scene's nodes and the buffer, as ``.glb`` bytes."""
    while len(b.blob) % 4:
        b.blob.append(0)
    gltf = {
        "asset": {"version": "2.0", "generator": "bipcad", "extras": {"bipcad": extras}},
        "scene": 0,
        "scenes": [{"name": name, "nodes": roots}],
        "nodes": doc["nodes"],
        "meshes": doc["meshes"],
        "materials": [{"name": "bip", "doubleSided": not closed,
                       "pbrMetallicRoughness": {"baseColorFactor": [float(c) for c in color], "metallicFactor": 0.0,
                                                "roughnessFactor": 0.6}}],
        "animations": [{"name": "morph", "samplers": doc["samplers"], "channels": doc["channels"]}],
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": len(b.blob)}],
    }
    text = json.dumps(gltf, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    total = 12 + 8 + len(text) + 8 + len(b.blob)
    return b"".join([struct.pack("<4sII", b"glTF", 2, total), struct.pack("<I4s", len(text), b"JSON"), text,
                     struct.pack("<I4s", len(b.blob), b"BIN\x00"), bytes(b.blob)])


def _fit_error(fit_error: float, tolerance: float | None) -> float:
    """``fit_error``, or its old name ``tolerance`` when that was given."""
    if tolerance is None:
        return fit_error
    if fit_error != _FIT_ERROR:
        raise InvalidParameter("give fit_error or its old name tolerance, not both")
    return tolerance


def to_glb(bip, duration: float = 2.0, fit_error: float = 1e-6, name: str = "bip",
           color=(0.80, 0.52, 0.28, 1.0), *, tolerance: float | None = None) -> bytes:
    """The ``.glb`` bytes of a BIP, PiecewiseBIP or Assembly (see the module docstring).

    Parameters
    ----------
    bip : BIP, PiecewiseBIP or Assembly
        An :class:`~bipcad.exact.assembly.Assembly` gives one node (per knot span) per
        component, named by the component, each animated over its window.
    duration : float
        Seconds of animation for the whole parameter domain (an assembly's
        shared time ``[0, 1]``).
    fit_error : float
        Largest weight error of the keyframes where the weights must be sampled (a basis
        of degree > 3, or one whose ``degree_on`` is None).
    name : str
        The scene's name (and a single BIP's mesh's).
    color : 4 floats
        The material's base colour (RGBA).
    tolerance : float, optional
        The old name of ``fit_error``, still accepted.

    Returns
    -------
    bytes : the binary glTF
    """
    if not duration > 0:
        raise InvalidParameter(f"duration must be positive, got {duration!r}")
    fit_error = _fit_error(fit_error, tolerance)
    b = _Builder()
    doc = {"nodes": [], "meshes": [], "samplers": [], "channels": []}
    if has_parts(bip):
        roots, extras, closed = _assembly_scene(b, doc, bip, fit_error, duration)
    else:
        roots, extras, closed = _bip_scene(b, doc, bip, name, fit_error, duration)
    return _glb(b, doc, roots, extras, closed, name, color)


def write_glb(bip, path, duration: float = 2.0, fit_error: float = 1e-6, name: str | None = None, *,
              tolerance: float | None = None) -> str:
    """Write :func:`to_glb` of a BIP, PiecewiseBIP or Assembly to ``path`` (atomically: a temporary file
    renamed). ``tolerance`` is the old name of ``fit_error``, still accepted. Returns the path."""
    path = os.fspath(path)
    data = to_glb(bip, duration, _fit_error(fit_error, tolerance),
                  name or os.path.splitext(os.path.basename(path))[0] or "bip")
    write_atomically(path, data)
    return path


def read_glb(data) -> tuple[dict, bytes]:
    """Split ``.glb`` bytes (or a path) into its JSON document and binary chunk."""
    if isinstance(data, (str, os.PathLike)):
        with open(data, "rb") as fh:
            data = fh.read()
    magic, version, total = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF" or version != 2:
        raise ValueError("not a glTF 2.0 binary")
    n, _ = struct.unpack_from("<I4s", data, 12)
    doc = json.loads(data[20:20 + n])
    blob = b""
    if 20 + n < total:
        m, _ = struct.unpack_from("<I4s", data, 20 + n)
        blob = data[28 + n:28 + n + m]
    return doc, blob


def accessor(doc: dict, blob: bytes, index: int) -> np.ndarray:
    """An accessor's data as a numpy array (count, components) (tightly packed views only)."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {_FLOAT: "<f4", _UINT16: "<u2", _UINT32: "<u4"}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    arr = np.frombuffer(blob, dtype=dtype, count=acc["count"] * width, offset=start)
    return arr.reshape(acc["count"], width) if width > 1 else arr
