"""OpenSCAD integration: ``.scad`` controls in, an animated ``.scad`` library out.

* :func:`load_scad` — a control from a ``.scad`` file, or from a module of a
  library called with arguments (``"shapes.scad:block(2, 1, 1)"``): the
  ``openscad`` binary exports it as OFF and bipcad reads it as a Polyhedron.
* :func:`write_library` — a self-contained OpenSCAD library that draws nothing
  itself (``use <bip.scad>`` or ``include <bip.scad>``, then ``bip(t);`` draws
  ``S(t)``; ``bip_preview(t)`` the BIP surface, instant in preview), and beside
  it ``bip-demo.scad`` with the Customizer's parameters and ``bip($t)``. The
  vertex positions are computed *inside OpenSCAD* from ``t`` (Bernstein weights
  times control points, the paper's section 3 animation); each convex BIP is
  ``hull()`` of its vertices. For non-convex controls the library draws the
  union of the convex-piece BIPs, so OpenSCAD's own render is the exact solid:
  only those that reach the boundary and the plateaus' slabs where bipcad's
  exact frames certify that union at sampled ``t``, else every combination
  (``combinations=``, :mod:`bipcad.plugins.openscad.combinations`).
  ``module=`` names the module and prefixes every other name, so several
  libraries can be used in one design.
* :func:`render` — run ``openscad`` on a file (or a library's ``MODULE(t)``)
  and return the mesh.

Errors from OpenSCAD (a missing binary, a file that does not compile, one that
yields no 3-D object) raise :class:`bipcad.BipcadError` quoting OpenSCAD.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter

from .combinations import COMBINATIONS, LibraryPlan, plan_library, slab_tuples

__all__ = ["load_scad", "render", "write_library", "scad_library", "scad_demo", "demo_path", "check_module",
           "library_module"]

_LIB = Path(__file__).with_name("bipcad_lib.scad")
#: The folder of the example controls (``shapes.scad``: block, ball, spike, ell).
EXAMPLES = str(Path(__file__).with_name("examples"))
_CALL = re.compile(r"^(?P<path>.+?\.scad):(?P<call>[A-Za-z_$][A-Za-z0-9_]*\s*\(.*\))\s*;?\s*$", re.S)


def render(scad_path, t: float | None = None, center=None, timeout: float | None = None, preview: bool = False,
           module: str | None = None):
    """Render a ``.scad`` file with OpenSCAD and read the result (binary STL, 32-bit).

    Parameters
    ----------
    scad_path : a ``.scad`` file
    t : float, optional
        None: render the file as it is (its top-level objects: a demo file, a
        design). A number: the file is a library written by :func:`write_library`,
        drawn as ``MODULE(t)`` through ``use <>``.
    center : (3,) float, optional
        A point near the model, to keep the 32-bit export relative to its size.
    timeout : seconds allowed to OpenSCAD (None: ``BIPCAD_OPENSCAD_TIMEOUT``, default 300)
    preview : with ``t``: draw ``MODULE_preview(t)`` (the BIP surface) instead
    module : with ``t``: the library's module name (default: the one its
        ``// bipcad-module:`` line names)

    Returns
    -------
    trimesh.Trimesh
    """
    from bipcad.io.openscad import run_openscad

    path = os.path.abspath(os.fspath(scad_path))
    if not os.path.exists(path):
        raise BipcadError(f"{scad_path}: no such file")
    if t is None:
        return run_openscad("", None, timeout, label=os.fspath(scad_path), path=path)
    name = check_module(module) if module is not None else library_module(path)
    call = f"{name}_preview" if preview else name
    return run_openscad(f"{call}({_check_t(t):.17g});", center, timeout, label=os.fspath(scad_path),
                        preamble=f"use <{path}>")


def library_module(path) -> str:
    """The module name of a library written by :func:`write_library` (its ``// bipcad-module:``
    line; ``bip`` for a library written before module names)."""
    with open(os.fspath(path), encoding="utf-8", errors="replace") as fh:
        for _, line in zip(range(20), fh):
            m = re.match(r"//\s*bipcad-module:\s*(\S+)", line)
            if m:
                return check_module(m.group(1))
    return "bip"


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
    from bipcad.polyhedron.base import Polyhedron
    from bipcad.io.openscad import run_openscad
    from bipcad.core.tolerance import TOL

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
    # OpenSCAD's binary STL holds 32-bit floats: planar faces are planar to their precision
    return Polyhedron.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), tolerance or TOL,
                                name=os.path.basename(spec), precision="float32")


def _num(x: float) -> str:
    return f"{x:.17g}"


def _points(a: np.ndarray) -> str:
    return "[" + ",".join("[" + ",".join(_num(c) for c in p) + "]" for p in a) + "]"


def _ints(rows) -> str:
    return "[" + ",".join("[" + ",".join(str(int(i)) for i in r) + "]" for r in rows) + "]"


_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# OpenSCAD's keywords and the built-in modules and functions: a library module of one of
# these names would shadow the built-in (the library itself calls hull(), polyhedron(), ...)
_RESERVED = frozenset("""
module function if else for let each assert echo true false undef include use intersection_for
cube sphere cylinder polyhedron square circle polygon text import surface projection linear_extrude
rotate_extrude translate rotate scale mirror multmatrix color offset resize hull minkowski union difference
intersection render children group parent_module
abs sign sin cos tan acos asin atan atan2 floor round ceil ln log pow sqrt exp len min max norm cross
concat lookup str chr ord search version version_num rands is_undef is_bool is_num is_string is_list
is_function
""".split())


def check_module(module) -> str:
    """Validate a library's module name: an OpenSCAD identifier that is not a keyword or built-in.

    Parameters
    ----------
    module : str

    Returns
    -------
    module : str

    Raises
    ------
    bipcad.core.errors.InvalidParameter
        Naming the problem: not a string, not an identifier (letters, digits and ``_``, not
        starting with a digit), or an OpenSCAD keyword or built-in.
    """
    if not isinstance(module, str):
        raise InvalidParameter(f"the OpenSCAD module name must be a string, got {module!r}")
    if not _IDENT.match(module):
        raise InvalidParameter(f"the OpenSCAD module name {module!r} is not an OpenSCAD identifier: use letters, "
                               "digits and '_', not starting with a digit (e.g. 'bip' or 'morph_2')")
    if module in _RESERVED:
        raise InvalidParameter(f"the OpenSCAD module name {module!r} is an OpenSCAD keyword or built-in; "
                               f"choose another (e.g. '{module}_bip')")
    return module


class _Parts:
    """What a library is written from, computed once: the plan
    (:func:`~bipcad.plugins.openscad.combinations.plan_library`), the preview surface and
    the default spacing."""

    def __init__(self, source, combinations: str = "auto"):
        if isinstance(source, _Parts):
            self.__dict__.update(source.__dict__)
            return
        self.plan = source if isinstance(source, LibraryPlan) else plan_library(source, combinations)
        self.pieces, self.combos, self.controls = self.plan.pieces, self.plan.combos, self.plan.controls
        self.slabs = [(p, idx) for p, pl in enumerate(self.plan.plateaus) for idx in slab_tuples(pl)]
        self.surface = _surface(self.controls, self.plan.basis)
        self.spacing = _default_spacing(self.controls)


def _surface(controls, basis):
    """The BIP surface drawn by ``NAME_preview``, its tuples indexing the written controls:
    the exact convex BIP for convex controls, else the paper's AGREL surface."""
    from bipcad.minkowski.bip import BIP

    return BIP.build(controls, basis)


