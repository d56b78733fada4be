"""OpenSCAD plugin: .scad controls in, a bip(t) library out, checked by the openscad binary itself."""
from __future__ import annotations

import itertools
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from bipcad import BIP, BipcadError, Polyhedron, shapes
from bipcad.core.errors import InvalidParameter
from bipcad.cli import main
from bipcad.plugins.openscad import load_scad, render, scad_library, write_library
from bipcad.verify.reference import minkowski_openscad
from bipcad.exact.exact_bip import ExactBIP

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
                 "module ball(r = 1) sphere(r = r, $fn = 16);\n"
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


def test_a_sphere_from_openscad_is_convex(lib):
    # OpenSCAD's STL holds 32-bit floats: its quads are planar to that precision, not to 1e-9
    ball = load_scad(f"{lib}:ball(1)")
    assert ball.is_convex and len(ball.faces) == 8 * 16 - 16 + 2  # 7 bands of 16 quads, 2 caps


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
    # the union tree lists every convex BIP once
    tree = re.search(r"^bip_tree = (.*);$", path_text := open(path).read(), re.M).group(1)
    assert sorted(int(i) for i in re.findall(r"\d+", tree)) == list(range(len(exact.bips)))
    assert path_text.count("hull() polyhedron(") == 1  # one hull() in the library, no faces per BIP
    for t in (0.0, 0.3, 0.7, 1.0):
        ours = exact.solid(t)
        theirs = render(path, t=t, center=ours.bounds.mean(axis=0))
        assert theirs.volume == pytest.approx(ours.volume, rel=1e-6), t
        assert np.allclose(theirs.bounds, ours.bounds, atol=1e-6 * np.ptp(ours.bounds, axis=0).max())


def test_demo_at_a_given_path_and_no_demo(tmp_path):
    bip = BIP.build(_controls_convex())
    write_library(bip, tmp_path / "a.scad", demo=tmp_path / "show.scad")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.scad", "show.scad"]
    assert "use <a.scad>" in (tmp_path / "show.scad").read_text()
    write_library(bip, tmp_path / "b.scad", demo=False)
    assert not (tmp_path / "b-demo.scad").exists()
    from bipcad.plugins.openscad import demo_path
    assert demo_path(tmp_path / "b.scad") == str(tmp_path / "b-demo.scad")


def test_library_from_a_convex_bip_and_demo_customizer(tmp_path):
    bip = BIP.build(_controls_convex())
    path = write_library(bip, tmp_path / "bip.scad", t=0.3)
    demo = tmp_path / "bip-demo.scad"
    text = demo.read_text()
    assert "use <bip.scad>" in text and "t = 0.3; // [0:0.01:1]" in text and "/* [Metamorphosis] */" in text
    assert "$t" in text
    with pytest.raises(BipcadError, match="bip.scad already exists"):
        write_library(bip, path)
    os.unlink(path)
    with pytest.raises(BipcadError, match="bip-demo.scad already exists"):  # the demo alone refuses too
        write_library(bip, path)
    assert not os.path.exists(path)
    write_library(bip, path, force=True)
    # the way a user renders a frame: -D on the demo file (animate off: the t slider)
    out = tmp_path / "frame.stl"
    run = _openscad(tmp_path, "-o", str(out), "-D", "animate=false", "-D", "t=0.6", str(demo))
    frame = trimesh.load(out)
    assert frame.volume == pytest.approx(bip.mesh(0.6).volume, rel=1e-5)  # 32-bit STL, not re-centred
    assert "WARNING" not in run.stderr


def _openscad(cwd, *args):
    run = subprocess.run([OPENSCAD, "--export-format", "binstl", *args], capture_output=True, text=True,
                         cwd=cwd, timeout=120)
    assert run.returncode == 0, run.stderr
    return run


def _small_nonconvex():
    # 2 x 1 convex pieces: two convex BIPs, each openscad call well under a second
    return [shapes.l_prism(center=(2, 1, 0.5)), shapes.box((1, 1, 2), center=(-2, 0, 1))]


def _volume(path) -> float:
    mesh = trimesh.load(path)
    assert mesh.is_watertight
    return mesh.volume


def test_library_draws_nothing_itself_and_include_and_use_agree(tmp_path):
    exact = ExactBIP.build(_small_nonconvex())
    path = write_library(exact, tmp_path / "morph.scad")
    with pytest.raises(BipcadError, match="top level object is empty"):
        render(path)  # no geometry of its own: include <> adds only the user's calls
    want = exact.solid(0.3).volume
    for how in ("use", "include"):
        (tmp_path / f"{how}.scad").write_text(f"{how} <morph.scad>\nbip(0.3);\n")
        _openscad(tmp_path, "-o", f"{how}.stl", f"{how}.scad")
        assert _volume(tmp_path / f"{how}.stl") == pytest.approx(want, rel=1e-6), how
    # the library's names do not leak into the user's file through include: the user's t stays theirs
    (tmp_path / "mine.scad").write_text("t = 0.7;\ninclude <morph.scad>\nbip(t);\n")
    _openscad(tmp_path, "-o", "mine.stl", "mine.scad")
    assert _volume(tmp_path / "mine.stl") == pytest.approx(exact.solid(0.7).volume, rel=1e-6)


