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
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from bipcad import BIP, BipcadError, shapes
from bipcad.minkowski.bipfile import _checksum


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
    import bipcad.minkowski.bip
    import bipcad.io.transactions

    if where == "writer":
        monkeypatch.setattr(bipcad.minkowski.bip.np, "savez_compressed", lambda fh, **a: _full_disk_writer(fh))
    else:
        def no_space(fd):
            raise OSError(errno.ENOSPC, "No space left on device")
        monkeypatch.setattr(bipcad.io.transactions.os, "fsync", no_space)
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


# ------------------------------------------------------ signals and kills
# A driver runs bipcad's main() with one function wrapped to stop at a chosen point:
# it writes the MARK file there and waits (time.sleep, which a signal interrupts).
DRIVER = r'''
import os, sys, time
point = os.environ["POINT"]
mark = os.environ["MARK"]
go = os.environ.get("GO")

def pause():
    with open(mark, "w") as fh:
        fh.write(str(os.getpid()))
    end = time.time() + 60
    while time.time() < end and not (go and os.path.exists(go)):
        time.sleep(0.05)

import bipcad.minkowski.bip, bipcad.io.transactions
import bipcad.export.frames as frames
if point == "build":
    build = bipcad.minkowski.bip.BIP.build.__func__
    def slow_build(cls, *a, **k):
        pause()
        return build(cls, *a, **k)
    bipcad.minkowski.bip.BIP.build = classmethod(slow_build)
elif point == "frames":
    write = frames._write_staged
    seen = [0]
    def slow_write(stage, name, data):
        out = write(stage, name, data)
        seen[0] += 1
        if seen[0] == 2:
            pause()
        return out
    frames._write_staged = slow_write
elif point == "commit":
    commit = bipcad.io.transactions.Transaction.commit
    def slow_commit(self):
        pause()
        return commit(self)
    bipcad.io.transactions.Transaction.commit = slow_commit
from bipcad.cli import main
sys.exit(main(sys.argv[1:]))
'''


def _start(tmp_path, point, argv, go=None):
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    mark = tmp_path / f"mark-{point}-{len(os.listdir(tmp_path))}"
    env = dict(os.environ, POINT=point, MARK=str(mark), **({"GO": str(go)} if go else {}))
    proc = subprocess.Popen([sys.executable, str(driver), *map(str, argv)], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while not mark.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the run never reached its pause"
        time.sleep(0.02)
    mark.unlink()
    return proc


def _visible(folder) -> list[str]:
    return sorted(n for n in os.listdir(folder)) if os.path.isdir(folder) else []


@pytest.mark.parametrize("point", ["build", "frames", "commit"])
@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP", "SIGINT"])
def test_a_signal_ends_the_run_with_one_line_and_no_files(tmp_path, boxes, point, signame):
    (tmp_path / "m.bip").write_bytes(b"an older file the run must not touch")
    before = _listing(tmp_path)
    argv = ["morph", *boxes, "-t", "0:1:5", "-o", "out", "-q", "--save", "s.bip", "--glb", "m.glb"]
    proc = _start(tmp_path, point, argv)
    sig = getattr(signal, signame)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (out, err)
    lines = err.strip().splitlines()
    assert lines == [f"bipcad: error: stopped by {signame}; nothing was written (outputs are moved into place "
                     f"only when the whole run succeeds)"], err
    after = _listing(tmp_path)
    after.pop("driver.py")
    assert after == before  # no frame, no staging, no lock, no output folder, the old file as it was


def test_sigterm_with_worker_processes(tmp_path, boxes):
    before = _listing(tmp_path)
    proc = _start(tmp_path, "frames", ["morph", *boxes, "-t", "0:1:6", "-o", "out", "-q", "--jobs", "2",
                                       "--format", "3mf"])
    proc.terminate()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, (out, err)
    lines = err.strip().splitlines()
    # a worker busy in a C call (qhull, manifold3d) on a loaded machine may outlive the 1 s it is
    # given; it is then stopped, and the run says so in one note line before its error
    stopped = [ln for ln in lines[:-1] if re.fullmatch(r"bipcad: note: stopped \d+ worker process(es)? \(pids? [\d, ]+\) "
                                                        r"that had not ended 1 s after the frames were done or stopped", ln)]
    assert lines[:-1] == stopped and lines[-1] == ("bipcad: error: stopped by SIGTERM; nothing was written (outputs are "
                                                   "moved into place only when the whole run succeeds)"), err
    after = _listing(tmp_path)
    after.pop("driver.py")
    assert after == before


@pytest.mark.parametrize("point", ["build", "frames", "commit"])
def test_sigkill_leaves_nothing_visible_and_a_rerun_cleans_up(tmp_path, boxes, point):
    argv = ["morph", *boxes, "-t", "0:1:5", "-o", "out", "-q", "--save", "s.bip"]
    proc = _start(tmp_path, point, argv)
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    left = _visible(tmp_path / "out")
    assert all(n == ".bipcad.lock" or n.startswith(".bipcad-staging-") for n in left), left
    assert not (tmp_path / "s.bip").exists()
    run = _cli(*argv, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "removed staging left by" in run.stdout
    names = [f"frame_{i:04d}_t{t:.4f}.stl" for i, t in enumerate(np.linspace(0, 1, 5))]
    assert _visible(tmp_path / "out") == sorted(names + ["frame-manifest.json"])
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".bipcad")]
    assert BIP.load(tmp_path / "s.bip").n_faces > 0


