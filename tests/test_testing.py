"""bipcad.testing: regression checks for users' CI (issue 14, item 5)."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from bipcad import BIP, InvalidParameter, Polyhedron, shapes
from bipcad.exact.assembly import Assembly, Component
from bipcad.verify.reference import minkowski_manifold
from bipcad.exact.exact_bip import ExactBIP
from bipcad.testing import assert_matches_minkowski, check_against_minkowski
from bipcad.verify.checks import FrameCheck, check_frame

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def convex():
    return BIP.build([shapes.box((2, 1, 1)), shapes.octahedron(center=(3, 0, 0)), shapes.cone(1, 2, 12)])


@pytest.fixture(scope="module")
def nonconvex():
    return [shapes.l_prism(), shapes.octahedron(center=(4, 0, 0))]


def _frame_of(controls, weights):
    """The true S(t) of convex controls: the hull of the scaled vertices' sums."""
    pts = np.zeros((1, 3))
    for c, w in zip(controls, weights):
        pts = (pts[:, None, :] + w * np.asarray(c.vertices)[None, :, :]).reshape(-1, 3)
        pts = trimesh.convex.convex_hull(pts).vertices
    return trimesh.convex.convex_hull(pts)


def test_every_kind_of_morph_passes_and_reports_its_measures(convex, nonconvex):
    exact = ExactBIP.build(nonconvex)
    piecewise = BIP.build([shapes.box(center=(3 * i, 0, 0)) if i % 2 else shapes.octahedron(center=(3 * i, 0, 0))
                           for i in range(5)], basis="bspline", degree=3)
    parts = [Component([shapes.box(), shapes.octahedron()], 0.0, 0.6, "a"),
             Component(nonconvex, 0.4, 1.0, "b")]
    assembly = Assembly.build(parts)
    # manifold3d 3.5.5's sum of these B-spline weights at t = 0.6 (0.128, 0.448, 0.416, 0.008 to the last
    # bit) is 7e-4 too large in volume (bipcad's frame equals the hull of the vertex sums): OpenSCAD there
    for morph, t, engine in ((convex, 0.4, "manifold"), (BIP.build(nonconvex), 0.5, "manifold"),
                             (exact, 0.5, "manifold"), (piecewise, 0.6, "openscad"), (assembly, 0.5, "manifold")):
        row = assert_matches_minkowski(morph, t, engine)
        assert isinstance(row, FrameCheck) and row.passed(1e-6) and row.t == t and row.engine == engine
        tol = 1e-9 if engine == "manifold" else 1e-6  # OpenSCAD's binary STL: 32-bit floats
        assert row.relative_volume_error <= tol and row.hausdorff <= tol * row.diagonal
        assert row.support_error <= 1e-12 * row.diagonal
        assert row.worst_direction is not None and np.isclose(np.linalg.norm(row.worst_direction), 1.0)
        assert row.support_ours == pytest.approx(row.support_expected, abs=1e-12)
    # the assembly's frame is the union of its parts, checked against the union of their sums
    both = assert_matches_minkowski(assembly, 0.5)
    single = assert_matches_minkowski(exact, assembly.local_times(0.5)[1])
    assert both.volume > single.volume


def test_the_numbers_are_those_of_bipcad_verify(nonconvex):
    exact = ExactBIP.build(nonconvex)
    row = assert_matches_minkowski(exact, 0.3, samples=500)
    ours, ref = exact.solid(0.3), minkowski_manifold(nonconvex, exact.weights(0.3))
    old = check_frame(0.3, ours, ref, nonconvex, exact.weights(0.3), samples=500)
    assert (row.volume, row.reference_volume, row.relative_volume_error, row.hausdorff, row.diagonal) == \
        (old.volume, old.reference_volume, old.relative_volume_error, old.hausdorff, old.diagonal)
    assert row.support_error == pytest.approx(old.support_error, abs=1e-15)


def test_openscad_engine(convex, nonconvex):
    row = assert_matches_minkowski(ExactBIP.build(nonconvex), 0.5, engine="openscad")
    assert row.engine == "openscad" and row.passed(1e-6)
    assert row.reference_seconds > 0 and row.relative_volume_error < 1e-6
    assert assert_matches_minkowski(convex, 0.5, engine="openscad").passed(1e-6)


