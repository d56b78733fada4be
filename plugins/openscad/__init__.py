"""OpenSCAD integration: ``.scad`` controls in, an animated ``.scad`` library out.

* :func:`load_scad` — a control from a ``.scad`` file, or from a module of a
  library called with arguments (``"shapes.scad:block(2, 1, 1)"``): the
  ``openscad`` binary exports it as OFF and bipcad reads it as a Polyhedron.
* :func:`write_library` — a self-contained OpenSCAD file such that
  ``use <bip.scad>`` then ``bip(t);`` draws ``S(t)``. The vertex positions are
  computed *inside OpenSCAD* from ``t`` (Bernstein weights times control
  points, the paper's section 3 animation); the faces are fixed lists. For
  non-convex controls the library draws the union of the convex-piece BIPs,
  so OpenSCAD's own render is the exact solid. ``bip($t)`` animates in
  OpenSCAD's viewer.
* :func:`render` — run ``openscad`` on a file and return the mesh.

Errors from OpenSCAD (a missing binary, a file that does not compile, one that
yields no 3-D object) raise :class:`bipcad.BipcadError` quoting OpenSCAD.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from bipcad.errors import BipcadError, InvalidParameter

__all__ = ["load_scad", "render", "write_library", "scad_library"]

_LIB = Path(__file__).with_name("bipcad_lib.scad")
_CALL = re.compile(r"^(?P<path>.+?\.scad):(?P<call>[A-Za-z_$][A-Za-z0-9_]*\s*\(.*\))\s*;?\s*$", re.S)


def render(scad_path, t: float | None = None, center=None, timeout: float = 600.0):
    """Render a ``.scad`` file with OpenSCAD and read the result (binary STL, 32-bit).

    Parameters
    ----------
    scad_path : a ``.scad`` file; a library written by :func:`write_library`
        is drawn as ``bip(t)``
    t : float, optional
        With a library: the frame to draw (default: the file's own ``t``).
    center : (3,) float, optional
        A point near the model, to keep the 32-bit export relative to its size.

    Returns
    -------
    trimesh.Trimesh
    """
    from bipcad.reference import run_openscad

    path = os.path.abspath(os.fspath(scad_path))
    if not os.path.exists(path):
        raise BipcadError(f"{scad_path}: no such file")
    if t is None:
        return run_openscad("", None, timeout, label=os.fspath(scad_path), path=path)
    return run_openscad(f"bip({float(t):.17g});", center, timeout, label=os.fspath(scad_path),
                        preamble=f"use <{path}>")


def load_scad(spec, tolerance=None):
    """A control polyhedron from OpenSCAD.

    Parameters
    ----------
    spec : str
        ``"part.scad"`` (its top-level object) or ``"lib.scad:module(args)"``.

    Returns
    -------
    bipcad.Polyhedron
    """
    from bipcad.polyhedron import Polyhedron
    from bipcad.reference import run_openscad
    from bipcad.tolerance import TOL

    spec = os.fspath(spec)
    m = _CALL.match(spec)
    if m:
        lib = os.path.abspath(m.group("path"))
        if not os.path.exists(lib):
            raise BipcadError(f"{m.group('path')}: no such file")
        pre, scad = f"use <{lib}>", f"{m.group('call')};"
    else:
        if not spec.endswith(".scad"):
            raise InvalidParameter(f"{spec}: expected a .scad file or file.scad:module(args)")
        if not os.path.exists(spec):
            raise BipcadError(f"{spec}: no such file")
        pre, scad = None, None
    mesh = run_openscad(scad, label=spec, preamble=pre) if pre else run_openscad("", label=spec, path=spec)
    return Polyhedron.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), tolerance or TOL,
                                name=os.path.basename(spec))


def _num(x: float) -> str:
    return f"{x:.17g}"


def _points(a: np.ndarray) -> str:
    return "[" + ",".join("[" + ",".join(_num(c) for c in p) + "]" for p in a) + "]"


def _ints(rows) -> str:
    return "[" + ",".join("[" + ",".join(str(int(i)) for i in r) + "]" for r in rows) + "]"


def _convex_bips(source):
    """(pieces per control, list of (piece index per control, BIP)) for a BIP, ExactBIP or controls."""
    from bipcad.bases import Bernstein
    from bipcad.bip import BIP, PiecewiseBIP
    from bipcad.solid import ExactBIP

    if isinstance(source, (BIP, PiecewiseBIP)):
        basis = source.basis
        source = ExactBIP.build(source.controls, basis, prune=False) if not source.exact else source
    if isinstance(source, (BIP, PiecewiseBIP)):
        if not isinstance(source.basis, Bernstein):
            raise InvalidParameter("the OpenSCAD library supports the Bezier basis; build the BIP with "
                                   "basis='bezier'")
        return [[c] for c in source.controls], [((0,) * len(source.controls), source)]
    if not isinstance(source, ExactBIP):
        source = ExactBIP.build(source, prune=False)
    if not source.complete:
        # a pruned ExactBIP fills the cavities of its union per frame; OpenSCAD only unions
        # what the library lists, so the library lists every combination
        source = ExactBIP.build(source.pieces, source.basis, prune=False)
    if not isinstance(source.basis, Bernstein):
        raise InvalidParameter("the OpenSCAD library supports the Bezier basis; build the BIP with basis='bezier'")
    return source.pieces, list(zip(source.combinations, source.bips))


def scad_library(source, name: str = "bip", t: float = 0.5) -> str:
    """The text of an OpenSCAD library drawing ``S(t)``; see :func:`write_library`."""
    pieces, combos = _convex_bips(source)
    K = len(pieces)
    lines = [
        f"// {name}: a Bezier Interpolating Polyhedron (Rossignac & Kaul 1994) written by bipcad.",
        f"// use <{name}.scad>  then  bip(t);   (t in [0, 1]; bip($t) animates: View > Animate)",
        f"// S(t) = sum_i B_i(t) P_i, Minkowski sums of {K} controls; vertices move along Bezier curves,",
        "// faces keep their normals. Non-convex controls are drawn as the union of the convex BIPs",
        "// of their convex pieces, so OpenSCAD's render is the exact solid.",
        "",
        "/* [Metamorphosis] */",
        "// Parameter of the metamorphosis (0 = first control, 1 = last)",
        f"t = {_num(t)}; // [0:0.01:1]",
        "// Draw the control polyhedra instead of S(t)",
        "show_controls = false;",
        "// Spacing between controls when show_controls is on",
        "control_spacing = 0; // [0:0.5:50]",
        "",
        "/* [Hidden] */",
        f"bip_degree = {K - 1};",
        "// bip_piece_points[k][p]: vertices of convex piece p of control k",
        "bip_piece_points = [" + ",\n  ".join("[" + ",".join(_points(p.vertices) for p in ps) + "]"
                                            for ps in pieces) + "];",
        "// bip_piece_faces[k][p]: its triangles, clockwise seen from outside (OpenSCAD's order)",
        "bip_piece_faces = [" + ",\n  ".join("[" + ",".join(_ints(p.triangles[:, ::-1]) for p in ps) + "]"
                                           for ps in pieces) + "];",
        "// bip_combos[c] = [piece per control, vertex tuples, face loops]: one convex BIP each",
        "bip_combos = [",
    ]
    rows = []
    for combo, bip in combos:
        s = bip.structure
        loops = [s.face(f)[::-1] for f in range(s.n_faces)]  # OpenSCAD wants clockwise
        rows.append("  [" + "[" + ",".join(str(int(c)) for c in combo) + "]," + _ints(s.tuples) + "," +
                    _ints(loops) + "]")
    lines.append(",\n".join(rows))
    lines.append("];")
    lines.append("")
    lines.append(_LIB.read_text())
    lines.append("bip(t);")
    return "\n".join(lines) + "\n"


def write_library(source, path, t: float = 0.5, force: bool = False) -> str:
    """Write the OpenSCAD library of a BIP.

    Parameters
    ----------
    source : BIP, ExactBIP, or a sequence of controls (Bezier basis)
    path : output ``.scad`` path (not overwritten unless ``force``)
    t : the default ``t`` a user sees in the Customizer

    Returns
    -------
    path : str
    """
    path = os.fspath(path)
    if os.path.exists(path) and not force:
        raise BipcadError(f"{path} already exists; pass force=True (--force) to overwrite")
    name = Path(path).stem
    text = scad_library(source, name=name, t=t)
    from bipcad.files import write_atomically

    return write_atomically(path, text)
