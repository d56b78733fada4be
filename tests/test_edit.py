"""Interactive editing (issue 13), in real headless Chromium (Debian's package, playwright-core).

* The standalone page: a control dragged by a known screen offset moves by the
  view-plane offset the page's own camera gives at the picked depth (computed
  here from the page's matrices and our own ray cast), and the morph's vertices
  read back from the page are those of the BIP built from the translated
  control (1e-6 of the diagonal), for a convex BIP and an AGREL surface; a
  shift-drag moves along one axis only; the saved offsets and the build123d
  line say the same offsets.
* The ``bipcad edit`` server: parameter inputs from the model's signature
  rebuild the morph; saving the model file pushes the new BIP to the page
  (within seconds) keeping t and the offsets; a model error shows in the page
  and the last good morph stays; the exact frame and an export come from the
  server; it listens on 127.0.0.1 only and serves only its four routes. The
  printed URL leaves no token in the address bar: the page, its socket and
  its fetches run on the HttpOnly cookie it set.
"""
from __future__ import annotations

import http.client
import json
import os
import re
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from bipcad import BIP, InvalidParameter, shapes
from bipcad.cli.edit import EditServer
from bipcad.cli.edit_model import model_parameters
from bipcad.export.viewer import to_html
from bipcad.io.offsets import apply_offsets, parse_offsets, read_offsets

from _node import Browser

W, H = 800, 600
ORIGIN = np.array([3.0, -2.0, 1.0])  # controls away from the origin


def _diag(points) -> float:
    p = np.asarray(points).reshape(-1, 3)
    return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))


def _same_points(page_positions, bip, t, diag):
    """Every corner the page computes is a vertex of ``bip.mesh(t)`` and every vertex is a corner."""
    ours = np.asarray(page_positions, dtype=float).reshape(-1, 3)
    ref = np.asarray(bip.mesh(t).vertices)
    d1, _ = cKDTree(ref).query(ours)
    d2, _ = cKDTree(ours).query(ref)
    return max(d1.max(), d2.max()) / diag


def _view_frame(m):
    """(right, up, forward, tan x, tan y, width, height) of the page's camera (row-major matrices)."""
    view, proj = np.array(m["view"]), np.array(m["proj"])
    return view[0, :3], view[1, :3], -view[2, :3], 1.0 / proj[0, 0], 1.0 / proj[1, 1], m["width"], m["height"]


def _ray_depth(control, eye, direction) -> float:
    """Depth (along the camera's forward axis) at which a ray (direction . forward = 1) first meets a control."""
    import trimesh

    mesh = trimesh.Trimesh(control.vertices, control.triangles, process=False)
    hits, _, _ = mesh.ray.intersects_location([eye], [direction / np.linalg.norm(direction)])
    assert len(hits), "the ray misses the control"
    return float(np.min(np.linalg.norm(hits - eye, axis=1))) / float(np.linalg.norm(direction))


CASES = {
    "convex": lambda: [shapes.box((1.5, 1, 1), center=ORIGIN), shapes.uv_sphere(0.8, 12, 6, center=ORIGIN + (4, 0, 0))],
    "agrel": lambda: [shapes.l_prism(center=ORIGIN), shapes.half_torus(1.2, 0.4, 6, 8, center=ORIGIN + (4, 0, 0))],
}


@pytest.fixture(scope="module")
def browser():
    b = Browser(W, H)
    yield b
    b.close()


