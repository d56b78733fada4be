"""Clean pictures of non-convex morphs (issue 14, item 2): the AGREL surface against the exact solid.

For non-convex controls the BIP is the paper's AGREL surface: it lies in S(t) and contains
its boundary. Many of its faces share one plane for every t (same normal, same height of
each control's generating feature along it: the plane's offset is sum_k w_k h_k) and
overlap there, e.g. the 224 parallelograms (edge of torus A + edge of torus B) that tile the
flat top of two coaxial tori. These tests check, against the exact solid
(``ExactBIP.build(controls).solid(t)``):

* the paper's property: every point of the exact boundary lies on the AGREL surface;
* that no AGREL face is redundant: none is covered, for every t, by a coplanar one (so
  there is nothing exact to merge away; the overlaps are partial and move with t);
* the keyframe sheet (the numpy z-buffer) draws the AGREL surface as the exact solid looks;
* the HTML viewer in headless Chromium: silhouette and flat-top shading against a CPU
  rendering of the exact solid through the page's own camera matrices.

Measured here: the shards on the flat top are not coplanar faces fighting (they share one
normal, so one colour, and the flat top drawn alone is spotless) but single MSAA samples at
the edges of the top's faces where the surplus AGREL faces beneath it win; with the page's
antialias off they go: the page draws without MSAA (the last test).
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image
from scipy import ndimage

from bipcad import BIP, shapes
from bipcad.minkowski.construct import Structure
from bipcad.export._common import default_camera, project_with
from bipcad.export.raster import rasterize, shade
from bipcad.export.sheet import render_frame, render_mesh
from bipcad.export.viewer import write_html
from bipcad.exact.exact_bip import ExactBIP
from bipcad.core.tolerance import TOL

from _node import viewer_shots

TIMES = (0.25, 0.5, 0.75)


def coaxial_tori():
    return [shapes.torus(2.0, 0.75, 16, 12), shapes.torus(1.5, 0.5, 16, 12, center=(0.0, 0.0, 3.0))]


def side_tori():
    return [shapes.torus(2.0, 0.75, 16, 12), shapes.torus(1.5, 0.5, 16, 12, center=(6.0, 0.0, 0.0))]


def l_and_half_torus():
    return [shapes.l_prism(center=(0.0, 0.0, 0.0)), shapes.half_torus(1.2, 0.4, 6, 8, center=(4.0, 0.0, 0.0))]


CASES = {"coaxial tori": coaxial_tori, "side tori": side_tori, "L + half-torus": l_and_half_torus}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    ctrl = CASES[request.param]()
    return request.param, ctrl, BIP.build(ctrl), ExactBIP.build(ctrl)


def _diag(points) -> float:
    return float(np.linalg.norm(np.ptp(np.asarray(points), axis=0)))


# ------------------------------------------------------------------ the paper's property
@pytest.mark.parametrize("t", TIMES)
def test_exact_boundary_lies_on_the_agrel_surface(case, t):
    name, _, bip, exact = case
    assert not bip.exact
    solid = exact.solid(t)
    surface = bip.mesh(t)
    points, _ = trimesh.sample.sample_surface(solid, 600, seed=int(100 * t))
    _, dist, _ = trimesh.proximity.closest_point(surface, points)
    diag = _diag(solid.vertices)
    assert dist.max() <= 1e-9 * diag, (name, t, dist.max() / diag)


@pytest.mark.parametrize("t", (0.3, 0.6))
def test_support_faces_are_on_the_exact_boundary_and_the_others_include_surplus(case, t):
    name, _, bip, exact = case
    flag = bip.support_faces()
    assert flag.any() and not flag.all(), name
    solid = exact.solid(t)
    diag = _diag(solid.vertices)
    v = bip.evaluate(t)
    tri, face = bip.structure.triangles()
    rng = np.random.default_rng(int(10 * t))

    def distances(mask):
        tris = v[tri[mask[face]]]
        r = rng.random((len(tris), 2))
        r = np.where(r.sum(axis=1, keepdims=True) > 1, 1 - r, r)  # uniform in each triangle
        pts = tris[:, 0] + r[:, :1] * (tris[:, 1] - tris[:, 0]) + r[:, 1:] * (tris[:, 2] - tris[:, 0])
        return trimesh.proximity.closest_point(solid, pts)[1]

    assert distances(flag).max() <= 1e-9 * diag, name  # one point in every triangle of a support face
    assert distances(~flag).max() > 1e-3 * diag, name  # some other face is surplus, inside S(t)
    assert bip.support_faces().sum() == flag.sum()


def test_every_face_of_a_convex_bip_is_a_support_face():
    assert BIP.build([shapes.box(), shapes.uv_sphere(1, 12, 6, center=(3, 0, 0))]).support_faces().all()


# ------------------------------------------------------------------ coplanar groups
def coplanar_groups(bip, tol=TOL) -> list[np.ndarray]:
    """Faces that share one plane for every t: the same normal (the builder keeps one
    normal per direction) and the same height of each control's feature along it."""
    s = bip.structure
    first = s.tuples[s.loops[s.offsets[:-1]]]  # (F, K): one vertex tuple of each face
    pts = [bip.controls[c].vertices for c in bip.span.controls]
    heights = np.stack([np.einsum("ij,ij->i", s.normals, p[first[:, k]]) for k, p in enumerate(pts)], axis=1)
    linear = tol.linear(np.concatenate(pts))
    key = np.concatenate([np.round(s.normals / tol.angle), np.round(heights / linear)], axis=1).astype(np.int64)
    _, group = np.unique(key, axis=0, return_inverse=True)
    group = group.reshape(-1)
    return [np.flatnonzero(group == g) for g in range(group.max() + 1)]