def _union_tree(parts: _Parts) -> str:
    """The library's union tree (``MODULE_tree``): the convex BIPs as a binary tree of
    neighbours (:func:`_tree`); with slabs, the list of that tree and, per plateau, its
    strips, each the flat list of the slab hulls (numbered after the BIPs) that share
    their polygons of every control but the last. OpenSCAD 2021.01 unions two 16 x 12
    tori's 448 slab hulls so in 19 s; mixed into the BIPs' binary tree, in 30 s."""
    bips = [bip for _, bip in parts.combos]
    mid = 0.5 * (bips[0].span.start + bips[0].span.stop)
    tree = _tree(np.array([bip.evaluate(mid).mean(axis=0) for bip in bips]))
    if not parts.slabs:
        return tree
    plateaus = []
    for q in range(len(parts.plan.plateaus)):
        strips: dict = {}
        for i, (p, idx) in enumerate(parts.slabs):
            if p == q:
                strips.setdefault(tuple(idx[:-1]), []).append(len(bips) + i)
        if strips:
            plateaus.append("[" + ",".join("[" + ",".join(map(str, strips[k])) + "]" for k in sorted(strips)) + "]")
    return "[" + ",".join([tree, *plateaus]) + "]"


def _tree(centres: np.ndarray) -> str:
    """The solids as a nested list: a binary tree whose every node holds neighbours (a
    median split along the longest extent of their centres), so that OpenSCAD unions
    near pieces first."""

    def split(idx: np.ndarray) -> str:
        if len(idx) == 1:
            return str(int(idx[0]))
        pts = centres[idx]
        axis = int(np.argmax(np.ptp(pts, axis=0)))
        order = idx[np.argsort(pts[:, axis], kind="stable")]
        half = len(order) // 2
        return f"[{split(order[:half])},{split(order[half:])}]"

    return split(np.arange(len(centres)))


