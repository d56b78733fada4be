"""Command line: ``bipcad morph``, ``verify``, ``info``, ``demo``.

A user's mistake (a missing file, a bad mesh, a bad ``-t``) prints one line
``bipcad: error: ...`` and exits with status 2; no traceback.
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from .errors import BipcadError, InvalidParameter
from .modelfile import is_model, load_assembly, load_model, model_errors, read_model  # noqa: F401 (bipcad.cli.*)

__all__ = ["main", "parse_times"]


def parse_times(spec: str) -> np.ndarray:
    """Parse ``-t``: ``start:stop:count`` (inclusive, like ``numpy.linspace``),
    a comma list ``0,0.25,1``, or one value.

    Returns
    -------
    t : (T,) float
    """
    text = spec.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            if count < 1:
                raise InvalidParameter(f"-t {spec}: the count must be at least 1")
            return np.linspace(start, stop, count)
        values = np.array([float(x) for x in text.split(",") if x.strip()])
    except ValueError:
        raise InvalidParameter(f"-t {spec!r}: expected start:stop:count (e.g. 0:1:11), a list (0,0.5,1) "
                               f"or one number") from None
    if len(values) == 0:
        raise InvalidParameter(f"-t {spec!r}: no values")
    return values


def _length(text: str) -> float:
    """A positive, finite length given on the command line."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive length (e.g. 1e-8)")
    return value


def _load_controls(paths: list[str], union_bodies: bool = False, precision=None):
    from .polyhedron import Polyhedron

    if len(paths) == 1 and is_model(paths[0]):
        return load_model(paths[0])
    models = [p for p in paths if is_model(p)]
    if models:
        raise InvalidParameter(f"{models[0]}: a model file gives all the controls; give it alone, without "
                               f"other files")
    return [Polyhedron.load(p, union_bodies=union_bodies, precision=precision) for p in paths]


def _describe_kind(bip, surface: bool = False) -> str:
    if bip.exact:
        return "exact: every control is convex, each frame is the closed solid S(t)"
    if surface:
        return ("AGREL surface: some controls are not convex and --surface was given, so each frame is the "
                "paper's display surface (contains the boundary of S(t) but is not a closed solid to print)")
    return "exact: non-convex controls, each frame is the closed solid S(t) (union of convex-piece BIPs)"


def _build(args):
    from .bip import BIP

    if len(args.controls) == 1 and args.controls[0].endswith((".bip", ".npz")):
        return BIP.load(args.controls[0])
    controls = _at_least_two(_load_controls(args.controls, getattr(args, "union_bodies", False),
                                            getattr(args, "precision", None)), " ".join(args.controls))
    return BIP.build(controls, basis=args.basis, degree=args.degree, knots=args.knots)


def cmd_morph(args) -> int:
    times = parse_times(args.t)
    _check_before_building(args, times)  # a mistake in the flags costs no build
    if len(args.controls) == 1 and is_model(args.controls[0]):
        model = read_model(args.controls[0])
        if model.kind == "assembly":  # morphing parts on one clock (models/fig6.py)
            return _morph_assembly(args, times, model)
        from .bip import BIP

        bip = BIP.build(_at_least_two(load_model(model), model.spec), basis=args.basis, degree=args.degree,
                        knots=args.knots)
    else:
        bip = _build(args)
    if args.save:
        bip.save(args.save)
    print(f"built {bip!r} in {bip.build_seconds:.3f} s")
    exact = None
    if not (bip.exact or args.surface):
        from .solid import ExactBIP

        exact = ExactBIP.build(bip.controls, bip.basis)
        print(f"built {exact!r} in {exact.build_seconds:.3f} s")
    if args.scad:
        from .plugins.openscad import write_library

        write_library(exact or bip, args.scad, force=args.force)
        print(f"wrote the OpenSCAD library {args.scad} (use <{os.path.basename(args.scad)}> then bip(t);)")
    done = _export_frames(bip, exact, times, args.output, args.prefix, args)
    print(_describe_kind(bip, args.surface))
    print(f"wrote {_count(len(done['files']), args.format.upper() + ' frame')} to {args.output} (manifest "
          f"{os.path.basename(done['manifest'])})" + (f"; saved the BIP to {args.save}" if args.save else ""))
    for kind, path in _write_views(bip, args.glb, args.html, args.sheet, times):
        print(f"{kind:<8}: {path}")
    return 0