@pytest.mark.parametrize("case", list(CASES))
def test_dragging_a_control_moves_the_morph_exactly(case, browser, tmp_path):
    controls = CASES[case]()
    bip = BIP.build(controls)
    page = tmp_path / "morph.html"
    page.write_text(to_html(bip, "drag"), encoding="utf-8")
    assert browser("goto", url=page.as_uri()) is None
    t = 0.4
    browser.eval(f"window.bipcad.setT({t}); window.bipcad.showControls(true)")
    m = browser.eval("window.bipcad.matrices()")
    s, u, f, tx, ty, width, height = _view_frame(m)
    eye = -np.array(m["view"])[:3, :3].T @ np.array(m["view"])[:3, 3]
    # grab control 1 where its centre projects
    centre = controls[1].vertices.mean(axis=0)
    px, py = browser.eval(f"window.bipcad.project({centre.tolist()})")
    picked = browser.eval(f"window.bipcad.pick({px}, {py})")
    assert picked["control"] == 1
    x, y = 2 * px / width - 1, 1 - 2 * py / height
    depth = _ray_depth(controls[1], eye, f + x * tx * s + y * ty * u)
    dx, dy = 40.0, -25.0
    browser("drag", **{"from": [px, py], "to": [px + dx, py + dy], "steps": 6})
    offsets = np.array(browser.eval("window.bipcad.offsets()"))
    expected = depth * (2 * dx / width * tx * s - 2 * dy / height * ty * u)
    diag = _diag(bip.mesh(t).vertices)
    assert np.allclose(offsets[0], 0.0)
    assert np.linalg.norm(offsets[1] - expected) <= 1e-6 * diag, (offsets[1], expected)
    assert np.linalg.norm(expected) > 0.05 * diag  # a real move
    # the morph the page draws is the BIP of the moved control
    moved = BIP.build(apply_offsets(controls, offsets))
    assert _same_points(browser.eval("window.bipcad.positions()"), moved, t, diag) <= 1e-6
    assert _same_points(browser.eval("window.bipcad.positions()"), bip, t, diag) > 1e-3  # and not the old one
    # shift: along one world axis
    c0 = controls[0].vertices.mean(axis=0)
    qx, qy = browser.eval(f"window.bipcad.project({c0.tolist()})")
    assert browser.eval(f"window.bipcad.pick({qx}, {qy})")["control"] == 0
    browser("drag", **{"from": [qx, qy], "to": [qx + 50, qy + 4], "steps": 5, "shift": True})
    o0 = np.array(browser.eval("window.bipcad.offsets()"))[0]
    assert np.count_nonzero(np.abs(o0) > 1e-12) == 1, o0
    # what the page saves says the same
    saved = parse_offsets(json.loads(browser.eval("window.bipcad.offsetsJSON()")), 2)
    now = np.array(browser.eval("window.bipcad.offsets()"))
    assert np.array_equal(saved, now)
    lines = browser.eval("window.bipcad.pythonLines()")
    assert "controls[0] = Pos(" in lines and "controls[1] = Pos(" in lines
    assert f"{now[1][0]:.6g}"[:6] in lines
    log = browser("log")
    assert not log["pageErrors"] and not log["console"]
    assert all(r.startswith("file://") for r in log["requests"])


def test_offsets_files_are_checked(tmp_path):
    p = tmp_path / "o.json"
    p.write_text(json.dumps({"bipcad": "offsets", "version": 1, "offsets": [[0, 0, 0], [1, 2, 3]]}))
    assert np.array_equal(read_offsets(p, 2), [[0, 0, 0], [1, 2, 3]])
    with pytest.raises(InvalidParameter, match="2 offsets for 3 controls"):
        read_offsets(p, 3)
    p.write_text(json.dumps([[0, 0, 0], [1, "x", 3]]))
    with pytest.raises(InvalidParameter, match="offset 1 is"):
        read_offsets(p)
    p.write_text("{not json")
    with pytest.raises(InvalidParameter, match="not JSON"):
        read_offsets(p)
    with pytest.raises(InvalidParameter, match="no such offsets file"):
        read_offsets(tmp_path / "missing.json")


# ------------------------------------------------------------------ the server
MODEL = '''
from bipcad import shapes


def controls(size: float = 1.0, offset: float = 4.0, sphere: bool = True):
    a = shapes.box((size, size, size), center=(3.0, -2.0, 1.0))
    if sphere:
        b = shapes.uv_sphere(0.8, 12, 6, center=(3.0 + offset, -2.0, 1.0))
    else:
        b = shapes.box((1, 2, 1), center=(3.0 + offset, -2.0, 1.0))
    return [a, b]
'''


def _model_controls(size=1.0, offset=4.0, sphere=True):
    space = {}
    exec(MODEL, space)
    return space["controls"](size=size, offset=offset, sphere=sphere)


@pytest.fixture
def server(tmp_path):
    model = tmp_path / "model.py"
    model.write_text(MODEL)
    log = open(tmp_path / "server.log", "w")
    bipcad = os.path.join(os.path.dirname(sys.executable), "bipcad")  # the command a user runs
    proc = subprocess.Popen([bipcad, "edit", str(model), "--port", "0"], stdout=subprocess.PIPE,
                            stderr=log, text=True, cwd=tmp_path)
    line = proc.stdout.readline()
    found = re.search(r"at (http://127\.0\.0\.1:\d+/\?token=[\w-]{40,}) \(parameters: size, offset, sphere\)", line)
    assert found, (line, (tmp_path / "server.log").read_text())
    url = found.group(1)
    proc.log = tmp_path / "server.log"
    yield model, url, proc
    proc.send_signal(signal.SIGINT)  # as Ctrl-C: the server stops its build process too
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    finally:
        log.close()
    assert proc.returncode == 0, (tmp_path / "server.log").read_text()
    assert "bipcad edit: stopped" in (tmp_path / "server.log").read_text()


