"""Build plates (``--plate``, ``export_frames(plate=)``), and every frame format and plate
sliced by a real slicer: Debian's PrusaSlicer, headless (``make system-deps`` installs it).

The slicer's ``--info`` reports, per object, its bounding box, whether it is manifold and
every repair it made (reversed facets, fixed edges, removed facets, ...): a file that
needs any is a failure. Its G-code (``--gcode-label-objects``, ``--dont-arrange``: the
objects where the file put them) says where each named object is printed: inside the
footprint the plate's manifest gives it, and filling it.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from bipcad import BIP, BipcadError, ExactBIP, InvalidParameter, Polyhedron, shapes
from bipcad.export.frames import export_frames
from bipcad.export.plate import object_name, pack, plate_paths
from bipcad.polyhedron.shapes import fig4_primitives

DATA = os.path.join(os.path.dirname(__file__), "data")
REPAIRS = ("degenerate_facets", "edges_fixed", "facets_removed", "facets_reversed", "backwards_edges",
           "open_edges")
REACH = 1.0  # mm: how far inside its footprint the slicer's outermost extrusion may stay (half a line, layers)


def _slicer() -> str:
    path = shutil.which("prusa-slicer")
    assert path, "prusa-slicer is missing: `make system-deps` installs Debian's prusa-slicer"
    return path


def slicer_info(path) -> list[dict]:
    """``prusa-slicer --info``: one dict per object, in the file's order."""
    run = subprocess.run([_slicer(), "--info", str(path)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    objects = []
    for line in run.stdout.splitlines():  # a log line "[2026-12-25 ...] [trace] ..." goes there too
        if re.fullmatch(r"\[[^\]]+\]", line.strip()):
            objects.append({})
        elif " = " in line and objects:
            key, value = (x.strip() for x in line.split(" = ", 1))
            objects[-1][key] = value
    assert objects, run.stdout + run.stderr
    return objects


def assert_printable(path) -> list[dict]:
    """Every object of ``path`` manifold, and nothing repaired; returns ``--info``'s objects."""
    info = slicer_info(path)
    for k, obj in enumerate(info):
        assert obj["manifold"] == "yes", (path, k, obj)
        repaired = {key: obj[key] for key in REPAIRS if key in obj}
        assert not repaired, f"{path}: PrusaSlicer repaired object {k}: {repaired}"
    return info


def slice_extents(path, bed, tmp_path, split: bool = False) -> dict[str, np.ndarray]:
    """Slice ``path`` to G-code where the file puts its objects; per labelled object, the
    (2, 2) [[xmin, ymin], [xmax, ymax]] of its extrusions."""
    out = tmp_path / (os.path.basename(str(path)) + ".gcode")
    x, y = bed
    cmd = [_slicer(), "--export-gcode", "--dont-arrange", "--gcode-label-objects", "--skirts", "0",
           "--bed-shape", f"0x0,{x:g}x0,{x:g}x{y:g},0x{y:g}", *(["--split"] if split else []),
           "--output", str(out), str(path)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and out.exists(), run.stdout + run.stderr
    label = re.compile(r"; printing object (.+) id:\d+ copy \d+$")
    points: dict[str, list] = {}
    current, pos, e = None, [np.nan, np.nan], 0.0
    for line in out.read_text().splitlines():
        if m := label.match(line):
            current = m.group(1)
        elif line.startswith("; stop printing object"):
            current = None
        elif line.startswith(("G1 ", "G0 ")):
            words = {w[0]: float(w[1:]) for w in line.split(";")[0].split()[1:] if w[0] in "XYE"}
            start = list(pos)
            pos = [words.get("X", pos[0]), words.get("Y", pos[1])]
            if "E" in words:
                if current is not None and words["E"] > e and ("X" in words or "Y" in words):
                    points.setdefault(current, []).extend([start, pos])
                e = words["E"]
    assert points, f"no labelled extrusion in the G-code of {path}"
    return {name: np.array([np.nanmin(p, axis=0), np.nanmax(p, axis=0)]) for name, p in points.items()}


def assert_where_the_plate_says(extents: np.ndarray, footprint, bed) -> None:
    """The slicer prints an object inside its footprint (and on the bed), filling it."""
    foot = np.asarray(footprint)
    assert (extents[0] >= foot[0] - 1e-3).all() and (extents[1] <= foot[1] + 1e-3).all(), (extents, foot)
    assert (extents[0] <= foot[0] + REACH).all() and (extents[1] >= foot[1] - REACH).all(), (extents, foot)
    assert (foot[0] >= 0).all() and (foot[1] <= bed).all()


def _scaled(poly: Polyhedron, scale: float, offset=(0, 0, 0)) -> Polyhedron:
    m = np.eye(4) * scale
    m[3, 3] = 1.0
    m[:3, 3] = offset
    return poly.transformed(m)


@pytest.fixture(scope="module")
def fig4():
    """The paper's Fig. 4 (block, sphere, cone, half-torus: tessellated primitives), 10 times: 20 mm."""
    return ExactBIP.build([_scaled(p, 10.0) for p in fig4_primitives(segments=12, torus_segments=6)])


@pytest.fixture(scope="module")
def xyz_cube(tmp_path_factory):
    """A real part (trimesh's 20 mm calibration cube, embossed letters: not convex) and a box."""
    folder = tmp_path_factory.mktemp("controls")
    cube = os.path.join(DATA, "meshes", "trimesh", "20mm-xyz-cube.stl")
    box = folder / "box.stl"
    shapes.box((8, 6, 4), center=(40, 0, 0)).to_trimesh().export(box)
    return [cube, str(box)]


def test_pack_keeps_the_order_the_gap_and_the_bed():
    rng = np.random.default_rng(3)
    sizes = rng.uniform(5, 60, size=(40, 2))
    bed, gap = (250.0, 210.0), 5.0
    spots = pack(sizes, bed, gap)
    plates = [p for p, _, _ in spots]
    assert plates == sorted(plates) and plates[-1] >= 1  # in order of t; 40 frames need several plates
    for k in set(plates):
        boxes = [np.array([[x, y], [x + s[0], y + s[1]]]) for (p, x, y), s in zip(spots, sizes) if p == k]
        for i, a in enumerate(boxes):
            assert (a[0] >= gap - 1e-12).all() and (a[1] <= np.array(bed) - gap + 1e-12).all()
            for b in boxes[:i]:  # apart by the gap in x or in y
                assert (a[0] >= b[1] + gap - 1e-9).any() or (b[0] >= a[1] + gap - 1e-9).any()
    with pytest.raises(BipcadError, match=r"frame t0\.5000 is 300 x 10: larger than the bed \(250 x 210"):
        pack([[10, 10], [300, 10]], bed, gap, names=["t0.0000", "t0.5000"])
    assert plate_paths("out/p.3mf", 3) == ["out/p.3mf", "out/p-2.3mf", "out/p-3.3mf"]
    assert object_name(0.25) == "t0.2500"
    assert object_name(0.4, [("top", 0.3), ("leg", 1.0)]) == "t0.4000 (top t0.3000, leg t1.0000)"


def test_fig4_frames_and_plates_slice_clean_where_the_plate_says(fig4, tmp_path):
    """3MF frames and a 3MF plate of the Fig. 4 morph over two plates, each sliced: nothing
    repaired, every object named by its t, printed where the manifest places it."""
    bed = (70.0, 30.0)  # two frames a shelf, one shelf: three frames need two plates
    doc = export_frames(fig4, [0, 0.5, 1], tmp_path / "frames", fmt="3mf", plate=tmp_path / "fig4.3mf", bed=bed,
                        gap=4.0, progress=False)
    assert [os.path.basename(p) for p in doc["plates"]] == ["fig4.3mf", "fig4-2.3mf"]
    manifest = json.loads((tmp_path / "frames" / "frame-manifest.json").read_text())
    assert manifest["plates"] == doc["plates"] and manifest["frames"] == doc["frames"]
    for frame, path in zip(doc["frames"], doc["files"]):
        (obj,) = assert_printable(path)
        assert float(obj["volume"]) == pytest.approx(frame["volume"], rel=1e-4)
        assert slice_extents(path, (400, 400), tmp_path)  # the frame file itself slices
    for path in doc["plates"]:
        placed = [f for f in doc["frames"] if f["plate"]["plate"] == os.path.basename(path)]
        info = assert_printable(path)
        assert len(info) == len(placed)
        for obj, frame in zip(info, placed):
            foot = np.array(frame["plate"]["footprint"])
            assert float(obj["min_z"]) == 0 and float(obj["volume"]) == pytest.approx(frame["volume"], rel=1e-4)
            assert np.allclose([[float(obj["min_x"]), float(obj["min_y"])], [float(obj["max_x"]),
                                float(obj["max_y"])]], foot, atol=1e-4)
        extents = slice_extents(path, bed, tmp_path)
        assert sorted(extents) == sorted(f["plate"]["name"] for f in placed)  # one object per frame, by t
        for frame in placed:
            assert frame["plate"]["name"] == object_name(frame["t"])
            assert_where_the_plate_says(extents[frame["plate"]["name"]], frame["plate"]["footprint"], bed)


def test_cli_stl_frames_and_stl_plate_of_a_real_part_slice_clean(xyz_cube, tmp_path, capsys):
    """``bipcad morph cube.stl box.stl --plate p.stl``: binary STL frames and one STL of
    separate bodies; the slicer splits it into the bodies, each where the manifest says."""
    from bipcad.cli import main

    out, plate = tmp_path / "frames", tmp_path / "plate.stl"
    assert main(["morph", *xyz_cube, "-t", "0:1:3", "-o", str(out), "-q", "--plate", str(plate)]) == 0
    said = capsys.readouterr().out
    assert f"wrote the build plate {plate} (3 frames)" in said and "did not fit" not in said
    doc = json.loads((out / "frame-manifest.json").read_text())
    for frame in doc["frames"]:
        (obj,) = assert_printable(out / frame["file"])
        assert float(obj["volume"]) == pytest.approx(frame["volume"], rel=1e-4)
        slice_extents(out / frame["file"], (400, 400), tmp_path)
    (whole,) = assert_printable(plate)
    assert int(whole["number_of_parts"]) == 3 and float(whole["min_z"]) == 0
    assert float(whole["volume"]) == pytest.approx(sum(f["volume"] for f in doc["frames"]), rel=1e-4)
    bodies = list(slice_extents(plate, (250, 210), tmp_path, split=True).values())
    assert len(bodies) == 3
    for frame in doc["frames"]:  # each footprint holds exactly one of the slicer's bodies
        inside = [b for b in bodies if (b[0] >= np.array(frame["plate"]["footprint"][0]) - 1e-3).all()
                  and (b[1] <= np.array(frame["plate"]["footprint"][1]) + 1e-3).all()]
        assert len(inside) == 1, (frame["plate"], bodies)
        assert_where_the_plate_says(inside[0], frame["plate"]["footprint"], (250, 210))


def test_cli_plate_alone_says_what_went_on_further_plates(tmp_path, capsys):
    from bipcad.cli import main

    a, b = tmp_path / "a.stl", tmp_path / "b.stl"
    shapes.box((20, 10, 10)).to_trimesh().export(a)
    shapes.uv_sphere(10, 12, 6, center=(30, 0, 20)).to_trimesh().export(b)
    plate = tmp_path / "p.3mf"
    argv = ["morph", str(a), str(b), "-t", "0:1:7", "--plate", str(plate), "--bed", "60,50", "-q", "--jobs", "2"]
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "wrote the build plate" in said and "note: 3 frames did not fit on one plate" in said
    assert sorted(os.listdir(tmp_path)) == ["a.stl", "b.stl", "p-2.3mf", "p-3.3mf", "p.3mf"]  # no frames folder
    assert main(argv) == 2 and "already exists" in capsys.readouterr().err  # never over a user's file
    (tmp_path / "p.3mf").unlink()
    assert main(argv) == 2 and "p-2.3mf already exists" in capsys.readouterr().err  # nor over a further plate
    assert main(argv[:4] + ["0:1:3"] + argv[5:] + ["--force"]) == 0
    said = capsys.readouterr().out
    assert "removed the earlier run's 2 further plates" in said
    assert sorted(os.listdir(tmp_path)) == ["a.stl", "b.stl", "p.3mf"]
    assert [float(o["min_x"]) for o in assert_printable(plate)] == pytest.approx([5, 30, 5], abs=1e-4)  # a shelf, then the next


@pytest.mark.parametrize("argv, error", [
    (["--plate", "p.obj"], "--plate p.obj: it writes a build plate (.3mf or .stl)"),
    (["--bed", "60,50", "-o", "f"], "--bed shapes the build plate, and this run writes none"),
    (["--plate", "p.3mf", "--bed", "0,50"], "'0,50': the bed's X and Y must be positive"),
    (["--plate", "p.3mf", "--bed", "sixty"], "give the bed's size as X,Y"),
    (["--plate", "p.3mf", "--bed", "10,10"], "the frame t0.0000 is 2 x 1: larger than the bed (10 x 10, less a gap"),
    (["--plate", "p.3mf", "-o", "f", "--surface"], "--plate lays out printable solids; --surface"),
])
def test_cli_plate_mistakes_are_one_line(tmp_path, capsys, monkeypatch, argv, error):
    from bipcad.cli import main

    monkeypatch.chdir(tmp_path)
    shapes.box((2, 1, 1)).to_trimesh().export("a.stl")
    shapes.l_prism(center=(4, 0, 0)).to_trimesh().export("b.stl")
    try:
        status = main(["morph", "a.stl", "b.stl", "-t", "0:1:3", "-q", *argv])
    except SystemExit as exc:  # argparse's own mistakes (a value of the wrong form)
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert error in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert sorted(os.listdir(tmp_path)) == ["a.stl", "b.stl"]  # nothing written


def test_a_frame_thinner_than_32_bit_floats_is_refused_on_an_stl_plate(tmp_path):
    thin = BIP.build([shapes.box((1, 1, 1e-7)), shapes.box((2, 1, 1e-7), center=(3, 0, 0))])
    with pytest.raises(BipcadError, match=r"t0\.5000: binary STL stores 32-bit floats.*write a \.3mf plate"):
        export_frames(thin, [0.5], None, plate=tmp_path / "thin.stl", progress=False)
    assert os.listdir(tmp_path) == []  # never written empty
    doc = export_frames(thin, [0.5], None, plate=tmp_path / "thin.3mf", progress=False)  # 3MF: every digit
    assert doc["plates"] == [str(tmp_path / "thin.3mf")] and doc["files"] == []
    with pytest.raises(InvalidParameter, match="give outdir"):
        export_frames(thin, [0.5], None, progress=False)


def test_what_a_plate_refuses_is_refused_before_any_frame(tmp_path, monkeypatch):
    bip = BIP.build([shapes.box((20, 10, 10)), shapes.box((30, 10, 10), center=(40, 0, 0))])

    def no_frame(t):
        raise RuntimeError("no frame should have been computed")

    monkeypatch.setattr(bip, "frame_arrays", no_frame)
    with pytest.raises(BipcadError, match=r"the frame t1\.0000 is 30 x 10: larger than the bed \(35 x 30"):
        export_frames(bip, [0, 1], tmp_path / "f", plate=tmp_path / "p.3mf", bed=(35, 30), progress=False)
    assert os.listdir(tmp_path) == []
    surface = BIP.build([shapes.l_prism(), shapes.box(center=(3, 0, 0))])  # its AGREL surface is not a solid
    with pytest.raises(InvalidParameter, match="a plate holds printable solids"):
        export_frames(surface, [0.5], None, plate=tmp_path / "p.3mf", surface=True, progress=False)
    assert os.listdir(tmp_path) == []


class _Holed(BIP):
    """A morph whose frames have a hole (a user's own Morph can give one)."""

    def frame_arrays(self, t):
        v, tri = super().frame_arrays(t)
        return v, tri[1:]


def test_a_frame_that_is_not_closed_is_refused_on_a_plate(tmp_path):
    bip = BIP.build([shapes.box((2, 1, 1)), shapes.octahedron(center=(4, 0, 0))])
    bip.__class__ = _Holed  # the same BIP, its frames holed
    with pytest.raises(BipcadError, match="t0.5000 is not a closed solid .* a plate holds printable solids"):
        export_frames(bip, [0.5], None, plate=tmp_path / "p.stl", progress=False)
    assert os.listdir(tmp_path) == []


def test_an_assemblys_frames_are_named_by_every_parts_own_t(tmp_path):
    from _assemblies import three_part_assembly

    table = three_part_assembly()
    doc = export_frames(table, [0.3], None, plate=tmp_path / "a.3mf", progress=False)
    (frame,) = doc["frames"]
    parts = ", ".join(f"{n} t{lt:.4f}" for n, lt in zip(table.names, table.local_times(0.3)))
    assert frame["plate"]["name"] == f"t0.3000 ({parts})"
    (obj,) = assert_printable(tmp_path / "a.3mf")
    assert float(obj["volume"]) == pytest.approx(frame["volume"], rel=1e-4)
    assert re.search(r'name="t0\.3000 \(left t0\.5000, ', _model_text(tmp_path / "a.3mf"))
    assert 'unit="millimeter"' in _model_text(tmp_path / "a.3mf")


def _model_text(path) -> str:
    import zipfile

    with zipfile.ZipFile(path) as z:
        return z.read("3D/3dmodel.model").decode()