def test_two_runs_into_one_folder_one_wins(tmp_path, boxes):
    go = tmp_path / "go"
    first = _start(tmp_path, "frames", ["morph", *boxes[:2], "-t", "0:1:4", "-o", "out", "-q"], go=go)
    for extra in ([], ["--force"]):
        second = _cli("morph", boxes[1], boxes[2], "-t", "0:1:3", "-o", "out", "-q", *extra, cwd=tmp_path)
        line = _one_error_line(second)
        assert f"{tmp_path / 'out'}: another bipcad run (pid {first.pid}) is writing there" in line, line
        assert "wait for it to finish" in line
    go.write_text("")
    out, err = first.communicate(timeout=60)
    assert first.returncode == 0, err
    doc = json.loads((tmp_path / "out" / "frame-manifest.json").read_text())
    assert [f["file"] for f in doc["frames"]] == [f"frame_{i:04d}_t{t:.4f}.stl"
                                                 for i, t in enumerate(np.linspace(0, 1, 4))]
    assert _visible(tmp_path / "out") == sorted([f["file"] for f in doc["frames"]] + ["frame-manifest.json"])
    # the first run's controls (named by their files), frames and manifest: nothing mixed
    assert doc["controls"] == [os.path.basename(b) for b in boxes[:2]]


# ------------------------------------------------------------- full disk
@pytest.mark.parametrize("on", [3, 6])
def test_full_disk_during_a_run_leaves_everything_as_it_was(tmp_path, boxes, monkeypatch, capsys, on):
    import bipcad.export.frames as frames
    from bipcad.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["morph", *boxes[:2], "-t", "0:1:3", "-o", "out", "-q", "--save", "good.bip"]) == 0
    before = _listing(tmp_path)
    write, seen = frames._write_staged, [0]

    def no_space(stage, name, data):
        seen[0] += 1
        if seen[0] == on:
            raise OSError(errno.ENOSPC, "No space left on device", os.path.join(stage, name))
        return write(stage, name, data)

    monkeypatch.setattr(frames, "_write_staged", no_space)
    capsys.readouterr()
    rc = main(["morph", *boxes, "-t", "0:1:5", "-o", "out", "-q", "--save", "good.bip", "--force"])
    err = capsys.readouterr().err
    assert rc == 2
    manifest = on == 6  # the sixth write is the manifest
    name = "frame-manifest.json" if manifest else f"frame_{on - 1:04d}_t{np.linspace(0, 1, 5)[on - 1]:.4f}.stl"
    assert err.strip() == (f"bipcad: error: {tmp_path / 'out' / name}: No space left on device; free some space "
                           f"and run again (nothing was written)"), err
    assert _listing(tmp_path) == before  # the good .bip, the old frames and manifest, nothing hidden
    assert len(BIP.load(tmp_path / "good.bip").controls) == 2