def _morph_assembly(args, times, model) -> int:
    """``bipcad morph models/fig6.py``: the frames of an assembly of morphing parts."""
    path = args.controls[0]
    for flag, given in (("--save", args.save), ("--scad", args.scad), ("--surface", args.surface)):
        if given:
            raise InvalidParameter(f"{flag} is for one BIP; {path} is an assembly of parts. "
                                   f"Its frames, --format, --glb, --html and --sheet work; or morph one part's "
                                   f"controls on their own")
    if times.min() < 0 or times.max() > 1:
        raise InvalidParameter(f"-t {args.t}: an assembly's shared time runs over [0, 1]")
    basis = None
    if args.basis is not None or args.degree is not None or args.knots is not None:
        from .bases import resolve_basis

        basis = resolve_basis(args.basis or ("bspline" if args.degree or args.knots else None), args.degree,
                              args.knots)
    assembly = load_assembly(model, basis)
    print(f"built {assembly!r} in {assembly.build_seconds:.3f} s")
    for name, bip, exact in zip(assembly.names, assembly.bips, assembly.exacts):
        print(f"  {name}: {bip!r}" + ("" if exact is bip else f"; {exact!r}"))
    done = _export_frames(assembly, None, times, args.output, args.prefix, args)
    print("exact: each frame is the union of the parts' closed solids, each part at its own t")
    print(f"wrote {_count(len(done['files']), args.format.upper() + ' frame')} to {args.output} (manifest "
          f"{os.path.basename(done['manifest'])})")
    for kind, out in _write_views(assembly, args.glb, args.html, args.sheet, times):
        print(f"{kind:<8}: {out}")
    return 0


def _count(n: int, word: str) -> str:
    """``1 control``, ``3 controls``."""
    return f"{n} {word}" + ("" if n == 1 else "s")


def _at_least_two(controls: list, where: str) -> list:
    if len(controls) < 2:
        raise InvalidParameter(f"{where}: a morph needs at least two controls, got {len(controls)}")
    return controls


_VIEWS = (("--glb", "glb", (".glb",), "a binary glTF"), ("--html", "html", (".html", ".htm"), "an HTML page"),
          ("--sheet", "sheet", (".png",), "a PNG image"))


def _check_before_building(args, times) -> None:
    """The flags' mistakes and the files that would be overwritten, before anything is built."""
    from .export.frames import frame_name, manifest_name

    if args.jobs < 1:
        raise InvalidParameter(f"--jobs {args.jobs}: give at least 1")
    if not args.prefix or os.sep in args.prefix or "/" in args.prefix:
        raise InvalidParameter(f"--prefix {args.prefix!r}: a file name prefix, not a path (-o sets the folder)")
    for flag, key, ends, what in _VIEWS:
        path = getattr(args, key)
        if path and not path.lower().endswith(ends):
            raise InvalidParameter(f"{flag} {path}: it writes {what}; give a file name ending in {ends[0]}")
    for path in (args.glb, args.html, args.sheet, args.save):
        if path and os.path.exists(path) and not args.force:
            raise BipcadError(f"{path} already exists; pass --force to overwrite")
    if not args.force:
        names = [frame_name(args.prefix, i, float(t), args.format) for i, t in enumerate(times)]
        for name in (*names, manifest_name(args.prefix)):
            if os.path.exists(os.path.join(args.output, name)):
                raise BipcadError(f"{os.path.join(args.output, name)} already exists; pass --force to overwrite")


def _export_frames(bip, exact, times, outdir, prefix, args) -> dict:
    """Frames (STL or 3MF) and their manifest, by bipcad.export.frames (all or nothing)."""
    from .export.frames import export_frames

    if args.jobs < 1:
        raise InvalidParameter(f"--jobs {args.jobs}: give at least 1")
    return export_frames(bip, times, outdir, fmt=args.format, prefix=prefix, jobs=args.jobs,
                         surface=getattr(args, "surface", False), force=args.force, progress=not args.quiet,
                         exact=exact)