@pytest.mark.parametrize("how", ["use", "include"])
def test_two_libraries_with_their_own_module_names_in_one_design(tmp_path, how):
    a = ExactBIP.build(_small_nonconvex())
    b = BIP.build([shapes.octahedron(center=(0, 6, 0)), shapes.box((1, 2, 1), center=(2, 6, 1))])
    write_library(a, tmp_path / "a.scad", module="ell_morph")
    write_library(b, tmp_path / "b.scad", module="oct_morph")
    for file, module in (("a.scad", "ell_morph"), ("b.scad", "oct_morph")):
        text = (tmp_path / file).read_text()
        # every top-level name (modules, functions, variables) starts with the module's name
        names = [m or v for m, v in re.findall(
            r"^(?:module|function)\s+([A-Za-z_]\w*)|^([A-Za-z_]\w*)\s*=", text, re.M)]
        assert f"{module}_preview" in names and f"{module}_weights" in names and len(names) > 10
        assert all(n == module or n.startswith(f"{module}_") for n in names), names
        assert "bip" not in " ".join(names)
    (tmp_path / "design.scad").write_text(f"{how} <a.scad>\n{how} <b.scad>\nell_morph(0.4);\noct_morph(0.4);\n")
    _openscad(tmp_path, "-o", "design.stl", "design.scad")
    want = a.solid(0.4).volume + b.mesh(0.4).volume  # apart: the volumes add
    assert _volume(tmp_path / "design.stl") == pytest.approx(want, rel=1e-6)


def test_demo_renders_frames_of_t_and_animates(tmp_path):
    exact = ExactBIP.build(_small_nonconvex())
    write_library(exact, tmp_path / "bip.scad")
    for t in (0.3, 0.8):
        _openscad(tmp_path, "-o", f"f{t}.stl", "-D", f"$t={t}", "bip-demo.scad")  # what View > Animate sets
        assert _volume(tmp_path / f"f{t}.stl") == pytest.approx(exact.solid(t).volume, rel=1e-6), t
    # the Customizer's switches, from the command line: the preview surface, the controls
    _openscad(tmp_path, "-o", "p.stl", "-D", "$t=0.3", "-D", "preview=true", "bip-demo.scad")
    assert len(trimesh.load(tmp_path / "p.stl", process=False).faces) == len(BIP.build(_small_nonconvex())
                                                                             .mesh(0.3).faces)
    _openscad(tmp_path, "-o", "c.stl", "-D", "show_controls=true", "-D", "spacing=10", "bip-demo.scad")
    assert _volume(tmp_path / "c.stl") == pytest.approx(sum(c.volume for c in _small_nonconvex()), rel=1e-6)


def test_demo_animates(tmp_path):
    # openscad --animate N: one file per frame, $t = 0, 1/N, ... (OpenSCAD's View > Animate, headless)
    exact = ExactBIP.build(_small_nonconvex())
    write_library(exact, tmp_path / "bip.scad")
    _openscad(tmp_path, "--animate", "3", "-o", "frame.stl", "bip-demo.scad")
    frames = sorted(tmp_path.glob("frame*.stl"))
    assert [p.name for p in frames] == ["frame00000.stl", "frame00001.stl", "frame00002.stl"]
    for i, p in enumerate(frames):
        assert _volume(p) == pytest.approx(exact.solid(i / 3).volume, rel=1e-6), p.name


@pytest.mark.parametrize("make", [_controls_convex, _small_nonconvex])
def test_preview_is_the_bip_surface(tmp_path, make):
    controls = make()
    surface = BIP.build(controls)
    path = write_library(ExactBIP.build(controls), tmp_path / "bip.scad")
    for t in (0.0, 0.4, 1.0):
        ours = surface.mesh(t)
        theirs = render(path, t=t, preview=True, center=ours.bounds.mean(axis=0))
        assert np.allclose(theirs.bounds, ours.bounds, atol=1e-6 * np.ptp(ours.bounds, axis=0).max()), t
        if surface.exact:  # convex controls: the surface is the exact solid
            assert theirs.volume == pytest.approx(ours.volume, rel=1e-6), t
        if 0 < t < 1:  # every vertex where bipcad puts it
            near = trimesh.proximity.ProximityQuery(theirs).vertex(surface.evaluate(t))[0]
            assert near.max() < 1e-6 * np.ptp(ours.bounds, axis=0).max(), t


