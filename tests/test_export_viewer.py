"""The HTML viewer in real headless Chromium (Debian's package, driven by playwright-core):
the GPU-evaluated BIP has the silhouette of the CPU-evaluated one, frames differ along t,
and the page loads nothing from anywhere."""
from __future__ import annotations

import re

import numpy as np
import pytest
from PIL import Image

from bipcad import BIP, shapes
from bipcad.export._common import project_with
from bipcad.export.raster import coverage
from bipcad.export.viewer import to_html, write_html

from _node import viewer_shots

W, H = 480, 360
TIMES = (0.0, 0.5, 1.0)


def _controls():
    return [shapes.box((2, 1, 1)), shapes.uv_sphere(1, 12, 6, center=(3, 0, 2)),
            shapes.cone(1, 2, 12, center=(6, 0, 2)), shapes.box((1, 1, 2), center=(9, 0, 0))]


CASES = {
    "cubic": lambda: BIP.build(_controls()),
    "bspline": lambda: BIP.build(_controls(), basis="bspline", degree=2),
    "agrel": lambda: BIP.build([shapes.l_prism(center=(0, 0, 0)), shapes.half_torus(1.2, 0.4, 6, 8, center=(4, 0, 0))]),
}


@pytest.fixture(scope="module", params=list(CASES))
def shot(request, tmp_path_factory):
    bip = CASES[request.param]()
    folder = tmp_path_factory.mktemp(f"viewer-{request.param}")
    page = write_html(bip, folder / "view.html")
    out = viewer_shots(page, folder, TIMES, W, H)
    return request.param, bip, page, out


def _image(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _foreground(img: np.ndarray) -> np.ndarray:
    return np.abs(img - 255).max(axis=2) > 48  # the background is white; the shading never is


def _cpu_mask(bip, t, m):
    piece = bip.piece(t) if hasattr(bip, "piece") else bip
    view, proj = np.array(m["view"]), np.array(m["proj"])
    screen = project_with(view, proj, piece.evaluate(t), m["width"], m["height"])
    tri, _ = piece.structure.triangles()
    return coverage(screen, tri, m["width"], m["height"])


def test_page_is_ready_without_errors_or_requests(shot):
    name, bip, page, out = shot
    assert out["error"] is None
    assert out["pageErrors"] == []
    assert [c for c in out["console"] if "GL Driver Message" not in c] == []
    assert out["requests"] == [out["url"]]  # the page itself, from file://, and nothing else
    assert out["info"]["pieces"] == len(getattr(bip, "pieces", [bip]))
    assert out["info"]["webgl"].startswith("WebGL")


def test_screenshots_differ_along_t(shot):
    _, _, _, out = shot
    imgs = [_image(s["file"]) for s in out["shots"]]
    assert all(img.shape == (H, W, 3) for img in imgs)
    for a in range(len(imgs)):
        assert _foreground(imgs[a]).sum() > 500  # something was drawn
        for b in range(a):
            assert np.abs(imgs[a] - imgs[b]).max(axis=2).astype(bool).mean() > 0.005


def test_silhouette_matches_the_cpu_mesh_through_the_viewers_camera(shot):
    _, bip, _, out = shot
    for s in out["shots"]:
        gpu = _foreground(_image(s["file"]))
        cpu = _cpu_mask(bip, s["t"], s["matrices"])
        iou = (gpu & cpu).sum() / (gpu | cpu).sum()
        assert iou > 0.95, (s["t"], iou)


def test_weights_computed_in_the_page_are_the_basis(shot):
    _, bip, _, out = shot
    for s in out["shots"]:
        assert np.allclose(s["allWeights"], bip.weights(s["t"]) if not hasattr(bip, "pieces")
                           else bip.basis.weights(s["t"], len(bip.controls)), atol=1e-12)


def test_camera_is_deterministic_and_the_same_for_every_t(shot):
    _, _, _, out = shot
    m = [s["matrices"] for s in out["shots"]]
    assert all(x == m[0] for x in m) and m[0]["width"] == W and m[0]["height"] == H


def test_orbit_zoom_play_and_slider(shot):
    _, bip, _, out = shot
    it = out["interaction"]
    lo, hi = (bip.pieces[0].span.start, bip.pieces[-1].span.stop) if hasattr(bip, "pieces") else (0.0, 1.0)
    before, dragged, zoomed = (np.array(it[k]["view"]) for k in ("before", "dragged", "zoomed"))
    assert not np.allclose(before[:3, :3], dragged[:3, :3])  # the drag turned the camera
    assert np.allclose(dragged[:3, :3], zoomed[:3, :3])  # the wheel only moved it along its axis ...
    assert np.linalg.norm(zoomed[:3, 3]) > np.linalg.norm(dragged[:3, 3]) * 1.1  # ... away (wheel down)
    assert it["playing"] == "Pause" and lo < it["tPlayed"] < hi  # play advanced t
    assert it["tSlider"] == pytest.approx(lo + 0.5 * (hi - lo)) and it["label"] == f"t = {lo + 0.5 * (hi - lo):.3f}"


def test_page_is_self_contained():
    text = to_html(CASES["cubic"]())
    assert not re.search(r"https?://|//cdn|<script[^>]+src=|<link[^>]+href=|@import", text, re.I)
    assert "default-src 'none'" in text  # the content security policy forbids any fetch as well
    assert "window.bipcad" in text and 'type="range"' in text and "Play" in text
