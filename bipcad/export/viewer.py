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

An :class:`~bipcad.assembly.Assembly` (several BIPs on one clock) embeds a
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

from ..bases import Bernstein, BSpline
from ..errors import InvalidParameter
from ..files import write_atomically
from ._common import bounds_of, default_camera, domain_of, flat_piece, pieces_of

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


def viewer_data(bip, title: str = "bipcad", duration: float = 4.0) -> dict:
    """The JSON the page embeds.

    Parameters
    ----------
    bip : BIP, PiecewiseBIP or Assembly
        An :class:`~bipcad.assembly.Assembly` gives ``domain`` [0, 1] (the
        shared time) and a ``parts`` list, per component its ``name``,
        ``window``, ``basis``, ``domain``, ``controls``, ``kind``, ``closed``
        and ``pieces``; ``bounds`` and ``camera`` cover every part at every
        time. A single BIP gives ``basis``, ``controls`` and ``pieces`` at the
        top level instead.
    title : str
    duration : float
        Seconds the play button takes over the whole domain.
    """
    from ..assembly import Assembly

    if isinstance(bip, Assembly):
        parts = []
        for name, comp, part in zip(bip.names, bip.components, bip.bips):
            lo, hi = domain_of(part)
            parts.append({"name": name, "window": [float(comp.start), float(comp.end)], "basis": _basis(part),
                          "domain": [lo, hi], "controls": _controls(part),
                          "kind": "exact convex" if part.exact else "AGREL surface",
                          "closed": all(p.structure.closed for p in pieces_of(part)),
                          "pieces": _pieces(part, f"component {name!r}")})
        boxes = np.stack([bounds_of(part) for part in bip.bips])
        bounds = np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
        return {"title": title, "domain": [0.0, 1.0], "duration": duration, "kind": "assembly",
                "closed": all(p["closed"] for p in parts), "bounds": bounds.tolist(),
                "camera": default_camera(bip, bounds=bounds).to_dict(), "parts": parts}
    pieces = _pieces(bip)
    lo, hi = domain_of(bip)
    return {"title": title, "basis": _basis(bip), "domain": [lo, hi], "duration": duration,
            "kind": "exact convex" if bip.exact else "AGREL surface",
            "closed": all(p.structure.closed for p in pieces_of(bip)),
            "controls": _controls(bip),
            "bounds": bounds_of(bip).tolist(), "camera": default_camera(bip).to_dict(), "pieces": pieces}


def to_html(bip, title: str = "bipcad", duration: float = 4.0) -> str:
    """The viewer page of a BIP, PiecewiseBIP or Assembly, as one string."""
    data = json.dumps(viewer_data(bip, title, duration), separators=(",", ":"))
    data = data.replace("</", "<\\/")  # nothing in the JSON may close the script element
    return (_PAGE.replace("%%TITLE%%", html.escape(title)).replace("%%DATA%%", data)
            .replace("%%SCRIPT%%", _SCRIPT))