def _write_views(bip, glb=None, html=None, sheet=None, times=None) -> list[tuple[str, str]]:
    """The glTF animation, the HTML viewer and the keyframe sheet, each when asked for."""
    import warnings

    out = []
    for path in (glb, html, sheet):
        if path and os.path.dirname(path):
            os.makedirs(os.path.dirname(path), exist_ok=True)
    if glb:
        from .export.gltf import write_glb

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            write_glb(bip, glb)
        for w in caught:
            print(f"note: {w.message}")
        out.append(("glTF", os.path.abspath(glb)))
    if html:
        from .export.viewer import write_html

        write_html(bip, html)
        out.append(("viewer", os.path.abspath(html)))
    if sheet:
        from .export.sheet import write_sheet

        # the sheet shows the frames' own t when they fit in a row, else five evenly
        write_sheet(bip, sheet, times=times if times is not None and 2 <= len(times) <= 9 else None)
        out.append(("sheet", os.path.abspath(sheet)))
    return out


def cmd_verify(args) -> int:
    import time

    from . import reference
    from .solid import ExactBIP
    from .verify import check_frame

    times = parse_times(args.t)
    bip = _build(args)
    for t in times:
        bip.weights(float(t))
    engine = {"manifold": reference.minkowski_manifold, "openscad": reference.minkowski_openscad}[args.engine]
    if args.engine == "openscad":
        reference.openscad_binary()
    exact = ExactBIP.build(bip.controls, bip.basis)
    print(f"{exact!r}, built in {exact.build_seconds:.3f} s; reference: {args.engine}")
    print(f"{'t':>7} {'volume':>14} {'reference':>14} {'rel.diff':>9} {'hausdorff':>9} {'support':>9} "
          f"{'ours s':>8} {'ref s':>8}  ok")
    failed = 0
    for t in times:
        t = float(t)
        start = time.perf_counter()
        ours = exact.solid(t)
        mid = time.perf_counter()
        ref = engine(bip.controls, bip.weights(t))
        end = time.perf_counter()
        row = check_frame(t, ours, ref, bip.controls, bip.weights(t), mid - start, end - mid, args.samples)
        ok = row.passed(args.tolerance)
        failed += not ok
        print(f"{t:7.4f} {row.volume:14.8g} {row.reference_volume:14.8g} {row.relative_volume_error:9.1e} "
              f"{row.hausdorff / row.diagonal:9.1e} {row.support_error / row.diagonal:9.1e} "
              f"{row.seconds:8.3f} {row.reference_seconds:8.3f}  {'yes' if ok else 'NO'}", flush=True)
    print(f"hausdorff and support errors are relative to the bounding-box diagonal; tolerance {args.tolerance:g}")
    if failed:
        print(f"{failed} of {len(times)} frames differ from the reference beyond the tolerance")
        return 1
    return 0


def cmd_info(args) -> int:
    path = args.file
    if path.endswith((".bip", ".npz")):
        from .bip import BIP, PiecewiseBIP

        bip = BIP.load(path)
        print(f"{path}: saved BIP")
        print(f"  basis     : {bip.basis!r}")
        print(f"  controls  : {len(bip.controls)} ({', '.join(c.name or '?' for c in bip.controls)})")
        pieces = bip.pieces if isinstance(bip, PiecewiseBIP) else [bip]
        for p in pieces:
            print(f"  span [{p.span.start:g}, {p.span.stop:g}] over controls {list(p.span.controls)}: "
                  f"{p.n_vertices} vertices, {p.n_faces} faces, {'closed' if p.structure.closed else 'open'}")
        print(f"  kind      : {_describe_kind(bip)}")
        return 0
    if is_model(path):
        return _info_model(path)
    from .polyhedron import Polyhedron

    p = Polyhedron.load(path, union_bodies=args.union_bodies, precision=args.precision)
    lo, hi = p.bounds
    holes = int(sum(len(f.holes) for f in p.faces))
    print(f"{path}: polyhedron")
    print(f"  vertices  : {len(p.vertices)}")
    print(f"  edges     : {len(p.edges)}")
    print(f"  faces     : {len(p.faces)} planar faces ({len(p.triangles)} triangles, {holes} hole loops)")
    print(f"  volume    : {p.volume:.6g}")
    print(f"  area      : {p.area:.6g}")
    print(f"  bounds    : {np.round(lo, 6).tolist()} .. {np.round(hi, 6).tolist()}")
    print(f"  convex    : {'yes' if p.is_convex else 'no'}")
    print(f"  tolerance : {p.tolerance.linear(p.vertices):.3g} (faces are planar and loops straight within it"
          f"{'; 32-bit data' if p.tolerance.absolute else ''})")
    return 0