def test_show_controls_and_spacing_are_parameters(tmp_path):
    controls = [shapes.box((2, 1, 1)), shapes.octahedron()]  # overlapping: a default spacing apart
    bip = BIP.build(controls)
    write_library(bip, tmp_path / "bip.scad")
    text = (tmp_path / "bip.scad").read_text()
    assert "bip_default_spacing = 2.5;" in text  # 1.25 x the widest x extent (2)
    for call, shift in (("bip(0.5, show_controls = true, spacing = 7)", 7),
                        ("bip(0.5, show_controls = true)", 2.5),
                        ("bip_preview(0.2, true, 4)", 4)):
        (tmp_path / "c.scad").write_text(f"use <bip.scad>\n{call};\n")
        _openscad(tmp_path, "-o", "c.stl", "c.scad")
        mesh = trimesh.load(tmp_path / "c.stl")
        assert mesh.volume == pytest.approx(sum(c.volume for c in controls), rel=1e-6), call
        assert np.allclose(mesh.bounds, [[-1, -1, -1], [shift + 1, 1, 1]], atol=1e-6), call
    # show_controls = false (the default) draws S(t), and a user's global show_controls does not leak in
    (tmp_path / "d.scad").write_text("use <bip.scad>\nshow_controls = true;\nbip(0.5);\n")
    _openscad(tmp_path, "-o", "d.stl", "d.scad")
    assert _volume(tmp_path / "d.stl") == pytest.approx(bip.mesh(0.5).volume, rel=1e-5)


@pytest.mark.parametrize("module, message", [
    ("2bip", "not an OpenSCAD identifier"), ("my-bip", "not an OpenSCAD identifier"), ("", "not an OpenSCAD"),
    ("$bip", "not an OpenSCAD identifier"), ("bip morph", "not an OpenSCAD identifier"),
    ("b\u00efp", "not an OpenSCAD identifier"), ("hull", "keyword or built-in"), ("module", "keyword or built-in"),
    (3, "must be a string"),
])
def test_module_name_is_an_openscad_identifier(tmp_path, module, message):
    with pytest.raises(InvalidParameter, match=message):
        write_library(BIP.build(_controls_convex()), tmp_path / "bip.scad", module=module)
    assert not list(tmp_path.iterdir())  # refused before writing


def test_bad_t_and_path_are_refused(tmp_path):
    bip = BIP.build(_controls_convex())
    with pytest.raises(InvalidParameter, match=r"t must be in \[0, 1\], got 1.5"):
        write_library(bip, tmp_path / "bip.scad", t=1.5)
    with pytest.raises(InvalidParameter, match="ends with .scad"):
        write_library(bip, tmp_path / "bip.stl")
    (tmp_path / "sub").mkdir()
    with pytest.raises(InvalidParameter, match="must be in the library's folder"):
        write_library(bip, tmp_path / "bip.scad", demo=tmp_path / "sub" / "d.scad")
    (tmp_path / "sub").rmdir()
    assert not list(tmp_path.iterdir())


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


def _cubes_and_octahedron():
    """A real pruned ExactBIP whose union of kept combinations has a cavity in S(t): the
    control is given as 3 x 3 x 3 unit cubes, and the middle cube touches no face of the
    whole, so its combination is pruned; near t = 0 the small octahedron's share does not
    close the hole it leaves, and bipcad's frame fills that cell by membership."""
    cubes = [shapes.box((1, 1, 1), center=(i, j, k)) for i, j, k in itertools.product(range(3), repeat=3)]
    return [cubes, shapes.octahedron(center=(6, 0, 0))]


def _tree_leaves(text, module="bip"):
    tree = re.search(rf"^{module}_tree = (.*);$", text, re.M).group(1)
    return sorted(int(i) for i in re.findall(r"\d+", tree))


def test_library_of_a_pruned_exact_bip_lists_every_combination():
    """A pruned ExactBIP builds only the combinations that can reach the boundary and fills
    the cavities of their union per frame; OpenSCAD can only union what the library lists,
    so where a sampled frame fills a cell the library is written from every combination
    (the two tori below are the certified case, written pruned)."""
    from bipcad.plugins.openscad.combinations import certify, plan_library

    exact = ExactBIP.build(_cubes_and_octahedron())
    assert not exact.complete and len(exact.combinations) == 26 and exact.selection.full == 27
    exact.face_union = False  # the union OpenSCAD would take (the outer faces close without the cell)
    exact.solid_arrays(0.2)
    assert exact.last_frame_cells == 1  # the middle cube's cell, filled by membership
    exact.solid_arrays(0.8)
    assert exact.last_frame_cells == 0  # closed there
    exact.face_union = True
    cert = certify(exact)  # it takes the union's frames itself
    assert exact.last_frame_cells == 0 and exact.face_union  # the caller's last frame is left as it was
    assert not cert.certified and cert.failure[1] >= 1 and cert.samples[0] == 0.0
    plan = plan_library(exact)
    assert plan.form == "all" and not plan.plateaus and plan.certificate.failure == cert.failure
    assert len(plan.combos) == 27 and sorted(c for c, _ in plan.combos) == sorted(
        itertools.product(*(range(len(p)) for p in plan.pieces)))
    with pytest.raises(InvalidParameter, match="combinations='boundary' is not certified"):
        plan_library(exact, "boundary")


