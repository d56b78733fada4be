"""Independent Minkowski combinations to check bipcad against.

Neither engine shares code with bipcad's construction; they only see the
scaled control meshes.

* :func:`minkowski_manifold` — manifold3d's ``minkowski_sum``, chained over
  the controls. manifold3d 3.5.5 has two faults we work around here (DESIGN
  section 3, checked on this machine):

  1. when an operand does not contain the origin it unions the *first
     operand itself* into the result (unit cube + unit cube moved by
     (5, 0, 0) has volume 9, not 8). Every operand is therefore translated so
     that it contains the origin, and the result moved back by the sum of the
     offsets;
  2. on the non-convex path (one hull per pair of triangles, plus the first
     operand) it misses the inside of the second operand when that one can
     hold a copy of the first: a small L-prism + a large one comes out
     hollow. With both operands containing the origin, the second operand is
     a subset of the true sum, so it is unioned in.

* :func:`minkowski_openscad` — OpenSCAD's ``minkowski()`` (CGAL), through the
  ``openscad`` binary.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import numpy as np

from .errors import BipcadError
from .readers import read_off  # noqa: F401  (moved to readers; kept importable from here)

__all__ = ["interior_point", "winding_number", "scaled_meshes", "minkowski_manifold", "minkowski_openscad"]


def winding_number(vertices: np.ndarray, triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of closed triangle meshes at points (solid angles, Van Oosterom-Strackee).

    Returns
    -------
    w : (P,) float, 1 inside, 0 outside
    """
    out = np.empty(len(points))
    for i, p in enumerate(np.asarray(points, dtype=float)):
        a, b, c = (vertices[triangles[:, k]] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la + \
            np.einsum("ij,ij->i", c, a) * lb
        out[i] = 2.0 * np.arctan2(num, den).sum() / (4.0 * np.pi)
    return out


def interior_point(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """A point strictly inside a closed, outward-oriented triangle mesh.

    Tries points just inside the largest faces (at decreasing depths) and keeps
    the first whose winding number is 1.
    """
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    normal = cross / np.where(area > 0, area, 1.0)[:, None]
    centre = v[t].mean(axis=1)
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    order = np.argsort(area)[::-1][:16]
    for depth in (1e-2, 1e-3, 1e-4, 1e-5):
        cand = centre[order] - depth * size * normal[order]
        w = winding_number(v, t, cand)
        good = np.flatnonzero(np.abs(w - 1.0) < 1e-6)
        if len(good):
            return cand[good[0]]
    raise BipcadError("could not find a point inside the mesh (is it closed and oriented outward?)")


def scaled_meshes(controls, weights) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices, triangles) of ``w_i P_i`` for the controls with a non-zero weight."""
    out = []
    for c, w in zip(controls, weights):
        if w != 0:
            out.append((np.asarray(c.vertices, dtype=float) * float(w), np.asarray(c.triangles)))
    return out


def minkowski_manifold(controls, weights):
    """``sum w_i P_i`` by manifold3d, made correct for operands away from the origin.

    Parameters
    ----------
    controls : sequence of Polyhedron (anything with ``vertices`` and ``triangles``)
    weights : (K,) float

    Returns
    -------
    trimesh.Trimesh
    """
    import manifold3d as m3d
    import trimesh

    from .decompose import from_manifold, to_manifold

    parts = scaled_meshes(controls, weights)
    if not parts:
        raise BipcadError("every weight is zero")
    shift = np.zeros(3)
    operands = []
    for v, t in parts:
        c = interior_point(v, t)
        shift += c
        operands.append(to_manifold(v - c, t))
    result = operands[0]
    for op in operands[1:]:
        result = m3d.Manifold.batch_boolean([result.minkowski_sum(op), op], m3d.OpType.Add)
    v, t = from_manifold(result)
    return trimesh.Trimesh(v + shift, t, process=False)


_GRID_SCALE = 1024.0


def _scad_polyhedron(v: np.ndarray, t: np.ndarray) -> str:
    pts = ",".join(f"[{x:.17g},{y:.17g},{z:.17g}]" for x, y, z in v)
    # OpenSCAD wants faces clockwise seen from outside
    faces = ",".join(f"[{a},{c},{b}]" for a, b, c in t)
    return f"polyhedron(points=[{pts}],faces=[{faces}],convexity=10);"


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


def minkowski_openscad(controls, weights, timeout: float = 600.0):
    """``sum w_i P_i`` by OpenSCAD's ``minkowski()``.

    Returns
    -------
    trimesh.Trimesh
    """
    parts = scaled_meshes(controls, weights)
    if not parts:
        raise BipcadError("every weight is zero")
    # each operand centred on the origin (the sum moves by the sum of the centres) and
    # drawn 1024 times larger: OpenSCAD snaps points to a 2^-20 grid, a 1e-6 error otherwise
    centres = [0.5 * (v.min(axis=0) + v.max(axis=0)) for v, _ in parts]
    body = "\n".join(_scad_polyhedron((v - c) * _GRID_SCALE, t) for (v, t), c in zip(parts, centres))
    scad = f"minkowski(convexity=10) {{\n{body}\n}}" if len(parts) > 1 else body
    mesh = run_openscad(f"scale({1.0 / _GRID_SCALE!r}) {scad}", None, timeout, label="minkowski()")
    mesh.apply_translation(np.sum(centres, axis=0))
    return mesh
