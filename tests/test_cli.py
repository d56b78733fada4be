"""The command line: frames written, names deterministic, mistakes reported in one line."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from bipcad import BIP, shapes
from bipcad.cli import main
from bipcad.cli.parser import parse_times


def _write(poly, path):
    # text formats are read as exact: write every digit (trimesh's OBJ default of 8 decimals
    # would make the sphere's facets non-planar, hence a slightly non-convex sphere)
    kwargs = {"digits": 17} if str(path).endswith((".obj", ".off")) else {}
    poly.to_trimesh().export(path, **kwargs)
    return str(path)


@pytest.fixture
def convex_files(tmp_path):
    return [_write(shapes.box((2, 1, 1), center=(4, 0, 0)), tmp_path / "a.stl"),
            _write(shapes.uv_sphere(1, 12, 6, center=(0, 5, 0)), tmp_path / "b.obj"),
            _write(shapes.cone(1, 2, 12, center=(0, 0, 6)), tmp_path / "c.ply"),
            _write(shapes.box((1, 1, 2), center=(7, 7, 7)), tmp_path / "d.off")]


def test_parse_times():
    assert np.allclose(parse_times("0:1:5"), [0, 0.25, 0.5, 0.75, 1])
    assert np.allclose(parse_times("0, 0.5,1"), [0, 0.5, 1])
    assert np.allclose(parse_times("0.3"), [0.3])
    for bad in ["", "a:b:c", "0:1", "0:1:0", "x"]:
        with pytest.raises(ValueError):
            parse_times(bad)


def test_morph_writes_one_watertight_stl_per_t(tmp_path, convex_files, capsys):
    out = tmp_path / "frames"
    assert main(["morph", *convex_files, "-t", "0:1:5", "-o", str(out), "-q"]) == 0
    names = sorted(n for n in os.listdir(out) if n != "frame-manifest.json")
    assert names == [f"frame_{i:04d}_t{t:.4f}.stl" for i, t in enumerate(np.linspace(0, 1, 5))]
    assert [f["file"] for f in json.loads((out / "frame-manifest.json").read_text())["frames"]] == names
    bip = BIP.build(convex_files)
    for name, t in zip(names, np.linspace(0, 1, 5)):
        mesh = trimesh.load(out / name)
        assert mesh.is_watertight
        assert mesh.volume == pytest.approx(bip.mesh(t).volume, rel=1e-5)  # STL stores float32
    said = capsys.readouterr().out
    assert "exact" in said and "wrote 5 STL frames" in said


def test_morph_end_frames_are_the_end_controls(tmp_path, convex_files):
    out = tmp_path / "ends"
    assert main(["morph", *convex_files, "-t", "0,1", "-o", str(out), "-q"]) == 0
    first = trimesh.load(out / "frame_0000_t0.0000.stl")
    last = trimesh.load(out / "frame_0001_t1.0000.stl")
    assert first.volume == pytest.approx(2.0, rel=1e-6)
    assert np.allclose(first.bounds, [[3, -0.5, -0.5], [5, 0.5, 0.5]], atol=1e-6)
    assert last.volume == pytest.approx(2.0, rel=1e-6)
    assert np.allclose(last.bounds, [[6.5, 6.5, 6], [7.5, 7.5, 8]], atol=1e-6)


def test_morph_does_not_overwrite_without_force(tmp_path, convex_files, capsys):
    out = tmp_path / "f"
    assert main(["morph", *convex_files[:2], "-t", "0.5", "-o", str(out), "-q"]) == 0
    target = out / "frame_0000_t0.5000.stl"
    before = target.read_bytes()
    assert main(["morph", *convex_files[2:], "-t", "0.5", "-o", str(out), "-q"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert target.read_bytes() == before
    assert main(["morph", *convex_files[2:], "-t", "0.5", "-o", str(out), "-q", "--force"]) == 0
    assert target.read_bytes() != before


def test_morph_nonconvex_writes_exact_solids_or_the_surface(tmp_path, capsys):
    from bipcad.verify.reference import minkowski_manifold

    lp, bx = shapes.l_prism(center=(3, 3, 3)), shapes.box(center=(-3, 0, 0))
    a, b = _write(lp, tmp_path / "l.stl"), _write(bx, tmp_path / "b.stl")
    assert main(["morph", a, b, "-t", "0.5", "-o", str(tmp_path / "o"), "-q"]) == 0
    said = capsys.readouterr().out
    assert "exact: non-convex controls" in said
    frame = trimesh.load(tmp_path / "o" / "frame_0000_t0.5000.stl")
    assert frame.is_watertight
    ref = minkowski_manifold([lp, bx], [0.5, 0.5])
    assert frame.volume == pytest.approx(ref.volume, rel=1e-6)
    assert main(["morph", a, b, "-t", "0.5", "-o", str(tmp_path / "s"), "-q", "--surface"]) == 0
    said = capsys.readouterr().out
    assert "AGREL surface" in said and "not a closed solid" in said


def test_verify_against_manifold_and_openscad(tmp_path, capsys):
    a = _write(shapes.l_prism(center=(3, 3, 3)), tmp_path / "l.stl")
    b = _write(shapes.octahedron(center=(-3, 0, 0)), tmp_path / "o.stl")
    for engine in ("manifold", "openscad"):
        assert main(["verify", a, b, "-t", "0.25,0.75", "--engine", engine, "--samples", "500"]) == 0
        rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().endswith("yes")]
        assert len(rows) == 2


def test_verify_fails_past_tolerance(tmp_path, capsys):
    a = _write(shapes.uv_sphere(1, 8, 4, center=(3, 3, 3)), tmp_path / "s.stl")
    b = _write(shapes.box(center=(-3, 0, 0)), tmp_path / "b.stl")
    # a zero tolerance cannot be met by two engines rounding differently
    assert main(["verify", a, b, "-t", "0.5", "--tolerance", "0", "--samples", "200"]) == 1
    assert "differ from the reference" in capsys.readouterr().out


def test_save_then_morph_from_saved_bip(tmp_path, convex_files):
    saved = tmp_path / "m.bip"
    assert main(["morph", *convex_files, "-t", "0.5", "-o", str(tmp_path / "a"), "-q", "--save", str(saved)]) == 0
    assert main(["morph", str(saved), "-t", "0.5", "-o", str(tmp_path / "b"), "-q"]) == 0
    a = trimesh.load(tmp_path / "a" / "frame_0000_t0.5000.stl")
    b = trimesh.load(tmp_path / "b" / "frame_0000_t0.5000.stl")
    assert np.array_equal(np.sort(a.vertices, axis=0), np.sort(b.vertices, axis=0))


def test_bspline_from_the_command_line(tmp_path, convex_files):
    out = tmp_path / "s"
    assert main(["morph", *convex_files, "--basis", "bspline", "--degree", "2", "-t", "0:1:4", "-o", str(out),
                 "-q"]) == 0
    assert sorted(os.listdir(out)) == ["frame-manifest.json"] + [f"frame_{i:04d}_t{t:.4f}.stl"
                                                               for i, t in enumerate(np.linspace(0, 1, 4))]


def test_info_describes_mesh_and_bip(tmp_path, convex_files, capsys):
    assert main(["info", convex_files[0]]) == 0
    said = capsys.readouterr().out
    assert "faces     : 6 planar faces" in said and "convex    : yes" in said
    saved = tmp_path / "x.bip"
    BIP.build(convex_files).save(saved)
    assert main(["info", str(saved)]) == 0
    said = capsys.readouterr().out
    assert "saved BIP" in said and "closed" in said


@pytest.mark.parametrize("argv, message", [
    (["morph", "missing.stl", "-o", "x"], "no such file"),
    (["info", "missing.stl"], "no such file"),
    (["morph", "A", "B", "-t", "0:2:3"], "outside the Bezier domain"),
    (["morph", "A", "B", "-t", "zz"], "expected start:stop:count"),
    (["morph", "A", "B", "--basis", "bezeir"], "did you mean 'bezier'"),
    (["morph", "A", "-o", "x"], "a morph needs at least two controls, got 1"),
    (["morph", "A", "B", "--jobs", "0"], "--jobs 0: give at least 1"),
    (["morph", "A", "B", "--prefix", "sub/f"], "a file name prefix, not a path"),
    (["morph", "A", "B", "--sheet", "s.jpg"], "--sheet s.jpg: it writes a PNG image; give a file name ending in .png"),
    (["morph", "A", "MODEL"], "a model file gives all the controls; give it alone"),
    (["info", "EMPTY"], "the file is empty"),
    (["info", "OPEN"], "not closed"),
])
def test_mistakes_are_one_line_no_traceback(tmp_path, convex_files, argv, message):
    (tmp_path / "empty.stl").write_bytes(b"")
    box = trimesh.creation.box()
    trimesh.Trimesh(box.vertices, box.faces[:-1]).export(tmp_path / "open.stl")
    (tmp_path / "model.py").write_text("def controls():\n    return []\n")
    subst = {"A": convex_files[0], "B": convex_files[1], "EMPTY": str(tmp_path / "empty.stl"),
             "OPEN": str(tmp_path / "open.stl"), "x": str(tmp_path / "x"), "MODEL": str(tmp_path / "model.py")}
    argv = [subst.get(a, a) for a in argv]
    run = subprocess.run([sys.executable, "-m", "bipcad.cli", *argv], capture_output=True, text=True,
                         cwd=tmp_path)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipcad: error:"), run.stderr
    assert message in lines[0]
    assert "Traceback" not in run.stderr


def test_demo_writes_frames_bip_glb_viewer_and_sheet(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "-o", str(out), "-q", "-t", "0:1:3"]) == 0
    said = capsys.readouterr().out
    names = sorted(os.listdir(out))
    assert "demo.bip" in names and sum(n.startswith("frame_") for n in names) == 3
    manifest = json.loads((out / "frame-manifest.json").read_text())
    assert manifest["controls"] == ["block", "sphere", "cone", "half-torus"]  # the paper's Fig. 4
    for n, entry in zip(sorted(n for n in names if n.startswith("frame_")), manifest["frames"]):
        mesh = trimesh.load(out / n)
        assert mesh.is_watertight and entry["file"] == n
        assert mesh.volume == pytest.approx(entry["volume"], rel=1e-5)
    for n in ("demo.glb", "demo.html", "demo-sheet.png", "frame-manifest.json"):
        assert (out / n).stat().st_size > 500
        assert str(out / n) in said  # the demo says where each output is
    assert (out / "demo-sheet.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["demo", "-o", str(out), "-q", "-t", "0:1:3"]) == 2  # no silent overwrite


def _tree(root):
    return sorted(os.path.relpath(os.path.join(d, n), root) for d, _, names in os.walk(root) for n in names)


def test_views_without_o_write_only_what_was_asked_for(tmp_path, convex_files, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["morph", *convex_files[:3], "-t", "0:1:3", "-q", "--glb", "m.glb", "--html", "m.html",
                 "--sheet", "m.png"]) == 0
    assert _tree(work) == ["m.glb", "m.html", "m.png"]  # no frames/ folder, no manifest
    said = capsys.readouterr().out
    assert "frame" not in said.replace("frame-", "") and str(work / "m.glb") in said
    assert main(["morph", *convex_files[:2], "-q", "--save", "ab.bip"]) == 0
    assert _tree(work) == ["ab.bip", "m.glb", "m.html", "m.png"]
    assert BIP.load(work / "ab.bip").n_faces == BIP.build(convex_files[:2]).n_faces
    # asked for, with -o: the frames as well
    assert main(["morph", *convex_files[:2], "-t", "0,1", "-q", "-o", "out", "--glb", "n.glb"]) == 0
    assert _tree(work / "out") == ["frame-manifest.json", "frame_0000_t0.0000.stl", "frame_0001_t1.0000.stl"]
    assert (work / "n.glb").stat().st_size > 0
    # nothing asked for: the frames, in the default folder
    assert main(["morph", *convex_files[:2], "-t", "0.5", "-q"]) == 0
    assert _tree(work / "frames") == ["frame-manifest.json", "frame_0000_t0.5000.stl"]


@pytest.mark.parametrize("flags, first", [(["--format", "3mf"], "--format"), (["--prefix", "p"], "--prefix"),
                                          (["--jobs", "2"], "--jobs"), (["--surface"], "--surface")])
def test_frame_flags_without_frames_are_a_mistake(tmp_path, convex_files, monkeypatch, capsys, flags, first):
    monkeypatch.chdir(tmp_path)
    before = _tree(tmp_path)
    assert main(["morph", *convex_files[:2], "-q", "--glb", "m.glb", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"bipcad: error: {first} says how the frames are written, and this run writes no frames (it "
                   f"writes only --glb); add -o FOLDER to write the frames too, or leave {first} out")
    assert _tree(tmp_path) == before


def test_verify_json_is_the_only_output_and_holds_the_measures(tmp_path, capsys):
    from bipcad.exact.exact_bip import ExactBIP
    from bipcad.testing import check_against_minkowski

    lp, oc = shapes.l_prism(center=(3, 3, 3)), shapes.octahedron(center=(-3, 0, 0))
    a, b = _write(lp, tmp_path / "l.obj"), _write(oc, tmp_path / "o.obj")
    assert main(["verify", a, b, "-t", "0,0.5", "--samples", "300", "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)  # nothing but the JSON document on stdout
    assert doc["passed"] is True and doc["failures"] == 0 and doc["engine"] == "manifold"
    assert doc["tolerance"] == 1e-6 and doc["controls"] == [a, b] and doc["samples"] == 300
    assert [f["t"] for f in doc["frames"]] == [0.0, 0.5]
    (row,) = check_against_minkowski(ExactBIP.build([lp, oc]), 0.5, samples=300)
    got = doc["frames"][1]
    for key in ("volume", "reference_volume", "relative_volume_error", "hausdorff", "support_error", "diagonal"):
        assert got[key] == pytest.approx(getattr(row, key), rel=1e-12, abs=1e-15), key
    assert got["passed"] is True and got["failures"] == [] and len(got["worst_direction"]) == 3
    assert got["hausdorff_relative"] == pytest.approx(row.hausdorff / row.diagonal, abs=1e-15)
    # past the tolerance: exit status 1, still one JSON document, the failing measures named
    assert main(["verify", a, b, "-t", "0.5", "--samples", "300", "--json", "--tolerance", "0"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["passed"] is False and doc["failures"] == 1
    assert set(doc["frames"][0]["failures"]) <= {"volume", "hausdorff", "support"} and doc["frames"][0]["failures"]


def test_verify_junit_one_testcase_per_t_failures_hold_the_diff(tmp_path, capsys):
    import xml.etree.ElementTree as ET

    a = _write(shapes.uv_sphere(1, 8, 4, center=(3, 3, 3)), tmp_path / "s.obj")
    b = _write(shapes.box(center=(-3, 0, 0)), tmp_path / "b.obj")
    report = tmp_path / "ci" / "verify.xml"
    assert main(["verify", a, b, "-t", "0:1:3", "--samples", "200", "--junit", str(report)]) == 0
    assert f"wrote the JUnit XML report {report} (3 testcases, 0 failures)" in capsys.readouterr().out
    root = ET.parse(report).getroot()
    assert root.tag == "testsuites" and root.get("tests") == "3" and root.get("failures") == "0"
    (suite,) = root.findall("testsuite")
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    assert props["engine"] == "manifold" and props["tolerance"] == "1e-06"
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == ["t=0.0000", "t=0.5000", "t=1.0000"]
    assert not any(c.find("failure") is not None for c in cases)
    # never overwritten without --force; a wrong ending refused before any work
    before = report.read_bytes()
    assert main(["verify", a, b, "-t", "0.5", "--junit", str(report), "--tolerance", "0"]) == 2
    assert f"{report} already exists; pass --force to overwrite" in capsys.readouterr().err
    assert report.read_bytes() == before
    assert main(["verify", a, b, "-t", "0.5", "--junit", str(tmp_path / "r.json")]) == 2
    assert "--junit" in capsys.readouterr().err and not (tmp_path / "r.json").exists()
    # a zero tolerance cannot be met by two engines rounding differently: a failure with the diff
    assert main(["verify", a, b, "-t", "0.25,0.5", "--samples", "200", "--junit", str(report), "--tolerance", "0",
                 "--force"]) == 1
    out = capsys.readouterr().out
    root = ET.parse(report).getroot()
    assert root.get("failures") == "2"
    for case in root.iter("testcase"):
        fail = case.find("failure")
        assert fail is not None and fail.get("type") == "AssertionError"
        assert fail.get("message").startswith(f"S(t={float(case.get('name')[2:]):g}) differs from manifold3d's "
                                              f"minkowski_sum beyond rel_tol=0:")
        lines = fail.text.splitlines()
        assert lines[1].startswith("  volume ") and lines[2].startswith("  hausdorff ") and \
            "worst in direction (" in lines[3]
        assert fail.text in out  # the table run prints the same diff


def test_verify_an_assembly_model(tmp_path, capsys):
    model = tmp_path / "pair.py"
    model.write_text("from bipcad import shapes\nfrom bipcad.exact.assembly import Component\n\n"
                     "def components():\n"
                     "    return [Component([shapes.box(), shapes.octahedron()], 0.0, 0.6, 'a'),\n"
                     "            Component([shapes.l_prism(center=(0, 0, 2)), shapes.box(center=(0, 0, 2))],"
                     " 0.4, 1.0, 'b')]\n")
    assert main(["verify", str(model), "-t", "0:1:3", "--samples", "300", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["passed"] and len(doc["frames"]) == 3


def test_scad_module_names_the_library_so_two_morphs_share_a_design(tmp_path, convex_files, monkeypatch, capsys):
    from bipcad.plugins.openscad import library_module, render
    from bipcad.io.openscad import run_openscad

    work = tmp_path / "design"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["morph", *convex_files[:2], "-t", "0.3", "-q", "--scad", "grow.scad", "--scad-module",
                 "grow"]) == 0
    said = capsys.readouterr().out
    assert "wrote the OpenSCAD library grow.scad (use <grow.scad> then grow(t);) and its demo grow-demo.scad" in said
    assert main(["morph", *convex_files[2:], "-t", "0:1:3", "-q", "--scad", "shrink.scad", "--scad-module",
                 "shrink_2"]) == 0
    assert _tree(work) == ["grow-demo.scad", "grow.scad", "shrink-demo.scad", "shrink.scad"]  # no frames
    assert library_module("grow.scad") == "grow" and library_module("shrink.scad") == "shrink_2"
    import re

    def demo_t(name):
        return float(re.search(r"^t = ([^;]+);", (work / name).read_text(), re.M).group(1))

    assert demo_t("grow-demo.scad") == 0.3 and demo_t("shrink-demo.scad") == 0.5  # the one -t given, else 0.5
    # both in one design: each module draws its own morph (the controls lie apart: disjoint solids)
    grow, shrink = BIP.build(convex_files[:2]).mesh(0.3), BIP.build(convex_files[2:]).mesh(0.6)
    (work / "design.scad").write_text("use <grow.scad>\nuse <shrink.scad>\ngrow(0.3);\nshrink_2(0.6);\n")
    both = run_openscad("", path=str(work / "design.scad"))
    assert both.volume == pytest.approx(grow.volume + shrink.volume, rel=1e-5)  # OpenSCAD's STL: 32-bit
    assert render("grow.scad", t=0.3).volume == pytest.approx(grow.volume, rel=1e-5)
    # the default module is bip
    assert main(["morph", *convex_files[:2], "-t", "0.5", "-q", "--scad", "plain.scad"]) == 0
    assert library_module("plain.scad") == "bip"


@pytest.mark.parametrize("argv, message", [
    (["--scad", "m.scad", "--scad-module", "2nd"], "--scad-module '2nd': the OpenSCAD module name '2nd' is not an "
                                                   "OpenSCAD identifier: use letters, digits and '_', not starting "
                                                   "with a digit (e.g. 'bip' or 'morph_2')"),
    (["--scad", "m.scad", "--scad-module", "my-morph"], "--scad-module 'my-morph': the OpenSCAD module name "
                                                        "'my-morph' is not an OpenSCAD identifier"),
    (["--scad", "m.scad", "--scad-module", "hull"], "--scad-module 'hull': the OpenSCAD module name 'hull' is an "
                                                    "OpenSCAD keyword or built-in; choose another (e.g. 'hull_bip')"),
    (["--scad", "m.scad", "--scad-module", ""], "--scad-module '': the OpenSCAD module name '' is not an OpenSCAD "
                                                "identifier"),
    (["--scad-module", "grow"], "--scad-module grow: it names the module of the OpenSCAD library; give the library "
                                "too (--scad FILE.scad --scad-module grow)"),
    (["--scad", "old.scad"], "old-demo.scad already exists; pass --force to overwrite"),
])
def test_scad_module_mistakes(tmp_path, convex_files, monkeypatch, capsys, argv, message):
    work = tmp_path / "design"
    work.mkdir()
    monkeypatch.chdir(work)
    (work / "old-demo.scad").write_text("// the user's own file\n")
    before = _tree(work)
    assert main(["morph", *convex_files[:2], "-q", "-o", "out", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("bipcad: error: ") and message in err and len(err.splitlines()) == 1
    assert _tree(work) == before and (work / "old-demo.scad").read_text() == "// the user's own file\n"
