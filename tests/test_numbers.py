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

    import distributed  # noqa: F401  (a pinned dependency: requirements.lock)
    with pytest.raises(BipcadError, match=r"--scheduler 'not a url': not a Dask scheduler's address.*tcp://"):
        check_scheduler("not a url")
    check_scheduler("tcp://127.0.0.1:8786")


def test_a_huge_t_is_said_to_be_a_t_problem_not_a_prefix_one(tmp_path):
    """``-t 1e308`` was reported as ``--prefix frame...: the frame names would be 330 characters``."""
    import types

    import numpy as np

    from bipcad.cli.targets import check_before_building

    args = types.SimpleNamespace(jobs=1, frames=True, prefix="frame", output=str(tmp_path / "out"), format="stl",
                                 force=False, threads=None, scheduler=None)
    with pytest.raises(BipcadError, match=r"^-t 1e\+308: .*t runs over the morph's domain"):
        check_before_building(args, np.array([1e308]))


@pytest.mark.parametrize("version", [2, "1", None, True])
def test_an_offsets_file_of_an_unknown_version_is_refused(tmp_path, version):
    from bipcad.io.offsets import read_turns

    path = tmp_path / "o.json"
    path.write_text(json.dumps({"bipcad": "offsets", "version": version, "offsets": [[0, 0, 0]]}))
    for read in (read_offsets, read_turns):
        with pytest.raises(BipcadError, match=rf"^{path}: offsets file version .*reads version 1"):
            read(path, 1)
    path.write_text(json.dumps({"bipcad": "offsets", "version": 1, "offsets": [[0, 0, 0]]}))
    assert read_offsets(path, 1).tolist() == [[0.0, 0.0, 0.0]]


def test_an_unreadable_offsets_file_is_said_to_be_unreadable(tmp_path, monkeypatch):
    import errno
    import os

    path = tmp_path / "o.json"
    path.write_text('{"offsets": [[0, 0, 0]]}')
    real = os.open

    def refuse(p, *a, **k):
        if os.fspath(p) == str(path):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real(p, *a, **k)

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(BipcadError, match=rf"^{path}: the file cannot be read \(Permission denied\)"):
        read_offsets(path, 1)


@pytest.mark.parametrize("call", ["os._exit(0)", "controls = lambda: os._exit(3)"])
def test_a_model_calling_os_exit_is_reported(tmp_path, call):
    import subprocess
    import sys

    path = tmp_path / "m.py"
    path.write_text(f"import os\n{call}\n")
    run = subprocess.run([sys.executable, "-m", "bipcad.cli", "info", str(path)], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode != 0
    assert run.stderr.strip().splitlines()[-1].startswith(f"bipcad: error: {path}: ")
    assert "os._exit(" in run.stderr and "no result" in run.stderr


@pytest.mark.parametrize("code, fix", [(24, r"ulimit -n"), (28, r"free some space"), (22, r"no locks")])
def test_a_lock_that_cannot_be_made_names_the_path_and_the_fix(tmp_path, monkeypatch, code, fix):
    import os

    from bipcad.io import locks

    def fail(*a, **k):
        raise OSError(code, os.strerror(code))

    where = {24: "open", 28: "pwrite", 22: "flock"}[code]
    if where == "flock":
        monkeypatch.setattr(locks.fcntl, "flock", fail)
    else:
        real = os.open
        monkeypatch.setattr(os, where, fail if where == "pwrite" else
                            (lambda p, *a, **k: fail() if str(p).endswith(locks.LOCK_NAME) else real(p, *a, **k)))
    with pytest.raises(BipcadError, match=rf"^{tmp_path / locks.LOCK_NAME}: cannot take this lock file .*{fix}"):
        locks.take_lock(str(tmp_path))
    monkeypatch.undo()
    assert os.listdir(tmp_path) == []  # the empty lock this run made is not left behind


def test_a_staging_folder_named_after_a_reused_pid_is_removed(tmp_path):
    import os
    import subprocess
    import sys

    from bipcad.io import transactions

    if not transactions._start_time(os.getpid()):
        raise AssertionError("no /proc: a reused pid cannot be told from its owner (bipcad runs on Linux)")
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        start = transactions._start_time(live.pid)
        reused = tmp_path / f"{transactions.STAGING_PREFIX}{live.pid}-s{int(start) + 7}-abcdefgh"  # the pid, not the process
        owned = tmp_path / f"{transactions.STAGING_PREFIX}{live.pid}-s{start}-abcdefgh"  # a live run's
        reused.mkdir()
        owned.mkdir()
        assert transactions.remove_stale(str(tmp_path)) == [str(reused)]
        assert owned.is_dir() and not reused.exists()
    finally:
        live.kill()
        live.wait()
    assert transactions._staging_prefix().startswith(f"{transactions.STAGING_PREFIX}{os.getpid()}-s")