def features(bip, f: int) -> list[np.ndarray]:
    """Control k's feature of face f as its vertex indices: the k-components of the face's
    vertex tuples (every vertex of a summand of a Minkowski sum of convex polygons is the
    component of some vertex of the sum)."""
    loop = bip.structure.face(f)
    return [np.unique(bip.structure.tuples[loop, k]) for k in range(len(bip.span.controls))]


def covers(bip, f: int, g: int, normal, tol=TOL) -> bool:
    """True when face g lies inside face f for every t (same plane assumed).

    ``F(w) = sum_k w_k F_k`` is the intersection of its half-planes ``u . x <= h_F(w)(u)`` over
    ``u`` in the in-plane normals and directions (both signs) of every edge of every ``F_k``
    (a Minkowski sum's edge normals are among its summands'; the directions pin a sum that
    degenerates to a segment). Support functions add, so ``h_G(w)(u) - h_F(w)(u) =
    sum_k w_k (h_{G_k}(u) - h_{F_k}(u))``: with every term <= 0 the face g is inside f for
    every non-negative weight vector, i.e. for every t of every basis bipcad has."""
    pts = [bip.controls[c].vertices for c in bip.span.controls]
    F, G = features(bip, f), features(bip, g)
    dirs = []
    for k, p in enumerate(pts):
        q = p[F[k]]
        for a in range(len(q)):
            for b in range(a + 1, len(q)):
                d = (q[b] - q[a]) / np.linalg.norm(q[b] - q[a])
                perp = np.cross(normal, d)
                dirs += [d, -d, perp, -perp]
    U = np.array(dirs)
    linear = tol.linear(np.concatenate(pts))
    return all(np.all((p[G[k]] @ U.T).max(axis=0) <= (p[F[k]] @ U.T).max(axis=0) + linear)
               for k, p in enumerate(pts))


def _census(bip):
    groups = [g for g in coplanar_groups(bip) if len(g) > 1]
    covered = sum(1 for grp in groups for g in grp for f in grp
                  if f != g and covers(bip, f, g, bip.structure.normals[f]))
    return groups, covered


def test_no_agrel_face_is_covered_by_a_coplanar_one_for_every_t(case):
    # every face of a coplanar group contributes area at some t: dropping one would open a
    # hole in the surface; the overlaps are partial and move with t (see the module notes)
    name, _, bip, _ = case
    groups, covered = _census(bip)
    assert groups, name  # the cases do have coplanar groups
    assert covered == 0, (name, covered)
    if name == "coaxial tori":  # the flat top: every edge of A with every non-parallel edge of B
        assert max(len(g) for g in groups) == 224


def test_the_cover_oracle_finds_a_duplicate():
    # the oracle above is only worth its silence if it speaks: a copy of a face is covered
    bip = BIP.build(coaxial_tori())
    s = bip.structure
    top = coplanar_groups(bip)
    big = max(top, key=len)
    f = int(big[0])
    loop = s.face(f)
    dup = Structure(s.tuples, np.concatenate([s.loops, loop]), np.concatenate([s.offsets, [len(s.loops) + len(loop)]]),
                    np.concatenate([s.normals, s.normals[f:f + 1]]), False)
    twin = BIP(bip.controls, bip.basis, bip.span, dup, False)
    assert covers(twin, f, s.n_faces, s.normals[f]) and covers(twin, s.n_faces, f, s.normals[f])
    # a parallelogram does not cover a different one of its group
    assert not covers(bip, f, int(big[1]), s.normals[f])


# ------------------------------------------------------------------ the keyframe sheet
def _top_mask(vertices, triangles, normals, screen_fn, width, height, axis_up=np.array([0.0, 0.0, 1.0])):
    """(H, W) bool: pixels where the nearest face of a mesh is its flat top (normal +z)."""
    up = (np.asarray(normals) @ axis_up > 1 - 1e-9).astype(float)
    img, depth = rasterize(screen_fn(vertices), triangles, np.stack([up, up, up], axis=1), width, height,
                           background=(0.0, 0.0, 0.0))
    return img[..., 0] > 0.5, np.isfinite(depth)