def _port_token(url: str) -> tuple[int, str]:
    """The port and the token of the URL ``bipcad edit`` printed."""
    found = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)", url)
    assert found, url
    return int(found.group(1)), found.group(2)


def _listening_address(port: int) -> str:
    """The local address of the socket listening on ``port`` (Linux /proc/net/tcp)."""
    for line in open("/proc/net/tcp").read().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        addr, p = local.split(":")
        if int(p, 16) == port and state == "0A":  # LISTEN
            return socket.inet_ntoa(bytes.fromhex(addr)[::-1])
    raise AssertionError(f"nothing listens on {port}")


def _positions_match(browser, controls, t, offsets=None):
    bip = BIP.build(apply_offsets(controls, offsets) if offsets is not None else controls)
    return _same_points(browser.eval("window.bipcad.positions()"), bip, t, _diag(bip.mesh(t).vertices))


def _settled(browser, action, proc, timeout=30000):
    """Do ``action`` and wait until the page has a new build and none is running."""
    before = browser.eval("window.bipcad.live().builds")
    action()
    try:
        browser("wait", js=f"window.bipcad.live().builds > {before} && !window.bipcad.live().building",
                timeout=timeout)
    except AssertionError:
        raise AssertionError(proc.log.read_text()[-3000:]) from None


def _rewrite(model, text):
    tmp = str(model) + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, model)  # as editors save: a new file renamed over the old one


def test_edit_server_rebuilds_live_and_keeps_t_and_offsets(server, browser, tmp_path):
    model, url, proc = server
    assert browser("goto", url=url) is None
    browser("wait", js="window.bipcad.live() && window.bipcad.live().connected")
    t = 0.3
    browser.eval(f"window.bipcad.setT({t})")
    assert _positions_match(browser, _model_controls(), t) <= 1e-6
    # the signature's parameters are inputs
    names = browser.eval("Array.from(document.querySelectorAll('#params input')).map(e => e.name)")
    assert names == ["size", "offset", "sphere"]
    browser.eval("window.bipcad.setOffset(1, [0, 0.5, 0])")
    _settled(browser, lambda: browser("fill", selector="#params input[name=offset]", value=6), proc)
    assert browser.eval("window.bipcad.getT()") == pytest.approx(t)
    offsets = np.array(browser.eval("window.bipcad.offsets()"))
    assert np.allclose(offsets, [[0, 0, 0], [0, 0.5, 0]])  # kept across the rebuild
    assert _positions_match(browser, _model_controls(offset=6.0), t, offsets) <= 1e-6
    # a saved model file is pushed to the page
    _settled(browser, lambda: _rewrite(model, MODEL.replace("size: float = 1.0", "size: float = 2.0")), proc)
    assert _positions_match(browser, _model_controls(size=2.0, offset=6.0), t, offsets) <= 1e-6
    # a model error shows, and the last good morph stays
    _rewrite(model, MODEL.replace("    a = shapes.box", "    raise ValueError('boom in the model')\n    a = shapes.box"))
    try:
        browser("wait", js="window.bipcad.live().error", timeout=30000)
    except AssertionError:
        raise AssertionError(proc.log.read_text()[-3000:]) from None
    assert "boom in the model" in browser.eval("window.bipcad.live().error")
    assert "boom in the model" in browser.eval("document.getElementById('status').textContent")
    assert _positions_match(browser, _model_controls(size=2.0, offset=6.0), t, offsets) <= 1e-6
    shot = tmp_path / "edit.png"
    browser.eval("window.bipcad.showControls(true)")
    browser("shot", path=str(shot))
    assert shot.stat().st_size > 10000
    _settled(browser, lambda: _rewrite(model, MODEL), proc)
    assert not browser.eval("window.bipcad.live().error")
    # a rotation or a scale changes the structure: the server rebuilds, the offsets stay
    from bipcad.io.offsets import Turn, apply_turns

    _settled(browser, lambda: browser.eval("window.bipcad.setTurn(1, {rotation: [0, 0, 30], scale: 1.5})"), proc)
    turned = apply_turns(_model_controls(offset=6.0), [Turn(((0, 0, 0), 1.0)), Turn(((0, 0, 30), 1.5))])
    assert _positions_match(browser, turned, t, offsets) <= 1e-6
    saved = json.loads(browser.eval("window.bipcad.offsetsJSON()"))
    assert saved["turns"][1] == {"rotation": [0, 0, 30], "scale": 1.5}
    assert np.array_equal(parse_offsets(saved, 2), offsets)
    log = browser("log")
    assert not log["pageErrors"]


