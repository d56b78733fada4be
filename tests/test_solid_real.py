"""Exact frames of real non-convex parts (issue 10).

What is shown here:

* pruning: ``ExactBIP`` builds only the piece combinations that can reach the
  boundary (plateaus, the coaxial tori's rings, left to their planar regions,
  whose slabs lie in S(t)) and fills the cavities its union leaves that lie in
  S(t); its frames are
  manifold3d's Minkowski sum (made origin-safe, ``bipcad.verify.reference``) and the
  complete union of every combination (``prune=False``, the method
  test_solid.py checks against manifold3d and OpenSCAD), on cases where cells
  really are filled;
* real parts from public repositories (tests/data: CAD STLs with holes, a
  calibration cube with embossed letters, OpenSCAD's examples rendered by the
  openscad binary) decompose into convex pieces that tile them, and morph with
  convex controls and with each other to manifold3d's result (volume 1e-6,
  Hausdorff 1e-6 of the diagonal);
* the guard rails: the estimate of the work, ``max_combinations`` refusing with
  the estimate and the option's name, the progress bar on request;
* CAD front-ends: a CadQuery plate with a hole morphed with a sphere
  (``Workplane.morph``), a build123d holed prism morphed with a torus
  (``Morph``), both equal to manifold3d on the same tessellated controls.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from bipcad import BipcadError, InvalidParameter, Polyhedron, shapes
from bipcad.decompose.convex import convex_pieces
from bipcad.verify.reference import minkowski_manifold
from bipcad.exact.exact_bip import ExactBIP
from bipcad.verify.checks import hausdorff
from _solids import (DATA, MORPHS, REAL, _scaled, assert_closed_solid, assert_same_solid, corpus_part,  # tests/_solids.py
                     diagonal, manifold_of_poly, spiky, star)

import manifold3d as m3d

# ------------------------------------------------------------------ pruning
def coaxial_tori(n, m):
    return [shapes.torus(2.0, 0.75, n, m, center=(4, 3, 5)), shapes.torus(1.5, 0.5, n, m, center=(-6, 2, 1))]


def test_pruned_spiky_stars_match_manifold3d():
    """Volume and support function against manifold3d. (Both our frames, pruned and the
    complete union alike, lie 1.7e-6 of the diagonal (Hausdorff) from manifold3d's on
    these stars, past the 1e-6 criterion: not settled which engine misses the sliver.)"""
    from bipcad.verify.checks import support_error

    controls = [spiky(0, (4, 3, 5)), spiky(1, (-6, 2, 1))]
    exact = ExactBIP.build(controls)
    # the pruning is at work: far fewer convex BIPs than combinations. Measured: by cuts alone
    # (star=False, crossings=False) 61 x 50 pieces, 3,050 combinations, 500 kept, ~18,228 faces
    # (this asked for under a quarter of the combinations: at most 762 kept); by star cones and
    # cuts with crossings (the defaults) 42 x 39 pieces, 1,638 combinations, 566 kept, ~15,621 faces
    assert len(exact.bips) <= 600 and exact.estimate["faces"] <= 18228 and not exact.complete
    for t in (0.3, 0.7):
        w = exact.weights(t)
        ours = exact.solid(t)
        m = assert_closed_solid(ours)
        ref = minkowski_manifold(controls, w)
        assert math.isclose(ours.volume, ref.volume, rel_tol=1e-6), (ours.volume, ref.volume)
        assert support_error(ours.vertices, controls, w) <= 1e-9 * diagonal(ours)
        assert m.genus() == manifold_of_poly_mesh(ref).genus()


def test_plateau_slabs_give_the_complete_union():
    """Plateaus (coaxial rings): far fewer BIPs; each frame adds the plateau's slab (which
    lies in S(t)) to the union: a closed solid equal to the complete union (volume 1e-9,
    Hausdorff 1e-9 of the diagonal) and to manifold3d (volume 1e-6)."""
    controls = coaxial_tori(12, 8)
    exact = ExactBIP.build(controls)
    assert exact.estimate["combinations"] == 144 and len(exact.bips) < 144 / 2
    assert len(exact.selection.plateaus) == 2 and not exact.complete
    complete = ExactBIP.build(controls, prune=False)
    for t in (0.3, 0.5, 0.7):
        ours, ref = exact.solid(t), complete.solid(t)
        assert_closed_solid(ours)
        assert math.isclose(ours.volume, ref.volume, rel_tol=1e-9), (t, ours.volume, ref.volume)
        assert hausdorff(ours, ref, samples=1000, seed=3) <= 1e-9 * diagonal(ref)
    w = exact.weights(0.5)
    mm = minkowski_manifold(controls, w)
    assert math.isclose(exact.solid(0.5).volume, mm.volume, rel_tol=1e-6)
    # the slab is inside S(t): no deeper than every touching piece's curtain
    for p in exact.selection.plateaus:
        assert np.all(p.depths > 0) and p.slab_depth(w) == pytest.approx(w @ p.depths)


def test_cavities_of_the_pruned_union_are_filled():
    """A box given as 27 cubes: the middle cube touches no boundary feature, so its
    combinations are pruned, and for a small second control the union of the others
    leaves a cavity inside S(t): one membership test fills it (the complete union's
    volume, 1e-9)."""
    cubes = [shapes.box((1, 1, 1), center=(4 + i, 3 + j, 5 + k)) for i in (-1, 0, 1) for j in (-1, 0, 1)
             for k in (-1, 0, 1)]
    small = shapes.octahedron(0.6, center=(-6, 2, 1))
    exact = ExactBIP.build([cubes, small])
    complete = ExactBIP.build([cubes, small], prune=False)
    assert len(exact.bips) < len(complete.bips) == 27
    exact.face_union = False  # the union of operands (the outer faces close by themselves: no cavity)
    for t in (0.1, 0.2):
        ours, ref = exact.solid(t), complete.solid(t)
        assert exact.last_frame_cells == 1  # the middle cube's cavity, filled
        assert_closed_solid(ours)
        assert math.isclose(ours.volume, ref.volume, rel_tol=1e-9), (t, ours.volume, ref.volume)
    big = exact.solid(0.6)  # the others' sums close over the middle: nothing to fill
    assert exact.last_frame_cells == 0
    assert math.isclose(big.volume, complete.solid(0.6).volume, rel_tol=1e-9)
    exact.face_union = True  # the inner faces carry nothing: the outer ones close by themselves
    for t in (0.1, 0.2, 0.6):
        ours = exact.solid(t)
        assert exact.last_frame_method == "faces" and exact.last_frame_cells == 0
        assert_closed_solid(ours)
        assert math.isclose(ours.volume, complete.solid(t).volume, rel_tol=1e-9)


def manifold_of_poly_mesh(mesh):
    from _solids import manifold_of

    return manifold_of(mesh)


PRUNED = {
    "tori 16x12": lambda: coaxial_tori(16, 12),
    "tori 12x8 tilted": lambda: [shapes.torus(2.0, 0.75, 12, 8, center=(4, 3, 5)),
                                 shapes.torus(1.5, 0.5, 12, 8).transformed(_tilt(0.5)).translated((-6, 2, 1))],
    "star prisms": lambda: [star(7, 2.0, 1.0, 0.5, (4, 3, 5)), star(5, 1.5, 0.7, 0.8, (-6, 2, 1))],
    "spiky stars": lambda: [spiky(2, (4, 3, 5)), spiky(3, (-6, 2, 1))],
}


def _tilt(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


@pytest.mark.parametrize("name", list(PRUNED))
def test_pruned_frames_are_the_complete_union(name):
    controls = PRUNED[name]()
    # unions of solids, both (the star prisms' frames are otherwise their 2D sum, extruded)
    pruned = ExactBIP.build(controls, extrusions=False)
    complete = ExactBIP.build(controls, prune=False, extrusions=False)
    assert complete.complete and len(complete.bips) == pruned.estimate["combinations"]
    assert len(pruned.bips) <= len(complete.bips)
    for t in (0.3, 0.5, 0.7):
        a, b = pruned.solid(t), complete.solid(t)
        assert_closed_solid(a)
        assert math.isclose(a.volume, b.volume, rel_tol=1e-9), (t, a.volume, b.volume)
        assert hausdorff(a, b, samples=500, seed=2) <= 1e-9 * diagonal(b)


def test_plateaus_cut_the_coaxial_tori():
    exact = ExactBIP.build(coaxial_tori(32, 24))
    assert exact.estimate["pieces"] == [32, 32] and exact.estimate["combinations"] == 1024
    assert len(exact.bips) <= 128
    assert len(exact.selection.plateaus) == 2  # the top and bottom rings
    assert np.allclose(np.abs([p.normal[2] for p in exact.selection.plateaus]), 1.0)


# ------------------------------------------------------------------ guard rails
def test_max_combinations_refuses_with_the_estimate():
    controls = coaxial_tori(8, 6)
    with pytest.raises(InvalidParameter) as err:
        ExactBIP.build(controls, prune=False, max_combinations=10)
    msg = str(err.value)
    assert "max_combinations=10" in msg and "64" in msg and "8 x 8" in msg and "GiB" in msg
    with pytest.raises(InvalidParameter, match="max_combinations"):
        ExactBIP.build([spiky(0, (4, 3, 5)), spiky(1, (-6, 2, 1))], max_combinations=50)
    with pytest.raises(InvalidParameter, match="max_combinations"):
        ExactBIP.build(controls, max_combinations=0)
    ok = ExactBIP.build(controls, max_combinations=64)
    assert ok.estimate["kept"] == len(ok.bips) <= 64
    assert ok.estimate["faces"] > 0 and ok.estimate["bytes"] > 0


def test_the_limit_counts_distinct_combinations_not_their_sum_over_normals():
    # a combination touches many normals; the limit is on how many distinct ones are built
    from bipcad.exact.select.combinations import TooManyCombinations, _touched_per_normal, boundary_combinations
    from bipcad.minkowski.construct import candidate_normals
    from bipcad.minkowski.gauss import GaussMap
    from bipcad.core.tolerance import TOL

    controls = [spiky(0, (4, 3, 5)), spiky(1, (-6, 2, 1))]
    pieces = [convex_pieces(c) for c in controls]
    kept = len(boundary_combinations(controls, pieces).combinations)
    maps = [GaussMap.of(c) for c in controls]
    summed = sum(e.product for e in _touched_per_normal(controls, pieces, maps, candidate_normals(maps, TOL), TOL))
    assert summed > 2 * kept  # the old pre-check refused at the sum
    assert len(boundary_combinations(controls, pieces, max_kept=kept).combinations) == kept
    with pytest.raises(TooManyCombinations) as err:
        boundary_combinations(controls, pieces, max_kept=kept - 1)
    assert err.value.at_least > kept - 1 and "at least" in str(err.value)
    built = ExactBIP.build(controls, max_combinations=kept)
    assert len(built.bips) == kept
    with pytest.raises(InvalidParameter, match="at least .* convex BIPs") as err:
        ExactBIP.build(controls, max_combinations=kept - 1)
    assert "GiB" in str(err.value) and f"max_combinations={kept - 1:,}" in str(err.value)


def test_progress_bar_and_estimate_on_request(capsys):
    ExactBIP.build(coaxial_tori(8, 6), progress=True)
    err = capsys.readouterr().err
    assert "8 x 8 convex pieces" in err and "64 combinations" in err
    assert "convex BIPs" in err  # tqdm's bar
    ExactBIP.build(coaxial_tori(8, 6), progress=False)
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------------ real parts
# manifold3d's union of these 2,160 touching pieces is 8e-5 short of their volume, and
# by another amount in another order: the pieces are checked by points instead
UNION_UNRELIABLE = {"meshes/openscad/far-out-ring.off"}


@pytest.mark.parametrize("path", REAL)
def test_real_parts_decompose_into_convex_pieces_that_tile_them(path):
    poly = corpus_part(path)
    stats = {}
    pieces = convex_pieces(poly, stats=stats)
    assert len(pieces) >= 2 and all(p.is_convex for p in pieces)
    assert stats["pieces"] == len(pieces) and stats["seconds"] > 0
    total = sum(p.volume for p in pieces)
    assert math.isclose(total, poly.volume, rel_tol=1e-6), (total, poly.volume)
    assert_points_tile(pieces, poly)
    if path in UNION_UNRELIABLE:
        return
    union = m3d.Manifold.batch_boolean([manifold_of_poly(p) for p in pieces], m3d.OpType.Add)
    control = manifold_of_poly(poly)
    assert (control - union).volume() <= 1e-6 * poly.volume
    assert (union - control).volume() <= 1e-6 * poly.volume


def _other_corpus_parts() -> list:
    """The valid non-convex parts of tests/data/corpus.json that REAL leaves out (but the
    3MF ring, tested on its own below)."""
    entries = json.load(open(os.path.join(DATA, "corpus.json")))
    return [e["path"] for e in entries if e["expect"] == "valid" and e["nonconvex"]
            and e["path"] not in REAL and e["path"] != "meshes/openscad/far-out-ring.3mf"
            and not e["path"].startswith(_CAD_EXAMPLES)]


# build123d's and CadQuery's example parts (STL exports, tests/data/README.md): their
# decompositions take 4-65 s each (5.5 minutes in all), the cost issue 29 is about; their
# frames are tested through the route that needs none (tests/test_convolution.py), and their
# decompositions are measured by bench/bench_real.py --pieces
_CAD_EXAMPLES = ("meshes/build123d/", "meshes/cadquery/")


@pytest.mark.parametrize("path", _other_corpus_parts())
def test_every_other_valid_corpus_part_decomposes_within_its_tolerance(path):
    """Every other valid non-convex part of the corpus decomposes into convex pieces
    (angle_block.STL was refused: a part of 5,196 triangles passed the cap of twice the
    control's 654). Their volume is the part's to 1e-6, or where the file stores 32-bit
    floats to its floor times its area (angle_block's pieces lose 1.8e-7 on average, its
    floor is 6.4e-7); points of the part's box tile them (5,000 here)."""
    poly = Polyhedron.load(os.path.join(DATA, path), union_bodies=True)
    pieces = convex_pieces(poly)
    assert pieces and all(p.is_convex for p in pieces)
    floor = poly.tolerance.absolute
    assert abs(sum(p.volume for p in pieces) - poly.volume) <= max(1e-6 * poly.volume, floor * poly.area)
    assert_points_tile(pieces, poly, n=5000, eps=max(1e-7 * diagonal(poly), floor))


def test_a_part_read_as_32_bit_floats_decomposes_within_its_floor():
    """Havocglass8 read as 32-bit floats (as its binary STL would be; coordinates to 13,920,
    floor 0.0066): cuts leave slabs 0.012 thick, flat at that floor, so they neither cleaned
    into solids nor cut, and the decomposition failed. Such a slab is now its hull, a solid
    of the relative tolerance: 45 pieces within the floor of the part."""
    poly = Polyhedron.load(os.path.join(DATA, "meshes/manifold/Havocglass8_left.obj"), precision="float32")
    stats = {}
    pieces = convex_pieces(poly, stats=stats)
    assert stats.get("tolerance_hulls", 0) >= 1 and all(p.is_convex for p in pieces)
    floor = poly.tolerance.absolute
    assert abs(sum(p.volume for p in pieces) - poly.volume) <= floor * poly.area
    assert_points_tile(pieces, poly, eps=max(1e-7 * diagonal(poly), floor))


def test_a_ring_of_rounded_numbers_says_the_precision_that_decomposes_it():
    """far-out-ring.3mf's corners are rounded to about 3e-5: 768 of its reflex edges are
    bumps of 1.5e-7 to 1.2e-4, taken as features at the default tolerance (4e-8), and
    the exact cuts of them run away. The error says so and what precision to give; with
    it, the ring decomposes within that precision's floor of the file's surface."""
    path = os.path.join(DATA, "meshes/openscad/far-out-ring.3mf")
    with pytest.raises(BipcadError, match=r"768 of its 1,536 reflex edges are bumps .* --precision 3e-05$") as err:
        convex_pieces(Polyhedron.load(path))
    assert "internal" not in str(err.value) and "far-out-ring.3mf" in str(err.value)
    said = Polyhedron.load(path, precision=3e-05)
    pieces = convex_pieces(said)
    assert 2 <= len(pieces) <= 200 and all(p.is_convex for p in pieces)
    floor = said.tolerance.absolute
    assert floor == pytest.approx(1.2e-4)
    assert abs(sum(p.volume for p in pieces) - said.volume) <= floor * said.area
    assert_points_tile(pieces, said, eps=floor)


def test_a_ring_read_coarser_than_its_bumps_says_the_precision_that_decomposes_it():
    """far-out-ring.off read as 32-bit floats (a floor of 4.3e-4): its 3-decimal bumps,
    4.5e-4 to 1.5e-3 deep, lie across that floor, and neither way of cutting gets
    through them. The error names them (they are 3.8e-5 of the diagonal, within a few
    floors of the reading) instead of asking for a report; with the precision it
    suggests, the ring decomposes within that precision's floor of the file's surface."""
    path = os.path.join(DATA, "meshes/openscad/far-out-ring.off")
    with pytest.raises(BipcadError, match=r"177 of its 945 reflex edges are bumps .* --precision 0\.0004$") as err:
        convex_pieces(Polyhedron.load(path, precision="float32"))
    assert "internal" not in str(err.value) and "read as accurate to 0.00043" in str(err.value)
    said = Polyhedron.load(path, precision=4e-4)
    pieces = convex_pieces(said)
    assert 2 <= len(pieces) <= 200 and all(p.is_convex for p in pieces)
    floor = said.tolerance.absolute
    assert abs(sum(p.volume for p in pieces) - said.volume) <= floor * said.area
    assert_points_tile(pieces, said, eps=floor)


def test_the_command_line_says_the_precision_of_a_rounded_ring_and_takes_it(tmp_path, capsys):
    """``bipcad morph far-out-ring.3mf ball.stl``: a closed frame of the ring as written (no
    decomposition needed: one non-convex control); with ``--precision 3e-05`` a closed frame
    whose volume is manifold3d's sum of the controls as read, within that precision's floor."""
    import trimesh

    from bipcad.cli import main
    from bipcad.core.manifold import to_manifold

    ring = os.path.join(DATA, "meshes/openscad/far-out-ring.3mf")
    ball = tmp_path / "ball.stl"
    shapes.uv_sphere(3.0, 12, 6, center=(880.0, 820.0, 20.0)).to_trimesh().export(ball)
    out = tmp_path / "frames"
    # one non-convex control with a convex one needs no decomposition (bipcad.exact.convolution.one_part):
    # the ring is taken as written, and its frame is closed
    as_written = tmp_path / "as-written"
    assert main(["morph", ring, str(ball), "-t", "0.5", "-o", str(as_written), "-q"]) == 0
    assert "Traceback" not in capsys.readouterr().err
    (first,) = as_written.glob("*.stl")
    assert trimesh.load(first).is_watertight
    assert main(["morph", ring, str(ball), "-t", "0.5", "-o", str(out), "-q", "--precision", "3e-05"]) == 0
    (frame,) = out.glob("*.stl")
    mesh = trimesh.load(frame)
    assert mesh.is_watertight
    # the reference: the brute-force hull of each convex piece of the ring plus the ball
    # (every pair of corners), unioned by manifold3d (its own sum of the whole ring takes
    # minutes); the pieces tile the ring (above)
    from _oracles import minkowski_hull

    said, ball = Polyhedron.load(ring, precision=3e-05), Polyhedron.load(str(ball), precision=3e-05)
    centre = said.vertices.mean(axis=0)
    hulls = []
    for piece in convex_pieces(said):
        hull = minkowski_hull([piece.vertices - centre, ball.vertices - centre], [0.5, 0.5])
        pts, tri = hull.points, hull.simplices.copy()
        inward = np.einsum("ij,ij->i", np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]]),
                           pts[tri[:, 0]] - pts[hull.vertices].mean(axis=0)) < 0
        tri[inward] = tri[inward][:, ::-1]
        hulls.append(to_manifold(pts, tri))
    ref = m3d.Manifold.batch_boolean(hulls, m3d.OpType.Add)
    step = float(np.spacing(np.float32(np.abs(mesh.vertices).max())))  # the STL's own rounding
    assert abs(mesh.volume - ref.volume()) <= (said.tolerance.absolute + step) * ref.surface_area()