# ------------------------------------------------------- --force, frames
def test_force_replaces_the_previous_frame_set(tmp_path, boxes, capsys):
    from bipcad.cli import main

    out = tmp_path / "out"
    assert main(["morph", *boxes, "-t", "0:1:6", "-o", str(out), "-q"]) == 0
    (out / "mine.txt").write_text("not a frame")
    assert main(["morph", *boxes[:2], "-t", "0:1:2", "-o", str(out), "-q", "--force"]) == 0
    said = capsys.readouterr().out
    assert "removed the previous run's 5 frames" in said  # all but frame_0000_t0.0000.stl
    doc = json.loads((out / "frame-manifest.json").read_text())
    listed = [f["file"] for f in doc["frames"]]
    assert sorted(os.listdir(out)) == sorted(listed + ["frame-manifest.json", "mine.txt"])
    assert main(["morph", *boxes[:2], "-t", "0,0.5,1", "-o", str(out), "-q", "--force", "--format", "3mf"]) == 0
    listed = [f["file"] for f in json.loads((out / "frame-manifest.json").read_text())["frames"]]
    assert all(n.endswith(".3mf") for n in listed) and len(listed) == 3
    assert sorted(os.listdir(out)) == sorted(listed + ["frame-manifest.json", "mine.txt"])


def test_a_frame_with_nan_is_refused_and_the_manifest_is_strict_json(bip, tmp_path):
    from bipcad.export.frames import export_frames

    back = BIP.load(_saved(bip, tmp_path))
    back._points = back._points.copy()
    back._points[0, 0, 0] = np.nan
    (tmp_path / "out").mkdir()
    with pytest.raises(BipcadError, match=r"frame 0 \(t = 0.25\): its vertices hold NaN or infinite"):
        export_frames(back, [0.25, 0.5], tmp_path / "out", progress=False)
    assert os.listdir(tmp_path / "out") == []
    doc = export_frames(bip, [0.25, 0.5], tmp_path / "out", progress=False)
    text = (tmp_path / "out" / "frame-manifest.json").read_text()
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the manifest")) == \
        {k: v for k, v in doc.items() if k not in ("files", "manifest")}


def _saved(bip, tmp_path):
    path = tmp_path / "saved.bip"
    bip.save(path)
    return path


def test_stl_frames_far_from_the_origin_point_at_3mf(tmp_path):
    paths = []
    for i, (size, centre) in enumerate([((1, 1, 2), (1e7, 1e7, 0)), ((2, 1, 1), (1e7, 1e7 + 3, 0))]):
        paths.append(tmp_path / f"far{i}.obj")
        shapes.box(size, center=centre).to_trimesh().export(paths[-1], digits=17)
    line = _one_error_line(_cli("morph", *paths, "-t", "0:1:5", "-o", tmp_path / "out", "-q"))
    assert "binary STL stores 32-bit floats" in line and "use --format 3mf" in line and "1e+07" in line
    assert not (tmp_path / "out").exists()
    run = _cli("morph", *paths, "-t", "0:1:5", "-o", tmp_path / "out", "-q", "--format", "3mf")
    assert run.returncode == 0, run.stderr
    vols = [f["volume"] for f in json.loads((tmp_path / "out" / "frame-manifest.json").read_text())["frames"]]
    import trimesh

    for f, v in zip(sorted(n for n in os.listdir(tmp_path / "out") if n.endswith(".3mf")), vols):
        m = trimesh.load(tmp_path / "out" / f)
        m = m.to_geometry() if isinstance(m, trimesh.Scene) else m
        assert m.volume == pytest.approx(v, rel=1e-6)  # what the manifest says is what the file holds
    assert len(set(np.round(vols, 6))) == 3  # 2, 2.1875, 2.25: not the float32 1, 1, 1, 2, 2


# ------------------------------------------------------- every message
MODELS = {
    "tol.py": "TOLERANCE = 'abc'\nfrom bipcad import shapes\n"
              "def controls():\n    return [shapes.box(), shapes.box(center=(3, 0, 0))]\n",
    "exits.py": "import sys\nsys.exit(0)\n",
    "exits_late.py": "def controls():\n    raise SystemExit(3)\n",
    "ctrl_c.py": "raise KeyboardInterrupt\n",
    "thin.py": "from bipcad import shapes\nfrom bipcad.exact.assembly import Component\n"
               "def components():\n    return [Component([shapes.box(), shapes.box(center=(3, 0, 0))], 0.5, 0.5 + 1e-9,"
               " 'thin'), Component([shapes.box(center=(0, 5, 0)), shapes.box((1, 2, 1), center=(3, 5, 0))])]\n",
    "sixteen.py": "from bipcad import shapes\n"
                  "def controls():\n    return [shapes.box(center=(3 * i, 0, 0)) for i in range(16)]\n",
}