def test_edit_server_gives_the_exact_frame_and_exports(server, browser):
    model, url, _ = server
    assert browser("goto", url=url) is None
    browser("wait", js="window.bipcad.live() && window.bipcad.live().connected")
    t = 0.6
    browser.eval(f"window.bipcad.setT({t}); window.bipcad.setOffset(0, [0.25, 0, -0.5])")
    faces = browser("wait", js="window.bipcad.showExact().then(m => m && m.faces)", timeout=30000)
    offsets = [[0.25, 0, -0.5], [0, 0, 0]]
    ref = BIP.build(apply_offsets(_model_controls(), offsets)).mesh(t)
    assert faces == len(ref.faces)
    port, token = _port_token(url)
    # the address bar, the script and every request after the first hold no token: the cookie does
    assert browser.eval("location.href") == f"http://127.0.0.1:{port}/"
    assert browser.eval("document.cookie") == ""  # HttpOnly: the page's script cannot read it
    size = browser.eval(f"fetch('/export?t={t}&format=stl&offsets=' + encodeURIComponent(JSON.stringify("
                        f"{json.dumps(offsets)}))).then(r => r.arrayBuffer()).then(b => b.byteLength)")
    assert size == 84 + 50 * len(ref.faces)
    bad = browser.eval("fetch('/export?t=0.5&format=obj').then(r => r.status)")
    assert bad == 400
    plain = "/export?t=0.5&format=stl&offsets=%5B%5B0,0,0%5D,%5B0,0,0%5D%5D"
    assert browser.eval(f"fetch('{plain}').then(r => r.status)") == 200
    assert browser.eval(f"fetch('{plain}', {{credentials: 'omit'}}).then(r => r.status)") == 403  # the cookie does it
    assert browser.eval(f"fetch('{plain}&token={token}', {{credentials: 'omit'}})"
                        ".then(r => r.status)") == 200  # and the token in the query still does (scripts)
    carried = [r for r in browser("log")["requests"] if token in r]
    assert carried[:1] == [url] and all("/export?" in r for r in carried[1:]), carried  # the page's own: none


def test_edit_server_listens_on_localhost_and_serves_nothing_else(server):
    model, url, _ = server
    port, token = _port_token(url)
    assert _listening_address(port) == "127.0.0.1"
    for path in ("/../../../etc/passwd", "/model.py", "/%2e%2e/%2e%2e/etc/passwd", "/static/model.py"):
        for query, status in (("", (403,)), (f"?token={token}", (200, 404))):  # no token: nothing at all
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
            conn.request("GET", path + query)
            r = conn.getresponse()
            body = r.read()
            assert b"root:" not in body and b"def controls" not in body
            assert r.status in status and (r.status == 404 or b"bipcad" in body), (path, query, r.status)
    with pytest.raises(InvalidParameter, match="127.0.0.1"):
        EditServer(str(model), host="0.0.0.0")


def test_model_parameters_come_from_the_signature(tmp_path):
    model = tmp_path / "m.py"
    model.write_text(MODEL)
    assert model_parameters(str(model)) == [{"name": "size", "kind": "float", "value": 1.0},
                                           {"name": "offset", "kind": "float", "value": 4.0},
                                           {"name": "sphere", "kind": "bool", "value": True}]
    model.write_text("def controls(size):\n    return []\n")
    with pytest.raises(Exception, match="has no default"):
        model_parameters(str(model))


def test_model_files_take_saved_offsets(tmp_path):
    from bipcad.core.errors import BipcadError
    from bipcad.cli.modelfile import load_model

    model = tmp_path / "m.py"
    model.write_text(MODEL + "\nOFFSETS = 'placed.json'\n")
    (tmp_path / "placed.json").write_text(json.dumps({"bipcad": "offsets", "version": 1,
                                                      "offsets": [[0, 0, 0], [0.5, -1.0, 2.0]]}))
    moved = load_model(str(model))
    plain = _model_controls()
    assert np.allclose(moved[0].vertices, plain[0].vertices)
    assert np.allclose(moved[1].vertices, plain[1].vertices + [0.5, -1.0, 2.0])
    model.write_text(MODEL + "\nOFFSETS = [[0, 0, 0]]\n")
    with pytest.raises(BipcadError, match="OFFSETS has 1 offsets for 2 controls"):
        load_model(str(model))
    model.write_text(MODEL + "\nOFFSETS = 'missing.json'\n")
    with pytest.raises(BipcadError, match="no such offsets file"):
        load_model(str(model))


