"""The ``bipcad`` command line's arguments: the argparse tree of every command and
the checks of its values (``-t``, lengths, tolerances, counts, knots).

A value's mistake is one line, as every other: ``bipcad: error: ...``, exit
status 2. Each command's parser sets ``command`` (``args.command``), which
:mod:`bipcad.cli.program` runs.
"""
from __future__ import annotations

import argparse

import numpy as np

from bipcad.core.errors import InvalidParameter

__all__ = ["MAX_FRAMES", "parse_times", "build_parser"]


#: the most frames one run writes (-t start:stop:count); more is nearly always a typo
MAX_FRAMES = 100_000

#: the help of --max-triangles, the same for every command that reads model files
_MAX_TRIANGLES_HELP = ("a model file's curved faces may be tessellated to about N triangles per control "
                       "(default 2,000,000; beyond that the estimate stops the run before the mesher)")


def parse_times(spec: str) -> np.ndarray:
    """Parse ``-t``: ``start:stop:count`` (inclusive, like ``numpy.linspace``),
    a comma list ``0,0.25,1``, or one value; at most :data:`MAX_FRAMES` values.

    Parameters
    ----------
    spec : str
        The ``-t`` argument as typed.

    Returns
    -------
    t : (T,) float
        Finite, ``1 <= T <= MAX_FRAMES``.

    Raises
    ------
    InvalidParameter
        Not one of the three forms, no values, too many, or not finite.
    """
    text = spec.strip()
    try:
        values = _range_values(spec, text) if ":" in text else _list_values(text)
    except InvalidParameter:
        raise
    except ValueError:
        raise InvalidParameter(f"-t {spec!r}: expected start:stop:count (e.g. 0:1:11), a list (0,0.5,1) "
                               f"or one number") from None
    if len(values) == 0:
        raise InvalidParameter(f"-t {spec!r}: no values; give e.g. -t 0:1:11 or -t 0.5")
    if not np.isfinite(values).all():
        raise InvalidParameter(f"-t {spec!r}: the values must be finite numbers (e.g. -t 0:1:11)")
    return values


def _range_values(spec: str, text: str) -> np.ndarray:
    """``-t start:stop:count``: ``(count,)`` values, ``ValueError`` when not three numbers."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError
    start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
    if count < 1:
        raise InvalidParameter(f"-t {spec}: the count must be at least 1 (e.g. -t 0:1:11)")
    if count > MAX_FRAMES:
        raise InvalidParameter(f"-t {spec}: {count:,} frames; one run writes at most {MAX_FRAMES:,} "
                               f"(split the range over several runs, e.g. -t {start:g}:{stop:g}:{MAX_FRAMES})")
    return np.linspace(start, stop, count)


def _list_values(text: str) -> np.ndarray:
    """``-t 0,0.5,1`` or ``-t 0.5``: ``(T,)`` values, ``ValueError`` when one is not a number."""
    items = [x for x in text.split(",") if x.strip()]
    if len(items) > MAX_FRAMES:
        raise InvalidParameter(f"-t: {len(items):,} values; one run writes at most {MAX_FRAMES:,} frames")
    return np.array([float(x) for x in items])


def _length(text: str) -> float:
    """A positive, finite length given on the command line."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive length (e.g. 1e-8)")
    return value


def _rel_tol(text: str) -> float:
    """``verify --rel-tol`` (``--tolerance``): a finite relative error, zero or more."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; give e.g. 1e-6") from None
    if not np.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite tolerance of 0 or more (e.g. 1e-6)")
    return value


def _positive_int(text: str) -> int:
    """A whole number, 1 or more."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give at least 1")
    return value