def test_a_wrong_frame_fails_with_the_diff(nonconvex):
    bip = BIP.build(nonconvex)
    surface = bip.mesh(0.5)  # the AGREL display surface, not the solid: it holds more volume
    with pytest.raises(AssertionError) as caught:
        assert_matches_minkowski(surface, 0.5, controls=nonconvex)  # Bezier weights of t
    text = str(caught.value)
    ref = minkowski_manifold(nonconvex, [0.5, 0.5])
    lines = text.splitlines()
    assert lines[0] == "S(t=0.5) differs from manifold3d's minkowski_sum beyond rel_tol=1e-06:"
    rel = abs(surface.volume - ref.volume) / ref.volume
    assert lines[1] == (f"  volume     FAIL (> 1e-06)  relative difference {rel:.2e}: ours {surface.volume:.10g}, "
                        f"reference {ref.volume:.10g}")
    assert lines[2].startswith("  hausdorff  FAIL (> 1e-06)  ")
    assert lines[3].startswith("  support    ok              ")  # the surface's hull is right
    assert len(lines) == 4


def test_the_worst_support_direction_points_at_the_fault():
    controls = [shapes.box(), shapes.box((2, 1, 1), center=(3, 0, 0))]
    frame = _frame_of(controls, [0.5, 0.5])
    corner = int(np.argmax(frame.vertices @ np.ones(3)))
    out = frame.vertices[corner] - frame.vertices.mean(axis=0)
    v = frame.vertices.copy()
    v[corner] += 0.05 * out / np.linalg.norm(out)
    with pytest.raises(AssertionError) as caught:
        assert_matches_minkowski((v, frame.faces), controls=controls, weights=[0.5, 0.5])
    text = str(caught.value)
    assert text.startswith("the frame differs from manifold3d's minkowski_sum beyond rel_tol=1e-06:")
    (row,) = check_against_minkowski((v, frame.faces), controls=controls, weights=[0.5, 0.5])
    assert row.failures(1e-6) == ["volume", "hausdorff", "support"]
    u = np.asarray(row.worst_direction)
    assert u @ out / np.linalg.norm(out) > 0.9  # within the 500 directions' spacing of the moved corner
    assert row.support_ours > row.support_expected
    assert row.support_error == pytest.approx(0.05 * (u @ out) / np.linalg.norm(out), rel=0.2)
    shown = ", ".join(f"{x:.4f}" for x in u)
    assert f"worst in direction ({shown}): ours {row.support_ours:.10g}, expected {row.support_expected:.10g}" in text


def test_frames_in_every_form(tmp_path):
    from build123d import Box, Pos

    from bipcad.plugins.build123d import Morph

    controls = [shapes.box((2, 1, 1)), shapes.octahedron(center=(3, 0, 0))]
    w = [0.3, 0.7]
    frame = _frame_of(controls, w)
    paths = []
    for i, c in enumerate(controls):
        paths.append(str(tmp_path / f"c{i}.obj"))
        c.to_trimesh().export(paths[-1], digits=17)
    frame.export(tmp_path / "frame.obj", digits=17)
    as_arrays = [(c.vertices, c.triangles) for c in controls]
    for given, cs in ((frame, controls), ((frame.vertices, frame.faces), as_arrays),
                      (Polyhedron.from_trimesh(frame), [c.to_trimesh() for c in controls]),
                      (str(tmp_path / "frame.obj"), paths), (tmp_path / "frame.obj", controls)):
        row = assert_matches_minkowski(given, controls=cs, weights=w)
        assert row.relative_volume_error < 1e-12 and np.isnan(row.t)
    # a build123d Morph part and its CAD controls (tessellated alike: bipcad's defaults)
    a, b = Box(2, 1, 1), Pos(3, 0, 0) * Box(1, 1, 2)
    assert assert_matches_minkowski(Morph(a, b, t=0.4), 0.4, controls=[a, b]).passed(1e-9)
    # a binary STL frame (32-bit floats) still passes 1e-6
    frame.export(tmp_path / "frame.stl")
    assert assert_matches_minkowski(tmp_path / "frame.stl", controls=controls, weights=w).passed(1e-6)


def test_several_t_report_every_failure(convex):
    rows = assert_matches_minkowski(convex, [0.0, 0.5, 1.0])
    assert [r.t for r in rows] == [0.0, 0.5, 1.0]
    assert len(assert_matches_minkowski(convex, np.linspace(0, 1, 3))) == 3
    with pytest.raises(AssertionError) as caught:
        assert_matches_minkowski(convex, [0.25, 0.75], rel_tol=0)  # two engines never agree to the last bit
    text = str(caught.value)
    assert text.startswith("2 of 2 frames differ from manifold3d's minkowski_sum beyond rel_tol=0\nS(t=0.25) ")
    assert "\nS(t=0.75) differs from" in text


