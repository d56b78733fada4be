"""Rigid motions combined with the morph (issue 13, paper section 7).

* :class:`bipcad.Motion` interpolates as glTF's LINEAR samplers do
  (lerp, slerp), holds outside its keys, turns about its pivot;
* an assembly's exact frames are the unmoved frames moved (volume kept, the
  triangles as they were), so STEP and STL frames follow;
* the ``.glb`` carries the motion as node animation beside the morph weights:
  the validator accepts it, and the node transform that a viewer computes from
  the file (the spec's interpolation, done here independently of bipcad) is
  the motion at every sampled time;
* the viewer page draws a moving part where the motion puts it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from bipcad import InvalidParameter, shapes
from bipcad.exact.assembly import Assembly, Component
from bipcad.export.gltf import accessor, read_glb, to_glb
from bipcad.core.motion import Motion

from _node import validate_gltf

CENTRE = np.array([6.0, -3.0, 2.0])


def _moving_assembly():
    wheel = [shapes.box((1.0, 2.0, 0.5), center=CENTRE), shapes.uv_sphere(0.9, 12, 6, center=CENTRE)]
    still = [shapes.box((1, 1, 1), center=(0, 0, 0)), shapes.octahedron(0.8, center=(0, 0, 1))]
    spin = Motion.keyframes([(0.0, (0, 0, 0), 0.0), (0.5, (2.0, 0, 0), 120.0), (1.0, (2.0, 1.5, 0.5), 300.0)],
                            axis=(0, 0, 1), pivot=CENTRE)
    return Assembly.build([Component(wheel, 0.0, 1.0, "wheel", motion=spin), Component(still, 0.2, 0.8, "still")]), spin


def _quat_angle_z(q):
    return math.degrees(2 * math.atan2(q[2], q[3]))


def test_motion_interpolates_and_holds():
    m = Motion.keyframes([(0.2, (0, 0, 0), 0.0), (0.6, (4, 0, 0), 180.0)], axis=(0, 0, 1), pivot=(1, 0, 0))
    move, q = m.at(0.4)
    assert np.allclose(move, [2, 0, 0]) and _quat_angle_z(q) == pytest.approx(90.0)
    assert np.allclose(m.at(0.0)[0], 0) and np.allclose(m.at(1.0)[0], [4, 0, 0])  # held outside the keys
    # the pivot stays put under the rotation
    assert np.allclose(m.apply([[1.0, 0, 0]], 0.6), [[5.0, 0, 0]])
    assert np.allclose(m.apply([[2.0, 0, 0]], 0.6), [[4.0, 0, 0]])  # half a turn about (1, 0, 0), then +4 x
    # keys are stored the short way round
    m2 = Motion.keyframes([(0, (0, 0, 0), 170.0), (1, (0, 0, 0), -170.0)], axis=(0, 0, 1))
    assert np.dot(m2.rotations[0], m2.rotations[1]) >= 0
    assert abs(_quat_angle_z(m2.at(0.5)[1])) == pytest.approx(180.0)
    with pytest.raises(InvalidParameter, match="must increase"):
        Motion.keyframes([(0.5, (0, 0, 0), 0), (0.5, (1, 0, 0), 0)])
    with pytest.raises(InvalidParameter, match="axis"):
        Motion.keyframes([(0, (0, 0, 0), 10)], axis=(0, 0, 0))
    with pytest.raises(InvalidParameter, match="keyframe 0"):
        Motion.keyframes([(0, "up", 10)])


def test_component_refuses_what_is_not_a_motion():
    c = [shapes.box(), shapes.octahedron()]
    with pytest.raises(InvalidParameter, match="motion must be a bipcad.Motion"):
        Component(c, motion=[(0, (0, 0, 0), 0)])
    with pytest.raises(InvalidParameter, match=r"\[0, 1\]"):
        Component(c, motion=Motion.keyframes([(0, (0, 0, 0), 0), (2, (1, 0, 0), 0)]))


def test_exact_frames_are_the_morph_moved():
    asm, spin = _moving_assembly()
    still = Assembly(asm.components[:1], asm.bips[:1], asm.exacts[:1])
    plain = Assembly([Component(asm.components[0].controls, 0.0, 1.0, "wheel")], asm.bips[:1], asm.exacts[:1])
    for tau in (0.0, 0.3, 0.5, 0.85, 1.0):
        (v, tri), = still.part_arrays(tau)
        (v0, tri0), = plain.part_arrays(tau)
        assert np.array_equal(tri, tri0)
        assert np.allclose(v, spin.apply(v0, tau), atol=1e-12)
        # a rigid motion: every distance kept
        assert np.allclose(np.linalg.norm(v - v[0], axis=1), np.linalg.norm(v0 - v0[0], axis=1), atol=1e-9)
    frame = asm.solid(0.5)
    assert frame.is_watertight and frame.volume > 0


def _node_matrix(doc, blob, node_index, seconds):
    """A node's local matrix at an animation time, as the glTF spec has a viewer compute it."""
    node = doc["nodes"][node_index]
    T = np.array(node.get("translation", [0, 0, 0]), dtype=float)
    q = np.array(node.get("rotation", [0, 0, 0, 1]), dtype=float)
    for ch in doc["animations"][0]["channels"]:
        if ch["target"]["node"] != node_index or ch["target"]["path"] not in ("translation", "rotation"):
            continue
        s = doc["animations"][0]["samplers"][ch["sampler"]]
        assert s["interpolation"] == "LINEAR"
        times = accessor(doc, blob, s["input"]).astype(float).reshape(-1)
        vals = accessor(doc, blob, s["output"]).astype(float).reshape(len(times), -1)
        if seconds <= times[0]:
            v = vals[0]
        elif seconds >= times[-1]:
            v = vals[-1]
        else:
            k = np.searchsorted(times, seconds, side="right") - 1
            u = (seconds - times[k]) / (times[k + 1] - times[k])
            if ch["target"]["path"] == "translation":
                v = (1 - u) * vals[k] + u * vals[k + 1]
            else:  # the spec's slerp
                a, b = vals[k] / np.linalg.norm(vals[k]), vals[k + 1] / np.linalg.norm(vals[k + 1])
                d = np.clip(a @ b, -1, 1)
                th = math.acos(d)
                v = a if th < 1e-9 else (math.sin((1 - u) * th) * a + math.sin(u * th) * b) / math.sin(th)
        if ch["target"]["path"] == "translation":
            T = v
        else:
            q = v / np.linalg.norm(v)
    x, y, z, w = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = R, T
    return m