def _bed(text: str) -> tuple[float, float]:
    """``--bed 250,210``: the build plate's X and Y, two positive numbers."""
    try:
        x, y = (float(v) for v in text.replace("x", ",").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give the bed's size as X,Y (e.g. 250,210)") from None
    if not (np.isfinite([x, y]).all() and x > 0 and y > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: the bed's X and Y must be positive numbers (e.g. 250,210)")
    return x, y


def _knots(text: str) -> list[float]:
    """``--knots 0,0,0,0,0.5,1,1,1,1``: the numbers (their order is the basis's to check)."""
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give the knots as numbers separated by commas "
                                         f"(e.g. 0,0,0,0,0.5,1,1,1,1)") from None


class _Parser(argparse.ArgumentParser):
    """argparse, with its mistakes in one line like every other: ``bipcad: error: ...``
    and where to look (``bipcad morph --help``), exit status 2."""

    def error(self, message):
        self.exit(2, f"bipcad: error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``bipcad`` parser: ``morph``, ``verify``, ``info``, ``edit``, ``demo``.

    Returns
    -------
    argparse.ArgumentParser
        Its ``parse_args`` gives a namespace whose ``command`` names the command.
    """
    ap = _Parser(prog="bipcad", description="Smooth metamorphoses of solids as Bezier curves "
                                 "of polyhedra (Rossignac & Kaul's BIPs).")
    sub = ap.add_subparsers(dest="command", required=True)
    _add_morph_inputs(sub.add_parser("morph", help="build a BIP from control meshes and write one STL per t"))
    _add_verify(sub.add_parser("verify", help="compare exact frames with an independent Minkowski engine"))
    _add_info(sub.add_parser("info", help="describe a mesh file, a saved BIP or a model file"))
    _add_edit(sub.add_parser("edit", help="serve a model file's morph on localhost: drag the controls, change its "
                                          "parameters, save the file, and the page follows"))
    _add_demo(sub.add_parser("demo", help="the paper's Fig. 4: frames, manifest, .glb, HTML viewer and keyframe "
                                          "sheet"))
    return ap


def _add_morph_inputs(m: argparse.ArgumentParser) -> None:
    """``bipcad morph``: what it builds (the controls, the basis, how they are read)."""
    m.add_argument("controls", nargs="+", help="control mesh files (STL, OBJ, OFF, PLY, 3MF), OpenSCAD files "
                   "(part.scad, or lib.scad:module(args)), one model file (models/fig4.py: its controls(); "
                   "models/fig6.py: an assembly, its components(); or a call: "
                   "'models/fig3.py:fig3_controls(tilt=60)'), "
                   "or one saved .bip")
    m.add_argument("-t", default="0:1:11", help="start:stop:count, a list 0,0.5,1, or one value (default 0:1:11)")
    m.add_argument("-o", "--output", default=None,
                   help="folder for the frames (default: frames; a run that asks for --glb, --html, --sheet, "
                        "--save, --scad or --plate writes frames only with -o)")
    m.add_argument("--basis", default=None, help="bezier (default), bspline or linear")
    m.add_argument("--degree", type=int, default=None, help="B-spline degree (default 3)")
    m.add_argument("--knots", type=_knots, default=None,
                   help="B-spline knots, comma separated")
    _add_morph_outputs(m)
    m.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    m.add_argument("--union-bodies", action="store_true",
                   help="a control file of several overlapping bodies is their union (refused otherwise)")
    m.add_argument("--max-triangles", type=_positive_int, default=None, metavar="N", help=_MAX_TRIANGLES_HELP)
    m.add_argument("--precision", type=_length, default=None, metavar="LENGTH",
                   help="the control files' coordinates are accurate to this length (default: exact as "
                        "written; 32-bit floats for binary STL)")
    m.add_argument("--offsets", default=None, metavar="FILE",
                   help="move the controls first by the offsets the viewer saved (its \"Save offsets\": "
                        "one [x, y, z] per control)")


def _add_morph_outputs(m: argparse.ArgumentParser) -> None:
    """``bipcad morph``: what it writes, and how the frames are computed."""
    m.add_argument("--prefix", default=None, help="frame file name prefix (default: frame)")
    m.add_argument("--save", default=None, help="also save the built BIP to this .bip file")
    m.add_argument("--scad", default=None, help="also write an OpenSCAD library (use <FILE> then bip(t);) and "
                   "beside it its demo, FILE-demo.scad (View > Animate, the Customizer)")
    m.add_argument("--scad-module", default=None, metavar="NAME",
                   help="the --scad library's module name (default bip); it prefixes every name in the "
                        "library (NAME_preview, ...), so several libraries can be used in one design")
    m.add_argument("--force", action="store_true", help="overwrite existing files")
    m.add_argument("--surface", action="store_true",
                   help="non-convex controls: write the paper's AGREL display surface (fast) instead of the "
                        "exact solid")
    m.add_argument("--format", choices=["stl", "3mf", "step"], default=None,
                   help="frame file format (default: stl; step: a B-rep with planar faces)")
    m.add_argument("--jobs", type=int, default=None, help="compute the frames in N processes (default 1)")
    m.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="compute the frames on a Dask cluster (tcp://host:8786); bipcad must be installed on "
                        "its workers (docs/distributed.md)")
    m.add_argument("--threads", type=int, default=None,
                   help="manifold3d threads per worker process (default: its machine's cores / its workers)")
    m.add_argument("--glb", default=None, help="also write the morph as a glTF 2.0 animation (.glb)")
    m.add_argument("--html", default=None, help="also write a self-contained WebGL viewer (.html)")
    m.add_argument("--sheet", default=None, help="also write a keyframe sheet (.png): the frames, and under them "
                   "their volume and bounding size over t")
    m.add_argument("--plate", default=None, metavar="FILE",
                   help="also lay the frames out on a build plate: FILE.3mf (one object per frame, named by its t) "
                        "or FILE.stl (separate bodies); frames that do not fit go on FILE-2.3mf, ...")
    m.add_argument("--bed", type=_bed, default=None, metavar="X,Y",
                   help="the plate's size in model units (default 250,210: millimetres in the 3MF)")
    m.add_argument("--gap", type=_length, default=None, metavar="D",
                   help="the plate's gap between frames and at its edges (default 5)")


def _add_verify(v: argparse.ArgumentParser) -> None:
    """``bipcad verify``: the controls, the reference engine, the relative tolerance, the reports."""
    v.add_argument("controls", nargs="+", help="control mesh files, one model file (an assembly's frames are "
                   "checked against the union of its parts' sums), or one saved .bip")
    v.add_argument("-t", default="0:1:5", help="start:stop:count, a list, or one value (default 0:1:5)")
    v.add_argument("--engine", choices=["manifold", "openscad"], default="manifold")
    # --rel-tol is the name (a relative error, as rel_tol elsewhere); --tolerance its old spelling
    v.add_argument("--rel-tol", "--tolerance", dest="rel_tol", type=_rel_tol, default=1e-6,
                   help="relative volume error, and Hausdorff/support error over the diagonal (default 1e-6; "
                        "--tolerance is its old name)")
    v.add_argument("--samples", type=_positive_int, default=4000, help="surface samples per side for Hausdorff")
    v.add_argument("--basis", default=None)
    v.add_argument("--degree", type=int, default=None)
    v.add_argument("--knots", type=_knots, default=None)
    v.add_argument("--union-bodies", action="store_true", help="as for morph")
    v.add_argument("--max-triangles", type=_positive_int, default=None, metavar="N", help=_MAX_TRIANGLES_HELP)
    v.add_argument("--precision", type=_length, default=None, metavar="LENGTH", help="as for morph")
    v.add_argument("--json", action="store_true",
                   help="print the results as one JSON document on stdout (nothing else), for CI")
    v.add_argument("--junit", default=None, metavar="FILE",
                   help="also write a JUnit XML report (.xml): one testcase per t, a failure holding the diff")
    v.add_argument("--force", action="store_true", help="overwrite an existing --junit file")


def _add_info(i: argparse.ArgumentParser) -> None:
    """``bipcad info``: one file, read as ``morph`` reads it."""
    i.add_argument("file")
    i.add_argument("--union-bodies", action="store_true", help="as for morph")
    i.add_argument("--max-triangles", type=_positive_int, default=None, metavar="N", help=_MAX_TRIANGLES_HELP)
    i.add_argument("--precision", type=_length, default=None, metavar="LENGTH", help="as for morph")


def _add_edit(e: argparse.ArgumentParser) -> None:
    """``bipcad edit``: the model file and the port."""
    e.add_argument("model", help="a model file whose controls(**params) give the controls (models/fig4.py)")
    e.add_argument("--port", type=int, default=8765, help="the port on 127.0.0.1 (default 8765; 0: a free one)")
    e.add_argument("--model-timeout", type=_length, default=120.0, metavar="S",
                   help="stop a run of the model's code (its top level, controls()) after S seconds (default 120)")
    e.add_argument("--model-memory", type=_positive_int, default=None, metavar="MB",
                   help="the memory the model's process may take, in MB (default: half of this machine's)")


def _add_demo(d: argparse.ArgumentParser) -> None:
    """``bipcad demo``: the output folder and the frames."""
    d.add_argument("-o", "--output", default="demo-out", help="output folder (default: demo-out)")
    d.add_argument("-t", default="0:1:11", help="frames (default 0:1:11)")
    d.add_argument("--format", choices=["stl", "3mf"], default="stl", help="frame file format (default: stl)")
    d.add_argument("--jobs", type=int, default=1, help="compute the frames in N processes (default 1)")
    d.add_argument("--force", action="store_true", help="overwrite an earlier demo's files")
    d.add_argument("-q", "--quiet", action="store_true")