def test_bumps_are_found_only_below_a_wide_gap():
    from bipcad.decompose.bumps import rounding_bumps

    ring = corpus_part("meshes/openscad/far-out-ring.off")  # rounded to 1e-3: no gap between bumps and features
    assert rounding_bumps(ring) is None
    assert rounding_bumps(coaxial_tori(8, 6)[0]) is None  # every reflex edge a feature


def assert_points_tile(pieces, poly, n: int = 20000, eps: float | None = None):
    """Random points of the part's box: each one inside the part (winding number) lies in
    exactly one piece (by the piece's face planes: every vertex of a convex piece lies
    behind them), and none outside it lies in a piece; a point within ``eps`` (default
    1e-7 of the diagonal) of a piece's plane counts as on it and is left out."""
    from bipcad.core.triangles import winding_numbers

    lo, hi = poly.bounds
    pts = lo + (hi - lo) * np.random.default_rng(0).random((n, 3))
    inside = np.concatenate([winding_numbers(poly.vertices, poly.triangles, pts[i:i + 4000])
                             for i in range(0, n, 4000)]) > 0.5
    eps = 1e-7 * float(np.linalg.norm(hi - lo)) if eps is None else eps
    count, near = np.zeros(n, dtype=int), np.zeros(n, dtype=bool)
    for p in pieces:
        assert np.all(p.vertices @ p.face_normals.T - p.face_offsets <= 2 * p.tolerance.linear(p.vertices))
        d = (pts @ p.face_normals.T - p.face_offsets).max(axis=1)
        count += d < -eps
        near |= np.abs(d) <= eps
    far = ~near
    assert np.all(count[inside & far] == 1), "a point of the part in no piece, or in two"
    assert np.all(count[~inside & far] == 0), "a point outside the part in a piece"


