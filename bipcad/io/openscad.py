"""The ``openscad`` binary (Debian's package): render OpenSCAD source to a
mesh. The OpenSCAD plugin reads ``.scad`` files with it and
:mod:`bipcad.verify.reference` computes OpenSCAD's ``minkowski()``."""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import numpy as np

from bipcad.core.errors import BipcadError

__all__ = ["openscad_binary", "run_openscad", "openscad_message"]


def openscad_binary() -> str:
    """Path of the ``openscad`` executable, or a clear error."""
    exe = shutil.which("openscad")
    if exe is None:
        raise BipcadError("the openscad binary is not installed (Debian: apt-get install openscad)")
    return exe


def run_openscad(scad: str, center=None, timeout: float = 600.0, label: str = "openscad", preamble: str = "",
                 path: str | None = None):
    """Render OpenSCAD source and read the result back.

    OpenSCAD 2021.01 writes 6 significant digits in its text formats (STL,
    OFF, AMF), a 1e-6 error; its binary STL keeps 32-bit floats. The model is
    moved by ``-center`` inside OpenSCAD before export and back here, so the
    32-bit rounding is relative to the model's size, not to its distance from
    the origin. ``preamble`` holds top-level statements (``use <...>``,
    ``include <...>``) that OpenSCAD does not allow inside a block. With
    ``path``, that file is rendered as it is (its errors then name its own lines).

    Returns
    -------
    trimesh.Trimesh
    """
    import trimesh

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
        run = subprocess.run([exe, "--export-format", "binstl", "-o", dst, src], capture_output=True, text=True,
                             timeout=timeout)
        if run.returncode != 0 or not os.path.exists(dst) or os.path.getsize(dst) == 0:
            raise BipcadError(f"{label}: openscad failed: {openscad_message(run.stderr)}")
        mesh = trimesh.load(dst, file_type="stl", process=True)
    mesh.apply_translation(c)
    return mesh


def openscad_message(stderr: str) -> str:
    """The lines of OpenSCAD's output that say what went wrong."""
    import re

    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    picked = [ln for ln in lines
              if re.match(r"(ERROR|WARNING|Current top level|Can't parse|Top level object is a 2D)", ln)]
    return "; ".join(picked or lines[-2:]) or "no message"
