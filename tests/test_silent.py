"""Silently wrong results (issue 30): each was written or loaded with exit status 0.

* a frame thinner than 32-bit floats resolve became an empty binary STL;
* a convex control planar only to about 1e-9 gave frames with edges of four
  triangles while the run said each frame is a closed solid;
* a saved ``.bip`` whose arrays were mirrored, moved, zeroed or flipped (its
  checksum recomputed, or a version 1 file without one) loaded and gave frames
  inside out; so did a model file's ``Polyhedron(...)`` built directly.
"""
from __future__ import annotations

import io
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import assume, given, settings, strategies as st
from scipy.spatial import ConvexHull

from bipcad import BIP, BipcadError, shapes
from bipcad.minkowski.bipfile import _checksum
from bipcad.polyhedron.base import Polyhedron


def _cli(*argv, cwd=None):
    return subprocess.run([sys.executable, "-m", "bipcad.cli", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def _one_error_line(run) -> str:
    assert run.returncode == 2, (run.returncode, run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipcad: error: "), run.stderr
    return lines[0]


# ------------------------------------------------------- a thin frame as STL
def test_a_frame_thinner_than_float32_is_refused_not_written_empty(tmp_path):
    thin, other = tmp_path / "thin.obj", tmp_path / "other.stl"
    trimesh.creation.box((1, 1, 1e-7)).export(thin, digits=17)
    shapes.box(center=(3, 0, 0)).to_trimesh().export(other)
    line = _one_error_line(_cli("morph", thin, other, "-t", "0:1:3", "-o", tmp_path / "out", "-q"))
    assert "frame 0 (t = 0)" in line and "32-bit floats" in line and "--format 3mf" in line, line
    assert "1e-07" in line, line
    assert not (tmp_path / "out").exists()  # nothing written: no 84-byte STL of no triangles
    run = _cli("morph", thin, other, "-t", "0:1:3", "-o", tmp_path / "out", "-q", "--format", "3mf")
    assert run.returncode == 0, run.stderr
    doc = json.loads((tmp_path / "out" / "frame-manifest.json").read_text())
    first = trimesh.load(tmp_path / "out" / doc["frames"][0]["file"])
    first = first.to_geometry() if isinstance(first, trimesh.Scene) else first
    assert first.is_watertight and first.volume == pytest.approx(1e-7, rel=1e-6)
    assert doc["frames"][0]["volume"] == pytest.approx(1e-7, rel=1e-6)


def test_what_float32_storage_would_lose_is_named():
    from bipcad.export.float32 import float32_solid, stored_loss

    box = trimesh.creation.box((1, 1, 1))
    assert stored_loss(*float32_solid(box.vertices, box.faces), box.volume) is None
    thin = trimesh.creation.box((1, 1, 1e-7))
    assert "leave none of its triangles" in stored_loss(*float32_solid(thin.vertices, thin.faces), thin.volume)
    thinner = trimesh.creation.box((1, 1, 1e-9))
    thinner.apply_translation((0, 0, 1))  # at z = 1 its top and bottom round to the same floats
    assert stored_loss(thinner.vertices, thinner.faces, thinner.volume) == "collapse 8 of its 12 triangles"
    thin.apply_translation((0, 0, 1))  # its top and bottom a float apart: 0.6 of its volume is kept
    assert stored_loss(thin.vertices, thin.faces, thin.volume) == "change its volume from 1e-07 to 5.96e-08"
    assert "open" in stored_loss(box.vertices, box.faces[1:], box.volume)
    assert "change its volume from 2 to 1" in stored_loss(box.vertices, box.faces, 2.0)


def test_a_thin_frame_that_float32_holds_is_still_written(tmp_path):
    from bipcad.export.meshfiles import render_frame

    bip = BIP.build([shapes.box((1, 1, 1e-3)), shapes.box(center=(3, 0, 0))])
    out = render_frame(bip, 0.0, "stl", "frame")
    back = trimesh.load(io.BytesIO(out["data"]), file_type="stl")
    assert back.is_watertight and back.volume == pytest.approx(1e-3, rel=1e-4)


# ------------------------------------------ a control planar only to 1e-9
def _jittered_cube(seed: int, points: int = 4, jitter: float = 3e-9) -> Polyhedron:
    """The convex hull of a cube's grid of ``points`` a side (corners, edges and faces), each
    point moved by up to ``jitter``: faces planar to about 1e-9, bent quads split in two."""
    rng = np.random.default_rng(seed)
    g = np.linspace(-0.5, 0.5, points)
    p = np.array([[x, y, z] for x in g for y in g for z in g])
    p = p[np.abs(p).max(axis=1) == 0.5]
    p = p + rng.uniform(-jitter, jitter, p.shape)
    hull = trimesh.Trimesh(p, ConvexHull(p).simplices)
    hull.remove_unreferenced_vertices()
    hull.fix_normals()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "triangles have no area within the tolerance": the edges' points
        return Polyhedron.from_mesh(hull.vertices, hull.faces)


def _edges_pair_each_way(tri: np.ndarray) -> bool:
    """Every edge in exactly two triangles, which run it in opposite directions."""
    u, v = tri.ravel(), tri[:, [1, 2, 0]].ravel()
    _, counts = np.unique(np.sort(np.stack([u, v], axis=1), axis=1), axis=0, return_counts=True)
    directed = np.unique(np.stack([u, v], axis=1), axis=0)
    return bool(len(tri) and np.all(counts == 2) and len(directed) == len(u))


def _sum_hull_volume(controls, w) -> float:
    """Brute force: the hull of every weighted sum of one vertex of each control."""
    pts = w[0] * controls[0].vertices
    for wk, c in zip(w[1:], controls[1:]):
        pts = (pts[:, None, :] + wk * c.vertices[None, :, :]).reshape(-1, 3)
    return ConvexHull(pts).volume


def _check_frames_closed(controls):
    bip = BIP.build(controls)
    assert bip.exact and all(c.is_convex for c in controls)
    for t in (0.0, 0.5, 1.0, 0.3, 0.77):
        v, tri = bip.frame_arrays(t)
        assert _edges_pair_each_way(tri), f"t = {t}: an edge not of two triangles running it opposite ways"
        mesh = trimesh.Trimesh(v, tri, process=False)
        assert mesh.volume == pytest.approx(_sum_hull_volume(controls, bip.weights(t)), rel=1e-6), t


@pytest.mark.parametrize("seed, points, jitter", [(4, 4, 3e-9), (28, 4, 3e-9), (3, 4, 1e-9), (11, 3, 1e-9),
                                                  (19, 3, 3e-9), (0, 2, 1e-9)])
def test_frames_of_a_control_planar_to_1e_9_are_closed(seed, points, jitter):
    # all but the last gave an edge of four triangles at t = 0 (and at every t but 1)
    _check_frames_closed([_jittered_cube(seed, points, jitter), shapes.octahedron(center=(3, 0, 0))])


@settings(max_examples=12)
@given(seed=st.integers(0, 10_000), points=st.sampled_from([2, 3, 4]), jitter=st.sampled_from([1e-9, 3e-9]))
def test_frames_of_jittered_cubes_are_closed(seed, points, jitter):
    other = [shapes.octahedron(center=(3, 0, 0)), shapes.box(center=(0, 3, 0)),
             _jittered_cube(seed + 1, points, jitter).translated((0, 0, 3))][seed % 3]
    controls = [_jittered_cube(seed, points, jitter), other]
    assume(all(c.is_convex for c in controls))  # a point moved inwards by more than the tolerance: not convex
    _check_frames_closed(controls)


# ------------------------------------------------ a saved BIP's geometry
@pytest.fixture(scope="module")
def bip():
    return BIP.build([shapes.box((2, 1, 1), center=(4, 0, 0)), shapes.octahedron(center=(0, 4, 0)),
                      shapes.box((1, 1, 2), center=(7, 7, 7))])


def _arrays(path) -> dict:
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _write(arrays: dict, path, version: int) -> None:
    """``arrays`` as a .bip: version 2 with the checksum recomputed the way the writer does,
    or version 1 (no checksum)."""
    arrays = dict(arrays)
    meta = json.loads(bytes(arrays.pop("meta")))
    meta["version"] = version
    meta.pop("sha256", None)
    meta.pop("arrays", None)
    if version >= 2:
        meta["arrays"] = sorted(arrays)
        meta["sha256"] = _checksum(arrays)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())


def _tampered(kind: str, a: dict) -> dict:
    a = dict(a)
    if kind == "mirrored":  # every control mirrored in x: the frames inside out
        for k in [k for k in a if k.endswith("_vertices")]:
            a[k] = a[k] * [-1.0, 1.0, 1.0]
    elif kind == "mirrored-with-normals":
        for k in [k for k in a if k.startswith("c") and (k.endswith("_vertices") or k.endswith("_normals"))]:
            a[k] = a[k] * [-1.0, 1.0, 1.0]
    elif kind == "moved":  # one corner of the first box moved
        v = a["c0_vertices"].copy()
        v[0] += [0.3, -0.2, 0.1]
        a["c0_vertices"] = v
    elif kind == "zeroed":
        a["c1_vertices"] = np.zeros_like(a["c1_vertices"])
    elif kind == "loop-flipped":  # one face of the BIP turned the other way round
        loops, off = a["p0_loops"].copy(), a["p0_offsets"]
        loops[off[12]:off[13]] = loops[off[12]:off[13]][::-1].copy()
        a["p0_loops"] = loops
    elif kind == "normal-flipped":
        n = a["p0_normals"].copy()
        n[12] = -n[12]
        a["p0_normals"] = n
    elif kind == "normals-zeroed":
        a["p0_normals"] = np.zeros_like(a["p0_normals"])
    elif kind == "piece-moved":  # the structure's vertices refer to other corners of control 2
        t = a["p0_tuples"].copy()
        t[:, 2] = (t[:, 2] + 1) % 8
        a["p0_tuples"] = t
    else:
        raise AssertionError(kind)
    return a


TAMPERED = {"mirrored": "control 0: its volume is -2: it is inside out",
            "mirrored-with-normals": "control 0: its volume is -2: it is inside out",
            "moved": "control 0: face", "zeroed": "control 1: its volume is 0: it is flat",
            "loop-flipped": "piece 0: its faces do not close: face 12's edge",
            "normal-flipped": "piece 0: face 12's normal points inward",
            "normals-zeroed": "piece 0: face 0's normal [0.0, 0.0, 0.0] is not a unit vector",
            "piece-moved": "piece 0: face"}


@pytest.mark.parametrize("version", [2, 1])
@pytest.mark.parametrize("kind", sorted(TAMPERED))
def test_a_consistent_bip_with_wrong_geometry_is_refused(bip, tmp_path, kind, version):
    good = tmp_path / "good.bip"
    bip.save(good)
    bad = tmp_path / "bad.bip"
    _write(_tampered(kind, _arrays(good)), bad, version)
    with pytest.raises(BipcadError) as err:
        BIP.load(bad)
    text = str(err.value)
    assert text.startswith(f"{bad}: damaged or not a bipcad file (") and TAMPERED[kind] in text, text
    assert "\n" not in text
    line = _one_error_line(_cli("morph", bad, "-t", "0.5", "-o", tmp_path / "out", "-q", cwd=tmp_path))
    assert str(bad) in line and TAMPERED[kind] in line
    assert not (tmp_path / "out").exists()


def test_the_moved_corner_is_measured():
    a = shapes.box((2, 1, 1))
    v = a.vertices.copy()
    v[0] += [0.3, -0.2, 0.1]
    from bipcad.polyhedron.soundness import brep_problem

    moved = Polyhedron(v, a.face_normals, a.face_loops, a.triangles, a.triangle_faces)
    assert "corners lie up to" in brep_problem(moved) and "off the plane of its normal" in brep_problem(moved)
    assert brep_problem(a) is None


@pytest.mark.parametrize("version", [2, 1])
def test_an_untampered_bip_loads_with_the_same_frames(bip, tmp_path, version):
    good = tmp_path / "good.bip"
    bip.save(good)
    again = tmp_path / "again.bip"
    _write(_arrays(good), again, version)
    for path in (good, again):
        back = BIP.load(path)
        for t in (0.0, 0.3, 0.5, 1.0):
            v0, t0 = bip.frame_arrays(t)
            v1, t1 = back.frame_arrays(t)
            assert np.array_equal(v0, v1) and np.array_equal(t0, t1)


def test_a_saved_piecewise_and_agrel_bip_load(tmp_path):
    mixed = [shapes.box(center=(3 * k, 0, 0)) if k % 2 else shapes.octahedron(center=(3 * k, 1, 0)) for k in range(5)]
    for i, controls in enumerate([mixed, [shapes.l_prism(), shapes.box(center=(4, 0, 0))]]):
        made = BIP.build(controls, basis="bspline" if i == 0 else None)
        made.save(tmp_path / f"{i}.bip")
        back = BIP.load(tmp_path / f"{i}.bip")
        assert np.array_equal(back.evaluate(0.61), made.evaluate(0.61))


MODEL = """from bipcad import shapes
from bipcad.polyhedron.base import Polyhedron


def controls():
    b = shapes.box()
    inside_out = Polyhedron(b.vertices * [-1, 1, 1], b.face_normals, b.face_loops, b.triangles, b.triangle_faces)
    return [inside_out, shapes.box(center=(3, 0, 0))]
"""


def test_a_model_files_polyhedron_is_checked(tmp_path):
    model = tmp_path / "model.py"
    model.write_text(MODEL)
    line = _one_error_line(_cli("morph", model, "-t", "0.5", "-o", tmp_path / "out", "-q", cwd=tmp_path))
    assert str(model) in line and "control 0" in line and "not a sound solid" in line, line
    assert "inside out" in line and "Polyhedron.from_mesh" in line, line
    assert not (tmp_path / "out").exists()
    model.write_text(MODEL.replace("b.vertices * [-1, 1, 1]", "b.vertices"))
    run = _cli("morph", model, "-t", "0.5", "-o", tmp_path / "out", "-q", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