def _default_spacing(controls) -> float:
    """0 when the controls' bounding boxes are apart (each is shown where it is), else
    1.25 x the widest control's x extent, rounded up to 2 significant digits."""
    import math

    boxes = [np.asarray(c.bounds, dtype=float) for c in controls]
    apart = all(np.any((a[1] < b[0]) | (b[1] < a[0]))
                for i, a in enumerate(boxes) for b in boxes[i + 1:])
    width = 1.25 * max(float(b[1, 0] - b[0, 0]) for b in boxes)
    if apart or width <= 0:
        return 0.0
    step = 10.0 ** (math.floor(math.log10(width)) - 1)
    return round(math.ceil(width / step) * step, 12)


def scad_library(source, name: str = "bip", module: str = "bip", combinations: str = "auto") -> str:
    """The text of an OpenSCAD library drawing ``S(t)``; see :func:`write_library`.

    Parameters
    ----------
    source : BIP, ExactBIP, or a sequence of controls (Bezier basis)
    name : the library's file name without ``.scad`` (for its comments)
    module : the module's name, the prefix of every other name in the library
    combinations : ``"auto"``, ``"boundary"`` or ``"all"``: see :func:`write_library`
    """
    module = check_module(module)
    parts = _Parts(source, combinations)
    M, spacing = module, parts.spacing
    lines = [
        f"// {name}.scad: a Bezier Interpolating Polyhedron (Rossignac & Kaul 1994) written by bipcad.",
        f"// bipcad-module: {M}",
        f"// bipcad-combinations: {_form_line(parts)}",
        f"// use <{name}.scad> (or include) then {M}(t); with t in [0, 1]; {M}($t) animates (View > Animate).",
        f"//   {M}(t, show_controls = false, spacing = {spacing:.12g}): the exact S(t)",
        f"//   {M}_preview(t, show_controls = false, spacing = ...): the paper's AGREL surface, instant in F5",
        "// The library draws nothing itself; " + f"{name}-demo.scad has the Customizer and {M}($t).",
        f"// S(t) = sum_i B_i(t) P_i, Minkowski sums of {len(parts.pieces)} controls; vertices move along Bezier",
        "// curves, faces keep their normals.",
        *_what_lines(parts),
        "",
        *_data_lines(parts, M),
        "",
        _LIB.read_text().replace("BIPNAME", M),
    ]
    return "\n".join(lines)