def test_glb_carries_the_motion_as_node_animation(tmp_path):
    asm, spin = _moving_assembly()
    data = to_glb(asm, duration=4.0)
    path = tmp_path / "moving.glb"
    path.write_bytes(data)
    report, = validate_gltf([path])
    assert report["issues"]["numErrors"] == 0, report["issues"]
    doc, blob = read_glb(data)
    names = [n.get("name") for n in doc["nodes"]]
    top = names.index("wheel motion")
    pivot = doc["nodes"][top]["children"][0]
    assert names[pivot] == "wheel pivot"
    assert set(doc["scenes"][0]["nodes"]) >= {top}
    assert not any(top in n.get("children", []) for n in doc["nodes"])
    for tau in (0.0, 0.1, 0.25, 0.5, 0.7, 1.0):
        m = _node_matrix(doc, blob, top, tau * 4.0) @ _node_matrix(doc, blob, pivot, tau * 4.0)
        assert np.allclose(m, spin.matrix(tau), atol=2e-6), (tau, m, spin.matrix(tau))


def test_viewer_draws_the_moving_part_where_the_motion_puts_it(tmp_path):
    from PIL import Image

    from bipcad.export._common import project_with
    from bipcad.export.raster import coverage
    from bipcad.export.viewer import write_html

    from _node import viewer_shots

    asm, spin = _moving_assembly()
    page = write_html(asm, tmp_path / "moving.html")
    taus = (0.0, 0.5, 1.0)
    out = viewer_shots(page, tmp_path, taus, 480, 360)
    assert out["error"] is None and out["pageErrors"] == []
    for s in out["shots"]:
        m = s["matrices"]
        view, proj = np.array(m["view"]), np.array(m["proj"])
        img = np.asarray(Image.open(s["file"]).convert("RGB")).astype(int)
        gpu = np.abs(img - 255).max(axis=2) > 48
        cpu = np.zeros_like(gpu)
        for v, tri in asm.part_arrays(s["t"]):
            cpu |= coverage(project_with(view, proj, v, m["width"], m["height"]), tri, m["width"], m["height"])
        iou = (gpu & cpu).sum() / (gpu | cpu).sum()
        assert iou > 0.95, (s["t"], iou)
