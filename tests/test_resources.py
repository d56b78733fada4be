"""Hostile input and faults, round three (issue 30): what bipcad reads and compiles is
bounded, and refusing it is one line that names the file.

The kernels compile once however many threads ask at once, and without a writable
numba cache; a FIFO, a device or a huge file given as a control or as ``--offsets``
is refused before it is read; a zip bomb (``.bip``, ``.3mf``) before it inflates;
an OFF header's counts before anything is made for them. Every run that could block
or fill memory runs in a subprocess with a timeout and, where it could grow, a cap on
its address space.
"""
from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from bipcad import BIP, shapes
from bipcad.core.errors import InvalidParameter, InvalidPolyhedron
from bipcad.io import limits
from bipcad.io.offsets import read_offsets
from bipcad.io.readers import read_mesh

import resource  # POSIX: the address-space caps

_AS_CAP = 3 << 30  # the CLI runs under this address-space cap: a file read whole would stop there


def _capped():
    resource.setrlimit(resource.RLIMIT_AS, (_AS_CAP, _AS_CAP))


def _cli(*argv, timeout=60):
    return subprocess.run([sys.executable, "-m", "bipcad.cli", *map(str, argv)], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=_capped)


def _one_error_line(run) -> str:
    assert run.returncode == 2, (run.returncode, run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipcad: error: "), run.stderr
    return lines[0]


def _script(tmp_path, body: str, env=None, timeout=300) -> subprocess.CompletedProcess:
    path = tmp_path / "script.py"
    path.write_text(textwrap.dedent(body))
    return subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})}, cwd=tmp_path)


@pytest.fixture
def controls(tmp_path):
    """Two convex control files."""
    paths = []
    for i, centre in enumerate([(0, 0, 0), (4, 0, 0)]):
        p = tmp_path / f"box{i}.stl"
        shapes.box((1, 1, 1), center=centre).to_trimesh().export(p)
        paths.append(str(p))
    return paths


# ------------------------------------------------------------- compiled kernels
_RACE = """
    import threading
    import numpy as np
    import trimesh
    from bipcad.exact.faces import kernels
    from bipcad.exact.faces.operands import Operands, Topology
    from bipcad.exact.faces.boundary import Planes

    rng = np.random.default_rng(1)
    meshes = []
    for k in range(3):
        h = trimesh.convex.convex_hull(rng.normal(size=(12, 3)) + 0.7 * k)
        meshes.append((np.asarray(h.vertices), np.asarray(h.faces)))
    ops = Operands(Topology.of_meshes(meshes), np.concatenate([v for v, _ in meshes]))
    planes = Planes(ops, np.arange(len(ops.topology.triangles)))
    g, o = np.repeat(np.arange(planes.count), len(ops)), np.tile(np.arange(len(ops)), planes.count)
    near = planes.nearest(ops)
    n = 8
    barrier, errors, results = threading.Barrier(n), [], []

    def work(i):
        try:
            barrier.wait()
            results.append(len(planes._sections(ops, g, o, planes.boxes[g])) if i % 2
                           else int(planes.covered(ops, near).sum()))
        except Exception as exc:
            errors.append(f"{type(exc).__name__}: {exc}")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print(kernels.engine(), len(results), len(errors), errors[:1])
"""


def test_kernels_compile_once_when_threads_ask_at_once(tmp_path):
    """Eight threads' first frames at once, in a fresh interpreter: every one gets its
    answer (numba refuses to decorate a compiled loop twice: 3-5 of 40 edits failed)."""
    import numba  # noqa: F401  (a pinned dependency: requirements.lock)
    run = _script(tmp_path, _RACE, {"BIPCAD_KERNELS": "numba"})
    assert run.returncode == 0, run.stderr
    assert run.stdout.split()[:3] == ["numba", "8", "0"], run.stdout + run.stderr


