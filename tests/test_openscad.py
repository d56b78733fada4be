"""OpenSCAD plugin: .scad controls in, a bip(t) library out, checked by the openscad binary itself."""
from __future__ import annotations

import itertools
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from bipcad import BIP, BipcadError, Polyhedron, shapes
from bipcad.cli import main
from bipcad.plugins.openscad import load_scad, render, scad_library, write_library
from bipcad.reference import minkowski_openscad
from bipcad.solid import ExactBIP

OPENSCAD = shutil.which("openscad")


def test_openscad_is_installed():
    # CI installs Debian's openscad (make test); nothing here is skipped without it
    assert OPENSCAD is not None


@pytest.fixture
def lib(tmp_path):
    p = tmp_path / "shapes.scad"
    p.write_text("module block(x = 2, y = 1, z = 1) cube([x, y, z]);\n"
                 "module ell(s = 2, w = 1, d = 1) linear_extrude(height = d)\n"
                 "  polygon([[0,0],[s,0],[s,w],[w,w],[w,s],[0,s]]);\n"
                 "translate([5, 4, 3]) cube(2);\n")
    return p


def test_cube_round_trips_to_six_faces(lib):
    p = load_scad(str(lib))
    assert isinstance(p, Polyhedron)
    assert len(p.faces) == 6 and len(p.vertices) == 8 and p.is_convex
    assert p.volume == pytest.approx(8.0, rel=1e-12)
    assert np.allclose(p.bounds, [[5, 4, 3], [7, 6, 5]])


def test_module_call_with_arguments(lib):
    block = load_scad(f"{lib}:block(3, 1.5, 0.5)")
    assert len(block.faces) == 6 and block.volume == pytest.approx(2.25, rel=1e-9)
    ell = load_scad(f"{lib}:ell(3, 1, 2)")
    assert not ell.is_convex and len(ell.faces) == 8 and ell.volume == pytest.approx(10.0, rel=1e-9)
    # Polyhedron.load and the command line take the same spelling
    assert Polyhedron.load(f"{lib}:block(1,1,1)").volume == pytest.approx(1.0)


@pytest.mark.parametrize("source, message", [
    ("cube(\n", "Parser error"),
    ("square(2);\n", "not a 3D object"),
    ("\n", "top level object is empty"),
])
def test_openscad_errors_are_quoted(tmp_path, source, message):
    p = tmp_path / "bad.scad"
    p.write_text(source)
    with pytest.raises(BipcadError) as err:
        load_scad(str(p))
    assert message.lower() in str(err.value).lower()
    assert "bad.scad" in str(err.value)


def test_unknown_module_and_missing_file(lib, tmp_path):
    with pytest.raises(BipcadError, match="unknown module 'nothing'"):
        load_scad(f"{lib}:nothing(1)")
    with pytest.raises(BipcadError, match="no such file"):
        load_scad(str(tmp_path / "missing.scad"))


def _controls_convex():
    return [shapes.box((2, 1, 1), center=(3, 3, 3)), shapes.uv_sphere(1, 12, 6, center=(-2, 0, 1)),
            shapes.cone(1, 2, 12, center=(0, 4, 0))]


def _controls_nonconvex():
    return [shapes.l_prism(center=(4, 3, 2)), shapes.torus(2, 0.75, 8, 6, center=(-3, 1, 2)),
            shapes.octahedron(center=(1, -4, 3))]


@pytest.mark.parametrize("make", [_controls_convex, _controls_nonconvex])
def test_library_renders_exact_frames_in_openscad(tmp_path, make):
    controls = make()
    exact = ExactBIP.build(controls)
    path = write_library(exact, tmp_path / "bip.scad")
    for t in (0.0, 0.3, 0.7, 1.0):
        ours = exact.solid(t)
        theirs = render(path, t=t, center=ours.bounds.mean(axis=0))
        assert theirs.volume == pytest.approx(ours.volume, rel=1e-6), t
        assert np.allclose(theirs.bounds, ours.bounds, atol=1e-6 * np.ptp(ours.bounds, axis=0).max())


def test_library_from_a_convex_bip_and_customizer(tmp_path):
    bip = BIP.build(_controls_convex())
    text = scad_library(bip, t=0.25)
    assert "t = 0.25; // [0:0.01:1]" in text and "/* [Metamorphosis] */" in text
    path = write_library(bip, tmp_path / "bip.scad")
    with pytest.raises(BipcadError, match="already exists"):
        write_library(bip, path)
    # the way a user renders a frame: -D on the library file itself
    out = tmp_path / "frame.stl"
    run = subprocess.run([OPENSCAD, "--export-format", "binstl", "-o", str(out), "-D", "t=0.6", str(path)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    frame = trimesh.load(out)
    assert frame.volume == pytest.approx(bip.mesh(0.6).volume, rel=1e-5)  # 32-bit STL, not re-centred
    assert "WARNING" not in run.stderr


def test_openscad_minkowski_agrees_on_small_controls():
    for controls in ([shapes.box((1, 2, 1), center=(3, 1, 2)), shapes.octahedron(center=(-2, 2, 0))],
                     [shapes.l_prism(center=(5, 5, 5)), shapes.box((1, 1, 2), center=(-3, 0, 1))]):
        exact = ExactBIP.build(controls)
        for t in (0.3, 0.6):
            ref = minkowski_openscad(controls, exact.weights(t))
            assert ref.volume == pytest.approx(exact.solid(t).volume, rel=1e-6)


def test_morph_scad_flag_writes_a_library(tmp_path, lib):
    out = tmp_path / "morph.scad"
    assert main(["morph", f"{lib}:block(2,1,1)", f"{lib}:ell(2,1,1)", "-t", "0.5", "-o", str(tmp_path / "f"),
                 "-q", "--scad", str(out)]) == 0
    frame = trimesh.load(tmp_path / "f" / "frame_0000_t0.5000.stl")
    theirs = render(out, t=0.5, center=frame.bounds.mean(axis=0))
    assert theirs.volume == pytest.approx(frame.volume, rel=1e-5)


def test_library_of_a_pruned_exact_bip_lists_every_combination():
    """A pruned ExactBIP builds only the combinations that reach the boundary and fills the
    cavities of their union per frame; OpenSCAD can only union what the library lists, so
    the library is written from every combination."""
    from bipcad.boundary import Selection
    from bipcad.plugins.openscad import _convex_bips
    from bipcad.solid import ExactBIP

    exact = ExactBIP.build([shapes.l_prism(), shapes.torus(2.0, 0.75, 8, 6, center=(4, 0, 0))])
    full = len(exact.combinations)
    assert exact.complete and full == 16
    # the same object as a pruned build would leave it: half of the combinations kept
    exact.combinations, exact.bips = exact.combinations[:8], exact.bips[:8]
    exact.selection = Selection(np.array(exact.combinations), [], full, 0)
    assert not exact.complete
    pieces, combos = _convex_bips(exact)
    assert len(combos) == full and sorted(c for c, _ in combos) == sorted(
        itertools.product(*(range(len(p)) for p in pieces)))