@pytest.mark.parametrize("t", TIMES)
def test_sheet_frame_of_the_agrel_surface_looks_like_the_exact_solid(case, t):
    name, _, bip, exact = case
    cam = default_camera(bip)
    W = H = 240
    agrel = render_frame(bip, t, cam, W, H, supersample=1)
    solid = exact.solid(t)
    ref = render_mesh(np.asarray(solid.vertices), np.asarray(solid.faces), np.asarray(solid.face_normals), cam, W, H,
                      supersample=1)
    fg_a = np.abs(agrel - 1).max(axis=2) > 0.02
    fg_r = np.abs(ref - 1).max(axis=2) > 0.02
    iou = (fg_a & fg_r).sum() / (fg_a | fg_r).sum()
    assert iou > 0.999, (name, t, iou)
    # shade agreement away from edges (a pixel on an edge may take either face's colour):
    # measured, every such pixel agrees; without the flat top's 224 faces, 1,793 to 2,593 do not
    inner = ndimage.binary_erosion(fg_a & fg_r, iterations=1)
    diff = np.abs(agrel - ref).max(axis=2)[inner]
    assert int((diff > 2 / 255).sum()) == 0, (name, t, int((diff > 2 / 255).sum()))


# ------------------------------------------------------------------ the viewer in Chromium
W_PAGE, H_PAGE = 640, 480


def _page_rows(folder, replace=None):
    """Screenshots of the tori's page at TIMES and the exact solid drawn through each
    screenshot's camera; ``replace`` = (old, new) edits the written page first."""
    ctrl = coaxial_tori()
    bip, exact = BIP.build(ctrl), ExactBIP.build(ctrl)
    page = write_html(bip, folder / "tori.html")
    if replace is not None:
        text = open(page, encoding="utf-8").read()
        assert text.count(replace[0]) == 1, replace[0]
        with open(page, "w", encoding="utf-8") as fh:
            fh.write(text.replace(*replace))
    out = viewer_shots(page, folder, TIMES, W_PAGE, H_PAGE)
    assert out["error"] is None and out["pageErrors"] == []
    rows = []
    for s in out["shots"]:
        m = s["matrices"]
        view, proj = np.array(m["view"]), np.array(m["proj"])
        solid = exact.solid(s["t"])
        v, tri, nrm = np.asarray(solid.vertices), np.asarray(solid.faces), np.asarray(solid.face_normals)
        ok = np.isfinite(nrm).all(axis=1)
        tri, nrm = tri[ok], nrm[ok]

        def screen(x):
            return project_with(view, proj, x, m["width"], m["height"])

        # the page lights with the camera's back vector (eye - target): the view matrix's third row
        img, depth = rasterize(screen(v), tri, shade(nrm, view[2, :3]), m["width"], m["height"])
        top, _ = _top_mask(v, tri, nrm, screen, m["width"], m["height"])
        gpu = np.asarray(Image.open(s["file"]).convert("RGB")).astype(float) / 255
        rows.append({"t": s["t"], "gpu": gpu, "cpu": img, "cpu_fg": np.isfinite(depth), "top": top})
    return rows


@pytest.fixture(scope="module")
def page_shots(tmp_path_factory):
    return _page_rows(tmp_path_factory.mktemp("agrel-clean"))


def _gpu_fg(img):
    return np.abs(img - 1).max(axis=2) > 48 / 255


def test_viewer_silhouette_is_the_exact_solids(page_shots):
    for r in page_shots:
        gpu, cpu = _gpu_fg(r["gpu"]), r["cpu_fg"]
        iou = (gpu & cpu).sum() / (gpu | cpu).sum()
        assert iou > 0.97, (r["t"], iou)


def _shards(r) -> int:
    """Pixels of the exact solid's flat top (2 pixels in from its edges) whose page colour
    differs from the exact solid's by more than 6 of 255 levels (the page lights in
    mediump floats: about 3 levels everywhere)."""
    top = ndimage.binary_erosion(r["top"] & r["cpu_fg"], iterations=2)
    diff = np.abs(r["gpu"] - r["cpu"]).max(axis=2)
    return int((top & (diff > 6 / 255)).sum())


def test_viewer_flat_top_is_mostly_the_exact_solids_shade(page_shots):
    # what holds today: the flat top is drawn, and nearly all of it in the exact solid's shade
    for r in page_shots:
        top = ndimage.binary_erosion(r["top"] & r["cpu_fg"], iterations=2)
        assert top.sum() > 3000, r["t"]
        assert _shards(r) < 0.01 * top.sum(), (r["t"], _shards(r), int(top.sum()))


def test_viewer_flat_top_has_no_shards(page_shots):
    # the page draws without MSAA: with it, Chromium (SwiftShader) showed 2, 23 and 17 off-shade
    # pixels (of 7,201, 9,887 and 6,570) on the flat top at t = 0.25, 0.5, 0.75, single samples
    # of the AGREL faces beneath it, where the CPU z-buffer shows none
    assert sum(_shards(r) for r in page_shots) <= 3, [_shards(r) for r in page_shots]
    for r in page_shots:
        gpu, cpu = _gpu_fg(r["gpu"]), r["cpu_fg"]
        assert (gpu & cpu).sum() / (gpu | cpu).sum() > 0.999, r["t"]