MISTAKES = [
    (["morph", "A", "B", "-o", "afile"], "-o afile: is a file, not a folder; give a folder"),
    (["morph", "A", "B", "-o", "out", "--sheet", "afile/s.png"], "afile is a file, not a folder; choose another"),
    (["morph", "A", "B", "-o", "out", "--scad", "x.stl"],
     "--scad x.stl: it writes an OpenSCAD library; give a file name ending in .scad"),
    (["morph", "A", "B", "-o", "out", "--save", "x.stl"], "--save x.stl: it writes a saved BIP; give a file name "
                                                         "ending in .bip"),
    (["morph", "A", "B", "-o", "out", "--glb", "folder.glb"], "--glb folder.glb: is a folder; give a file name"),
    (["morph", "A", "B", "-o", "out", "--scad", "old.scad"], "old.scad already exists; pass --force"),
    (["morph", "A", "B", "-o", "out", "--save", "old.bip"], "old.bip already exists; pass --force"),
    (["morph", "A", "B", "-o", "out", "-t", "0:1:0"], "-t 0:1:0: the count must be at least 1"),
    (["morph", "A", "B", "-o", "out", "-t", "0:1:100000000"], "one run writes at most 100,000"),
    (["morph", "A", "B", "-o", "out", "-t", "nan"], "the values must be finite numbers"),
    (["morph", "A", "B", "-o", "out", "--prefix", ".hidden"], "not a path or a hidden name"),
    (["morph", "A", "B", "-o", "out", "--basis", "bspline", "--degree", "1", "--knots", "0,0.5,0.2,1"],
     "knots must be finite and non-decreasing, got [0, 0.5, 0.2, 1]"),
    (["morph", "A", "B", "-o", "out", "--knots", "0,a"], "give the knots as numbers separated by commas"),
    (["verify", "A", "B", "--tolerance", "nan"], "--tolerance: 'nan': give a finite tolerance of 0 or more"),
    (["verify", "A", "B", "--tolerance", "-1"], "--tolerance: '-1': give a finite tolerance of 0 or more"),
    (["verify", "A", "B", "--samples", "0"], "--samples: '0': give at least 1"),
    (["verify", "A", "B", "--samples", "-5"], "--samples: '-5': give at least 1"),
    (["morph", "tol.py", "-o", "out"], "tol.py: TOLERANCE must be a positive number, got 'abc' (TOLERANCE is the old "
                                       "name of LINEAR_DEFLECTION); set TOLERANCE to a positive number"),
    (["info", "tol.py"], "tol.py: TOLERANCE must be a positive number, got 'abc'"),
    (["morph", "exits.py", "-o", "out"], "exits.py: the model called sys.exit(0); a model file defines controls()"),
    (["morph", "exits_late.py", "-o", "out"], "exits_late.py: controls() called sys.exit(3)"),
    (["info", "ctrl_c.py"], "ctrl_c.py: the model raised KeyboardInterrupt; remove it from the model file"),
    (["morph", "thin.py", "-t", "0:1:3", "-o", "out", "--glb", "t.glb"], "the window of 'thin' is too narrow"),
    (["morph", "sixteen.py", "-t", "0:1:3", "-o", "out", "--html", "v.html"],
     "at most 15 active controls per span, this BIP has 16; use a B-spline basis of lower degree (--basis bspline"),
    (["morph", "nothing", "-o", "out"], "bipcad morph: the following arguments are required"),
    (["morph", "A", "B", "-o", ""], "-o '': give a folder for the frames (e.g. -o frames)"),
    (["morph", "A", "B", "-o", "out", "--prefix", "p" * 300], "the frame names would be 317 characters, longer "
                                                              "than file systems take (255); give a shorter prefix"),
]


@pytest.mark.parametrize("argv, message", MISTAKES, ids=[" ".join(a[:1] + a[3:])[:60] for a, _ in MISTAKES])
def test_every_mistake_is_one_line_and_changes_nothing(tmp_path, boxes, argv, message):
    for name, text in MODELS.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "afile").write_text("a file")
    (tmp_path / "folder.glb").mkdir()
    (tmp_path / "old.scad").write_text("// mine")
    (tmp_path / "old.bip").write_bytes(b"mine")
    subst = {"A": boxes[0], "B": boxes[1]}
    argv = [subst.get(a, a) for a in argv]
    if argv[1:] == ["nothing", "-o", "out"]:
        argv = ["morph"]
    before = _listing(tmp_path)
    run = _cli(*argv, cwd=tmp_path)
    line = _one_error_line(run)
    assert message in line, line
    assert "np.float64" not in line and ".part" not in line and STAGING not in line
    assert "built" not in run.stdout or argv[1] in ("thin.py", "sixteen.py")  # checked before any build
    assert _listing(tmp_path) == before