def _form_line(parts: _Parts) -> str:
    """The machine-readable ``// bipcad-combinations:`` line: the form, the convex BIPs
    written of all combinations, the slab hulls, the sampled t of the certificate."""
    plan = parts.plan
    out = f"{plan.form} {len(parts.combos)} of {plan.full}"
    if plan.form == "boundary":
        out += f", {len(plan.plateaus)} plateaus in {len(parts.slabs)} slab hulls, " \
               f"certified at {len(plan.certificate.samples)} sampled t"
    elif plan.certificate is not None:
        out += f", boundary not certified (at t = {plan.certificate.failure[0]:.6g})"
    return out


def _what_lines(parts: _Parts) -> list[str]:
    """The header's comment lines saying which convex solids the library unions, and why."""
    plan = parts.plan
    if plan.full == 1:
        return ["// The controls are convex: S(t) is one convex BIP, the hull() of its vertices."]
    if plan.form == "all":
        out = [f"// Non-convex controls: S(t) is the union of the convex BIPs of every combination of their",
               f"// convex pieces ({len(parts.combos)}), so OpenSCAD's render is the exact solid."]
        if plan.certificate is not None:
            out += ["// Not only those that reach the boundary of S(t): " + plan.certificate.describe() + ",",
                    "// which OpenSCAD's union cannot fill."]
        return out
    return [f"// Non-convex controls: S(t) is the union of the {len(parts.combos)} convex BIPs (of {plan.full}",
            "// combinations of their convex pieces) that can reach the boundary of S(t), and of",
            f"// {len(plan.plateaus)} plateau slab(s) ({len(parts.slabs)} convex hulls): where every pair of pieces",
            "// touches one plane, the region sum_i w_i G_i of that plane, moved down by a depth that stays",
            "// inside S(t). Certified: " + plan.certificate.describe() + ".",
            "// write_library(..., combinations=\"all\") writes every combination instead."]


def _data_lines(parts: _Parts, M: str) -> list[str]:
    """The library's data: controls, pieces, convex BIPs, plateau slabs, union tree, surface."""
    pieces, combos, controls, surface = parts.pieces, parts.combos, parts.controls, parts.surface
    return [
        f"{M}_degree = {len(pieces) - 1};",
        f"{M}_default_spacing = {parts.spacing:.12g};",
        f"{M}_convexity = 10;",
        f"// {M}_control_points[k], {M}_control_faces[k]: control k (faces clockwise seen from outside)",
        f"{M}_control_points = [" + ",\n  ".join(_points(c.vertices) for c in controls) + "];",
        f"{M}_control_faces = [" + ",\n  ".join(_ints(c.triangles[:, ::-1]) for c in controls) + "];",
        f"// {M}_piece_points[k][p]: vertices of convex piece p of control k",
        f"{M}_piece_points = [" + ",\n  ".join("[" + ",".join(_points(p.vertices) for p in ps) + "]"
                                             for ps in pieces) + "];",
        f"// {M}_combos[c] = [piece per control, vertex tuples]: the vertices of one convex BIP, one",
        "// vertex index into each control's piece per vertex",
        f"{M}_combos = [",
        ",\n".join("  [[" + ",".join(str(int(c)) for c in combo) + "]," + _ints(bip.structure.tuples) + "]"
                   for combo, bip in combos),
        "];",
        f"// {M}_plateaus[p] = [[e1, e2, normal], heights, depths, polygons]: the plane normal . x =",
        "// w . heights, its slab w . depths deep; polygons[k][j]: the 2D points (in e1, e2) of the top",
        "// of touching piece j of control k",
        f"{M}_plateaus = [" + ",\n  ".join(_plateau(pl) for pl in parts.plan.plateaus) + "];",
        f"// {M}_slabs[s] = [plateau, polygon per control]: one convex hull of a slab, the region's",
        "// polygon sum_k w_k polygons[k][j_k] from the plane down by the depth",
        f"{M}_slabs = [" + ",".join(f"[{p},[{','.join(str(int(j)) for j in idx)}]]" for p, idx in parts.slabs)
        + "];",
        f"// {M}_tree: the convex BIPs (0 .. {len(combos) - 1}) as a binary tree of neighbours (split at the",
        "// median along the longest extent of their centres at t = 0.5), unioned from the leaves up;",
        f"// with slabs, [that tree, per plateau its strips of slab hulls (numbered from {len(combos)})]",
        f"{M}_tree = {_union_tree(parts)};",
        f"// {M}_surface_tuples, {M}_surface_faces: the BIP surface ({M}_preview), vertex tuples into",
        "// the controls and face loops (clockwise seen from outside)",
        f"{M}_surface_tuples = {_ints(surface.structure.tuples)};",
        f"{M}_surface_faces = " + _ints(surface.structure.face(f)[::-1] for f in range(surface.structure.n_faces))
        + ";",
    ]


