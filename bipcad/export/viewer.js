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
  function bspline(t, p, k, n) {         // Cox-de Boor, as bipcad.core.bases.bspline_basis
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
  function keyWeights(b, t) {            // sampled keys, per span: cubic Hermite, as bipcad.export._common.hermite
    var spans = b.spans, s = spans[spans.length - 1], i, k;
    for (i = 0; i < spans.length; i++) if (t < spans[i].stop) { s = spans[i]; break; }
    var T = s.times, j = 0;
    while (j < T.length - 2 && t >= T[j + 1]) j++;
    var h = T[j + 1] - T[j], u = (t - T[j]) / h, u2 = u * u, u3 = u2 * u;
    var out = new Array(b.n).fill(0), v0 = s.values[j], v1 = s.values[j + 1], m0 = s.slopes[j], m1 = s.slopes[j + 1];
    for (k = 0; k < s.controls.length; k++) {
      out[s.controls[k]] = (2 * u3 - 3 * u2 + 1) * v0[k] + (u3 - 2 * u2 + u) * h * m0[k]
                         + (-2 * u3 + 3 * u2) * v1[k] + (u3 - u2) * h * m1[k];
    }
    return out;
  }
  function basisWeights(b, t) {          // all controls of one BIP
    if (b.name === "keys") return keyWeights(b, t);
    return b.name === "bezier" ? bernstein(t, b.n - 1) : bspline(t, b.degree, b.knots, b.n);
  }
  function pieceAt(part, t) {            // a knot belongs to the span on its right
    var pieces = part.pieces;
    for (var i = 0; i < pieces.length; i++) if (t < pieces[i].stop) return pieces[i];
    return pieces[pieces.length - 1];
  }
  function localTime(part, tau) {        // as bipcad.Component.local_time, onto the part's domain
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
  function mul(a, b) {                  // 4x4 row-major product
    var out = [];
    for (var r = 0; r < 4; r++) { out.push([]); for (var c = 0; c < 4; c++) {
      var v = 0; for (var k = 0; k < 4; k++) v += a[r][k] * b[k][c]; out[r].push(v); } }
    return out;
  }
  function slerp(q0, q1, u) {            // as bipcad.core.motion.slerp (keys stored the short way round)
    var d = Math.max(-1, Math.min(1, q0[0] * q1[0] + q0[1] * q1[1] + q0[2] * q1[2] + q0[3] * q1[3])), q;
    if (d > 1 - 1e-12) q = [0, 1, 2, 3].map(function (i) { return (1 - u) * q0[i] + u * q1[i]; });
    else { var th = Math.acos(d), s = Math.sin(th);
           q = [0, 1, 2, 3].map(function (i) { return (Math.sin((1 - u) * th) * q0[i] + Math.sin(u * th) * q1[i]) / s; }); }
    var l = Math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    return q.map(function (x) { return x / l; });
  }
  function motionMatrix(mo, tau) {       // as bipcad.Motion.matrix: R (x - pivot) + pivot + T
    var ts = mo.times, n = ts.length, T, q;
    if (tau <= ts[0]) { T = mo.translations[0]; q = mo.rotations[0]; }
    else if (tau >= ts[n - 1]) { T = mo.translations[n - 1]; q = mo.rotations[n - 1]; }
    else {
      var k = 0; while (tau >= ts[k + 1]) k++;
      var u = (tau - ts[k]) / (ts[k + 1] - ts[k]);
      T = [0, 1, 2].map(function (i) { return (1 - u) * mo.translations[k][i] + u * mo.translations[k + 1][i]; });
      q = slerp(mo.rotations[k], mo.rotations[k + 1], u);
    }
    var x = q[0], y = q[1], z = q[2], w = q[3], p = mo.pivot;
    var R = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
             [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
             [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]];
    return [0, 1, 2].map(function (r) {
      return [R[r][0], R[r][1], R[r][2], p[r] + T[r] - (R[r][0] * p[0] + R[r][1] * p[1] + R[r][2] * p[2])];
    }).concat([[0, 0, 0, 1]]);
  }
  function columnMajor(m) {
    var out = new Float32Array(16);
    for (var r = 0; r < 4; r++) for (var c = 0; c < 4; c++) out[c * 4 + r] = m[r][c];
    return out;
  }

  // -------------------------------------------------------------- camera
  var cam0 = DATA.camera, cam = {};
  function fitDistance(aspect, box, azimuth, elevation) {  // as bipcad.export._common.fit_distance
    var b = box || DATA.bounds;
    var az = (azimuth === undefined ? cam0.azimuth : azimuth) * Math.PI / 180;
    var el = (elevation === undefined ? cam0.elevation : elevation) * Math.PI / 180;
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
  // no MSAA: its single samples of the AGREL faces just below a flat top showed as shards there
  var opts = { antialias: false, preserveDrawingBuffer: true, alpha: false };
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
  function link(vs, fs, attributes) {    // a program whose attributes take locations 0, 1, ... in order
    var prog = gl.createProgram();
    gl.attachShader(prog, compile(gl.VERTEX_SHADER, vs));
    gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, fs));
    attributes.forEach(function (name, i) { gl.bindAttribLocation(prog, i, name); });
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) fail("program: " + gl.getProgramInfoLog(prog));
    return prog;
  }
  var programs = {};
  function program(K) {                  // one per number of active controls
    if (programs[K]) return programs[K];
    if (K + 1 > maxAttribs) fail("this GPU takes " + maxAttribs + " vertex attributes; the BIP needs " + (K + 1));
    var decl = "", sum = "vec3(0.0)";
    for (var k = 0; k < K; k++) { decl += "attribute vec3 p" + k + ";\n"; sum += " + w[" + k + "] * p" + k; }
    var vs = "precision highp float;\n" + decl +
      "attribute vec3 normal;\nuniform float w[" + K + "];\nuniform vec3 shift;\nuniform mat4 view, proj;\n" +
      "varying vec3 vn;\nvoid main() {\n  vec3 p = " + sum + " + shift;\n  vn = normal;\n  gl_Position = proj * view * vec4(p, 1.0);\n}\n";
    var fs = "precision mediump float;\nvarying vec3 vn;\nuniform vec3 light, fill, color;\n" +
      "void main() {\n  vec3 n = normalize(gl_FrontFacing ? vn : -vn);\n" +
      "  float d = 0.62 * max(dot(n, light), 0.0) + 0.18 * max(dot(n, fill), 0.0);\n" +
      "  gl_FragColor = vec4(color * (0.28 + d), 1.0);\n}\n";
    var names = [];
    for (k = 0; k < K; k++) names.push("p" + k);
    var prog = link(vs, fs, names.concat(["normal"]));
    var u = { prog: prog, w: gl.getUniformLocation(prog, "w"), shift: gl.getUniformLocation(prog, "shift"), view: gl.getUniformLocation(prog, "view"),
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
    return { start: p.start, stop: p.stop, controls: p.controls, K: K, attrs: attrs, points: pts, L: L,
             normals: buffer(gl.ARRAY_BUFFER, decode(p.normals, Float32Array)),
             index: buffer(gl.ELEMENT_ARRAY_BUFFER, idx), count: p.indices, type: type, prog: program(K) };
  }
  // a single BIP is one part without a window (its own t); an assembly's parts each run over their window
  var assembly = !!DATA.parts;
  function partsOf(D) {
    return (D.parts ? D.parts : [{ name: D.title, basis: D.basis, domain: D.domain,
                                   controls: D.controls, pieces: D.pieces }]).map(function (d) {
      return { name: d.name, window: d.window || null, basis: d.basis, domain: d.domain, controls: d.controls,
               motion: d.motion || null, pieces: d.pieces.map(makePiece) };
    });
  }
  var parts = partsOf(DATA);
  var nPieces = parts.reduce(function (n, part) { return n + part.pieces.length; }, 0);

  // ---------------------------------------------------------------- draw
  var t = lo;
  function resize() {
    var dpr = window.devicePixelRatio || 1;
    var w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  }
  var follow = false;
  function frameBounds() {               // S(t)'s box: support functions add, so it is sum_k w_k box_k
    var all = basisWeights(parts[0].basis, localTime(parts[0], t)), lo = [0, 0, 0], hi = [0, 0, 0];
    DATA.controlBounds.forEach(function (b, k) {
      var o = edit.offsets[k] || [0, 0, 0];
      for (var a = 0; a < 3; a++) { lo[a] += all[k] * (b[0][a] + o[a]); hi[a] += all[k] * (b[1][a] + o[a]); }
    });
    return [lo, hi];
  }
  function followFrame() {               // the camera keeps the frame centred and its size on screen
    var b = frameBounds(), zoom = cam.distance / cam.fitted;
    cam.target = [0, 1, 2].map(function (a) { return (b[0][a] + b[1][a]) / 2; });
    cam.fitted = fitDistance(canvas.width / canvas.height, b, cam.azimuth, cam.elevation);
    cam.distance = zoom * cam.fitted; cam.near = cam.fitted / 50; cam.far = cam.fitted * 10;
  }
  function draw() {
    resize();
    if (follow) followFrame();
    var m = matrices(), e = eye();
    var back = unit(sub(e, cam.target)), right = unit(cross(back, [0, 0, 1])), up = cross(right, back);
    var light = unit([back[0] + 0.5 * up[0] - 0.4 * right[0], back[1] + 0.5 * up[1] - 0.4 * right[1],
                      back[2] + 0.5 * up[2] - 0.4 * right[2]]);
    var fill = unit([back[0] - up[0] + right[0], back[1] - up[1] + right[1], back[2] - up[2] + right[2]]);
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(1, 1, 1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    for (var i = 0; i < parts.length && !edit.exact; i++) {  // every part at its own t
      var local = localTime(parts[i], t), p = pieceAt(parts[i], local), all = basisWeights(parts[i].basis, local);
      var u = p.prog;
      gl.useProgram(u.prog);
      gl.uniform1fv(u.w, new Float32Array(p.controls.map(function (c) { return all[c]; })));
      gl.uniform3fv(u.shift, new Float32Array(shiftOf(i, all)));
      gl.uniformMatrix4fv(u.view, false, columnMajor(parts[i].motion ? mul(m.view, motionMatrix(parts[i].motion, t)) : m.view));
      gl.uniformMatrix4fv(u.proj, false, columnMajor(m.proj));
      if (parts[i].motion) {             // normals stay in the part's frame: turn the lights back instead
        var M = motionMatrix(parts[i].motion, t), back3 = function (v) {
          return [0, 1, 2].map(function (c) { return M[0][c] * v[0] + M[1][c] * v[1] + M[2][c] * v[2]; }); };
        gl.uniform3fv(u.light, back3(light)); gl.uniform3fv(u.fill, back3(fill));
      } else { gl.uniform3fv(u.light, light); gl.uniform3fv(u.fill, fill); }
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
    if (edit.show) drawControls(m, light, fill);
    if (edit.exact) drawExact(m, light, fill);
    gl.finish();
    tval.textContent = "t = " + t.toFixed(3);
  }
  var pending = false;
  function redraw() { if (!pending) { pending = true; requestAnimationFrame(function () { pending = false; draw(); }); } }

  function setT(value) {
    var v = Math.min(hi, Math.max(lo, Number(value)));
    if (!isFinite(v)) v = lo;
    if (v !== t) clearExact();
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
    canvas.setPointerCapture(e.pointerId); canvas.style.cursor = "grabbing";
    if (edit.show && startControlDrag(e)) { drag = null; return; }
    drag = { x: e.clientX, y: e.clientY };
  });
  canvas.addEventListener("pointermove", function (e) {
    if (edit.dragging) { moveControl(e); return; }
    if (!drag) return;
    cam.azimuth -= (e.clientX - drag.x) * 0.4;
    cam.elevation = Math.max(-89, Math.min(89, cam.elevation + (e.clientY - drag.y) * 0.4));
    drag = { x: e.clientX, y: e.clientY };
    redraw();
  });
  function endDrag() { drag = null; if (edit.dragging) endControlDrag(); canvas.style.cursor = "grab"; }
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

  // ------------------------------------------------------------- editing
  // Translating control i by d changes no normal and no extreme feature, so the BIP's structure stays
  // and every vertex moves by w_i(t) d: the page keeps one offset per control and the vertex shader adds
  // shift = sum_i w_i(t) o_i. A dragged control moves the morph (convex BIP or AGREL surface) in the
  // same frame, exactly. Only a single BIP's controls are edited (an assembly's parts are not).
  var edit = { show: false, exact: null, offsets: [], dragging: null, controls: [], hover: -1 };
  var editPanel = document.getElementById("edit"), statusLine = document.getElementById("status");
  function resetOffsets(n, given) {
    edit.offsets = [];
    for (var i = 0; i < n; i++) edit.offsets.push(given && given[i] ? given[i].slice(0, 3).map(Number) : [0, 0, 0]);
  }
  resetOffsets(assembly ? 0 : DATA.controls.length, DATA.offsets);
  function shiftOf(partIndex, all) {
    var s = [0, 0, 0];
    if (assembly) return s;
    for (var i = 0; i < edit.offsets.length; i++) for (var a = 0; a < 3; a++) s[a] += all[i] * edit.offsets[i][a];
    return s;
  }
  function flatMesh(v, tri) {            // unshared corners with the face normal: GPU buffers and picking data
    var n = tri.length / 3, pos = new Float32Array(n * 9), nrm = new Float32Array(n * 9);
    for (var f = 0; f < n; f++) {
      var a = [], k, c;
      for (k = 0; k < 3; k++) a.push([v[3 * tri[3 * f + k]], v[3 * tri[3 * f + k] + 1], v[3 * tri[3 * f + k] + 2]]);
      var nn = cross(sub(a[1], a[0]), sub(a[2], a[0])), l = Math.sqrt(dot(nn, nn)) || 1;
      for (k = 0; k < 3; k++) for (c = 0; c < 3; c++) { pos[9 * f + 3 * k + c] = a[k][c]; nrm[9 * f + 3 * k + c] = nn[c] / l; }
    }
    return { pos: pos, count: 3 * n, posBuf: buffer(gl.ARRAY_BUFFER, pos), nrmBuf: buffer(gl.ARRAY_BUFFER, nrm) };
  }
  function loadControls(D) {
    edit.controls = (D.controlMeshes || []).map(function (c) {
      var m = flatMesh(decode(c.vertices, Float32Array), decode(c.triangles, Uint32Array));
      m.name = c.name;
      return m;
    });
  }
  loadControls(DATA);
  var flatProg = null;
  function flatProgram() {               // one mesh, moved by a uniform offset; translucent for the controls
    if (flatProg) return flatProg;
    var vs = "precision highp float;\nattribute vec3 pos;\nattribute vec3 normal;\nuniform vec3 offset;\n" +
      "uniform mat4 view, proj;\nvarying vec3 vn;\nvoid main() {\n  vn = normal;\n" +
      "  gl_Position = proj * view * vec4(pos + offset, 1.0);\n}\n";
    var fs = "precision mediump float;\nvarying vec3 vn;\nuniform vec3 light, fill, color;\nuniform float alpha;\n" +
      "void main() {\n  vec3 n = normalize(gl_FrontFacing ? vn : -vn);\n" +
      "  float d = 0.62 * max(dot(n, light), 0.0) + 0.18 * max(dot(n, fill), 0.0);\n" +
      "  gl_FragColor = vec4(color * (0.28 + d), alpha);\n}\n";
    var prog = link(vs, fs, ["pos", "normal"]);
    flatProg = { prog: prog };
    ["offset", "view", "proj", "light", "fill", "color", "alpha"].forEach(function (name) {
      flatProg[name] = gl.getUniformLocation(prog, name);
    });
    return flatProg;
  }
  function drawFlat(mesh, m, light, fill, offset, color, alpha) {
    var u = flatProgram();
    gl.useProgram(u.prog);
    gl.uniformMatrix4fv(u.view, false, columnMajor(m.view));
    gl.uniformMatrix4fv(u.proj, false, columnMajor(m.proj));
    gl.uniform3fv(u.light, light); gl.uniform3fv(u.fill, fill);
    gl.uniform3fv(u.offset, new Float32Array(offset)); gl.uniform3fv(u.color, color); gl.uniform1f(u.alpha, alpha);
    gl.bindBuffer(gl.ARRAY_BUFFER, mesh.posBuf); gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, mesh.nrmBuf); gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 0, 0);
    for (var k = 2; k < maxAttribs; k++) gl.disableVertexAttribArray(k);
    gl.drawArrays(gl.TRIANGLES, 0, mesh.count);
  }
  function drawControls(m, light, fill) {
    gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA); gl.depthMask(false);
    edit.controls.forEach(function (c, i) {
      var active = edit.dragging && edit.dragging.control === i;
      drawFlat(c, m, light, fill, edit.offsets[i], active ? [0.15, 0.65, 0.3] : [0.25, 0.45, 0.85], 0.35);
    });
    gl.depthMask(true); gl.disable(gl.BLEND);
  }
  function drawExact(m, light, fill) { drawFlat(edit.exact, m, light, fill, [0, 0, 0], [0.55, 0.6, 0.68], 1.0); }

  function rayAt(px, py) {               // px, py: CSS pixels in the canvas; dir . forward = 1 (depth along it)
    var rect = canvas.getBoundingClientRect(), x = 2 * px / rect.width - 1, y = 1 - 2 * py / rect.height;
    var e = eye(), f = unit(sub(cam.target, e)), s = unit(cross(f, [0, 0, 1])), u = cross(s, f);
    var ty = Math.tan(cam.fov * Math.PI / 360), tx = ty * canvas.width / canvas.height;
    return { origin: e, dir: [0, 1, 2].map(function (a) { return f[a] + x * tx * s[a] + y * ty * u[a]; }),
             s: s, u: u, tx: tx, ty: ty, width: rect.width, height: rect.height };
  }
  function pick(ray) {                   // the nearest control triangle the ray meets (Moller-Trumbore)
    var best = { control: -1, depth: Infinity };
    edit.controls.forEach(function (c, i) {
      var o = edit.offsets[i], p = c.pos;
      for (var f = 0; f < c.count; f += 3) {
        var a = [p[3 * f] + o[0], p[3 * f + 1] + o[1], p[3 * f + 2] + o[2]];
        var e1 = [p[3 * f + 3] + o[0] - a[0], p[3 * f + 4] + o[1] - a[1], p[3 * f + 5] + o[2] - a[2]];
        var e2 = [p[3 * f + 6] + o[0] - a[0], p[3 * f + 7] + o[1] - a[1], p[3 * f + 8] + o[2] - a[2]];
        var h = cross(ray.dir, e2), det = dot(e1, h);
        if (Math.abs(det) < 1e-300) continue;
        var sv = sub(ray.origin, a), uu = dot(sv, h) / det;
        if (uu < 0 || uu > 1) continue;
        var q = cross(sv, e1), vv = dot(ray.dir, q) / det;
        if (vv < 0 || uu + vv > 1) continue;
        var d = dot(e2, q) / det;
        if (d > 0 && d < best.depth) best = { control: i, depth: d };
      }
    });
    return best.control < 0 ? null : best;
  }
  function pointerIn(e) { var r = canvas.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; }
  function startControlDrag(e) {
    var at = pointerIn(e), ray = rayAt(at[0], at[1]), hit = pick(ray);
    if (!hit) return false;
    clearExact();
    edit.dragging = { control: hit.control, depth: hit.depth, x: e.clientX, y: e.clientY, ray: ray,
                      start: edit.offsets[hit.control].slice() };
    redraw();
    return true;
  }
  function dragDelta(g, dx, dy, axisLocked) {
    // the view plane through the picked point: one CSS pixel is 2 depth tan(fov/2) / height of world
    var r = g.ray, d = [0, 1, 2].map(function (a) {
      return g.depth * (2 * dx / r.width * r.tx * r.s[a] - 2 * dy / r.height * r.ty * r.u[a]);
    });
    if (!axisLocked) return d;
    // along the world axis whose screen direction is closest to the pointer's motion
    var bestAxis = 0, bestCos = -1, m = Math.sqrt(dx * dx + dy * dy) || 1;
    for (var a = 0; a < 3; a++) {
      var sx = r.s[a], sy = r.u[a], l = Math.sqrt(sx * sx + sy * sy) || 1e-12;
      var c = Math.abs((sx * dx - sy * dy) / (l * m));
      if (c > bestCos) { bestCos = c; bestAxis = a; }
    }
    var axis = [0, 0, 0]; axis[bestAxis] = 1;
    var k = dot(d, axis) / (r.s[bestAxis] * r.s[bestAxis] + r.u[bestAxis] * r.u[bestAxis]);
    axis[bestAxis] = k;
    return axis;
  }
  function moveControl(e) {
    var g = edit.dragging, d = dragDelta(g, e.clientX - g.x, e.clientY - g.y, e.shiftKey);
    edit.offsets[g.control] = [g.start[0] + d[0], g.start[1] + d[1], g.start[2] + d[2]];
    showOffsets();
    redraw();
  }
  function endControlDrag() {
    edit.selected = edit.dragging.control; edit.dragging = null; showOffsets(); showTurn(); redraw();
    if (live) live.offsetsChanged();
  }
  // rotations and scaling change the BIP's structure (its normals): the server rebuilds for them
  edit.turns = []; edit.selected = -1;
  function resetTurns(n, given) {
    edit.turns = [];
    for (var i = 0; i < n; i++) edit.turns.push(given && given[i] ? { rotation: given[i].rotation.slice(),
                                                                      scale: given[i].scale } :
                                                { rotation: [0, 0, 0], scale: 1 });
  }
  resetTurns(assembly ? 0 : DATA.controls.length, DATA.turns);
  var turnBox = document.getElementById("turn");
  function showTurn() {
    if (!turnBox) return;
    var i = edit.selected;
    turnBox.style.display = live && edit.show && i >= 0 ? "block" : "none";
    if (i < 0 || !edit.turns[i]) return;
    document.getElementById("turnName").textContent = DATA.controls[i];
    ["rx", "ry", "rz"].forEach(function (id, a) { document.getElementById(id).value = edit.turns[i].rotation[a]; });
    document.getElementById("scale").value = edit.turns[i].scale;
  }
  function setTurn(i, turn) {
    edit.turns[i] = { rotation: turn.rotation.slice(0, 3).map(Number), scale: Number(turn.scale) };
    if (live) live.send({ type: "turns", turns: edit.turns });
    showOffsets();
    return edit.turns[i];
  }
  ["rx", "ry", "rz", "scale"].forEach(function (id) {
    var input = document.getElementById(id);
    if (!input) return;
    input.addEventListener("change", function () {
      var i = edit.selected;
      if (i < 0) return;
      setTurn(i, { rotation: ["rx", "ry", "rz"].map(function (k) { return Number(document.getElementById(k).value); }),
                   scale: Number(document.getElementById("scale").value) });
    });
  });

  function num(x) { var s = Number(x).toPrecision(7); return String(Number(s)); }
  function pythonLines() {               // build123d: Pos(x, y, z) * part translates it
    var names = assembly ? [] : DATA.controls;
    return edit.offsets.map(function (o, i) {
      return "controls[" + i + "] = Pos(" + o.map(num).join(", ") + ") * controls[" + i + "]  # " + names[i];
    }).filter(function (line, i) { var o = edit.offsets[i]; return o[0] || o[1] || o[2]; }).join("\n");
  }
  function offsetsJSON() {
    var out = { bipcad: "offsets", version: 1, controls: assembly ? [] : DATA.controls, offsets: edit.offsets };
    var turned = edit.turns.some(function (r) { return r.scale !== 1 || r.rotation.some(function (a) { return a; }); });
    if (turned) out.turns = edit.turns;
    return JSON.stringify(out, null, 1);
  }
  function showOffsets() {
    if (!editPanel) return;
    editPanel.style.display = edit.show ? "block" : "none";
    document.getElementById("python").value = pythonLines() || "# drag a control (shift: along an axis)";
  }
  function download(name, blob) {
    var a = document.createElement("a");
    a.href = URL.createObjectURL(blob); a.download = name;
    document.body.appendChild(a); a.click(); document.body.removeChild(a);
    setTimeout(function () { URL.revokeObjectURL(a.href); }, 1000);
  }
  function toggleControls(on) {
    edit.show = on === undefined ? !edit.show : !!on;
    document.getElementById("controls").textContent = edit.show ? "Hide controls" : "Controls";
    showOffsets(); showTurn();
    draw();
    return edit.show;
  }
  var followButton = document.getElementById("follow");
  function setFollow(on) {
    follow = on === undefined ? !follow : !!on;
    followButton.textContent = follow ? "Whole path" : "Follow";
    if (!follow) resetCamera();
    draw();
    return follow;
  }
  if (assembly || !DATA.controlBounds) followButton.style.display = "none";
  followButton.addEventListener("click", function () { setFollow(); });
  var controlsButton = document.getElementById("controls");
  if (assembly || !edit.controls.length) controlsButton.style.display = "none";
  controlsButton.addEventListener("click", function () { toggleControls(); });
  document.getElementById("save").addEventListener("click", function () {
    download("offsets.json", new Blob([offsetsJSON()], { type: "application/json" }));
  });
  function clearExact() { if (edit.exact) { edit.exact = null; setStatus("exact frame hidden (t or a control changed)"); } }
  function setStatus(text, isError) {
    if (!statusLine) return;
    statusLine.textContent = text; statusLine.className = isError ? "error" : "";
  }

  // ---------------------------------------------------------------- live
  // Served by `bipcad edit MODEL.py`: the page takes new morphs over a WebSocket (keeping t, the camera
  // and the offsets), sends parameter changes, and asks for the exact frame and the exports.
  var live = null;
  function startLive() {
    var L = { connected: false, builds: 0, error: null, seconds: null, socket: null };
    var url = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws";  // the token's cookie goes with it
    var sock = new WebSocket(url);
    L.socket = sock;
    sock.onopen = function () { L.connected = true; setStatus("connected"); };
    sock.onclose = function () { L.connected = false; setStatus("the server has stopped", true); };
    sock.onmessage = function (ev) {
      var m = JSON.parse(ev.data);
      L.building = m.type === "building";
      if (m.type === "morph") { applyMorph(m.data); L.builds += 1; L.error = null; L.seconds = m.seconds;
                                setStatus("built in " + m.seconds.toFixed(2) + " s (" + m.summary + ")"); }
      else if (m.type === "building") setStatus("building\u2026");
      else if (m.type === "error") { L.error = m.message; setStatus(m.message + " \u2014 the last good morph stays", true); }
      if (m.params) showParams(m.params);
    };
    L.send = function (obj) { if (L.connected) sock.send(JSON.stringify(obj)); };
    L.offsetsChanged = function () {};
    return L;
  }
  function applyMorph(D) {               // a new BIP from the server: keep t, the camera and the offsets
    var keep = edit.offsets;
    DATA.controls = D.controls; DATA.basis = D.basis; DATA.pieces = D.pieces; DATA.kind = D.kind;
    DATA.controlMeshes = D.controlMeshes; DATA.controlBounds = D.controlBounds;
    parts = partsOf(D);
    loadControls(D);
    resetOffsets(D.controls.length, keep);
    if (edit.turns.length !== D.controls.length) { resetTurns(D.controls.length); edit.selected = -1; }
    lo = D.domain[0]; hi = D.domain[1];
    api.info.controls = D.controls; api.info.kind = D.kind;
    clearExact();
    showOffsets();
    setT(t);
  }
  var paramBox = document.getElementById("params");
  function showParams(list) {
    if (!paramBox) return;
    paramBox.innerHTML = "";
    list.forEach(function (p) {
      var row = document.createElement("label"), input = document.createElement("input");
      row.textContent = p.name + " ";
      input.name = p.name;
      if (p.kind === "bool") { input.type = "checkbox"; input.checked = !!p.value; }
      else { input.type = (p.kind === "int" || p.kind === "float") ? "number" : "text";
             if (p.kind === "float") input.step = "any"; input.value = p.value; }
      input.addEventListener("change", function () {
        var v = p.kind === "bool" ? input.checked : p.kind === "int" ? parseInt(input.value, 10) :
                p.kind === "float" ? Number(input.value) : input.value;
        live.send({ type: "params", values: (function () { var o = {}; o[p.name] = v; return o; })() });
      });
      row.appendChild(input);
      paramBox.appendChild(row);
    });
  }
  // The server answers no request without this run's token: the page's requests carry it in the
  // cookie that opening the URL bipcad edit printed set (HttpOnly: this script never sees it), not in URLs.
  function query() {
    return "t=" + encodeURIComponent(t) + "&offsets=" + encodeURIComponent(JSON.stringify(edit.offsets));
  }
  function showExact() {                 // S(t) from the server (the exact solid for non-convex controls)
    setStatus("computing the exact frame\u2026");
    return fetch("/exact?" + query()).then(function (r) { return r.json(); }).then(function (m) {
      if (m.error) { setStatus(m.error, true); return null; }
      edit.exact = flatMesh(decode(m.vertices, Float32Array), decode(m.triangles, Uint32Array));
      edit.exact.faces = m.faces;
      setStatus("exact S(" + t.toFixed(3) + "): " + m.faces + " triangles in " + m.seconds.toFixed(2) + " s");
      draw();
      return m;
    });
  }
  function exportFrame(fmt) {
    setStatus("exporting " + fmt + "\u2026");
    return fetch("/export?" + query() + "&format=" + encodeURIComponent(fmt)).then(function (r) {
      if (!r.ok) return r.text().then(function (text) { setStatus(text, true); return null; });
      var name = (r.headers.get("Content-Disposition") || "").replace(/.*filename="?([^";]+)"?.*/, "$1") || "frame." + fmt;
      return r.blob().then(function (b) { download(name, b); setStatus("exported " + name); return name; });
    });
  }
  if (DATA.live) {
    live = startLive();
    document.getElementById("liveTools").style.display = "flex";
    document.getElementById("exact").addEventListener("click", function () { edit.exact ? (clearExact(), draw()) : showExact(); });
    document.getElementById("export").addEventListener("click", function () {
      exportFrame(document.getElementById("fmt").value);
    });
    if (DATA.live.params) showParams(DATA.live.params);
  }

  function positions() {                 // the current piece's corner positions, as the shader computes them
    var all = basisWeights(parts[0].basis, localTime(parts[0], t)), p = pieceAt(parts[0], t);
    var sh = shiftOf(0, all), out = new Array(p.L * 3);
    for (var j = 0; j < p.L; j++) for (var a = 0; a < 3; a++) {
      var s = sh[a];
      for (var k = 0; k < p.K; k++) s += all[p.controls[k]] * p.points[(k * p.L + j) * 3 + a];
      out[j * 3 + a] = s;
    }
    return out;
  }

  // ------------------------------------------------------------------ api
  api.setT = setT;
  api.getT = function () { return t; };
  api.weights = function (value) { return weights(Number(value)); };
  api.matrices = matrices;
  api.setCamera = function (c) { for (var key in c) cam[key] = c[key]; draw(); return matrices(); };
  api.resetCamera = function () { resetCamera(); draw(); return matrices(); };
  api.play = play;
  api.pause = pause;
  api.showControls = toggleControls;
  api.follow = setFollow;
  api.frameBounds = frameBounds;
  api.offsets = function () { return edit.offsets.map(function (o) { return o.slice(); }); };
  api.setOffset = function (i, o) { edit.offsets[i] = o.slice(0, 3).map(Number); clearExact(); showOffsets(); draw();
                                    return api.offsets(); };
  api.offsetsJSON = offsetsJSON;
  api.setTurn = setTurn;
  api.turns = function () { return edit.turns.map(function (r) { return { rotation: r.rotation.slice(), scale: r.scale }; }); };
  api.pythonLines = pythonLines;
  api.positions = positions;
  api.project = function (p) {           // world point -> CSS pixel in the canvas (for tests and scripts)
    var m = matrices(), v = [p[0], p[1], p[2], 1], c = [0, 0, 0, 0];
    for (var r = 0; r < 4; r++) { var s = 0, q = [0, 0, 0, 0];
      for (var k = 0; k < 4; k++) q[k] = m.view[k][0] * v[0] + m.view[k][1] * v[1] + m.view[k][2] * v[2] + m.view[k][3];
      for (k = 0; k < 4; k++) s += m.proj[r][k] * q[k]; c[r] = s; }
    var rect = canvas.getBoundingClientRect();
    return [(c[0] / c[3] + 1) / 2 * rect.width, (1 - c[1] / c[3]) / 2 * rect.height];
  };
  api.pick = function (px, py) { return pick(rayAt(px, py)); };
  api.live = function () { return live && { connected: live.connected, builds: live.builds, error: live.error,
                                            seconds: live.seconds, building: !!live.building }; };
  api.showExact = function () { return showExact(); };
  api.exact = function () { return edit.exact && { faces: edit.exact.faces }; };
  api.exportFrame = exportFrame;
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
  if (DATA.still) ["play", "t", "tval"].forEach(function (id) { document.getElementById(id).style.display = "none"; });
  resetCamera();
  setT(typeof DATA.start === "number" ? DATA.start : lo);   // a notebook's morph part opens at its own t
  api.ready = true;
})();