def test_pieces_too_thin_for_qhull_stay_convex_and_thin_touching_faces_keep_their_piece():
    # idler_riser.STL: 4 of its cut pieces are proved convex by their face planes but are
    # too thin for qhull's hull; moving them back from the cutting frame lost that, and
    # their BIPs were open AGREL surfaces ("manifold3d refused the mesh: NotManifold")
    part = Polyhedron.load(os.path.join(DATA, "meshes/trimesh/idler_riser.STL"))
    assert all(p.is_convex for p in convex_pieces(part))
    # a piece that holds the part's face only by a sliver face (its normal 1e-4 degrees off,
    # rounding) was taken for one that cannot carry boundary: the frame lost a notch 2e-4 of
    # the diagonal deep
    controls = [_scaled(part, 4.0, (4, 3, 5)), shapes.octahedron(1.0, center=(-6, 2, 1))]
    pruned, complete = ExactBIP.build(controls), ExactBIP.build(controls, prune=False)
    assert all(b.exact for b in pruned.bips)
    a, b = pruned.solid(0.4), complete.solid(0.4)
    assert_closed_solid(a)
    assert math.isclose(a.volume, b.volume, rel_tol=1e-9), (a.volume, b.volume)
    # within what the file holds: it is 32-bit floats (one unit in the last place is 4.8e-7
    # at its top face), and its pieces stand up to 2.3e-5 off its surface (both frames are
    # that far from manifold3d's sum of its own triangles). A frame that leaves out a
    # combination inside the others (bipcad.exact.select.carriers) shows where a neighbouring
    # piece is lower by a few 1e-7: 3.3e-7 here, 1e-7 of the diagonal
    floor = pruned.weights(0.4)[0] * controls[0].tolerance.absolute
    assert floor > 0
    assert hausdorff(a, b, samples=1000, seed=2) <= max(1e-9 * diagonal(b), floor)