STAGING = ".bipcad-staging-"


def test_jobs_are_capped_at_what_helps(tmp_path, boxes):
    run = _cli("morph", *boxes, "-t", "0:1:3", "-o", tmp_path / "out", "-q", "--jobs", "1000", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    cores = os.cpu_count()
    assert f"note: --jobs 1000 capped at {min(3, cores)} (3 frames, {cores} core" in run.stdout
    assert len([n for n in os.listdir(tmp_path / "out") if n.endswith(".stl")]) == 3


def test_a_full_disk_names_the_users_file_not_a_temporary(tmp_path, boxes, monkeypatch, capsys):
    import bipcad.io.transactions
    from bipcad.cli import main

    monkeypatch.chdir(tmp_path)
    before = _listing(tmp_path)

    def no_space(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(bipcad.io.transactions.os, "fsync", no_space)
    assert main(["morph", *boxes[:2], "-t", "0.5", "-o", "out", "-q", "--glb", "sub/m.glb"]) == 2
    err = capsys.readouterr().err
    assert err == (f"bipcad: error: {tmp_path / 'sub' / 'm.glb'}: No space left on device; free some space and "
                   f"run again (nothing was written)\n")
    assert _listing(tmp_path) == before  # neither out/ nor sub/ was left behind


# ------------------------------------------------- random argument vectors
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

COUNTS = {"0:1:3": 3, "0.5": 1, "0,1": 2, "0:1:2": 2}
# one mistake (or none) on top of a valid argument vector: (flag, value) replacing or adding
MISTAKE = [("-t", "0:1:0"), ("-t", "1.5"), ("-t", "x"), ("-o", "afile"), ("-o", "afile/x"), ("--save", "s.stl"),
           ("--save", "afile/s.bip"), ("--glb", "m.png"), ("--html", "v.txt"), ("--scad", "l.stl"),
           ("--jobs", "0"), ("--prefix", "a/b"), ("--sheet", "afile/s.png"), ("controls", "1")]


@settings(max_examples=20)
@given(t=st.sampled_from(sorted(COUNTS)), fmt=st.sampled_from(["stl", "3mf"]),
       out=st.sampled_from(["out", "out/sub"]), save=st.sampled_from([None, "s.bip", "out/s.bip"]),
       glb=st.sampled_from([None, "m.glb"]), html=st.sampled_from([None, "v.html"]),
       scad=st.sampled_from([None, "l.scad"]), jobs=st.sampled_from([1, 2, 64]),
       prefix=st.sampled_from(["frame", "p"]), force=st.booleans(), previous=st.booleans(),
       n=st.sampled_from([2, 3]), mistake=st.tuples(st.booleans(), st.sampled_from(MISTAKE)))
def test_random_argument_vectors_all_or_nothing(t, fmt, out, save, glb, html, scad, jobs, prefix, force, previous,
                                                 n, mistake):
    import contextlib
    import shutil
    import tempfile

    from bipcad.cli import main

    opts = {"-t": t, "-o": out, "--save": save, "--glb": glb, "--html": html, "--scad": scad, "--jobs": str(jobs),
            "--prefix": prefix, "--format": fmt, "--sheet": None}
    wrong, (flag, value) = mistake
    if wrong and flag == "controls":
        n = int(value)
    elif wrong:
        opts[flag] = value
    work = tempfile.mkdtemp(prefix="bipcad-faults-")
    cwd = os.getcwd()
    try:
        os.chdir(work)
        boxes = []
        for i, (size, centre) in enumerate([((2, 1, 1), (4, 0, 0)), ((1, 2, 1), (0, 4, 0)), ((1, 1, 2), (7, 7, 7))]):
            shapes.box(size, center=centre).to_trimesh().export(f"box{i}.stl")
            boxes.append(f"box{i}.stl")
        open("afile", "w").write("a file")
        if previous:  # an earlier run's frames, manifest and BIP in the folder
            with contextlib.redirect_stdout(io.StringIO()):
                assert main(["morph", *boxes[:2], "-t", "0:1:4", "-o", "out", "-q", "--save", "s.bip"]) == 0
        argv = ["morph", *boxes[:n], "-q"] + [x for k, v in opts.items() if v for x in (k, v)]
        if force:
            argv.append("--force")
        before = _listing(work)
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                rc = main(argv)
            except SystemExit as exc:  # argparse
                rc = exc.code
        assert rc in (0, 2), (argv, rc, stderr.getvalue())
        assert not [p for p in _listing(work) if os.path.basename(p.rstrip("/")).startswith(".bipcad")], argv
        if rc == 2:
            lines = stderr.getvalue().strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("bipcad: error: "), (argv, stderr.getvalue())
            assert _listing(work) == before, argv
            # a run fails only for a mistake, or for files it would overwrite without --force
            assert wrong or (previous and not force and "already exists" in lines[0]), (argv, lines)
            return
        assert not wrong, argv
        out = opts["-o"]
        doc = json.loads(open(os.path.join(out, f"{prefix}-manifest.json")).read())
        listed = [f["file"] for f in doc["frames"]]
        assert len(listed) == COUNTS[t] and all(f.endswith("." + fmt) for f in listed)
        assert sorted(f for f in os.listdir(out) if f.startswith(prefix + "_")) == sorted(listed), argv
        for f in listed:
            assert os.path.getsize(os.path.join(out, f)) > 0
        if save:
            assert len(BIP.load(save).controls) == n
        for path in (glb, html, scad):
            if path:
                assert os.path.getsize(path) > 0
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)


# ------------------------------------------------------------ limits on work
FINE = ("from build123d import Box, Pos, Sphere\nLINEAR_DEFLECTION = {lin}\n"
        "def controls():\n    return [Pos(5, 0, 0) * Sphere(10), Box(2, 1, 1)]\n")


def test_a_runaway_tessellation_is_estimated_and_stopped_first(tmp_path):
    import build123d  # noqa: F401  (the CAD set is part of the test install: fail, never skip, without it)
    (tmp_path / "fine.py").write_text(FINE.format(lin="1e-5"))
    # stopped by the estimate, not by the mesher: the line is the estimate's (and _cli's timeout ends a hang)
    line = _one_error_line(_cli("info", "fine.py", cwd=tmp_path))
    assert line.startswith("bipcad: error: fine.py control 0: at linear deflection 1e-05, angular 0.3 rad its "
                           "curved faces would need about ") and "triangles (the limit is 2,000,000" in line
    n = int(line.split("about ")[1].split(" triangles")[0].replace(",", ""))
    assert 5e6 < n < 2e7  # pi * diagonal / deflection: a sphere of radius 10 gives about 1e7
    assert "raise LINEAR_DEFLECTION" in line and f"--max-triangles {n}" in line
    # the estimate is close to what the mesher makes, and the option moves the limit both ways
    (tmp_path / "coarse.py").write_text(FINE.format(lin="0.05"))
    from bipcad import Polyhedron
    from bipcad.cli.modelfile import estimated_triangles
    from build123d import Sphere

    made = len(Polyhedron.from_shape(Sphere(10), 0.05).triangles)
    assert made <= estimated_triangles(Sphere(10), 0.05) < 2 * made
    line = _one_error_line(_cli("info", "coarse.py", "--max-triangles", "500", cwd=tmp_path))
    assert "--max-triangles" in line and "the limit is 500 per control" in line
    run = _cli("info", "coarse.py", cwd=tmp_path)
    assert run.returncode == 0 and "2 controls" in run.stdout, run.stderr


def test_a_deflection_the_cad_kernel_refuses_is_one_line(tmp_path):
    import build123d  # noqa: F401  (the CAD set is part of the test install: fail, never skip, without it)
    (tmp_path / "tiny.py").write_text("from build123d import Box, Pos\nLINEAR_DEFLECTION = 1e-9\n"
                                      "def controls():\n    return [Box(2, 1, 1), Pos(5, 0, 0) * Box(1, 1, 3)]\n")
    line = _one_error_line(_cli("morph", "tiny.py", "-o", "out", "-q", cwd=tmp_path))  # OCCT 7.8 refuses it
    assert line.startswith("bipcad: error: tiny.py control 0: the tessellation failed at linear deflection 1e-09")
    assert "check LINEAR_DEFLECTION and ANGULAR_DEFLECTION" in line
    assert not (tmp_path / "out").exists()


def test_frames_that_would_fill_the_disk_are_refused_before_writing(tmp_path, boxes, monkeypatch, capsys):
    import shutil

    from bipcad.cli import main

    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=1000))
    before = _listing(tmp_path)
    assert main(["morph", *boxes, "-t", "0:1:50", "-o", str(tmp_path / "out"), "-q", "--glb",
                 str(tmp_path / "m.glb")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"bipcad: error: -o {tmp_path / 'out'}: 50 frames of about 12 triangles need about "
                          f"34.2 kB, and only 1.0 kB is free there; free some space"), err
    assert _listing(tmp_path) == before
    monkeypatch.undo()
    assert main(["morph", *boxes, "-t", "0:1:50", "-o", str(tmp_path / "out"), "-q"]) == 0


# ------------------------------------------------------------ the commit
def test_a_failing_move_at_commit_puts_everything_back(tmp_path, monkeypatch):
    import bipcad.io.transactions
    from bipcad.io.transactions import Transaction

    (tmp_path / "a.txt").write_text("old a")
    (tmp_path / "b.txt").write_text("old b")
    (tmp_path / "gone.txt").write_text("to be removed")
    before = _listing(tmp_path)
    real, moves = os.replace, []

    def flaky(src, dst):
        moves.append((src, dst))
        if os.path.basename(dst) == "b.txt" and os.path.basename(os.path.dirname(src)).startswith(".bipcad-staging-"):
            # the second file's move in (not its backup's way back)
            raise OSError(errno.EIO, "Input/output error", dst)
        return real(src, dst)

    with Transaction(force=True) as txn:
        for name in ("a.txt", "b.txt", "c.txt"):
            with open(txn.stage(tmp_path / name), "w") as fh:
                fh.write(f"new {name}")
        txn.remove(tmp_path / "gone.txt")
        monkeypatch.setattr(bipcad.io.transactions.os, "replace", flaky)
        with pytest.raises(OSError, match="Input/output error"):
            txn.commit()
    monkeypatch.undo()
    assert any(os.path.basename(d) == "a.txt" for _, d in moves)  # a.txt had been moved in, then back out
    assert _listing(tmp_path) == before
    with Transaction(force=True) as txn:  # and the same change goes through whole
        for name in ("a.txt", "b.txt"):
            with open(txn.stage(tmp_path / name), "w") as fh:
                fh.write(f"new {name}")
        txn.remove(tmp_path / "gone.txt")
        assert sorted(txn.commit()) == [str(tmp_path / "a.txt"), str(tmp_path / "b.txt")]
    assert _listing(tmp_path) == {"a.txt": b"new a.txt", "b.txt": b"new b.txt"}


def test_a_version_1_bip_still_loads_and_is_checked(bip, tmp_path):
    good = tmp_path / "new.bip"
    bip.save(good)
    arrays = _arrays(good)
    meta = json.loads(bytes(arrays["meta"]))
    meta["version"] = 1
    del meta["sha256"], meta["arrays"]
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    old = tmp_path / "old.bip"
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    old.write_bytes(buf.getvalue())
    assert np.array_equal(BIP.load(old).evaluate(0.4), bip.evaluate(0.4))  # files written before version 2
    t = arrays["p0_tuples"].copy()
    t[3, 0] = -1
    arrays["p0_tuples"] = t
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    old.write_bytes(buf.getvalue())
    with pytest.raises(BipcadError, match="p0_tuples refers to vertices control 0 does not have"):
        BIP.load(old)  # no checksum to catch it: the structural checks do


def test_saving_through_a_link_replaces_the_file_it_names(bip, tmp_path):
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "m.bip"
    target.write_bytes(b"old")
    (tmp_path / "link.bip").symlink_to(target)
    bip.save(tmp_path / "link.bip")
    assert (tmp_path / "link.bip").is_symlink() and BIP.load(target).n_faces == bip.n_faces
    from bipcad.io.transactions import Transaction

    with Transaction(force=True) as txn:
        with open(txn.stage(tmp_path / "link.bip"), "wb") as fh:
            fh.write(b"staged")
        txn.commit()
    assert (tmp_path / "link.bip").is_symlink() and target.read_bytes() == b"staged"
    assert sorted(os.listdir(tmp_path / "real")) == ["m.bip"]


def test_a_signal_after_the_commit_says_the_outputs_are_there(tmp_path, boxes, monkeypatch, capsys):
    import bipcad.cli.morph as cli
    from bipcad.cli import main
    from bipcad.cli.interrupts import Stopped

    assert main(["morph", *boxes[:2], "-t", "0.5", "-o", str(tmp_path / "first"), "-q"]) == 0
    real = cli._report_frames

    def late(*a):
        raise Stopped(signal.SIGTERM)

    monkeypatch.setattr(cli, "_report_frames", late)
    assert main(["morph", *boxes[:2], "-t", "0,1", "-o", str(tmp_path / "out"), "-q"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "bipcad: error: stopped by SIGTERM after the outputs were written\n"
    assert len(os.listdir(tmp_path / "out")) == 3
    monkeypatch.setattr(cli, "_report_frames", real)

    def early(*a, **k):
        raise Stopped(signal.SIGTERM)

    monkeypatch.setattr(cli, "write_views", early)  # after a committed run in this process: its own message
    assert main(["morph", *boxes[:2], "-t", "0,1", "-o", str(tmp_path / "new"), "-q"]) == 128 + signal.SIGTERM
    assert "nothing was written" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


# --------------------------------------------------------------- one huge polygon face (issue 30, item 15)
def _prism_obj(path, n: int) -> None:
    """A prism whose two caps are single ``n``-gon faces (as exporters write a fine cylinder)."""
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.column_stack([np.cos(a), np.sin(a)])
    lines = [f"v {x:.12f} {y:.12f} {z}" for z in (0, 1) for x, y in ring]
    lines.append("f " + " ".join(str(i + 1) for i in range(n - 1, -1, -1)))
    lines.append("f " + " ".join(str(n + i + 1) for i in range(n)))
    lines += [f"f {i + 1} {(i + 1) % n + 1} {n + (i + 1) % n + 1} {n + i + 1}" for i in range(n)]
    path.write_text("\n".join(lines) + "\n")


def test_a_50000_gon_prism_is_convex_in_linear_work_and_morphs(tmp_path):
    """The joggled hull's volume missed the tolerance at 50,000 points per rim, so the prism
    went down the non-convex route (a local search per normal: minutes); the plane test
    climbs the hull's graph instead, a few neighbours per face."""
    from bipcad.polyhedron import Polyhedron
    from bipcad.polyhedron.convexity import planes_support

    n = 50_000
    _prism_obj(tmp_path / "prism.obj", n)
    prism = Polyhedron.load(tmp_path / "prism.obj")
    assert len(prism.face_loops) == n + 2
    assert prism.is_convex
    stats = {}
    start = np.array([loops[0][0] for loops in prism.face_loops])
    ok, _ = planes_support(prism.vertices, prism.face_normals, prism.face_offsets, start, 1e-8, stats)
    assert ok and stats["steps"] <= 200 * len(prism.face_loops)  # V * F would be 5e9
    shapes.box((1, 1, 1), center=(3, 0, 0)).to_trimesh().export(tmp_path / "cube.stl")
    # the steps above are the bound on the work (no wall clock); the timeout only ends a hang
    run = _cli("morph", tmp_path / "prism.obj", tmp_path / "cube.stl", "-t", "0.5", "-o", tmp_path / "out",
               timeout=240)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "out" / "frame-manifest.json").exists()


def test_the_plane_test_finds_a_vertex_beyond_a_plane():
    from bipcad.polyhedron.convexity import planes_support

    rng = np.random.default_rng(3)
    points = rng.normal(size=(3000, 3))
    normals = points[:50] / np.linalg.norm(points[:50], axis=1)[:, None]
    support = (points @ normals.T).max(axis=0)
    start = np.zeros(50, dtype=np.int64)
    assert planes_support(points, normals, support, start, 1e-9)[0]
    lowered = support.copy()
    lowered[17] -= 1e-3
    assert not planes_support(points, normals, lowered, start, 1e-9)[0]


# --------------------------------------------------------------- many controls (issue 30, item 17)
def _tiny_boxes(k: int) -> list:
    rng = np.random.default_rng(0)
    return [shapes.box(tuple(rng.uniform(0.001, 0.01, 3)), center=tuple(rng.uniform(-1, 1, 3))) for _ in range(k)]


def test_a_thousand_controls_are_refused_with_the_estimate_before_building():
    """1,030 boxes under one Bezier curve ran out of memory at 5.3 GB; the estimate refuses first."""
    from bipcad.minkowski.budget import build_bytes

    boxes = _tiny_boxes(1030)
    # refused before building: the message is the estimate's (a build would need the 10 GB it names)
    with pytest.raises(BipcadError, match=r"1030 controls .* about 10\.\d GB .* give fewer controls or a B-spline "
                                          r"basis of lower degree"):
        BIP.build(boxes)
    assert 100e6 < build_bytes([12] * 100) < 130e6  # measured: 116 MB at 100 boxes, four times that at 200
    assert len(BIP.build(_tiny_boxes(20)).normals) >= 6