@pytest.mark.parametrize("call, message", [
    (lambda b, f: assert_matches_minkowski(b), "give t: the frame of the BIP to check, e.g. "
                                               "assert_matches_minkowski(morph, t=0.5)"),
    (lambda b, f: assert_matches_minkowski(b, 0.5, controls=b.controls),
     "controls= and weights= are for a frame you made; a BIP has its own controls and weights (give t)"),
    (lambda b, f: assert_matches_minkowski(b, 1.5), "t = 1.5 is outside the Bezier domain [0, 1]"),
    (lambda b, f: assert_matches_minkowski(b, "half"), "t must be a number, got 'half'"),
    (lambda b, f: assert_matches_minkowski(b, []), "t is an empty sequence; give a number or a list of numbers"),
    (lambda b, f: assert_matches_minkowski(b, 0.5, engine="cgal"),
     "engine must be one of 'manifold', 'openscad', got 'cgal'"),
    (lambda b, f: assert_matches_minkowski(b, 0.5, rel_tol=-1), "rel_tol must be 0 or more, got -1"),
    (lambda b, f: assert_matches_minkowski(b, 0.5, rel_tol=float("nan")), "rel_tol must be a finite number"),
    (lambda b, f: assert_matches_minkowski(b, 0.5, samples=0), "samples must be a whole number of at least 1"),
    (lambda b, f: assert_matches_minkowski(f), "a frame needs its controls: assert_matches_minkowski(frame, "
                                               "controls=[a, b], weights=[0.5, 0.5])"),
    (lambda b, f: assert_matches_minkowski(f, controls=b.controls), "a frame needs its weights"),
    (lambda b, f: assert_matches_minkowski(f, controls=b.controls, weights=[1]),
     "weights: give one per control (3), got [1]"),
    (lambda b, f: assert_matches_minkowski(f, controls=b.controls, weights=[0.5, -0.5, 1]),
     "weights must be finite, 0 or more and not all 0, got [0.5, -0.5, 1.0]"),
    (lambda b, f: assert_matches_minkowski(f, controls=[1, 2], weights=[0.5, 0.5]),
     "control 0 is a int; give a Polyhedron, a mesh file path, a trimesh.Trimesh, (vertices, triangles) or a "
     "CAD solid"),
    (lambda b, f: assert_matches_minkowski({"v": 1}, 0.5), "frame_or_morph is a dict; give a BIP, PiecewiseBIP, "
                                                          "ExactBIP or Assembly (with t), or a frame"),
    (lambda b, f: assert_matches_minkowski("missing.stl", controls=b.controls, weights=[1, 0, 0]),
     "missing.stl: no such file (the frame to check)"),
    (lambda b, f: assert_matches_minkowski((f.vertices[:, :2], f.faces), controls=b.controls, weights=[1, 0, 0]),
     "a frame given as arrays is (vertices (V, 3), triangles (T, 3))"),
])
def test_mistakes_are_named(convex, call, message):
    with pytest.raises(InvalidParameter) as caught:
        call(convex, convex.mesh(0.5))
    assert message in str(caught.value)


def test_the_example_test_file_runs(tmp_path):
    """docs/examples/test_my_design.py, as a user runs it: pytest in their own folder."""
    example = os.path.join(REPO, "docs", "examples", "test_my_design.py")
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir",
                          str(tmp_path), "--junitxml", str(tmp_path / "report.xml"), example],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "8 passed" in run.stdout
    import xml.etree.ElementTree as ET

    cases = ET.parse(tmp_path / "report.xml").getroot().iter("testcase")
    assert len(list(cases)) == 8
    assert sorted(os.listdir(tmp_path)) == ["report.xml"]  # nothing else written where it ran


def test_the_docstring_examples_run():
    import doctest

    import bipcad.verify.regression  # bipcad.testing's definitions, with their examples

    result = doctest.testmod(bipcad.verify.regression)
    assert result.attempted >= 3 and result.failed == 0


class _Wrapped:
    """A user's own Morph: it delegates to a BIP (and so must match the Minkowski reference)."""

    def __init__(self, bip, shift=(0.0, 0.0, 0.0)):
        self.bip, self.shift = bip, np.asarray(shift, dtype=float)

    controls = property(lambda self: self.bip.controls)
    domain = property(lambda self: self.bip.domain)

    def weights(self, t):
        return self.bip.weights(t)

    def frame_arrays(self, t):
        v, tri = self.bip.frame_arrays(t)
        return v + self.shift, tri

    def frame(self, t):
        import trimesh

        return trimesh.Trimesh(*self.frame_arrays(t), process=False)

    def surface_arrays(self, t):
        return self.frame_arrays(t)


def test_a_users_own_morph_is_checked_by_its_frames():
    bip = BIP.build([shapes.box(center=(3, 2, 1)), shapes.octahedron(center=(-1, 5, 2))])
    assert_matches_minkowski(_Wrapped(bip), [0.3, 0.7])
    with pytest.raises(AssertionError, match="volume|hausdorff|support"):
        assert_matches_minkowski(_Wrapped(bip, shift=(0.01, 0.0, 0.0)), 0.5)  # a frame that moved is caught