def test_fig4_model_has_edit_parameters():
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    params = model_parameters(os.path.join(here, "models", "fig4.py"))
    assert [p["name"] for p in params] == ["spacing", "radius", "cone_height", "torus_major", "torus_minor"]
    assert all(p["kind"] == "float" for p in params)


def test_morph_takes_saved_offsets(tmp_path):
    from bipcad.cli import main

    controls = CASES["convex"]()
    for i, c in enumerate(controls):
        c.to_trimesh().export(tmp_path / f"c{i}.stl")
    (tmp_path / "o.json").write_text(json.dumps({"bipcad": "offsets", "version": 1,
                                                 "offsets": [[0, 0, 0], [0.5, -1.0, 0.25]]}))
    args = [str(tmp_path / "c0.stl"), str(tmp_path / "c1.stl"), "-t", "0.4", "-q"]
    assert main(["morph", *args, "-o", str(tmp_path / "out"), "--offsets", str(tmp_path / "o.json")]) == 0
    import trimesh

    frame = trimesh.load(next((tmp_path / "out").glob("*.stl")))
    ref = BIP.build(apply_offsets(controls, [[0, 0, 0], [0.5, -1.0, 0.25]])).mesh(0.4)
    assert frame.volume == pytest.approx(ref.volume, rel=1e-6)
    assert np.allclose(frame.bounds, ref.bounds, atol=1e-6)
    (tmp_path / "turned.json").write_text(json.dumps({"bipcad": "offsets", "version": 1,
                                                      "offsets": [[0, 0, 0], [0.5, -1.0, 0.25]],
                                                      "turns": [{"rotation": [0, 0, 0], "scale": 1},
                                                                {"rotation": [10, 0, 45], "scale": 0.5}]}))
    assert main(["morph", *args, "-o", str(tmp_path / "turned"), "--offsets", str(tmp_path / "turned.json")]) == 0
    from bipcad.io.offsets import Turn, apply_turns

    turned = apply_offsets(apply_turns(controls, [Turn(((0, 0, 0), 1.0)), Turn(((10, 0, 45), 0.5))]),
                           [[0, 0, 0], [0.5, -1.0, 0.25]])
    frame = trimesh.load(next((tmp_path / "turned").glob("*.stl")))
    ref = BIP.build(turned).mesh(0.4)
    assert frame.volume == pytest.approx(ref.volume, rel=1e-6)
    assert np.allclose(frame.bounds, ref.bounds, atol=1e-6)
    (tmp_path / "bad.json").write_text(json.dumps([[0, 0, 0]]))
    assert main(["morph", *args, "-o", str(tmp_path / "out2"), "--offsets", str(tmp_path / "bad.json")]) == 2
    assert not (tmp_path / "out2").exists()  # nothing written
    assert main(["edit", str(tmp_path / "c0.stl")]) == 2


def test_follow_camera_keeps_the_frame_centred(browser, tmp_path):
    """The viewer's Follow mode: at every t the frame's box (sum_k w_k box_k) is centred and
    fills the view as much as at the other end of the path; the whole-path camera leaves a
    small end of the morph small and off-centre."""
    controls = [shapes.box((1, 1, 1), center=(-8, 2, 1)), shapes.uv_sphere(3, 12, 6, center=(12, -3, 2))]
    bip = BIP.build(controls)
    page = tmp_path / "follow.html"
    page.write_text(to_html(bip, "follow"), encoding="utf-8")
    assert browser("goto", url=page.as_uri()) is None

    def view(t):
        browser.eval(f"window.bipcad.setT({t})")
        v = np.asarray(bip.mesh(t).vertices)
        px = np.array([browser.eval(f"window.bipcad.project({p.tolist()})") for p in (v.min(0), v.max(0))])
        w = browser.eval("window.bipcad.matrices()")["width"]
        h = browser.eval("window.bipcad.matrices()")["height"]
        box = np.array(browser.eval("window.bipcad.frameBounds()"))
        assert np.allclose(box, [v.min(0), v.max(0)], atol=1e-9)  # support functions add
        return px.mean(axis=0) / [w, h] - 0.5, np.abs(px[1] - px[0]).max() / max(w, h)

    off_far, size_far = view(0.0)
    assert np.abs(off_far).max() > 0.1  # the whole path: the small box sits at one side
    browser.eval("window.bipcad.follow(true)")
    sizes = []
    for t in (0.0, 0.5, 1.0):
        off, size = view(t)
        assert np.abs(off).max() < 0.02, (t, off)
        sizes.append(size)
    assert sizes[0] > 3 * size_far  # the small end fills the view
    assert max(sizes) / min(sizes) < 1.6
    browser.eval("window.bipcad.follow(false)")
