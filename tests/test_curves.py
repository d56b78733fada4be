"""The volume and bounding size over t (bipcad.export.curves): exact everywhere for convex
controls (the volume a polynomial of degree 3d per span: mixed volumes), the exact frames'
volumes otherwise; the sheet's chart draws them and the manifest carries the same numbers."""
from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from bipcad import BIP, ExactBIP, shapes
from bipcad.export.chart import CHART_HEIGHT, _PLOT, _TITLE, _VOLUME, chart_image, t_axis
from bipcad.export.curves import bernstein_values, bounds_at, curves, frame_volumes, volume_polynomial
from bipcad.export.frames import export_frames
from bipcad.export.sheet import render_sheet

RNG_T = np.random.default_rng(7).uniform(0, 1, 9)


@pytest.fixture(scope="module")
def four():
    return BIP.build([shapes.box((2, 1, 1)), shapes.uv_sphere(1, 10, 5, center=(3, 0, 2)),
                      shapes.cone(1, 2, 10, center=(6, 0, 2)), shapes.box((1, 1, 2), center=(9, 0, 0))])


def _mesh_volume(morph, t):  # trimesh's, not ours
    return trimesh.Trimesh(*morph.frame_arrays(float(t)), process=False).volume


def test_two_boxes_volume_is_the_product_of_their_blended_sides():
    a, b = np.array([2.0, 1.0, 3.0]), np.array([0.5, 4.0, 1.0])
    bip = BIP.build([shapes.box(tuple(a)), shapes.box(tuple(b), center=(7, 1, -2))])
    (span,) = volume_polynomial(bip)
    assert span["degree"] == 3 and (span["start"], span["stop"]) == (0.0, 1.0)
    want = np.prod((1 - RNG_T[:, None]) * a + RNG_T[:, None] * b, axis=1)
    assert np.allclose(bernstein_values(span["bernstein"], 0, 1, RNG_T), want, rtol=1e-12, atol=0)
    sizes = np.array([np.ptp(bounds_at(bip, t), axis=0) for t in RNG_T])
    assert np.allclose(sizes, (1 - RNG_T[:, None]) * a + RNG_T[:, None] * b, rtol=1e-13)


def test_convex_volume_is_exact_at_every_t_bezier_and_bspline(four):
    (span,) = volume_polynomial(four)
    assert span["degree"] == 9  # a cubic form in cubic weights
    c = curves(four, RNG_T)
    assert c.volume_exact and len(c.t) >= 129
    assert np.allclose(c.frame_volume, [_mesh_volume(four, t) for t in RNG_T], rtol=1e-11, atol=0)
    between = c.t[(c.t > 0.1) & (c.t < 0.9)][::17]  # the drawn samples, not only the frames
    assert np.allclose(c.volume[np.isin(c.t, between)], [_mesh_volume(four, t) for t in between], rtol=1e-11)
    spline = BIP.build(four.controls + [shapes.octahedron(center=(2, 2, 2))], basis="bspline", degree=2)
    spans = volume_polynomial(spline)
    assert len(spans) == 3 and {s["degree"] for s in spans} == {6}
    c = curves(spline, RNG_T)
    assert np.allclose(c.frame_volume, [_mesh_volume(spline, t) for t in RNG_T], rtol=1e-11, atol=0)


def test_bounds_are_exact_for_any_controls_and_assemblies(four):
    from _assemblies import three_part_assembly

    exact = ExactBIP.build([shapes.l_prism(center=(3, 1, 2)), shapes.box((1, 2, 1), center=(-4, 0, 1))])
    table = three_part_assembly()
    for morph in (four, exact, table):
        for t in (0.0, 0.3, 0.55, 1.0):
            v = np.asarray(morph.frame_arrays(t)[0])
            assert np.allclose(bounds_at(morph, t), [v.min(axis=0), v.max(axis=0)], rtol=0, atol=1e-12)
    assert volume_polynomial(exact) is None and volume_polynomial(table) is None
    c = curves(exact, [0.0, 0.5, 1.0])
    assert not c.volume_exact and np.allclose(c.frame_volume, frame_volumes(exact, [0, 0.5, 1]))
    assert np.allclose(c.frame_volume, [_mesh_volume(exact, t) for t in (0, 0.5, 1)], rtol=1e-12)
    surface = BIP.build(exact.controls)  # its frames are the AGREL surface: no volume but the solids'
    assert curves(surface, [0.5]).volume is None
    assert curves(surface, [0.5], [2.5]).frame_volume.tolist() == [2.5]


