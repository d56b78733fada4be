"""The paper's Fig. 6 table (models/fig6.py): an assembly of BIPs whose frames stay one printable solid.

Oracles: support functions (each part's height span and the top's length are
constant because all of a part's controls share them), watertightness and the
number of connected bodies of every frame.
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
import trimesh

from bipcad.exact.assembly import Assembly
from bipcad.cli import main
from bipcad.models import fig6

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
pytestmark = pytest.mark.build123d  # the models are build123d's


@pytest.fixture(scope="module")
def table():
    return Assembly.build(fig6.fig6_components(), tolerance=fig6.TOLERANCE, angular_tolerance=fig6.ANGULAR_TOLERANCE)


def test_table_parts_are_the_papers(table):
    assert table.names == ["leg left", "top", "leg right"]
    assert [(c.start, c.end) for c in table.components] == [(0.0, 0.5), (0.25, 0.75), (0.5, 1.0)]
    for bip, name in zip(table.bips, table.names):
        assert bip.exact  # block, cones: all convex
        assert [c.name for c in bip.controls] == [f"{name} {k}" for k in ("block", "cone", "inverted cone", "block")]
        block, up, down, again = bip.controls
        assert np.array_equal(block.vertices, again.vertices)  # "the initial block again"
        # apex up, then apex down: the cone's top is a point, the inverted cone's bottom
        assert np.isclose(up.bounds[1, 2], down.bounds[1, 2]) and np.isclose(up.bounds[0, 2], down.bounds[0, 2])
        top_up = up.vertices[np.isclose(up.vertices[:, 2], up.bounds[1, 2])]
        bottom_down = down.vertices[np.isclose(down.vertices[:, 2], down.bounds[0, 2])]
        assert len(top_up) == 1 and len(bottom_down) == 1


@pytest.mark.parametrize("tau", np.linspace(0, 1, 9))
def test_every_frame_is_one_watertight_table(table, tau):
    mesh = table.solid(tau)
    assert mesh.is_watertight and mesh.volume > 0
    assert len(mesh.split(only_watertight=False)) == 1  # the legs stay joined to the top
    lo, hi = mesh.bounds
    # support functions add: every part keeps the heights its controls share
    assert lo[2] == pytest.approx(0.0, abs=1e-9) and hi[2] == pytest.approx(2.3, abs=1e-9)
    # the top keeps its length (its cones' radius is half of it), to the tessellation's tolerance ...
    assert lo[0] == pytest.approx(-2.0, abs=fig6.TOLERANCE) and hi[0] == pytest.approx(2.0, abs=fig6.TOLERANCE)
    # ... and exactly what the support functions of the tessellated controls say
    d = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])
    want = np.max([sum(w * c.support(d) for w, c in zip(ws, b.controls))
                   for ws, b in zip(table.weights(tau), table.bips)], axis=0)
    assert np.allclose((mesh.vertices @ d.T).max(axis=0), want, atol=1e-9)
    for (v, _), name in zip(table.part_arrays(tau), table.names):
        if name.startswith("leg"):  # from the floor to half-way into the top
            assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9) and v[:, 2].max() == pytest.approx(2.15, abs=1e-9)


def test_the_wave_moves_through_the_parts(table):
    # each part changes only inside its window, and the parts are out of phase
    def volumes(tau):
        return np.array([trimesh.Trimesh(*p).volume for p in table.part_arrays(tau)])

    rest = volumes(0.0)
    assert np.allclose(volumes(1.0), rest)
    mid = volumes(0.125)  # the left leg alone is morphing
    assert mid[0] < rest[0] - 1e-3 and np.allclose(mid[1:], rest[1:])
    late = volumes(0.875)  # only the right leg still is
    assert late[2] < rest[2] - 1e-3 and np.allclose(late[:2], rest[:2])


def test_four_legs_and_bad_parameters():
    four = Assembly.build(fig6.fig6_components(legs=4, wave=0.2), tolerance=0.05, angular_tolerance=0.5)
    assert four.n_components == 5
    assert [n for n in four.names if n.startswith("leg")] == ["leg front left", "leg back left",
                                                                "leg front right", "leg back right"]
    assert len(four.solid(0.5).split(only_watertight=False)) == 1
    for kwargs, message in [({"legs": 3}, "legs must be 2 or 4"), ({"wave": 0.5}, r"wave must be in \[0, 0.5\)"),
                            ({"leg_inset": 0.1}, "leg_inset"), ({"height": -1}, "positive")]:
        with pytest.raises(ValueError, match=message):
            fig6.fig6_components(**kwargs)


def test_fig6_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "frames"
    glb, page = tmp_path / "table.glb", tmp_path / "table.html"
    assert main(["morph", os.path.join(ROOT, "models", "fig6.py"), "-t", "0:1:5", "-o", str(out), "-q",
                 "--format", "step", "--glb", str(glb), "--html", str(page)]) == 0
    assert "Assembly of 3 components" in capsys.readouterr().out
    from bipcad.export.gltf import read_glb

    doc, _ = read_glb(glb.read_bytes())
    assert [n["name"] for n in doc["nodes"]] == ["leg left", "top", "leg right"]
    assert [c["window"] for c in doc["asset"]["extras"]["bipcad"]["components"]] == [[0, 0.5], [0.25, 0.75],
                                                                                     [0.5, 1]]
    assert '"parts"' in page.read_text()
    man = json.loads((out / "frame-manifest.json").read_text())
    assert [c["name"] for c in man["components"]] == ["leg left", "top", "leg right"]
    assert all(f["watertight"] for f in man["frames"])
    from build123d import import_step

    solid = import_step(str(out / man["frames"][2]["file"]))
    assert solid.is_valid and solid.volume == pytest.approx(man["frames"][2]["volume"], rel=1e-6)


def test_info_describes_model_files(capsys):
    assert main(["info", os.path.join(ROOT, "models", "fig6.py")]) == 0
    said = capsys.readouterr().out
    assert "an assembly of 3 parts" in said and "top      : t runs over [0.25, 0.75]" in said
    assert main(["info", os.path.join(ROOT, "models", "fig4.py")]) == 0
    said = capsys.readouterr().out
    assert "4 controls, tessellated at linear deflection 0.02, angular 0.4 rad" in said and "half-torus" in said and "not convex" in said


def test_a_model_call_with_parameters(tmp_path, capsys):
    from bipcad.cli.modelfile import load_model, read_model

    fig3 = os.path.join(ROOT, "models", "fig3.py")
    cone, dome = load_model(f"{fig3}:fig3_controls(tilt=60)")
    assert (cone.name, dome.name) == ("cone", "half-sphere")
    upright, _ = load_model(fig3)
    # tilting the cone 60 degrees about y takes its apex (0, 0, 2) to (2 sin 60, 0, 2 cos 60)
    apex = cone.vertices[np.argmax(cone.vertices[:, 0])]
    assert apex == pytest.approx([2 * np.sin(np.pi / 3), 0, 1], abs=1e-9)
    assert upright.vertices[:, 2].max() == pytest.approx(2, abs=1e-9)
    model = read_model(os.path.join(ROOT, "models", "fig6.py") + ":fig6_components(legs=4)")
    assert model.kind == "assembly" and len(model.items) == 5
    out = tmp_path / "tilted"
    assert main(["morph", f"{fig3}:fig3_controls(tilt=60)", "-t", "0,0.5,1", "-o", str(out), "-q"]) == 0
    assert len(os.listdir(out)) == 4  # three frames and the manifest
    capsys.readouterr()
    for call, message in [("fig3_controls(1, 2, 3, 4, 5, 6)", "failed to run (TypeError"),
                          ("no_such()", "no_such() failed to run (NameError"),
                          ("TOLERANCE", "TOLERANCE gave a float, not a list")]:
        assert main(["morph", f"{fig3}:{call}", "-o", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err


@pytest.mark.parametrize("body, message", [
    ("from build123d import Box\ndef controls():\n    return Box(1, 1, 1)\n",
     "controls() gave a Box, not a list of solids or parts; put it in a list"),
    ("from build123d import Box\ndef controls():\n    return [Box(1, 1, 1)]\n",
     "a morph needs at least two controls, got 1"),
    ("from build123d import Box\ndef controls():\n    return [Box(1, 1, 1), 3]\n",
     "control 1: an int is not a solid"),
    ("from build123d import Box\ndef controls():\n    return [Box(1, 1, 1), Box(1, 1, 1).faces()[0]]\n",
     "control 1: the shape is a face with no solid in it"),
    ("def components():\n    return [1, 2]\n", "components() must return bipcad.Component parts, got int"),
    ("def components():\n    return []\n", "components() must return bipcad.Component parts, got none"),
    pytest.param("import cadquery as cq\nfrom bipcad.exact.assembly import Component\ndef components():\n"
                 "    return [Component(cq.Workplane().box(1, 1, 1), 0, 1, 'w')]\n",
                 "component 'w': give the controls as a list of solids, not Workplane", marks=pytest.mark.cadquery),
])
def test_model_mistakes_name_the_file_and_the_control(tmp_path, capsys, body, message):
    model = tmp_path / "m.py"
    model.write_text(body)
    assert main(["morph", str(model), "-o", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"bipcad: error: {model}") and message in err and "Traceback" not in err


def test_a_compound_control_is_its_union(tmp_path):
    from build123d import Box, Compound, Pos

    from bipcad.cli.modelfile import load_model

    model = tmp_path / "m.py"
    model.write_text("from build123d import Box, Compound, Pos\ndef controls():\n"
                     "    return [Compound([Box(1, 1, 1), Pos(0.5, 0, 0) * Box(1, 1, 1)]), Pos(5, 0, 0) * Box(2, 1, 1)]\n")
    first, second = load_model(str(model))
    assert first.volume == pytest.approx(1.5, rel=1e-12) and len(first.faces) == 6  # overlapping boxes: one block
    assert second.volume == pytest.approx(2.0, rel=1e-12)
    assert Compound([Box(1, 1, 1), Pos(0.5, 0, 0) * Box(1, 1, 1)]).volume == pytest.approx(2.0)  # not fused by OCP


def test_flag_mistakes_cost_no_build(tmp_path, capsys):
    fig6 = os.path.join(ROOT, "models", "fig6.py")
    assert main(["morph", fig6, "-t", "0,2", "-o", str(tmp_path / "a")]) == 2
    captured = capsys.readouterr()
    assert "an assembly's shared time runs over [0, 1]" in captured.err and "built" not in captured.out
    assert main(["morph", fig6, "-t", "0,1", "-o", str(tmp_path / "b"), "-q"]) == 0
    capsys.readouterr()
    assert main(["morph", fig6, "-t", "0,1", "-o", str(tmp_path / "b")]) == 2  # the frames exist
    captured = capsys.readouterr()
    assert "already exists; pass --force" in captured.err and "built" not in captured.out
    # a B-spline basis (and its degree) reaches every part
    assert main(["morph", fig6, "-t", "0,0.5", "-o", str(tmp_path / "c"), "-q", "--degree", "2"]) == 0
    man = json.loads((tmp_path / "c" / "frame-manifest.json").read_text())
    assert all(c["basis"]["name"] == "bspline" and c["basis"]["degree"] == 2 for c in man["components"])


def test_step_frames_print_only_our_lines(tmp_path):
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "bipcad.cli", "morph", os.path.join(ROOT, "models", "fig6.py"),
                          "-t", "0.5", "-o", str(tmp_path / "f"), "-q", "--format", "step"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "wrote 1 STEP frame to" in run.stdout
    assert "Step" not in run.stdout and "WorkSession" not in run.stdout  # OCCT's transfer report stays out