def test_uncertified_library_lists_every_combination_and_renders_the_filled_cell(tmp_path):
    exact = ExactBIP.build(_cubes_and_octahedron())
    path = write_library(exact, tmp_path / "cubes.scad")
    text = open(path).read()
    assert "// bipcad-combinations: all 27 of 27, boundary not certified (at t = 0.0151515)" in text
    assert "filled 1 cavity of it" in text and _tree_leaves(text) == list(range(27))
    assert "bip_slabs = [];" in text
    ours = exact.solid(0.2)  # from the carrying faces: no cell to fill
    exact.face_union = False
    union = exact.solid(0.2)
    exact.face_union = True
    assert exact.last_frame_cells == 1 and union.volume == pytest.approx(ours.volume, rel=1e-9)
    theirs = render(path, t=0.2, center=ours.bounds.mean(axis=0))
    assert theirs.volume == pytest.approx(ours.volume, rel=1e-6)
    with pytest.raises(InvalidParameter, match="not certified"):
        write_library(exact, tmp_path / "b.scad", combinations="boundary")
    assert not (tmp_path / "b.scad").exists()


def _two_tori():
    return [shapes.torus(2.0, 0.75, 16, 12), shapes.torus(1.5, 0.5, 16, 12, center=(6.0, 1.0, 2.0))]


@pytest.fixture(scope="module")
def tori(tmp_path_factory):
    """The two 16 x 12 tori of issue 14: their pruned ExactBIP and its (certified) library."""
    exact = ExactBIP.build(_two_tori())
    path = write_library(exact, tmp_path_factory.mktemp("tori") / "tori.scad", module="tori")
    return exact, path, open(path).read()


def test_tori_library_is_the_certified_boundary_form(tori):
    exact, _, text = tori
    assert not exact.complete and len(exact.combinations) == 32 and len(exact.selection.plateaus) == 2
    assert "// bipcad-combinations: boundary 32 of 256, 2 plateaus in 448 slab hulls, certified at 67 sampled t" \
        in text
    assert "a check at those samples, not a proof for every t" in text
    assert _tree_leaves(text, "tori") == list(range(32 + 448))
    assert text.count("hull() polyhedron(") == 1  # BIPs and slab hulls: one hull() module


@pytest.mark.parametrize("t", [0.3, 0.8])
def test_tori_boundary_library_renders_the_exact_solid(tori, t):
    from bipcad.verify.checks import hausdorff

    exact, path, _ = tori
    ours = exact.solid(t)
    assert exact.last_frame_cells == 0
    theirs = render(path, t=t, center=ours.bounds.mean(axis=0))  # about 20 s in OpenSCAD 2021.01
    assert theirs.volume == pytest.approx(ours.volume, rel=1e-6)
    diag = float(np.linalg.norm(np.ptp(ours.bounds, axis=0)))
    assert hausdorff(theirs, ours) < 1e-6 * diag


def test_forced_full_library_writes_every_combination(tmp_path, tori):
    exact, _, _ = tori
    path = write_library(exact, tmp_path / "full.scad", combinations="all", demo=False)
    text = open(path).read()
    assert "// bipcad-combinations: all 256 of 256\n" in text and "certified" not in text
    assert _tree_leaves(text) == list(range(256)) and "bip_slabs = [];" in text
    combos = re.search(r"^bip_combos = \[\n(.*?)\n\];", text, re.M | re.S).group(1).split("\n")
    assert sorted(tuple(map(int, re.match(r"\s*\[\[([\d,]+)\]", c).group(1).split(","))) for c in combos) == \
        sorted(itertools.product(range(16), range(16)))
    with pytest.raises(InvalidParameter, match="combinations must be one of 'auto', 'boundary', 'all'"):
        write_library(exact, tmp_path / "x.scad", combinations="every")


def test_library_of_a_bip_of_non_convex_controls_is_certified_like_an_exact_bip(tmp_path):
    # bipcad morph --scad without frames passes the BIP: the library builds the pruned ExactBIP itself
    path = write_library(BIP.build(_two_tori()), tmp_path / "t.scad", demo=False)
    assert "// bipcad-combinations: boundary 32 of 256, 2 plateaus in 448 slab hulls, certified at 67 sampled t" \
        in open(path).read()