_NO_CACHE = """
    import os, sys, warnings
    import numba
    from numba.core import caching

    mode, allowed = sys.argv[1], os.environ["TMPDIR"]

    def refuse(self):  # a read-only HOME, package folder and NUMBA_CACHE_DIR (the tests run as root)
        path = self.get_cache_path()
        if mode != "private" or not path.startswith(allowed):
            raise PermissionError(13, "Permission denied", path)
        os.makedirs(path, exist_ok=True)

    caching._CacheLocator.ensure_cache_path = refuse
    if mode == "broken":
        def broken(*args, **kwargs):
            raise RuntimeError("no LLVM here")
        numba.njit = broken
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from bipcad import shapes
        from bipcad.exact.faces import kernels
        from bipcad.exact.exact_bip import ExactBIP
        solid = ExactBIP.build([shapes.l_prism(), shapes.torus(center=(5, 0, 0))], convolution=False).solid(0.5)
    ours = [str(w.message) for w in caught if issubclass(w.category, kernels.KernelWarning)]
    print(kernels.engine(), solid.is_watertight, repr(float(solid.volume)), len(ours))
    print(*ours, sep="\\n")
"""


def test_kernels_without_a_writable_numba_cache(tmp_path):
    """Where numba finds nowhere to cache (HOME, the package's __pycache__ and
    NUMBA_CACHE_DIR unwritable), a non-convex frame still comes out, with one warning:
    cached in a private folder of the temporary folder, else compiled uncached, else
    (numba broken) made by the numpy kernels; the three frames agree."""
    import numba  # noqa: F401  (a pinned dependency: requirements.lock)
    out = {}
    for mode in ("private", "uncached", "broken"):
        root = tmp_path / mode
        (root / "tmp").mkdir(parents=True)
        env = {"TMPDIR": str(root / "tmp"), "HOME": str(root / "home"), "NUMBA_CACHE_DIR": str(root / "ro"),
               "XDG_CACHE_HOME": str(root / "ro"), "BIPCAD_KERNELS": "numba"}
        (tmp_path / "script.py").write_text(textwrap.dedent(_NO_CACHE))
        run = subprocess.run([sys.executable, str(tmp_path / "script.py"), mode], capture_output=True, text=True,
                             timeout=300, env={**os.environ, **env}, cwd=root)
        assert run.returncode == 0, run.stderr[-3000:]
        head, *warned = run.stdout.strip().splitlines()
        engine, watertight, volume, count = head.split()
        assert (engine, watertight, count) == ("numpy" if mode == "broken" else "numba", "True", "1"), run.stdout
        assert len(warned) == 1 and "bipcad's compiled kernels" in warned[0], run.stdout
        cached = [f for _, _, files in os.walk(root) for f in files if f.endswith((".nbi", ".nbc"))]
        assert bool(cached) == (mode == "private"), cached  # cached where it says, nowhere else
        if mode == "private":
            assert str(root / "tmp" / "bipcad-numba-") in warned[0]
        out[mode] = float(volume)
    assert out["private"] > 0
    assert out["uncached"] == pytest.approx(out["private"], rel=1e-9)
    assert out["broken"] == pytest.approx(out["private"], rel=1e-6)


# ------------------------------------------------------------- decompression bombs
def _declaring(path, name: str, declared: int) -> None:
    """A zip of one small member whose central directory says it inflates to ``declared`` bytes."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(name, b"\0" * 1000)
    data = bytearray(path.read_bytes())
    at = data.rfind(b"PK\x01\x02")
    data[at + 24:at + 28] = struct.pack("<I", declared)
    path.write_bytes(bytes(data))


def test_bip_declaring_gigabytes_refused_before_inflating(tmp_path):
    """A ``.bip`` whose member declares 4 GB: one line naming the file and the bound,
    under an address-space cap, before anything inflates."""
    bomb = tmp_path / "bomb.bip"
    _declaring(bomb, "meta.npy", 4_000_000_000)
    line = _one_error_line(_cli("info", bomb))
    assert str(bomb) in line and "declare 3.73 GiB" in line and "MAX_INFLATED_BYTES" in line, line
    assert "damaged or not a bipcad file" not in line


_BOMBS = """
    import io, resource, sys, zipfile
    import numpy as np
    from bipcad import BIP, BipcadError
    from bipcad.io import limits
    from bipcad.io.readers import read_mesh

    def status():
        with open("/proc/self/status") as fh:
            return {k: int(v.split()[0]) << 10 for k, v in (line.split(":", 1) for line in fh) if k == "VmSize"}

    import trimesh  # everything imported; then at most 150 MB more address space
    cap = status()["VmSize"] + (150 << 20)
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    limits.MAX_INFLATED_BYTES = 64 << 20
    for path, load in ((sys.argv[1], BIP.load), (sys.argv[2], read_mesh)):
        try:
            load(path)
        except BipcadError as exc:
            print(str(exc))
        else:
            print("read")