def _plateau(pl) -> str:
    """One plateau as an OpenSCAD list: ``[[e1, e2, normal], heights, depths, polygons]``."""
    polys = "[" + ",".join("[" + ",".join(_points(np.asarray(q, dtype=float)) for q in pk) + "]"
                           for pk in pl.polygons) + "]"
    return (f"[{_points(np.array([pl.e1, pl.e2, pl.normal], dtype=float))},[{','.join(map(_num, pl.heights))}],"
            f"[{','.join(map(_num, pl.depths))}],{polys}]")


def scad_demo(library: str, module: str = "bip", t: float = 0.5, spacing: float = 0.0) -> str:
    """The text of a library's demo file: the Customizer's parameters and ``MODULE($t)``.

    Parameters
    ----------
    library : the library's file name (``bip.scad``), used as ``use <library>``
    module : the library's module name
    t : the frame drawn when ``animate`` is off
    spacing : the default spacing of ``show_controls``
    """
    module = check_module(module)
    t = _check_t(t)
    M = module
    return "\n".join([
        f"// Demo of {library} (written by bipcad): open it in OpenSCAD. View > Animate plays the",
        "// metamorphosis; the Customizer (Window > Customizer) sets the parameters below.",
        f"use <{library}>",
        "",
        "/* [Metamorphosis] */",
        "// Follow $t (View > Animate); off: draw the frame t",
        "animate = true;",
        "// The frame drawn when animate is off (0 = first control, 1 = last)",
        f"t = {float(t)!r}; // [0:0.01:1]",  # the shortest digits that read back as t
        "// The paper's AGREL surface (instant in preview, F5) instead of the exact solid",
        "preview = false;",
        "// Draw the control polyhedra instead of S(t)",
        "show_controls = false;",
        "// show_controls: control k is moved by k * spacing along x",
        f"spacing = {spacing:.12g}; // [0:0.5:100]",
        "",
        "// $t inside the calls, not in a top-level variable: a top-level assignment runs before",
        "// the command line's -D '$t=...' (which OpenSCAD appends to the file)",
        f"if (preview) {M}_preview(animate ? $t : t, show_controls, spacing);",
        f"else {M}(animate ? $t : t, show_controls, spacing);",
        "",
    ])


def _check_t(t) -> float:
    try:
        value = float(t)
    except (TypeError, ValueError):
        raise InvalidParameter(f"t must be a number in [0, 1], got {t!r}") from None
    if not 0.0 <= value <= 1.0:
        raise InvalidParameter(f"t must be in [0, 1], got {value:g}")
    return value


def demo_path(path) -> str:
    """The demo file written beside the library ``path``: ``NAME.scad`` -> ``NAME-demo.scad``."""
    p = Path(os.fspath(path))
    return str(p.with_name(f"{p.stem}-demo.scad"))