def test_the_manifest_carries_the_numbers_the_sheet_draws(four, tmp_path):
    times = [0.0, 0.2, 0.5, 1.0]
    doc = export_frames(four, times, tmp_path, progress=False)
    on_disk = json.loads((tmp_path / "frame-manifest.json").read_text())
    assert on_disk["curves"] == doc["curves"]
    cur = on_disk["curves"]
    assert cur["volume_exact"] and len(cur["t"]) == len(cur["size"]) == len(cur["volume"])
    (span,) = cur["volume_polynomial"]
    for f in on_disk["frames"]:
        assert bernstein_values(span["bernstein"], 0, 1, f["t"])[0] == pytest.approx(f["volume"], rel=1e-11)
        mesh = four.mesh(f["t"])
        assert np.allclose(f["bounds"], mesh.bounds, rtol=0, atol=1e-12)
        k = cur["t"].index(f["t"])
        assert np.allclose(cur["size"][k], np.ptp(mesh.bounds, axis=0), atol=1e-12)
    sheet_curves = curves(four, times)  # what the sheet's chart is drawn from
    assert np.allclose(sheet_curves.volume[np.isin(sheet_curves.t, cur["t"])],
                       np.array(cur["volume"])[np.isin(cur["t"], sheet_curves.t)], rtol=1e-13)
    nonconvex = ExactBIP.build([shapes.l_prism(), shapes.box(center=(3, 0, 0))])
    doc = export_frames(nonconvex, [0, 0.5, 1], tmp_path / "nc", progress=False)
    assert doc["curves"]["volume"] is None and not doc["curves"]["volume_exact"]  # the frames' own volumes


def test_the_chart_draws_the_volume_where_it_is(tmp_path):
    a, b = np.array([2.0, 1.0, 3.0]), np.array([0.5, 4.0, 1.0])
    bip = BIP.build([shapes.box(tuple(a)), shapes.box(tuple(b), center=(7, 1, -2))])
    times = np.linspace(0, 1, 5)
    width = 5 * 120
    c = curves(bip, times, samples=width)
    img = chart_image(c, (0, 1), width, times, 5)
    assert img.shape == (CHART_HEIGHT, width, 3)
    x0, x1 = t_axis(times, (0, 1), width, 5)
    assert (x0, x1) == (60, width - 60)  # each frame's t under its panel's centre
    scale = 1.05 * np.abs(c.volume).max()
    drawn = np.all(np.isclose(img, _VOLUME, atol=1e-6), axis=2)
    for col in range(int(x0) + 3, int(x1) - 3, 37):
        t = (col - x0) / (x1 - x0)
        want = _TITLE + _PLOT - 1 - np.prod((1 - t) * a + t * b) / scale * (_PLOT - 4)
        rows = np.flatnonzero(drawn[:, col])
        assert len(rows) and abs(rows.mean() - want) < 2.5, (col, rows, want)
    # a BIP of non-convex controls draws its surface: no volume without its solids' volumes
    surface = BIP.build([shapes.l_prism(), shapes.box(center=(3, 0, 0))])
    plain = render_sheet(surface, times, 64, 64)[64 + 24:]
    assert not np.all(np.isclose(plain, _VOLUME, atol=1e-6), axis=2)[:_TITLE + _PLOT].any()
    given = render_sheet(surface, times, 64, 64, volumes=(times, frame_volumes(ExactBIP.build(surface.controls),
                                                                              times)))[64 + 24:]
    assert np.all(np.isclose(given, _VOLUME, atol=1e-6), axis=2)[:_TITLE + _PLOT].any()


def test_cli_sheet_of_nonconvex_controls_shows_their_exact_volumes(tmp_path, capsys):
    from PIL import Image

    from bipcad.cli import main

    a, b = tmp_path / "a.stl", tmp_path / "b.stl"
    shapes.l_prism().to_trimesh().export(a)
    shapes.box(center=(3, 0, 0)).to_trimesh().export(b)
    assert main(["morph", str(a), str(b), "-t", "0:1:3", "--sheet", str(tmp_path / "s.png"), "-q"]) == 0
    img = np.asarray(Image.open(tmp_path / "s.png").convert("RGB")).astype(float) / 255
    chart = img[-CHART_HEIGHT:]
    assert (np.abs(chart - _VOLUME).max(axis=2) < 2 / 255)[:_TITLE + _PLOT].sum() > 50  # the volume's line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.stl", "b.stl", "s.png"]