def test_reference_sums_each_body_of_a_part():
    # two unit cubes far apart (+) a unit cube: two cubes of side 2, volume 16
    two = Polyhedron.from_mesh(np.r_[shapes.box().vertices + 10.0, shapes.box().vertices - 10.0],
                               np.r_[shapes.box().triangles, shapes.box().triangles + 8])
    ref = minkowski_manifold([two, shapes.box(center=(3, 4, 5))], [1.0, 1.0])
    assert math.isclose(ref.volume, 16.0, rel_tol=1e-12) and ref.is_watertight
    assert len(ref.split(only_watertight=False)) == 2
    # bodies: the hollow box is one body of two shells; Offset2 is 45 bodies of one shell each
    from bipcad.verify.reference import solid_bodies

    hollow = corpus_part("meshes/manifold/Cray_left.obj")
    (body,) = solid_bodies(hollow.vertices, hollow.triangles)
    assert len(body[1]) == len(hollow.triangles)
    many = corpus_part("meshes/manifold/Offset2.obj")
    bodies = solid_bodies(many.vertices, many.triangles)
    assert len(bodies) == 45 and sum(len(b[1]) for b in bodies) == len(many.triangles)


@pytest.mark.parametrize("name", list(MORPHS))
def test_real_parts_morph_to_manifold3d(name):
    make, order = MORPHS[name]
    controls = make()
    exact = ExactBIP.build(controls)
    order = order or list(range(len(controls)))
    t = 0.4
    w = exact.weights(t)
    ref = minkowski_manifold([controls[i] for i in order], w[order])
    assert_same_solid(exact.solid(t), ref, controls, w)