def cmd_demo(args) -> int:
    from .bip import BIP
    from .models import fig4

    with model_errors("demo", "its model (models/fig4.py, build123d)"):
        controls = fig4.fig4_controls()
    bip = BIP.build(controls)
    times = parse_times(args.t)
    os.makedirs(args.output, exist_ok=True)
    save = os.path.join(args.output, "demo.bip")
    views = {"glb": os.path.join(args.output, "demo.glb"), "html": os.path.join(args.output, "demo.html"),
             "sheet": os.path.join(args.output, "demo-sheet.png")}
    for path in (save, *views.values()):
        if os.path.exists(path) and not args.force:
            raise BipcadError(f"{path} already exists; pass --force to overwrite the demo output")
    exact = None
    if not bip.exact:  # the half-torus is not convex: the frames are the exact solids
        from .solid import ExactBIP

        exact = ExactBIP.build(bip.controls, bip.basis)
    done = _export_frames(bip, exact, times, args.output, "frame", args)
    for i, c in enumerate(controls):
        c.to_trimesh().export(os.path.join(args.output, f"control_{i}_{c.name}.stl"))
    bip.save(save)
    written = _write_views(bip, **views)
    names = done["files"]
    print(f"demo: the paper's Fig. 4, a cubic BIP of {len(controls)} controls "
          f"({' -> '.join(c.name for c in controls)}; models/fig4.py)")
    print(f"built {bip!r} in {bip.build_seconds * 1e3:.1f} ms" +
          (f"; {exact!r} in {exact.build_seconds * 1e3:.1f} ms" if exact is not None else ""))
    print(f"frames  : {len(names)} {args.format.upper()} files in {os.path.abspath(args.output)} "
          f"({os.path.basename(names[0])} ...); {_describe_kind(bip)}")
    print(f"manifest: {os.path.abspath(done['manifest'])}")
    print("controls: control_*.stl in the same folder")
    print(f"BIP     : {os.path.abspath(save)} (bipcad info {save})")
    for kind, path in written:
        print(f"{kind:<8}: {path}" + ("  (the AGREL display surface, animated on the GPU)" if kind != "sheet" and
                                      not bip.exact else ""))
    return 0


