"""The ``openscad`` binary (Debian's package): render OpenSCAD source to a
mesh. The OpenSCAD plugin reads ``.scad`` files with it and
:mod:`bipcad.verify.reference` computes OpenSCAD's ``minkowski()``.

OpenSCAD is not trusted further than its output can be checked: each run has a time
limit (``BIPCAD_OPENSCAD_TIMEOUT``, seconds, default 300) and a memory limit
(``BIPCAD_OPENSCAD_MEMORY``, MB of address space, default half this machine's memory),
it runs in a process group of its own (so a timeout ends whatever it started), and an
STL that does not read back as a non-empty mesh is refused. Each failure is one line
naming the input and the setting that allows more."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile

import numpy as np

from bipcad.core.errors import BipcadError

__all__ = ["openscad_binary", "run_openscad", "openscad_message", "openscad_limits"]

_TIMEOUT_S = 300.0
_MEMORY_HINTS = ("bad_alloc", "MemoryError", "out of memory", "Cannot allocate memory")


def _setting(name: str, default: float) -> float:
    """A positive number from the environment variable ``name`` (``default`` if unset)."""
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value > 0 or value == float("inf"):
        raise BipcadError(f"{name}={text!r}: expected a positive number; set it so or unset it")
    return value


def openscad_limits(timeout: float | None = None) -> tuple[float, int]:
    """(seconds, MB) one OpenSCAD run may take: ``timeout``, else ``BIPCAD_OPENSCAD_TIMEOUT``
    (default 300); ``BIPCAD_OPENSCAD_MEMORY`` (default half of this machine's memory)."""
    seconds = float(timeout) if timeout is not None else _setting("BIPCAD_OPENSCAD_TIMEOUT", _TIMEOUT_S)
    try:
        half = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2 // 2**20
    except (ValueError, OSError, AttributeError):
        half = 8192
    return seconds, int(_setting("BIPCAD_OPENSCAD_MEMORY", max(1024, half)))


def _limit_memory(mb: int):
    """A ``preexec_fn`` capping the child's address space at ``mb`` MB (None where unsupported)."""
    try:
        import resource
    except ImportError:
        return None

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (mb * 2**20, mb * 2**20))

    return limit


def _run(cmd, label: str, timeout: float | None):
    """Run OpenSCAD within its limits; one clear error when it takes too long or too much."""
    seconds, mb = openscad_limits(timeout)
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, errors="replace", start_new_session=True, preexec_fn=_limit_memory(mb))
    try:
        out, err = proc.communicate(timeout=seconds)
    except BaseException as exc:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # it and whatever it started
        except OSError:
            pass
        proc.communicate()
        if isinstance(exc, subprocess.TimeoutExpired):
            raise BipcadError(f"{label}: openscad did not finish within {seconds:g} s; simplify the model "
                              f"(a lower $fn) or allow more with BIPCAD_OPENSCAD_TIMEOUT=SECONDS") from None
        raise
    if proc.returncode != 0 and (proc.returncode < 0 or any(h in err for h in _MEMORY_HINTS)):
        raise BipcadError(f"{label}: openscad stopped ({_ended(proc.returncode)}), most likely at its {mb} MB "
                          f"memory limit; simplify the model (a lower $fn) or allow more with "
                          f"BIPCAD_OPENSCAD_MEMORY=MB")
    return proc.returncode, err


def _ended(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


def _read_stl(dst: str, label: str):
    """The mesh OpenSCAD wrote, refused unless it reads back as a non-empty triangle mesh."""
    import trimesh

    try:
        mesh = trimesh.load(dst, file_type="stl", process=True)
    except Exception as exc:  # a damaged file: whatever the reader trips on
        why = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
    else:
        why = ("not one mesh" if not isinstance(mesh, trimesh.Trimesh) else "no triangles" if len(mesh.faces) == 0
               else "coordinates not finite" if not np.isfinite(mesh.vertices).all() else None)
    if why is not None:
        raise BipcadError(f"{label}: openscad reported success but wrote an STL that cannot be read ({why}); "
                          f"check the openscad on PATH (openscad --version) or export the model to STL and "
                          f"pass that file")
    return mesh


def openscad_binary() -> str:
    """Path of the ``openscad`` executable, or a clear error."""
    exe = shutil.which("openscad")
    if exe is None:
        raise BipcadError("the openscad binary is not installed (Debian: apt-get install openscad)")
    return exe


def run_openscad(scad: str, center=None, timeout: float | None = None, label: str = "openscad", preamble: str = "",
                 path: str | None = None):
    """Render OpenSCAD source and read the result back.

    OpenSCAD 2021.01 writes 6 significant digits in its text formats (STL,
    OFF, AMF), a 1e-6 error; its binary STL keeps 32-bit floats. The model is
    moved by ``-center`` inside OpenSCAD before export and back here, so the
    32-bit rounding is relative to the model's size, not to its distance from
    the origin. ``preamble`` holds top-level statements (``use <...>``,
    ``include <...>``) that OpenSCAD does not allow inside a block. With
    ``path``, that file is rendered as it is (its errors then name its own lines).
    ``timeout`` (seconds) overrides ``BIPCAD_OPENSCAD_TIMEOUT``; see the module's docstring
    for the limits.

    Returns
    -------
    trimesh.Trimesh
    """
    exe = openscad_binary()
    c = np.zeros(3) if center is None else np.asarray(center, dtype=float)
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "model.scad")
        dst = os.path.join(tmp, "model.stl")
        if path is not None:
            src = os.path.abspath(path)
        else:
            with open(src, "w") as fh:
                fh.write(f"{preamble}\n")
                if scad:
                    fh.write(f"translate([{-c[0]:.17g},{-c[1]:.17g},{-c[2]:.17g}]) {{\n{scad}\n}}\n")
        code, err = _run([exe, "--export-format", "binstl", "-o", dst, src], label, timeout)
        if code != 0 or not os.path.exists(dst) or os.path.getsize(dst) == 0:
            raise BipcadError(f"{label}: openscad failed: {openscad_message(err)}")
        mesh = _read_stl(dst, label)
    mesh.apply_translation(c)
    return mesh


def openscad_message(stderr: str) -> str:
    """The lines of OpenSCAD's output that say what went wrong."""
    import re

    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    picked = [ln for ln in lines
              if re.match(r"(ERROR|WARNING|Current top level|Can't parse|Top level object is a 2D)", ln)]
    return "; ".join(picked or lines[-2:]) or "no message"
