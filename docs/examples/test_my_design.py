"""Regression tests for a design's metamorphosis: an example to copy into your project.

Run it with pytest (``pytest docs/examples/test_my_design.py``); in CI, pytest's own
``--junitxml`` report shows each frame as a test case, and a failure's message is the
diff between our frame and the reference (volumes, Hausdorff distance, the worst
direction of the support-function error). From the command line the same checks are
``bipcad verify CONTROLS -t 0:1:5 --junit report.xml`` (or ``--json``).

Each frame S(t) of a BIP is the Minkowski combination sum_i w_i(t) P_i of its
controls; :func:`bipcad.testing.assert_matches_minkowski` computes that sum with an
engine that shares no code with bipcad (manifold3d, or OpenSCAD's ``minkowski()``)
and compares.
"""
import json

import pytest

from bipcad import BIP, shapes
from bipcad.cli import main
from bipcad.exact.exact_bip import ExactBIP
from bipcad.testing import assert_matches_minkowski


def design_controls():
    """The design: an L-shaped bracket that becomes a ball (replace with your own controls:
    Polyhedron.load("part.stl"), Polyhedron.from_shape(build123d_part), ...)."""
    return [shapes.l_prism(), shapes.uv_sphere(1, 12, 6, center=(4, 0, 0))]


@pytest.fixture(scope="module")
def morph():
    # build once per module: the exact frames of non-convex controls reuse the decomposition
    return ExactBIP.build(design_controls())


@pytest.mark.parametrize("t", [0.0, 0.3, 0.5, 0.7, 1.0])
def test_frame_is_the_minkowski_sum(morph, t):
    assert_matches_minkowski(morph, t)  # manifold3d, rel_tol=1e-6


def test_a_frame_against_openscad(morph):
    # OpenSCAD's minkowski() (CGAL) is slower on non-convex controls: one frame here
    check = assert_matches_minkowski(morph, 0.5, engine="openscad")
    print(check.report(1e-6))  # the measures, shown with pytest -s


def test_several_frames_in_one_call():
    bip = BIP.build([shapes.box((2, 1, 1)), shapes.octahedron(center=(3, 0, 0)), shapes.cone(1, 2, 12)])
    rows = assert_matches_minkowski(bip, [0.25, 0.5, 0.75])  # one AssertionError lists every failing t
    assert len(rows) == 3


def test_the_written_frames(tmp_path):
    """The files `bipcad morph` wrote, each checked with the weights of its manifest."""
    controls = []
    for name, poly in zip(("bracket.stl", "ball.stl"), design_controls()):
        poly.to_trimesh().export(tmp_path / name)
        controls.append(str(tmp_path / name))
    out = tmp_path / "frames"
    assert main(["morph", *controls, "-t", "0:1:3", "-o", str(out), "-q"]) == 0
    manifest = json.loads((out / "frame-manifest.json").read_text())
    for frame in manifest["frames"]:
        assert_matches_minkowski(out / frame["file"], frame["t"], controls=controls, weights=frame["weights"])