def write_html(bip, path, title: str | None = None, duration: float = 4.0) -> str:
    """Write :func:`to_html` of a BIP, PiecewiseBIP or Assembly to ``path`` atomically; returns the path."""
    path = os.fspath(path)
    text = to_html(bip, title or os.path.splitext(os.path.basename(path))[0] or "bipcad", duration)
    write_atomically(path, text)
    return path


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>%%TITLE%% - bipcad BIP viewer</title>
<style>
  html, body { margin: 0; height: 100%; overflow: hidden; background: #ffffff; font: 14px sans-serif; color: #222; }
  #view { position: absolute; left: 0; top: 0; right: 0; bottom: 48px; }
  #view canvas { width: 100%; height: 100%; display: block; touch-action: none; cursor: grab; }
  #bar { position: absolute; left: 0; right: 0; bottom: 0; height: 48px; display: flex; align-items: center;
         gap: 12px; padding: 0 12px; box-sizing: border-box; background: #eceff3; border-top: 1px solid #ccd; }
  #bar input[type=range] { flex: 1; }
  #bar button { width: 72px; height: 30px; }
  #tval { width: 84px; font-variant-numeric: tabular-nums; }
  #msg { color: #555; white-space: nowrap; overflow: hidden; text-overflow: ellipsis; max-width: 40%; }
</style>
</head>
<body>
<div id="view"><canvas id="canvas"></canvas></div>
<div id="bar">
  <button id="play" type="button">Play</button>
  <input id="t" type="range" min="0" max="1000" step="1" value="0" aria-label="t">
  <span id="tval">t = 0.000</span>
  <button id="reset" type="button">Camera</button>
  <span id="msg"></span>
</div>
<script type="application/json" id="bip-data">%%DATA%%</script>
<script>
%%SCRIPT%%
</script>
</body>
</html>
"""

_SCRIPT = r"""
(function () {
  "use strict";
  var api = { ready: false, error: null };
  window.bipcad = api;
  var DATA = JSON.parse(document.getElementById("bip-data").textContent);
  var canvas = document.getElementById("canvas");
  var msg = document.getElementById("msg");
  var slider = document.getElementById("t");
  var tval = document.getElementById("tval");
  var playButton = document.getElementById("play");
  var lo = DATA.domain[0], hi = DATA.domain[1];

  function fail(text) { api.error = text; msg.textContent = text; throw new Error(text); }

  function decode(s, Type) {
    var bin = atob(s), u8 = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
    return new Type(u8.buffer);
  }

  // ------------------------------------------------------------ the basis
  function bernstein(t, n) {            // degree n, by the de Casteljau recurrence
    var w = [1];
    for (var j = 1; j <= n; j++) {
      var next = new Array(j + 1);
      for (var i = 0; i <= j; i++) {
        next[i] = (i < j ? (1 - t) * w[i] : 0) + (i > 0 ? t * w[i - 1] : 0);
      }
      w = next;
    }
    return w;
  }
  function bspline(t, p, k, n) {         // Cox-de Boor, as bipcad.bases.bspline_basis
    var s = -1, i;
    if (t >= k[n]) { for (i = n - 1; i >= p; i--) if (k[i] < k[i + 1]) { s = i; break; } }
    else { for (i = p; i < n; i++) if (k[i] <= t && t < k[i + 1]) s = i; }
    var out = new Array(n).fill(0);
    if (s < 0) return out;
    var N = [1], left = [0], right = [0];
    for (var j = 1; j <= p; j++) {
      left[j] = t - k[s + 1 - j]; right[j] = k[s + j] - t;
      var saved = 0;
      for (var r = 0; r < j; r++) {
        var d = right[r + 1] + left[j - r];
        var temp = d !== 0 ? N[r] / d : 0;
        N[r] = saved + right[r + 1] * temp;
        saved = left[j - r] * temp;
      }
      N[j] = saved;
    }
    for (i = 0; i <= p; i++) out[s - p + i] = N[i];
    return out;
  }
  function basisWeights(b, t) {          // all controls of one BIP
    return b.name === "bezier" ? bernstein(t, b.n - 1) : bspline(t, b.degree, b.knots, b.n);
  }
  function pieceAt(part, t) {            // a knot belongs to the span on its right
    var pieces = part.pieces;
    for (var i = 0; i < pieces.length; i++) if (t < pieces[i].stop) return pieces[i];
    return pieces[pieces.length - 1];
  }
  function localTime(part, tau) {        // as bipcad.assembly.Component.local_time, onto the part's domain
    if (!part.window) return tau;        // a single BIP: its own t
    var s = part.window[0], e = part.window[1], u = Math.min(1, Math.max(0, (tau - s) / (e - s)));
    return part.domain[0] + u * (part.domain[1] - part.domain[0]);
  }
  function partWeights(part, tau) { return basisWeights(part.basis, localTime(part, tau)); }
  function weights(tau) {                // a single BIP: all its weights; an assembly: a list, per part
    return assembly ? parts.map(function (part) { return partWeights(part, tau); }) : partWeights(parts[0], tau);
  }

  // ---------------------------------------------------------------- math
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function unit(a) { var l = Math.sqrt(dot(a, a)); return [a[0] / l, a[1] / l, a[2] / l]; }
  function lookAt(eye, target, up) {     // row-major, as bipcad.export._common.look_at
    var f = unit(sub(target, eye)), s = unit(cross(f, up)), u = cross(s, f);
    return [[s[0], s[1], s[2], -dot(s, eye)], [u[0], u[1], u[2], -dot(u, eye)],
            [-f[0], -f[1], -f[2], dot(f, eye)], [0, 0, 0, 1]];
  }
  function perspective(fov, aspect, near, far) {
    var f = 1 / Math.tan(fov * Math.PI / 360);
    return [[f / aspect, 0, 0, 0], [0, f, 0, 0],
            [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)], [0, 0, -1, 0]];
  }
  function columnMajor(m) {
    var out = new Float32Array(16);
    for (var r = 0; r < 4; r++) for (var c = 0; c < 4; c++) out[c * 4 + r] = m[r][c];
    return out;
  }

  // -------------------------------------------------------------- camera
  var cam0 = DATA.camera, cam = {};
  function fitDistance(aspect) {         // as bipcad.export._common.fit_distance
    var b = DATA.bounds, az = cam0.azimuth * Math.PI / 180, el = cam0.elevation * Math.PI / 180;
    var back = [Math.cos(el) * Math.cos(az), Math.cos(el) * Math.sin(az), Math.sin(el)];
    var right = unit(cross([-back[0], -back[1], -back[2]], [0, 0, 1]));
    var up = cross(right, [-back[0], -back[1], -back[2]]);
    var ty = Math.tan(cam0.fov * Math.PI / 360), tx = ty * aspect, d = 0;
    for (var i = 0; i < 8; i++) {
      var c = [0, 1, 2].map(function (a) { return (((i >> a) & 1) ? b[1][a] : b[0][a]) - (b[0][a] + b[1][a]) / 2; });
      d = Math.max(d, Math.max(Math.abs(dot(c, right)) / tx, Math.abs(dot(c, up)) / ty) + dot(c, back));
    }
    return Math.max(d * 1.06, 1e-9);
  }
  function resetCamera() {               // fitted to the canvas: deterministic for a given size
    resize();
    var d = fitDistance(canvas.width / canvas.height);
    cam = { target: cam0.target.slice(), distance: d, azimuth: cam0.azimuth, elevation: cam0.elevation,
            fov: cam0.fov, near: d / 50, far: d * 10, fitted: d };
  }
  function eye() {
    var az = cam.azimuth * Math.PI / 180, el = cam.elevation * Math.PI / 180;
    return [cam.target[0] + cam.distance * Math.cos(el) * Math.cos(az),
            cam.target[1] + cam.distance * Math.cos(el) * Math.sin(az),
            cam.target[2] + cam.distance * Math.sin(el)];
  }
  function matrices() {
    var w = canvas.width, h = canvas.height;
    return { view: lookAt(eye(), cam.target, [0, 0, 1]), proj: perspective(cam.fov, w / h, cam.near, cam.far),
             width: w, height: h };
  }

  // --------------------------------------------------------------- WebGL
  var opts = { antialias: true, preserveDrawingBuffer: true, alpha: false };
  var gl = canvas.getContext("webgl2", opts) || canvas.getContext("webgl", opts);
  if (!gl) fail("this browser gives no WebGL context");
  var uint32 = (typeof WebGL2RenderingContext !== "undefined" && gl instanceof WebGL2RenderingContext) ||
               !!gl.getExtension("OES_element_index_uint");
  var maxAttribs = gl.getParameter(gl.MAX_VERTEX_ATTRIBS);

  function compile(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) fail("shader: " + gl.getShaderInfoLog(s));
    return s;
  }
  var programs = {};
  function program(K) {                  // one per number of active controls
    if (programs[K]) return programs[K];
    if (K + 1 > maxAttribs) fail("this GPU takes " + maxAttribs + " vertex attributes; the BIP needs " + (K + 1));
    var decl = "", sum = "vec3(0.0)";
    for (var k = 0; k < K; k++) { decl += "attribute vec3 p" + k + ";\n"; sum += " + w[" + k + "] * p" + k; }
    var vs = "precision highp float;\n" + decl +
      "attribute vec3 normal;\nuniform float w[" + K + "];\nuniform mat4 view, proj;\nvarying vec3 vn;\n" +
      "void main() {\n  vec3 p = " + sum + ";\n  vn = normal;\n  gl_Position = proj * view * vec4(p, 1.0);\n}\n";
    var fs = "precision mediump float;\nvarying vec3 vn;\nuniform vec3 light, fill, color;\n" +
      "void main() {\n  vec3 n = normalize(gl_FrontFacing ? vn : -vn);\n" +
      "  float d = 0.62 * max(dot(n, light), 0.0) + 0.18 * max(dot(n, fill), 0.0);\n" +
      "  gl_FragColor = vec4(color * (0.28 + d), 1.0);\n}\n";
    var prog = gl.createProgram();
    gl.attachShader(prog, compile(gl.VERTEX_SHADER, vs));
    gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, fs));
    for (k = 0; k < K; k++) gl.bindAttribLocation(prog, k, "p" + k);
    gl.bindAttribLocation(prog, K, "normal");
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) fail("program: " + gl.getProgramInfoLog(prog));
    var u = { prog: prog, w: gl.getUniformLocation(prog, "w"), view: gl.getUniformLocation(prog, "view"),
              proj: gl.getUniformLocation(prog, "proj"), light: gl.getUniformLocation(prog, "light"),
              fill: gl.getUniformLocation(prog, "fill"), color: gl.getUniformLocation(prog, "color") };
    programs[K] = u;
    return u;
  }
  function buffer(target, array) {
    var b = gl.createBuffer();
    gl.bindBuffer(target, b); gl.bufferData(target, array, gl.STATIC_DRAW);
    return b;
  }

  function makePiece(p) {
    var K = p.controls.length, L = p.corners;
    var pts = decode(p.points, Float32Array), idx = decode(p.triangles, Uint32Array), type = gl.UNSIGNED_INT;
    if (!uint32) {
      if (L > 65536) fail("this WebGL has no 32-bit indices and the BIP has " + L + " corners");
      idx = new Uint16Array(idx); type = gl.UNSIGNED_SHORT;
    }
    var attrs = [];
    for (var k = 0; k < K; k++) attrs.push(buffer(gl.ARRAY_BUFFER, pts.subarray(k * L * 3, (k + 1) * L * 3)));
    return { start: p.start, stop: p.stop, controls: p.controls, K: K, attrs: attrs,
             normals: buffer(gl.ARRAY_BUFFER, decode(p.normals, Float32Array)),
             index: buffer(gl.ELEMENT_ARRAY_BUFFER, idx), count: p.indices, type: type, prog: program(K) };
  }
  // a single BIP is one part without a window (its own t); an assembly's parts each run over their window
  var assembly = !!DATA.parts;
  var parts = (assembly ? DATA.parts : [{ name: DATA.title, basis: DATA.basis, domain: DATA.domain,
                                          controls: DATA.controls, pieces: DATA.pieces }]).map(function (d) {
    return { name: d.name, window: d.window || null, basis: d.basis, domain: d.domain, controls: d.controls,
             pieces: d.pieces.map(makePiece) };
  });
  var nPieces = parts.reduce(function (n, part) { return n + part.pieces.length; }, 0);

  // ---------------------------------------------------------------- draw
  var t = lo;
  function resize() {
    var dpr = window.devicePixelRatio || 1;
    var w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  }
  function draw() {
    resize();
    var m = matrices(), e = eye();
    var back = unit(sub(e, cam.target)), right = unit(cross(back, [0, 0, 1])), up = cross(right, back);
    var light = unit([back[0] + 0.5 * up[0] - 0.4 * right[0], back[1] + 0.5 * up[1] - 0.4 * right[1],
                      back[2] + 0.5 * up[2] - 0.4 * right[2]]);
    var fill = unit([back[0] - up[0] + right[0], back[1] - up[1] + right[1], back[2] - up[2] + right[2]]);
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(1, 1, 1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    for (var i = 0; i < parts.length; i++) {  // every part at its own t
      var local = localTime(parts[i], t), p = pieceAt(parts[i], local), all = basisWeights(parts[i].basis, local);
      var u = p.prog;
      gl.useProgram(u.prog);
      gl.uniform1fv(u.w, new Float32Array(p.controls.map(function (c) { return all[c]; })));
      gl.uniformMatrix4fv(u.view, false, columnMajor(m.view));
      gl.uniformMatrix4fv(u.proj, false, columnMajor(m.proj));
      gl.uniform3fv(u.light, light); gl.uniform3fv(u.fill, fill);
      gl.uniform3fv(u.color, [0.80, 0.52, 0.28]);
      for (var k = 0; k < p.K; k++) {
        gl.bindBuffer(gl.ARRAY_BUFFER, p.attrs[k]);
        gl.enableVertexAttribArray(k);
        gl.vertexAttribPointer(k, 3, gl.FLOAT, false, 0, 0);
      }
      gl.bindBuffer(gl.ARRAY_BUFFER, p.normals);
      gl.enableVertexAttribArray(p.K);
      gl.vertexAttribPointer(p.K, 3, gl.FLOAT, false, 0, 0);
      for (k = p.K + 1; k < maxAttribs; k++) gl.disableVertexAttribArray(k);
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, p.index);
      gl.drawElements(gl.TRIANGLES, p.count, p.type, 0);
    }
    gl.finish();
    tval.textContent = "t = " + t.toFixed(3);
  }
  var pending = false;
  function redraw() { if (!pending) { pending = true; requestAnimationFrame(function () { pending = false; draw(); }); } }

  function setT(value) {
    var v = Math.min(hi, Math.max(lo, Number(value)));
    if (!isFinite(v)) v = lo;
    t = v;
    slider.value = String(Math.round((t - lo) / (hi - lo) * 1000));
    draw();
    if (assembly) return weights(t);     // per part, all its controls
    var all = weights(t);
    return pieceAt(parts[0], t).controls.map(function (c) { return all[c]; });
  }

  // ------------------------------------------------------------ controls
  var playing = false, last = 0;
  function frame(now) {
    if (!playing) return;
    var dt = last ? (now - last) / 1000 : 0;
    last = now;
    var next = t + dt / DATA.duration * (hi - lo);
    setT(next > hi ? lo + (next - hi) : next);
    requestAnimationFrame(frame);
  }
  function play() { if (!playing) { playing = true; last = 0; playButton.textContent = "Pause"; requestAnimationFrame(frame); } }
  function pause() { playing = false; playButton.textContent = "Play"; }
  playButton.addEventListener("click", function () { playing ? pause() : play(); });
  slider.addEventListener("input", function () { pause(); setT(lo + (hi - lo) * Number(slider.value) / 1000); });
  document.getElementById("reset").addEventListener("click", function () { resetCamera(); redraw(); });

  var drag = null;
  canvas.addEventListener("pointerdown", function (e) {
    drag = { x: e.clientX, y: e.clientY }; canvas.setPointerCapture(e.pointerId); canvas.style.cursor = "grabbing";
  });
  canvas.addEventListener("pointermove", function (e) {
    if (!drag) return;
    cam.azimuth -= (e.clientX - drag.x) * 0.4;
    cam.elevation = Math.max(-89, Math.min(89, cam.elevation + (e.clientY - drag.y) * 0.4));
    drag = { x: e.clientX, y: e.clientY };
    redraw();
  });
  function endDrag() { drag = null; canvas.style.cursor = "grab"; }
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    cam.distance = Math.max(cam.fitted * 0.05, Math.min(cam.fitted * 20, cam.distance * Math.exp(e.deltaY * 0.001)));
    redraw();
  }, { passive: false });
  canvas.addEventListener("dblclick", function () { resetCamera(); redraw(); });
  window.addEventListener("resize", function () {   // keep the orbit and the zoom, refit to the new aspect
    var z = cam.distance / cam.fitted;
    resize();
    cam.fitted = fitDistance(canvas.width / canvas.height);
    cam.distance = z * cam.fitted; cam.near = cam.fitted / 50; cam.far = cam.fitted * 10;
    redraw();
  });

  // ------------------------------------------------------------------ api
  api.setT = setT;
  api.getT = function () { return t; };
  api.weights = function (value) { return weights(Number(value)); };
  api.matrices = matrices;
  api.setCamera = function (c) { for (var key in c) cam[key] = c[key]; draw(); return matrices(); };
  api.resetCamera = function () { resetCamera(); draw(); return matrices(); };
  api.play = play;
  api.pause = pause;
  api.info = { title: DATA.title, kind: DATA.kind, domain: DATA.domain,
               controls: assembly ? parts.map(function (part) { return part.controls; }) : DATA.controls,
               pieces: nPieces, corners: [].concat.apply([], (assembly ? DATA.parts : [DATA]).map(function (d) {
                 return d.pieces.map(function (p) { return p.corners; }); })),
               webgl: gl.getParameter(gl.VERSION), maxAttribs: maxAttribs };
  if (assembly) {
    api.info.parts = parts.map(function (part) { return part.name; });
    api.info.windows = parts.map(function (part) { return part.window; });
  }
  document.title = DATA.title + " - " + DATA.kind + " - bipcad BIP viewer";
  msg.textContent = DATA.title + ": " + DATA.kind + ", " + (assembly ? parts.map(function (part) {
    return part.name + " [" + part.window[0] + ", " + part.window[1] + "]"; }).join(", ") :
    DATA.controls.join(" \u2192 "));
  resetCamera();
  setT(lo);
  api.ready = true;
})();
"""
