"""Faults and hostile input: nothing lost, nothing half-written, one clear line (issue 11).

Damaged ``.bip`` files, a full disk, signals and SIGKILL during a run, two runs
into one folder, and the command line's mistakes; each run is checked by what
it leaves in its folder.
"""
from __future__ import annotations

import errno
import io
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bipcad import BIP, BipcadError, shapes
from bipcad.bip import _checksum


def _listing(folder) -> dict:
    """Every file under ``folder`` (hidden ones included) with its bytes."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            out[os.path.relpath(os.path.join(root, d), folder) + "/"] = None
        for f in files:
            p = os.path.join(root, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = fh.read()
    return out


def _cli(*argv, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "bipcad.cli", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def _one_error_line(run) -> str:
    assert run.returncode == 2, (run.returncode, run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipcad: error: "), run.stderr
    assert "Traceback" not in run.stderr
    return lines[0]


@pytest.fixture(scope="module")
def bip():
    return BIP.build([shapes.box((2, 1, 1), center=(4, 0, 0)), shapes.octahedron(center=(0, 4, 0)),
                      shapes.box((1, 1, 2), center=(7, 7, 7))])


@pytest.fixture
def boxes(tmp_path):
    """Three convex control files (each run on them is fast)."""
    paths = []
    for i, (size, centre) in enumerate([((2, 1, 1), (4, 0, 0)), ((1, 2, 1), (0, 4, 0)), ((1, 1, 2), (7, 7, 7))]):
        p = tmp_path / f"box{i}.stl"
        shapes.box(size, center=centre).to_trimesh().export(p)
        paths.append(str(p))
    return paths


# --------------------------------------------------------------- .bip files
def _arrays(path) -> dict:
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _rewrite(arrays: dict, path, fix_checksum: bool) -> None:
    arrays = dict(arrays)
    meta = json.loads(bytes(arrays["meta"]))
    body = {k: v for k, v in arrays.items() if k != "meta"}
    if fix_checksum:  # a consistent file whose content is wrong: the structural checks must catch it
        meta["sha256"] = _checksum(body)
        meta["arrays"] = sorted(body)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())


def test_saved_bip_carries_version_and_checksum(bip, tmp_path):
    path = tmp_path / "m.bip"
    bip.save(path)
    arrays = _arrays(path)
    meta = json.loads(bytes(arrays.pop("meta")))
    assert meta["version"] == 2 and meta["arrays"] == sorted(arrays)
    assert meta["sha256"] == _checksum(arrays) and len(meta["sha256"]) == 64
    back = BIP.load(path)
    assert np.array_equal(back.evaluate(0.3), bip.evaluate(0.3))
    assert [n for n in os.listdir(tmp_path)] == ["m.bip"]  # no temporary left beside it


def _damage(kind: str, good, path):
    data = good.read_bytes()
    arrays = _arrays(good)
    if kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "zeroed":
        z = bytearray(data)
        z[len(z) // 3: len(z) // 3 + 200] = bytes(200)
        path.write_bytes(bytes(z))
    elif kind == "zeroed-directory":
        z = bytearray(data)
        z[-150:-50] = bytes(100)
        path.write_bytes(bytes(z))
    elif kind == "missing-array":
        del arrays["p0_tuples"]
        _rewrite(arrays, path, fix_checksum=False)
    elif kind == "missing-array-consistent":
        del arrays["c1_triangles"]
        _rewrite(arrays, path, fix_checksum=True)
    elif kind == "nan":
        v = arrays["c0_vertices"].copy()
        v[0, 0] = np.nan
        arrays["c0_vertices"] = v
        _rewrite(arrays, path, fix_checksum=False)
    elif kind == "nan-consistent":
        v = arrays["p0_normals"].copy()
        v[1, 2] = np.inf
        arrays["p0_normals"] = v
        _rewrite(arrays, path, fix_checksum=True)
    elif kind == "index-consistent":
        t = arrays["p0_tuples"].copy()
        t[0, 1] = 10_000
        arrays["p0_tuples"] = t
        _rewrite(arrays, path, fix_checksum=True)
    elif kind == "shape-consistent":
        arrays["c2_vertices"] = arrays["c2_vertices"][:, :2].copy()
        _rewrite(arrays, path, fix_checksum=True)
    elif kind == "version":
        meta = json.loads(bytes(arrays["meta"]))
        meta["version"] = 99
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        path.write_bytes(buf.getvalue())
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "npz-of-other-arrays":
        buf = io.BytesIO()
        np.savez(buf, x=np.arange(3))
        path.write_bytes(buf.getvalue())
    else:
        raise AssertionError(kind)


DAMAGE = {"truncated": "not a complete zip archive", "zeroed": "BadZipFile", "zeroed-directory": "BadZipFile",
          "missing-array": "missing array p0_tuples", "missing-array-consistent": "missing array c1_triangles",
          "nan": "checksum", "nan-consistent": "p0_normals holds NaN or infinite numbers",
          "index-consistent": "p0_tuples refers to vertices control", "shape-consistent": "c2_vertices is",
          "version": "format version 99", "empty": "the file is empty",
          "npz-of-other-arrays": "no bipcad metadata"}


@pytest.mark.parametrize("kind", sorted(DAMAGE))
def test_damaged_bip_is_one_clear_error(bip, tmp_path, kind):
    good = tmp_path / "good.bip"
    bip.save(good)
    bad = tmp_path / "bad.bip"
    _damage(kind, good, bad)
    with pytest.raises(BipcadError) as err:
        BIP.load(bad)
    text = str(err.value)
    assert text.startswith(f"{bad}: damaged or not a bipcad file (") and DAMAGE[kind] in text, text
    assert "\n" not in text and "np.float64" not in text
    for cmd in (["info", bad], ["morph", bad, "-t", "0.5", "-o", tmp_path / "out", "-q"]):
        line = _one_error_line(_cli(*cmd, cwd=tmp_path))
        assert "damaged or not a bipcad file" in line and str(bad) in line
    assert not (tmp_path / "out").exists()


def test_an_stl_renamed_bip_says_so(bip, tmp_path):
    for name, data in (("bin.bip", bip.mesh(0.5).export(file_type="stl")),
                       ("text.bip", bip.mesh(0.5).export(file_type="stl_ascii").encode())):
        (tmp_path / name).write_bytes(data)
        line = _one_error_line(_cli("info", tmp_path / name))
        assert "it is an STL mesh, not a saved BIP" in line and "pickled" not in line


def _full_disk_writer(fh):
    fh.write(b"PK\x03\x04 half a zip archive")
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("where", ["writer", "fsync"])
def test_full_disk_keeps_the_good_bip(bip, tmp_path, monkeypatch, where):
    path = tmp_path / "m.bip"
    bip.save(path)
    before = _listing(tmp_path)
    import bipcad.bip
    import bipcad.files

    if where == "writer":
        monkeypatch.setattr(bipcad.bip.np, "savez_compressed", lambda fh, **a: _full_disk_writer(fh))
    else:
        def no_space(fd):
            raise OSError(errno.ENOSPC, "No space left on device")
        monkeypatch.setattr(bipcad.files.os, "fsync", no_space)
    with pytest.raises(OSError) as err:
        bip.save(path)
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(path)  # the user's path, not a .part
    assert _listing(tmp_path) == before  # the old file whole, no temporary beside it
    monkeypatch.undo()
    assert np.array_equal(BIP.load(path).evaluate(0.5), bip.evaluate(0.5))


def test_a_bip_with_nan_is_not_saved(bip, tmp_path):
    path = tmp_path / "n.bip"
    bip.save(path)
    arrays = _arrays(path)
    v = arrays["c0_vertices"].copy()
    v[0] = np.nan
    bad = BIP.load(path)
    bad.controls[0].vertices = v
    before = _listing(tmp_path)
    with pytest.raises(BipcadError, match="NaN or infinite"):
        bad.save(path)
    assert _listing(tmp_path) == before