"""


def _npy_header(shape) -> bytes:
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return head.getvalue()


def _zeros_member(z: zipfile.ZipFile, name: str, size: int, fill: bytes, head: bytes = b"") -> None:
    """A member of ``head`` and ``size`` bytes of ``fill``, written a MiB at a time."""
    with z.open(name, "w") as fh:
        fh.write(head)
        chunk = fill * (1 << 20)
        for _ in range(size >> 20):
            fh.write(chunk)


def test_zip_bombs_refused_within_bounded_memory(tmp_path, bip_file):
    """A ``.bip`` with 200 MB of zeros in one member and a ``.3mf`` with 200 MB of spaces,
    read with the bound lowered to 64 MiB under an address-space cap 150 MB above what
    the imports took: each refused in one line naming it and the bound."""
    if not os.path.exists("/proc/self/status"):
        raise AssertionError("reads the address space from /proc (bipcad runs on Linux)")
    bip, mf = tmp_path / "zeros.bip", tmp_path / "spaces.3mf"
    with zipfile.ZipFile(bip_file) as src, zipfile.ZipFile(bip, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        for info in src.infolist():
            z.writestr(info.filename, src.read(info))
        _zeros_member(z, "c9_vertices.npy", 200 << 20, b"\0", _npy_header((25 << 20,)))
    with zipfile.ZipFile(mf, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        _zeros_member(z, "3D/3dmodel.model", 200 << 20, b" ")
    assert bip.stat().st_size < 2 << 20 and mf.stat().st_size < 2 << 20
    run = subprocess.run([sys.executable, "-c", textwrap.dedent(_BOMBS), str(bip), str(mf)], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    lines = run.stdout.strip().splitlines()
    assert len(lines) == 2, run.stdout
    for path, line in zip((bip, mf), lines):
        assert line.startswith(f"{path}: its members declare 200 MiB") and "at most 64 MiB" in line, line


@pytest.fixture
def bip_file(tmp_path):
    path = tmp_path / "good.bip"
    BIP.build([shapes.box((1, 1, 1)), shapes.octahedron(center=(3, 0, 0))]).save(path)
    return path


def test_a_bip_still_reads_and_its_arrays_are_checked(tmp_path, bip_file):
    """A sound ``.bip`` reads as before (writable arrays); a member whose header declares
    more than its bytes hold is a damaged file, not an allocation."""
    again = BIP.load(bip_file)
    assert len(again.controls) == 2 and len(again.controls[1].vertices) == 6
    liar = tmp_path / "liar.bip"
    with zipfile.ZipFile(bip_file) as src, zipfile.ZipFile(liar, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            raw = src.read(info)
            if info.filename == "c0_vertices.npy":
                raw = _npy_header((10 ** 12, 3)) + b"\0" * 48
            z.writestr(info.filename, raw)
    with pytest.raises(Exception, match=r"liar\.bip: damaged .*c0_vertices declares shape \(1000000000000, 3\)"):
        BIP.load(liar)


def test_inflating_stops_past_the_bound(monkeypatch):
    """Members that inflate to more than they declare stop at the bound, chunk by chunk."""

    class Lying:
        def infolist(self):
            return [zipfile.ZipInfo("a"), zipfile.ZipInfo("b")]  # each declares 0 bytes

        def open(self, info):
            return io.BytesIO(b"x" * (3 << 20))

    monkeypatch.setattr(limits, "MAX_INFLATED_BYTES", 5 << 20)
    members = limits.inflated(Lying(), "lying.zip", InvalidParameter)
    assert next(members) == ("a", b"x" * (3 << 20))
    with pytest.raises(InvalidParameter, match=r"lying\.zip: its members inflate to more than they declare; "
                                               r"bipcad inflates at most 5 MiB"):
        next(members)


def test_3mf_members_within_the_bound_still_read(tmp_path):
    """A small 3MF reads as before through its checked bytes."""
    mesh = shapes.box((1, 2, 3)).to_trimesh()
    path = tmp_path / "box.3mf"
    mesh.export(path)
    data = read_mesh(path)
    assert data.format == "3mf" and len(data.faces) == 12


# ------------------------------------------------------------- FIFOs, devices, sizes
def test_a_fifo_control_or_offsets_is_refused_not_waited_on(tmp_path, controls):
    """A FIFO as a control, as a model file or as ``--offsets``: one line, at once."""
    fifo = tmp_path / "pipe.stl"
    os.mkfifo(fifo)
    line = _one_error_line(_cli("info", fifo))
    assert f"{fifo}: is a FIFO (named pipe), not a mesh file; give a regular file" in line
    model = tmp_path / "model.py"
    os.mkfifo(model)
    assert f"{model}: is a FIFO (named pipe), not a model file" in _one_error_line(_cli("info", model))
    offsets = tmp_path / "offsets.json"
    os.mkfifo(offsets)
    line = _one_error_line(_cli("morph", *controls, "--offsets", offsets, "-o", tmp_path / "out", "-t", "0.5"))
    assert f"{offsets}: is a FIFO (named pipe), not an offsets file; give a regular file" in line, line
    assert not (tmp_path / "out").exists()


def test_a_device_as_offsets_is_refused_not_read(tmp_path, controls):
    """``--offsets /dev/zero`` read 5 GB before advising fewer controls; now it is one line."""
    if not os.path.exists("/dev/zero"):
        raise AssertionError("no /dev/zero (bipcad runs on Linux)")
    line = _one_error_line(_cli("morph", *controls, "--offsets", "/dev/zero", "-o", tmp_path / "out", "-t", "0.5"))
    assert "/dev/zero: is a character device" in line and "memory" not in line, line


def test_files_past_the_size_bounds_are_refused_before_reading(tmp_path, monkeypatch):
    """An offsets file over :data:`MAX_OFFSETS_BYTES` (sparse: nothing is written) and a
    mesh over a lowered :data:`MAX_MESH_BYTES`: one line each, naming the file and bound."""
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(limits.MAX_OFFSETS_BYTES + 1)
    with pytest.raises(InvalidParameter, match=r"big\.json: 16 MiB \(16,777,217 bytes\), more than the 16 MiB "
                                               r"\(16,777,216 bytes\) bipcad reads as an offsets file"):
        read_offsets(big, 2)
    mesh = tmp_path / "big.obj"
    mesh.write_text("v 0 0 0\n" * (1 << 18))
    monkeypatch.setattr(limits, "MAX_MESH_BYTES", 1 << 20)
    with pytest.raises(InvalidPolyhedron, match=r"big\.obj: 2 MiB .*more than the 1 MiB .* as a mesh file"):
        read_mesh(mesh)
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"offsets": [[0, 0, 0], [1, 0, 0]]}))
    assert read_offsets(good, 2)[1].tolist() == [1, 0, 0]


# ------------------------------------------------------------- header counts
def test_an_off_header_count_past_the_file_is_refused(tmp_path):
    """353,535,235,358 vertices in a 40-byte file: one line naming the file and the count
    (it asked numpy for 7.72 TiB, and ``bipcad info`` said only "out of memory")."""
    path = tmp_path / "huge.off"
    path.write_text("OFF\n353535235358 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(InvalidPolyhedron, match=r"huge\.off is not a mesh file \(line 2: the header gives "
                                                r"353,535,235,358 vertices and 1 faces"):
        read_mesh(path)
    line = _one_error_line(_cli("info", path))
    assert str(path) in line and "353,535,235,358 vertices" in line and "memory" not in line, line