def write_library(source, path, t: float = 0.5, force: bool = False, module: str = "bip", demo=True,
                  combinations: str = "auto") -> str:
    """Write the OpenSCAD library of a BIP, and beside it its demo file.

    The library (``NAME.scad``) defines ``MODULE(t, show_controls = false, spacing = ...)``
    (the exact ``S(t)``) and ``MODULE_preview(t, ...)`` (the AGREL surface, instant in
    preview) and draws nothing itself, so both ``use <NAME.scad>`` and
    ``include <NAME.scad>`` work. ``NAME-demo.scad`` holds the Customizer's parameters and
    ``MODULE($t)`` (View > Animate).

    Parameters
    ----------
    source : BIP, ExactBIP, or a sequence of controls (Bezier basis); or the
        :class:`~bipcad.plugins.openscad.combinations.LibraryPlan` that
        ``plan_library(source, combinations)`` made (``combinations`` is then its own)
    path : output ``.scad`` path (not overwritten unless ``force``)
    t : the default ``t`` of the demo's Customizer, in [0, 1]
    force : overwrite existing files
    module : the module's name; it prefixes every other name in the library
        (``MODULE_preview``, ``MODULE_weights``, ...), so libraries with different
        module names can be used in one design. An OpenSCAD identifier.
    demo : True (``NAME-demo.scad`` beside ``path``), False (no demo file), or the
        path to write the demo to, in the library's folder (it says
        ``use <NAME.scad>``; a caller that stages its outputs passes the staged
        ``demo_path(target)`` beside the staged library)
    combinations : ``"auto"`` (default), ``"boundary"`` or ``"all"``
        What ``MODULE(t)`` unions for non-convex controls. ``"all"``: the convex BIP of
        every combination of the controls' convex pieces (two 16 x 12 tori: 256).
        ``"boundary"``: what a pruned :class:`~bipcad.exact.exact_bip.ExactBIP` keeps,
        the combinations that can reach the boundary and the plateaus' slabs (two
        tori: 32 and 448 small hulls), only where bipcad's exact frames at the ends and
        65 evenly spaced ``t`` (:func:`~bipcad.plugins.openscad.combinations.certify`)
        fill no cavity of that union, else refused. ``"auto"``: ``"boundary"`` where so
        certified, else ``"all"``. The header says which was written and how it was
        checked (at samples, not a proof for every ``t``).

    Returns
    -------
    path : str, the library's path
    """
    from bipcad.io.transactions import write_atomically

    module = check_module(module)
    t = _check_t(t)
    path = os.fspath(path)
    if not path.endswith(".scad"):
        raise InvalidParameter(f"{path}: an OpenSCAD library's name ends with .scad")
    if combinations not in COMBINATIONS:
        raise InvalidParameter(f"combinations must be one of {', '.join(map(repr, COMBINATIONS))}, "
                               f"got {combinations!r}")
    demo_file = _demo_file(path, demo)
    for p in (path, demo_file):
        if p is not None and os.path.exists(p) and not force:
            raise BipcadError(f"{p} already exists; pass force=True (--force) to overwrite")
    parts = _Parts(source, combinations)
    write_atomically(path, scad_library(parts, name=Path(path).stem, module=module))
    if demo_file is not None:
        write_atomically(demo_file, scad_demo(os.path.basename(path), module, t, parts.spacing))
    return path


def _demo_file(path: str, demo):
    """The demo's path (None: no demo), refused unless a ``.scad`` in the library's folder."""
    demo_file = demo_path(path) if demo is True else (os.fspath(demo) if demo else None)
    if demo_file is not None:
        if not demo_file.endswith(".scad"):
            raise InvalidParameter(f"{demo_file}: an OpenSCAD demo file's name ends with .scad")
        if os.path.dirname(os.path.abspath(demo_file)) != os.path.dirname(os.path.abspath(path)):
            raise InvalidParameter(f"{demo_file}: the demo says use <{os.path.basename(path)}>, so it must be in "
                                   f"the library's folder ({os.path.dirname(os.path.abspath(path))})")
    return demo_file