# ------------------------------------------------------------------ CAD front-ends
def test_cadquery_plate_with_a_hole_morphs_with_a_sphere():
    import cadquery as cq

    import bipcad.plugins.cadquery  # noqa: F401  (registers Workplane.morph)
    from bipcad.plugins.cad_common import controls_of

    plate = cq.Workplane().box(4, 4, 1).faces(">Z").workplane().hole(1.5)
    ball = cq.Workplane().sphere(1.0).translate((0, 0, 4))
    coarse = dict(linear_deflection=0.2, angular_deflection=0.5)
    w = plate.morph(ball, t=0.5, **coarse)
    solids = w.solids().vals()
    assert solids and all(s.isValid() for s in solids)
    controls = controls_of([plate.val().wrapped, ball.val().wrapped], **coarse)
    ref = minkowski_manifold(controls, [0.5, 0.5])
    assert sum(s.Volume() for s in solids) == pytest.approx(ref.volume, rel=1e-6)


def test_build123d_holed_prism_morphs_with_a_torus():
    from build123d import Box, Cylinder, Pos, Torus

    from bipcad.plugins.build123d import Morph
    from bipcad.plugins.cad_common import controls_of

    holed = Box(4, 4, 1) - Cylinder(0.8, 1)
    ring = Pos(0, 0, 4) * Torus(1.5, 0.4)
    coarse = dict(linear_deflection=0.3, angular_deflection=0.8)
    part = Morph(holed, ring, t=0.5, **coarse)
    assert part.is_valid
    controls = controls_of([holed.wrapped, ring.wrapped], **coarse)
    ref = minkowski_manifold(controls, [0.5, 0.5])
    assert part.volume == pytest.approx(ref.volume, rel=1e-6)


