"""Out-of-range numbers: one line naming the input and the valid range, never a traceback (issue 30, item 18)."""
from __future__ import annotations

import json

import pytest

from bipcad import BipcadError, shapes
from bipcad.io.offsets import apply_offsets, parse_turns, read_offsets


@pytest.mark.parametrize("text, message", [
    ('{"offsets": [[1' + "0" * 400 + ', 0, 0]]}', r"offset 0 is .*within \+-1e\+75"),
    ('{"offsets": [[1e300, 0, 0]]}', r"offset 0 is \[1e\+300, 0, 0\].*within \+-1e\+75"),
    ("[" * 100_000 + "]" * 100_000, r"nested too deeply"),
])
def test_offsets_out_of_range_are_one_line(tmp_path, text, message):
    path = tmp_path / "offsets.json"
    path.write_text(text)
    with pytest.raises(BipcadError, match=message):
        read_offsets(path, 1)


@pytest.mark.parametrize("scale", [1e-120, 1e200, 10 ** 400])
def test_a_turn_scale_out_of_range_is_refused(scale):
    with pytest.raises(BipcadError, match=r"turn 0 .*scale.*\[1e-30, 1e\+30\]"):
        parse_turns({"turns": [{"rotation": [0, 0, 0], "scale": scale}]}, 1)


def test_an_offset_beyond_float_precision_of_the_control_is_refused():
    box = shapes.box((1, 1, 1))
    with pytest.raises(BipcadError, match=r"offset 0 .*size 1 .*1e\+17.*within 1e\+12 times"):
        apply_offsets([box], [[1e17, 0, 0]])
    moved = apply_offsets([box], [[1e6, 0, 0]])[0]
    assert abs(moved.volume - 1.0) < 1e-6


def test_a_model_offsets_file_with_a_huge_integer_is_one_line(tmp_path):
    path = tmp_path / "o.json"
    path.write_text(json.dumps({"bipcad": "offsets", "version": 1, "offsets": [[10 ** 400, 0, 0]]}))
    with pytest.raises(BipcadError, match=str(path)):
        read_offsets(path, 1)


@pytest.mark.parametrize("basis", ["bezier", "bspline"])
def test_a_t_just_past_one_is_printed_as_it_is(basis):
    """``t = 1.0000000000000002`` was reported as ``t = 1 is outside [0, 1]`` (issue 30, item 20)."""
    from bipcad.core.bases import resolve_basis

    b = resolve_basis(basis, None, None)
    with pytest.raises(BipcadError, match=r"t = 1\.0000000000000002 is outside"):
        b.weights([0.5, 1.0000000000000002], 4)


def _cube_obj(path, size: float, offset: float = 0.0):
    corners = [[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    lines = [f"v {offset + x * size!r} {offset + y * size!r} {offset + z * size!r}" for x, y, z in corners]
    path.write_text("\n".join(lines + ["f " + " ".join(str(i + 1) for i in q) for q in quads]) + "\n")
    return path


def _cube_3mf(path, scale: float):
    import zipfile

    corners = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    tris = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
            (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    v = "".join(f'<vertex x="{a}" y="{b}" z="{c}"/>' for a, b, c in corners)
    t = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in tris)
    ns = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
    model = (f'<?xml version="1.0" encoding="UTF-8"?><model unit="millimeter" xmlns="{ns}"><resources>'
             f'<object id="1" type="model"><mesh><vertices>{v}</vertices><triangles>{t}</triangles></mesh>'
             f'</object></resources><build><item objectid="1" transform="{scale} 0 0 0 {scale} 0 0 0 {scale} '
             f'0 0 0"/></build></model>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.openxmlformats.org/'
            'package/2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" '
            'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("_rels/.rels", rels)
        z.writestr("3D/3dmodel.model", model)
    return path


@pytest.mark.parametrize("size", [1e300, 1e154, 1e103, 1e99])
def test_a_mesh_beyond_the_coordinate_range_is_one_line(tmp_path, size):
    """A cKDTree overflow in the weld (1e154, 1e300), or "zero volume" / "volume inf" (1e99, 1e103)."""
    from bipcad import Polyhedron

    path = _cube_obj(tmp_path / "cube.obj", size)
    with pytest.raises(BipcadError, match=rf"^{path}: vertex \d+ has a coordinate of .*outside the \+-1e\+75"):
        Polyhedron.load(path)


def test_a_3mf_scaled_past_the_range_is_one_line(tmp_path):
    from bipcad import Polyhedron

    assert Polyhedron.load(_cube_3mf(tmp_path / "one.3mf", 1)).volume == pytest.approx(1.0)
    path = _cube_3mf(tmp_path / "huge.3mf", 1e300)
    with pytest.raises(BipcadError, match=rf"^{path}: vertex \d+ has a coordinate of 1e\+300, outside"):
        Polyhedron.load(path)


def test_info_of_a_cube_beyond_the_range_exits_with_one_line(tmp_path):
    import subprocess
    import sys

    path = _cube_obj(tmp_path / "cube.obj", 1e103)
    run = subprocess.run([sys.executable, "-m", "bipcad.cli", "info", str(path)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode != 0 and "volume" not in run.stdout
    assert run.stderr.strip().splitlines()[-1].startswith(f"bipcad: error: {path}: vertex")
    assert "Traceback" not in run.stderr


def test_a_mesh_below_the_size_floor_is_one_line(tmp_path):
    import numpy as np

    from bipcad import Polyhedron
    from bipcad.io.limits import MIN_SIZE

    box = shapes.box((1, 1, 1))
    tiny = (box.vertices * 1e-40).astype(np.float32)
    with pytest.raises(BipcadError, match=rf"below the {MIN_SIZE:g}"):
        Polyhedron.from_mesh(tiny, box.triangles, name="tiny.stl", precision="float32")


@pytest.mark.parametrize("size", [1e-5, 1e-20, 1e-29, 1e30, 1e74])
@pytest.mark.parametrize("offset", [0.0, 3.0])
def test_a_cube_of_any_size_in_range_is_convex(size, offset):
    """A 1e-5 cube was "convex: no": qhull's joggle is not relative to the points' size."""
    from bipcad import Polyhedron

    box = shapes.box((1, 1, 1))
    p = Polyhedron.from_mesh(box.vertices * size + offset * size, box.triangles)
    assert p.is_convex
    assert p.volume / size ** 3 == pytest.approx(1.0)


@pytest.mark.parametrize("offsets", ["[[1e300, 0, 0]]", "[[1, 2]]"])
def test_a_bad_offsets_in_a_model_names_the_file_once(tmp_path, offsets):
    from bipcad.cli.modelfile import read_model

    path = tmp_path / "m.py"
    path.write_text(f"from bipcad import shapes\nOFFSETS = {offsets}\n"
                    f"def controls():\n    return [shapes.box((1, 1, 1))]\n")
    with pytest.raises(BipcadError) as info:
        read_model(str(path))
    assert str(info.value).count(str(path)) == 1 and "offset 0" in str(info.value)


def test_a_scheduler_that_is_not_an_address_is_one_line():
    from bipcad.cli.targets import check_scheduler

    pytest.importorskip("distributed")
    with pytest.raises(BipcadError, match=r"--scheduler 'not a url': not a Dask scheduler's address.*tcp://"):
        check_scheduler("not a url")
    check_scheduler("tcp://127.0.0.1:8786")
