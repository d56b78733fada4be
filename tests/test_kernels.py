"""The compiled kernels of the faces route (:mod:`bipcad.exact.faces.kernels`) against
their numpy references, on random convex operands placed away from the origin, and
whole frames made with each engine against each other."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from bipcad.core.errors import BipcadError
from bipcad.exact.faces import kernels
from bipcad.exact.faces.operands import Operands, Topology
from bipcad.exact.faces.boundary import Planes, _meeting_pairs
from bipcad.verify.checks import hausdorff

def random_operands(seed: int, n: int, offset: float):
    rng = np.random.default_rng(seed)
    meshes = []
    for _ in range(n):
        pts = rng.normal(size=(rng.integers(5, 30), 3)) * rng.uniform(0.3, 1.5, 3) + rng.normal(size=3) * 0.5  # mostly overlapping
        h = trimesh.convex.convex_hull(pts + offset)
        meshes.append((np.asarray(h.vertices), np.asarray(h.faces)))
    topology = Topology.of_meshes(meshes)
    ops = Operands(topology, np.concatenate([v for v, _ in meshes]))
    return rng, ops


def all_pairs(rng, planes, ops, boxes_from):
    g = np.repeat(np.arange(planes.count), len(ops))
    o = np.tile(np.arange(len(ops)), planes.count)
    if boxes_from == "planes":
        boxes = planes.boxes[g]
    else:  # random boxes about each plane's own, some cutting sections, some not
        c = 0.5 * (planes.boxes[g, :2] + planes.boxes[g, 2:])
        half = rng.uniform(0.0, 2.0, (len(g), 2)) * planes.scale
        boxes = np.concatenate([c - half, c + half], axis=1)
    return g, o, boxes


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(2, 9), offset=st.floats(-40.0, 40.0),
       boxes_from=st.sampled_from(["planes", "random"]))
def test_sections_match_numpy(seed, n, offset, boxes_from):
    """Every (plane, operand) pair's covered polygon, cut to its box: the same polygons,
    corner for corner, in the same order."""
    rng, ops = random_operands(seed, n, offset)
    planes = Planes(ops, np.arange(len(ops.topology.triangles)))
    g, o, boxes = all_pairs(rng, planes, ops, boxes_from)
    with kernels.using("numpy"):
        ref = planes._sections(ops, g, o, boxes)
    with kernels.using("numba"):
        ours = planes._sections(ops, g, o, boxes)
    assert len(ours) == len(ref)
    for a, b in zip(ours, ref):
        assert a.shape == b.shape
        assert same_ring(a, b, 1e-6), (a, b)  # canvas units: 1e-12 of the diagonal


def same_ring(a, b, atol):
    """The same polygon: the same corners in the same cyclic order (where the ring
    starts is the sort's, at an angle of -pi: rounding decides it)."""
    return any(np.allclose(np.roll(a, -r, axis=0), b, rtol=0, atol=atol) for r in range(len(a)))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(2, 12), offset=st.floats(-40.0, 40.0))
def test_meeting_pairs_match_numpy(seed, n, offset):
    """The second pass's candidates: boxes that meet, less the pairs done, less the
    operands with a face plane that has the region's box outside; same pairs, same order."""
    rng, ops = random_operands(seed, n, offset)
    planes = Planes(ops, np.arange(len(ops.topology.triangles)))
    m = int(rng.integers(1, 40))
    lg = rng.integers(0, planes.count, m)
    corners = np.stack([ops.vertices[ops.topology.triangles[rng.integers(0, len(ops.topology.triangles), m)]]
                        [:, [0, 1, 2, 0]] for _ in range(1)])[0]
    corners = corners + rng.normal(scale=0.3, size=corners.shape)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    live = np.flatnonzero(rng.random(len(ops)) < 0.8)
    olo, ohi = ops.lo[live] - planes.eps, ops.hi[live] + planes.eps
    dg = rng.integers(0, planes.count, 3 * n)
    do = rng.integers(0, len(ops), 3 * n)
    code = np.unique(dg * len(ops) + do)
    done = (code // len(ops), code % len(ops))
    ref = _meeting_pairs(ops, lo, hi, lg, corners, live, olo, ohi, done, planes.eps)
    start = np.searchsorted(done[0], np.arange(planes.count + 1))
    ours = kernels.meeting_pairs(lo, hi, lg, corners, live, olo, ohi, ops.normals, ops.offsets, ops.pstart,
                                 start, done[1], planes.eps)
    np.testing.assert_array_equal(ours[0], ref[0])
    np.testing.assert_array_equal(ours[1], ref[1])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(2, 9), offset=st.floats(-40.0, 40.0))
def test_covered_triangles_match_numpy(seed, n, offset):
    """The triangles one of their nearest operands covers whole: the same ones; and each
    lies inside that operand (its centroid pulled a little towards each corner)."""
    rng, ops = random_operands(seed, n, offset)
    planes = Planes(ops, np.arange(len(ops.topology.triangles)))
    near = planes.nearest(ops)
    with kernels.using("numpy"):
        ref = planes.covered(ops, near)
    with kernels.using("numba"):
        ours = planes.covered(ops, near)
    np.testing.assert_array_equal(ours, ref)
    for f in np.flatnonzero(ours):
        inside = [q for q in near[f] if q != planes.owner[f]
                  and np.all(planes.points[f] @ ops.normals[ops.pstart[q]:ops.pstart[q + 1]].T
                             <= ops.offsets[ops.pstart[q]:ops.pstart[q + 1]])]
        assert inside, f


def test_frames_of_both_engines_agree():
    """A star pair's frames from faces, one engine and the other: the same solid."""
    from bipcad.exact.exact_bip import ExactBIP
    from _solids import scaled_spiky

    controls = [scaled_spiky(0, 1.0, (10.0, -7.0, 4.0)), scaled_spiky(1, 1.0, (14.0, -6.0, 5.5))]
    exact = ExactBIP.build(controls)
    for t in (0.3, 0.7):
        meshes = {}
        for name in kernels.ENGINES:
            with kernels.using(name):
                meshes[name] = exact.solid(t)
                assert exact.last_frame_method == "faces"
        a, b = meshes["numba"], meshes["numpy"]
        assert a.is_watertight and b.is_watertight
        assert abs(a.volume - b.volume) <= 1e-12 * b.volume
        assert hausdorff(a, b, samples=2000, seed=1) <= 1e-9 * float(np.linalg.norm(np.ptp(b.vertices, axis=0)))


def test_an_unknown_engine_is_named_with_a_suggestion():
    with pytest.raises(BipcadError, match="did you mean 'numba'"):
        with kernels.using("Numba "):
            pass
    with pytest.raises(BipcadError, match="one of numba, numpy"):
        with kernels.using("cuda"):
            pass
    assert kernels.engine() in kernels.ENGINES


def test_warm_kernels_compiles_them_before_a_frame_needs_them():
    """``make`` and ``bipcad edit`` warm the kernels (bipcad.exact.warm): in a fresh process the
    warm-up leaves them compiled, and a frame after it runs on them."""
    import subprocess
    import sys

    code = ("from bipcad.exact.faces import kernels; from bipcad.exact.warm import warm_kernels; "
            "assert not kernels._READY; print(warm_kernels(), kernels._READY)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["numba", "[True]"]