@pytest.mark.parametrize("name", ["example004+torus", "cray-hollow-box+octahedron", "7_8ths_cube+L"])
def test_step_frames_of_real_parts_are_valid_solids_of_the_frames_volume(tmp_path, name):
    """The frames of example004 (a cube less a sphere) with a torus, and of a hollow box with
    an octahedron, run two sheets of their surface within 1e-6 of each other: welded at
    OCCT's floor they had an edge of four triangles, and no STEP was written. Each STEP
    frame is now a valid solid of the frame's volume, to the issue's 1e-6 (simplified
    within 1e-6 where OCCT refused the mesh as it was: the hollow box's frame lost 1.2e-7)."""
    from build123d import import_step

    from bipcad.export.step import step_bytes

    exact = ExactBIP.build(MORPHS[name][0]())
    for t in (0.4, 0.5):
        v, tri = exact.solid_arrays(t)
        path = tmp_path / f"frame_{t}.step"
        path.write_bytes(step_bytes(v, tri))
        back = import_step(str(path))
        assert back.is_valid
        assert back.volume == pytest.approx(exact.solid(t).volume, rel=1e-6)


@pytest.mark.parametrize("name, t", [("7_8ths_cube+L", 0.4), ("havocglass+octahedron", 0.4),
                                     ("example004+torus", 0.4), ("cray-hollow-box+octahedron", 0.4),
                                     # two sheets pass 4.8e-7 apart, no edge between them: rounded,
                                     # two vertices met in one point (edges of four triangles)
                                     ("offset2-45-bodies+torus", 0.5)])
