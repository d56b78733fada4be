"""The keyframe sheet: a PNG row of flat-shaded frames (the paper's Fig. 4), rendered headless."""
from __future__ import annotations

import os

import numpy as np
import pytest
from PIL import Image

from bipcad import BIP
from bipcad.export._common import default_camera, project
from bipcad.export.chart import CHART_HEIGHT
from bipcad.export.raster import coverage, png_bytes, rasterize
from bipcad.export.sheet import render_frame, render_sheet, write_sheet
from bipcad.polyhedron.shapes import fig4_primitives  # the paper's Fig. 4 from tessellated primitives


@pytest.fixture(scope="module")
def fig4():
    return BIP.build(fig4_primitives(segments=12, torus_segments=6))


def test_sheet_png_size_and_panels_differ(fig4, tmp_path):
    path = write_sheet(fig4, tmp_path / "sheet.png", times=[0, 0.25, 0.5, 0.75, 1], width=160, height=120)
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    assert img.shape == (120 + 24 + CHART_HEIGHT, 5 * 160, 3)  # the frames, their labels, the chart
    panels = [img[:120, i * 160:(i + 1) * 160 - 1] for i in range(5)]
    fg = [np.abs(p - 255).max(axis=2) > 30 for p in panels]
    assert all(f.mean() > 0.03 for f in fg)  # each panel shows a shape
    for a in range(5):
        for b in range(a):
            assert (fg[a] != fg[b]).mean() > 0.01, (a, b)  # ... a different one
    # flat shading: several distinct face shades, not one flat colour
    assert len(np.unique(panels[0][fg[0]].reshape(-1, 3), axis=0)) >= 3
    # the labels are drawn under the panels
    assert (img[120:, :] < 128).any()
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".part")]


def test_frame_render_matches_the_projected_mesh(fig4):
    cam = default_camera(fig4, aspect=1.0)
    img = render_frame(fig4, 0.5, cam, 200, 200, supersample=1)
    drawn = np.abs(img - 1.0).max(axis=2) > 0.02
    mask = coverage(project(cam, fig4.evaluate(0.5), 200, 200), fig4.structure.triangles()[0], 200, 200)
    assert (drawn & mask).sum() / (drawn | mask).sum() > 0.99


def test_rasterizer_depth_and_png_roundtrip():
    # two overlapping squares: the nearer one (smaller depth) wins where they overlap
    sq = np.array([[2, 2, 0.5], [12, 2, 0.5], [12, 12, 0.5], [2, 12, 0.5]], float)
    near = sq + [4, 4, -0.5]
    tri = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    img, depth = rasterize(np.concatenate([sq, near]), tri, np.array([[1, 0, 0]] * 2 + [[0, 0, 1]] * 2), 20, 20)
    assert np.allclose(img[10, 10], [0, 0, 1]) and np.allclose(img[3, 3], [1, 0, 0])
    assert np.allclose(img[0, 0], [1, 1, 1]) and np.isinf(depth[0, 0])
    assert coverage(sq, tri[:2], 20, 20).sum() == 100  # 10 x 10 pixel centres
    import io

    back = np.asarray(Image.open(io.BytesIO(png_bytes(img))).convert("RGB"))
    assert np.array_equal(back, np.round(img * 255).astype(np.uint8))


def test_fig4_primitives_are_the_papers_figure():
    block, sphere, cone, arch = fig4_primitives()
    assert [c.name for c in (block, sphere, cone, arch)] == ["box", "sphere", "cone", "half-torus"]
    assert block.is_convex and sphere.is_convex and cone.is_convex and not arch.is_convex
    lo, hi = arch.bounds
    assert lo[2] == pytest.approx(0, abs=1e-12) and hi[2] > 1.5  # the arch stands on z = 0
    assert hi[0] - lo[0] > hi[1] - lo[1]  # ... in the xz-plane
    assert [c.bounds.mean(axis=0)[0] < d.bounds.mean(axis=0)[0] for c, d in
            zip((block, sphere, cone), (sphere, cone, arch))] == [True] * 3  # left to right


def test_a_users_own_basis_draws_its_weights(fig4):
    from _user_basis import Squared

    bip = BIP.build(fig4.controls, basis=Squared())
    times = np.array([0.0, 0.3, 0.7, 1.0])
    cam = default_camera(fig4, aspect=1.0)
    for t in times:  # the frame at t is the Bezier BIP's at t**2: the basis's weights, not Bernstein's
        assert np.allclose(render_frame(bip, t, cam, 120, 120, supersample=1),
                           render_frame(fig4, t**2, cam, 120, 120, supersample=1), rtol=0, atol=1e-9)
    sheet = render_sheet(bip, times, 120, 100, labels=False, curves=False)
    assert np.allclose(sheet, render_sheet(fig4, times**2, 120, 100, labels=False, curves=False), rtol=0, atol=1e-9)
    assert not np.allclose(sheet, render_sheet(fig4, times, 120, 100, labels=False, curves=False), rtol=0,
                           atol=1e-3)


def test_any_morph_draws_its_surface_an_exact_bip_its_solid(tmp_path):
    from bipcad import ExactBIP, shapes
    from bipcad.core.triangles import triangle_normals
    from bipcad.export.sheet import render_mesh

    exact = ExactBIP.build([shapes.l_prism(center=(3, 1, 2)), shapes.torus(1.5, 0.5, 8, 6, center=(-4, 2, 1))])
    cam = default_camera(exact.bips[0])
    for t in (0.0, 0.4, 1.0):
        v, tri = exact.solid_arrays(t)
        want = render_mesh(v, tri, triangle_normals(v, tri)[0], cam, 96, 96)
        assert np.array_equal(render_frame(exact, t, cam, 96, 96), want)
    sheet = render_sheet(exact, [0.0, 0.5, 1.0], 64, 64)
    assert sheet.shape == (64 + 24 + CHART_HEIGHT, 3 * 64, 3)
    panels = [sheet[:64, i * 64:(i + 1) * 64] for i in range(3)]
    assert all((p < 0.99).any() for p in panels)  # something is drawn in each
    assert not np.array_equal(panels[0], panels[1])
    assert os.path.getsize(write_sheet(exact, tmp_path / "exact.png", [0.5], 48, 48)) > 0