def _info_model(path: str) -> int:
    """``bipcad info models/fig4.py``: the model's controls (or parts) as tessellated."""
    model = read_model(path)
    if model.kind == "assembly":
        assembly = load_assembly(model)
        print(f"{path}: an assembly of {assembly.n_components} parts, built in "
              f"{assembly.build_seconds:.3f} s")
        width = max(len(n) for n in assembly.names)
        for name, comp, bip in zip(assembly.names, assembly.components, assembly.bips):
            print(f"  {name:<{width}}: t runs over [{comp.start:g}, {comp.end:g}] of the shared time; "
                  f"{len(bip.controls)} controls ({', '.join(c.name for c in bip.controls)}); "
                  f"{bip.n_faces} faces, {'exact' if bip.exact else 'AGREL surface'}")
        return 0
    controls = load_model(model)
    print(f"{path}: {len(controls)} controls, tessellated at {model.tessellation}")
    width = max(len(c.name or "") for c in controls)
    for i, c in enumerate(controls):
        print(f"  {i}: {c.name:<{width}} {len(c.faces):>6} faces, volume {c.volume:.6g}, "
              f"{'convex' if c.is_convex else 'not convex'}")
    return 0


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="bipcad", description="Smooth metamorphoses of solids as Bezier curves "
                                 "of polyhedra (Rossignac & Kaul's BIPs).")
    sub = ap.add_subparsers(dest="command", required=True)

    m = sub.add_parser("morph", help="build a BIP from control meshes and write one STL per t")
    m.add_argument("controls", nargs="+", help="control mesh files (STL, OBJ, OFF, PLY, 3MF), OpenSCAD files "
                   "(part.scad, or lib.scad:module(args)), one model file (models/fig4.py: its controls(); "
                   "models/fig6.py: an assembly, its components(); or a call: "
                   "'models/fig3.py:fig3_controls(tilt=60)'), "
                   "or one saved .bip")
    m.add_argument("-t", default="0:1:11", help="start:stop:count, a list 0,0.5,1, or one value (default 0:1:11)")
    m.add_argument("-o", "--output", default="frames", help="output folder (default: frames)")
    m.add_argument("--basis", default=None, help="bezier (default), bspline or linear")
    m.add_argument("--degree", type=int, default=None, help="B-spline degree (default 3)")
    m.add_argument("--knots", type=lambda s: [float(x) for x in s.split(",")], default=None,
                   help="B-spline knots, comma separated")
    m.add_argument("--prefix", default="frame", help="file name prefix (default: frame)")
    m.add_argument("--save", default=None, help="also save the built BIP to this .bip file")
    m.add_argument("--scad", default=None, help="also write an OpenSCAD library: use <FILE> then bip(t);")
    m.add_argument("--force", action="store_true", help="overwrite existing files")
    m.add_argument("--surface", action="store_true",
                   help="non-convex controls: write the paper's AGREL display surface (fast) instead of the "
                        "exact solid")
    m.add_argument("--format", choices=["stl", "3mf", "step"], default="stl",
                   help="frame file format (default: stl; step: a B-rep with planar faces)")
    m.add_argument("--jobs", type=int, default=1, help="compute the frames in N processes (default 1)")
    m.add_argument("--glb", default=None, help="also write the morph as a glTF 2.0 animation (.glb)")
    m.add_argument("--html", default=None, help="also write a self-contained WebGL viewer (.html)")
    m.add_argument("--sheet", default=None, help="also write a keyframe sheet (.png)")
    m.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    m.add_argument("--union-bodies", action="store_true",
                   help="a control file of several overlapping bodies is their union (refused otherwise)")
    m.add_argument("--precision", type=_length, default=None, metavar="LENGTH",
                   help="the control files' coordinates are accurate to this length (default: exact as "
                        "written; 32-bit floats for binary STL)")
    m.set_defaults(func=cmd_morph)

    v = sub.add_parser("verify", help="compare exact frames with an independent Minkowski engine")
    v.add_argument("controls", nargs="+", help="control mesh files, or one saved .bip")
    v.add_argument("-t", default="0:1:5", help="start:stop:count, a list, or one value (default 0:1:5)")
    v.add_argument("--engine", choices=["manifold", "openscad"], default="manifold")
    v.add_argument("--tolerance", type=float, default=1e-6,
                   help="relative volume error, and Hausdorff/support error over the diagonal (default 1e-6)")
    v.add_argument("--samples", type=int, default=4000, help="surface samples per side for Hausdorff")
    v.add_argument("--basis", default=None)
    v.add_argument("--degree", type=int, default=None)
    v.add_argument("--knots", type=lambda s: [float(x) for x in s.split(",")], default=None)
    v.add_argument("--union-bodies", action="store_true", help="as for morph")
    v.add_argument("--precision", type=_length, default=None, metavar="LENGTH", help="as for morph")
    v.set_defaults(func=cmd_verify)

    i = sub.add_parser("info", help="describe a mesh file, a saved BIP or a model file")
    i.add_argument("file")
    i.add_argument("--union-bodies", action="store_true", help="as for morph")
    i.add_argument("--precision", type=_length, default=None, metavar="LENGTH", help="as for morph")
    i.set_defaults(func=cmd_info)

    d = sub.add_parser("demo", help="the paper's Fig. 4: frames, manifest, .glb, HTML viewer and keyframe sheet")
    d.add_argument("-o", "--output", default="demo-out", help="output folder (default: demo-out)")
    d.add_argument("-t", default="0:1:11", help="frames (default 0:1:11)")
    d.add_argument("--format", choices=["stl", "3mf"], default="stl", help="frame file format (default: stl)")
    d.add_argument("--jobs", type=int, default=1, help="compute the frames in N processes (default 1)")
    d.add_argument("--force", action="store_true", help="overwrite an earlier demo's files")
    d.add_argument("-q", "--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except (BipcadError, OSError) as exc:
        print(f"bipcad: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