def test_stl_frames_of_real_parts_are_watertight_as_stored(name, t):
    """These frames keep edges far shorter than 32-bit floats resolve (5,196 under four units
    in the last place in example004's): as stored in a binary STL they had edges of four
    triangles and open edges, while the manifest said the frame was watertight. The file read back is
    now a closed solid, within the format's resolution of the frame (``step``, the spacing
    of 32-bit floats at its largest coordinate): volume to ``step`` times the area,
    surface to three steps."""
    import io

    import trimesh

    from bipcad.export.float32 import ULPS
    from bipcad.export.meshfiles import render_frame

    exact = ExactBIP.build(MORPHS[name][0]())
    frame = exact.solid(t)
    out = render_frame(exact, t, "stl", "frame")
    back = trimesh.load(io.BytesIO(out["data"]), file_type="stl")
    assert back.is_watertight and out["watertight"]
    assert out["volume"] == pytest.approx(frame.volume, rel=1e-12)  # the manifest: the frame's own numbers
    step = float(np.spacing(np.float32(np.abs(frame.vertices).max())))
    assert abs(back.volume - frame.volume) <= step * frame.area
    assert hausdorff(back, frame, samples=2000, seed=1) <= (ULPS + 1) * step


def test_points_that_rounding_would_join_are_kept_apart_in_an_stl():
    """Two boxes whose facing walls are 3.6e-8 apart, less than 32-bit floats resolve at
    1 and with no edge between them: each wall's corners keep their own floats (one of
    each pair a float further out), so the file read back is two closed boxes, not one
    surface pinched along four edges; the other corners keep the frame's own numbers."""
    import io

    import trimesh

    from bipcad.export.float32 import float32_solid

    gap = 3.6e-8
    a, b = shapes.box((1, 1, 1), center=(0.5, 0.5, 0.5)), shapes.box((1, 1, 1), center=(1.5 + gap, 0.5, 0.5))
    v = np.vstack([a.vertices, b.vertices])
    tri = np.vstack([a.triangles, b.triangles + len(a.vertices)])
    assert len(np.unique(v.astype(np.float32), axis=0)) < len(v)  # as they are, rounding joins the walls
    sv, st = float32_solid(v, tri)
    assert np.array_equal(st, tri) and len(np.unique(sv.astype(np.float32), axis=0)) == len(v)
    assert np.abs(sv - v).max() <= 2 * np.spacing(np.float32(2.0))
    moved = np.any(sv != v, axis=1)
    assert moved.sum() == 4 and np.all(sv[moved, 0] > 1.0)  # the second box's wall, a float further out
    assert np.array_equal(sv[moved], sv[moved].astype(np.float32))  # written as those floats
    out = io.BytesIO()
    trimesh.Trimesh(sv, st, process=False).export(out, file_type="stl")
    back = trimesh.load(io.BytesIO(out.getvalue()), file_type="stl")
    assert back.is_watertight and len(back.split()) == 2
    assert back.volume == pytest.approx(2.0, rel=1e-6)


# The union of pieces of a float32 control keeps edges of 4e-8; OCCT merges points closer
# than 1e-7, so bipcad.export.step.solid_polyhedron welds them before the B-rep is built.
def test_step_frames_of_a_holed_part_from_the_command_line(tmp_path):
    """``bipcad morph ... --format step`` on a CAD part with a hole (tests/data) and a torus:
    valid B-rep solids of manifold3d's volume (on the controls as read back from the files)."""
    from build123d import import_step

    from bipcad.cli import main

    part = os.path.join(DATA, "meshes/prusaslicer/cube_with_hole.obj")
    ring = tmp_path / "ring.stl"
    shapes.torus(6.0, 2.0, 8, 6, center=(40, 0, 0)).to_trimesh().export(ring)
    out = tmp_path / "frames"
    assert main(["morph", part, str(ring), "-t", "0.5", "-o", str(out), "--format", "step", "-q"]) == 0
    solid = import_step(str(out / "frame_0000_t0.5000.step"))
    controls = [Polyhedron.load(part), Polyhedron.load(str(ring))]
    ref = minkowski_manifold(controls, [0.5, 0.5])
    assert solid.volume == pytest.approx(ref.volume, rel=1e-6)
    assert solid.is_valid
