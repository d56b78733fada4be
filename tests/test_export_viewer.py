"""The HTML viewer in real headless Chromium (Debian's package, driven by playwright-core):
the GPU-evaluated BIP has the silhouette of the CPU-evaluated one, frames differ along t,
an assembly draws every part at its own t on the shared clock, and the page loads nothing
from anywhere."""
from __future__ import annotations

import re

import numpy as np
import pytest
from PIL import Image

from bipcad import BIP, shapes
from bipcad.export._common import project_with
from bipcad.export.raster import coverage
from bipcad.export.viewer import to_html, write_html

from _assemblies import three_part_assembly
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


# ------------------------------------------------------------------ assemblies
TAUS = (0.0, 0.15, 0.5, 0.85, 1.0)  # before, inside and after the parts' windows


def _assembly():
    return three_part_assembly()


@pytest.fixture(scope="module")
def assembly_shot(tmp_path_factory):
    asm = _assembly()
    folder = tmp_path_factory.mktemp("viewer-assembly")
    page = write_html(asm, folder / "table.html")
    return asm, viewer_shots(page, folder, TAUS, W, H)


def _parts_at(asm, tau):
    """Each part's (vertices, triangles) at its local t of the shared time ``tau``."""
    out = []
    for bip, t in zip(asm.bips, asm.local_times(tau)):
        piece = bip.piece(t) if hasattr(bip, "piece") else bip
        out.append((piece.evaluate(float(t)), piece.structure.triangles()[0]))
    return out


def test_assembly_page_is_ready_without_errors_or_requests(assembly_shot):
    asm, out = assembly_shot
    assert out["error"] is None and out["pageErrors"] == []
    assert [c for c in out["console"] if "GL Driver Message" not in c] == []
    assert out["requests"] == [out["url"]]
    info = out["info"]
    assert info["parts"] == asm.names == ["left", "middle", "right"]
    assert info["windows"] == [[0.0, 0.6], [0.2, 0.7], [0.4, 1.0]] and info["domain"] == [0.0, 1.0]
    assert info["pieces"] == 4 and len(info["corners"]) == 4 and info["kind"] == "assembly"


def test_assembly_screenshots_differ_along_tau(assembly_shot):
    _, out = assembly_shot
    imgs = [_image(s["file"]) for s in out["shots"]]
    for a in range(len(imgs)):
        assert _foreground(imgs[a]).sum() > 500
        for b in range(a):
            assert np.abs(imgs[a] - imgs[b]).max(axis=2).astype(bool).mean() > 0.005, (TAUS[a], TAUS[b])


def test_assembly_silhouette_is_every_part_at_its_own_t(assembly_shot):
    asm, out = assembly_shot
    for s in out["shots"]:
        m = s["matrices"]
        view, proj = np.array(m["view"]), np.array(m["proj"])
        gpu = _foreground(_image(s["file"]))
        cpu = np.zeros_like(gpu)
        for v, tri in _parts_at(asm, s["t"]):
            cpu |= coverage(project_with(view, proj, v, m["width"], m["height"]), tri, m["width"], m["height"])
        iou = (gpu & cpu).sum() / (gpu | cpu).sum()
        assert iou > 0.95, (s["t"], iou)


def test_assembly_weights_are_each_parts_basis_at_its_local_t(assembly_shot):
    asm, out = assembly_shot
    for s in out["shots"]:
        expected = asm.weights(s["t"])
        for got in (s["weights"], s["allWeights"]):  # setT(tau) returns what weights(tau) does
            assert len(got) == len(expected)
            for g, e in zip(got, expected):
                assert np.allclose(g, e, atol=1e-12)


def test_assembly_camera_sees_every_part_at_every_tau(assembly_shot):
    asm, out = assembly_shot
    m = [s["matrices"] for s in out["shots"]]
    assert all(x == m[0] for x in m)
    view, proj = np.array(m[0]["view"]), np.array(m[0]["proj"])
    for tau in np.linspace(0, 1, 41):
        for v, _ in _parts_at(asm, tau):
            screen = project_with(view, proj, v, W, H)
            assert (screen[:, 0] >= 0).all() and (screen[:, 0] <= W).all(), tau
            assert (screen[:, 1] >= 0).all() and (screen[:, 1] <= H).all(), tau


def test_assembly_play_and_slider_run_the_shared_time(assembly_shot):
    _, out = assembly_shot
    it = out["interaction"]
    assert it["playing"] == "Pause" and 0 < it["tPlayed"] < 1
    assert it["tSlider"] == pytest.approx(0.5) and it["label"] == "t = 0.500"


# ------------------------------------------------------------------ a user's own basis
def test_a_users_own_basis_is_sent_as_keys_the_page_evaluates(tmp_path):
    import warnings

    from bipcad import Bernstein
    from bipcad.export._common import SampledWeightsWarning, hermite
    from bipcad.export.viewer import viewer_data

    from _user_basis import Squared

    bip = BIP.build(_controls()[:3], basis=Squared())
    with pytest.warns(SampledWeightsWarning, match="viewer samples them"):
        data = viewer_data(bip, fit_error=1e-8)
    basis = data["basis"]
    assert basis["name"] == "keys" and basis["sampled"] is True and basis["maxError"] <= 1e-8
    (span,) = basis["spans"]
    t = np.linspace(0, 1, 201)
    w = hermite(span["times"], np.array(span["values"]), np.array(span["slopes"]), t)
    assert np.abs(w - bip.basis.weights(t, 3)).max() <= 2e-8

    class Renamed(Bernstein):  # says "bezier" but is not the page's Bernstein: keys as well
        weights, degree_on = Squared.weights, Squared.degree_on

    with pytest.warns(SampledWeightsWarning):
        assert viewer_data(BIP.build(_controls()[:3], basis=Renamed()))["basis"]["name"] == "keys"
    with warnings.catch_warnings():
        warnings.simplefilter("error", SampledWeightsWarning)  # the page evaluates these itself
        assert viewer_data(CASES["cubic"]())["basis"]["name"] == "bezier"
    with pytest.warns(SampledWeightsWarning):
        page = write_html(bip, tmp_path / "squared.html", fit_error=1e-8)
    out = viewer_shots(page, tmp_path, TIMES, W, H)
    assert out["error"] is None and out["pageErrors"] == []
    for s in out["shots"]:
        assert np.allclose(s["allWeights"], bip.basis.weights(s["t"], 3), rtol=0, atol=2e-8)
        gpu, cpu = _foreground(_image(s["file"])), _cpu_mask(bip, s["t"], s["matrices"])
        assert (gpu & cpu).sum() / (gpu | cpu).sum() > 0.95, s["t"]
