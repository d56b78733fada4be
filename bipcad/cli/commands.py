"""Command line: ``bipcad morph``, ``verify``, ``info``, ``demo``.

A user's mistake (a missing file, a bad mesh, a bad ``-t``) prints one line
``bipcad: error: ...`` and exits with status 2; no traceback.
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.io.formats import model, plugin
from bipcad.io.files import Transaction, check_folder, check_target, user_paths
from bipcad.cli.modelfile import is_model, load_assembly, load_model, model_errors, read_model  # noqa: F401 (bipcad.cli.commands.*)

__all__ = ["main", "parse_times"]


#: the most frames one run writes (-t start:stop:count); more is nearly always a typo
MAX_FRAMES = 100_000


def parse_times(spec: str) -> np.ndarray:
    """Parse ``-t``: ``start:stop:count`` (inclusive, like ``numpy.linspace``),
    a comma list ``0,0.25,1``, or one value; at most :data:`MAX_FRAMES` values.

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
                raise InvalidParameter(f"-t {spec}: the count must be at least 1 (e.g. -t 0:1:11)")
            if count > MAX_FRAMES:
                raise InvalidParameter(f"-t {spec}: {count:,} frames; one run writes at most {MAX_FRAMES:,} "
                                       f"(split the range over several runs, e.g. -t {start:g}:{stop:g}:{MAX_FRAMES})")
            values = np.linspace(start, stop, count)
        else:
            items = [x for x in text.split(",") if x.strip()]
            if len(items) > MAX_FRAMES:
                raise InvalidParameter(f"-t: {len(items):,} values; one run writes at most {MAX_FRAMES:,} frames")
            values = np.array([float(x) for x in items])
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


def _length(text: str) -> float:
    """A positive, finite length given on the command line."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a positive length (e.g. 1e-8)")
    return value


def _tolerance(text: str) -> float:
    """``verify --tolerance``: a finite number, zero or more."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; give e.g. 1e-6") from None
    if not np.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a finite tolerance of 0 or more (e.g. 1e-6)")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give at least 1")
    return value


def _knots(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give the knots as numbers separated by commas "
                                         f"(e.g. 0,0,0,0,0.5,1,1,1,1)") from None


def _load_controls(paths: list[str], union_bodies: bool = False, precision=None):
    from bipcad.polyhedron.base import Polyhedron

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
    from bipcad.minkowski.bip import BIP

    offsets = getattr(args, "offsets", None)
    if len(args.controls) == 1 and args.controls[0].endswith((".bip", ".npz")):
        if offsets:
            raise InvalidParameter(f"--offsets moves controls before the BIP is built; {args.controls[0]} is a "
                                   f"BIP already built: give its control files instead")
        return BIP.load(args.controls[0])
    controls = _at_least_two(_load_controls(args.controls, getattr(args, "union_bodies", False),
                                            getattr(args, "precision", None)), " ".join(args.controls))
    if offsets:
        from bipcad.io.offsets import apply_offsets, apply_turns, read_offsets, read_turns

        moves = read_offsets(offsets, len(controls))
        controls = apply_offsets(apply_turns(controls, read_turns(offsets, len(controls))), moves)
    return BIP.build(controls, basis=args.basis, degree=args.degree, knots=args.knots)


def _frame_outputs(args) -> None:
    """Which outputs the run writes: frames in ``-o`` when it is given, or when nothing else is
    asked for (``-o frames``); a run that asks for ``--glb``, ``--html``, ``--sheet``, ``--save``
    or ``--scad`` without ``-o`` writes only those (``args.frames`` False). A flag that only
    shapes the frames (``--format``, ``--prefix``, ``--jobs``, ``--surface``) in a run without
    frames is a mistake, named with the fix."""
    others = [flag for flag, key, _, _ in _FILES if getattr(args, key, None)]
    args.frames = args.output is not None or not others
    if not args.frames:
        given = [flag for flag, key in (("--format", "format"), ("--prefix", "prefix"), ("--jobs", "jobs"),
                                        ("--scheduler", "scheduler"), ("--threads", "threads"))
                 if getattr(args, key, None) is not None]
        if args.surface:
            given.append("--surface")
        if given:
            raise InvalidParameter(f"{given[0]} says how the frames are written, and this run writes no frames "
                                   f"(it writes only {', '.join(others)}); add -o FOLDER to write the frames "
                                   f"too, or leave {given[0]} out")
    if args.output is None:
        args.output = "frames"
    args.format = args.format or "stl"
    args.prefix = "frame" if args.prefix is None else args.prefix
    args.jobs = 1 if args.jobs is None else args.jobs


def cmd_morph(args) -> int:
    times = parse_times(args.t)
    _frame_outputs(args)
    _check_before_building(args, times)  # a mistake in the flags costs no build, and writes nothing
    assembly_model = None
    if len(args.controls) == 1 and is_model(args.controls[0]):
        model = read_model(args.controls[0])
        if model.kind == "assembly":  # morphing parts on one clock (models/fig6.py)
            assembly_model = model
    if assembly_model is not None:
        _check_assembly_flags(args, times)
    with Transaction(force=args.force) as txn:
        _take_folders(txn, args)  # locked before any work: a second run into these folders is refused now
        if assembly_model is not None:
            return _morph_assembly(args, times, assembly_model, txn)
        if len(args.controls) == 1 and is_model(args.controls[0]):
            from bipcad.minkowski.bip import BIP

            bip = BIP.build(_at_least_two(load_model(model), model.spec), basis=args.basis, degree=args.degree,
                            knots=args.knots)
        else:
            bip = _build(args)
        print(f"built {bip!r} in {bip.build_seconds:.3f} s")
        if args.save:
            bip.save(txn.stage(args.save))
        # the views need only the BIP: cheap, so before the exact solids and the frames (a view that
        # cannot be made, e.g. --html of 16 controls, costs no frame work)
        views = _write_views(bip, args.glb, args.html, args.sheet, times, txn)
        exact = None
        if args.frames and not (bip.exact or args.surface):  # without frames, --scad builds what it needs
            from bipcad.exact.exact_bip import ExactBIP

            exact = ExactBIP.build(bip.controls, bip.basis)
            print(f"built {exact!r} in {exact.build_seconds:.3f} s")
        if args.scad:
            write_library = plugin("openscad").write_library
            # the demo's Customizer opens at the one -t given, else mid-way
            write_library(exact or bip, txn.stage(args.scad), t=float(times[0]) if len(times) == 1 else 0.5,
                          force=True, module=args.scad_module or "bip", demo=txn.stage(_scad_demo(args.scad)))
        done = None
        if args.frames:
            if exact is None:
                _check_space(bip, times, args)
            done = _export_frames(bip, exact, times, args.output, args.prefix, args, txn)
        txn.commit()
    if args.frames:
        print(_describe_kind(bip, args.surface))
    if args.scad:
        print(f"wrote the OpenSCAD library {args.scad} (use <{os.path.basename(args.scad)}> then "
              f"{args.scad_module or 'bip'}(t);) and its demo {_scad_demo(args.scad)}")
    _report_frames(args, done, txn)
    if args.save:
        print(f"saved the BIP to {args.save}")
    for kind, path in views:
        print(f"{kind:<8}: {path}")
    return 0


def _report_frames(args, done, txn) -> None:
    if done is None:  # a run of --glb / --html / --sheet / --save / --scad only
        return
    print(f"wrote {_count(len(done['files']), args.format.upper() + ' frame')} to {args.output} (manifest "
          f"{os.path.basename(done['manifest'])})")
    removed = [p for p in txn.removed if os.path.dirname(p) == os.path.abspath(args.output)]
    if removed:
        print(f"removed the previous run's {_count(len(removed), 'frame')} that this run did not rewrite "
              f"(listed in its manifest)")
    if txn.stale:
        print(f"note: removed staging left by {_count(len(txn.stale), 'killed run')}")


def _check_assembly_flags(args, times) -> None:
    path = args.controls[0]
    for flag, given in (("--save", args.save), ("--scad", args.scad), ("--surface", args.surface),
                        ("--offsets", getattr(args, "offsets", None))):
        if given:
            raise InvalidParameter(f"{flag} is for one BIP; {path} is an assembly of parts. "
                                   f"Its frames, --format, --glb, --html and --sheet work; or morph one part's "
                                   f"controls on their own")
    if times.min() < 0 or times.max() > 1:
        raise InvalidParameter(f"-t {args.t}: an assembly's shared time runs over [0, 1]")


def _morph_assembly(args, times, model, txn) -> int:
    """``bipcad morph models/fig6.py``: the frames of an assembly of morphing parts."""
    basis = None
    if args.basis is not None or args.degree is not None or args.knots is not None:
        from bipcad.core.bases import resolve_basis

        basis = resolve_basis(args.basis or ("bspline" if args.degree or args.knots else None), args.degree,
                              args.knots)
    assembly = load_assembly(model, basis)
    print(f"built {assembly!r} in {assembly.build_seconds:.3f} s")
    for name, bip, exact in zip(assembly.names, assembly.bips, assembly.exacts):
        print(f"  {name}: {bip!r}" + ("" if exact is bip else f"; {exact!r}"))
    views = _write_views(assembly, args.glb, args.html, args.sheet, times, txn)
    done = _export_frames(assembly, None, times, args.output, args.prefix, args, txn) if args.frames else None
    txn.commit()
    if args.frames:
        print("exact: each frame is the union of the parts' closed solids, each part at its own t")
    _report_frames(args, done, txn)
    for kind, out in views:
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
_FILES = (*_VIEWS, ("--save", "save", (".bip", ".npz"), "a saved BIP"),
          ("--scad", "scad", (".scad",), "an OpenSCAD library"))


def _check_before_building(args, times) -> None:
    """The flags' mistakes and every output path (folders, endings, files that would be
    overwritten), before anything is built or written."""
    from bipcad.export.frames import frame_name, manifest_name

    if args.jobs < 1:
        raise InvalidParameter(f"--jobs {args.jobs}: give at least 1")
    if not getattr(args, "frames", True):  # only --glb / --html / --sheet / --save / --scad
        _check_files(args)
        return
    if not args.prefix or os.sep in args.prefix or "/" in args.prefix or args.prefix.startswith("."):
        raise InvalidParameter(f"--prefix {args.prefix!r}: a file name prefix, not a path or a hidden name "
                               f"(-o sets the folder)")
    if not args.output.strip():
        raise InvalidParameter(f"-o {args.output!r}: give a folder for the frames (e.g. -o frames)")
    check_folder(args.output, "-o")
    longest = max(len(frame_name(args.prefix, len(times) - 1, float(t), args.format).encode()) for t in times)
    if longest > 255 - 16:  # the file system's limit on a name, less room for a temporary's suffix
        raise InvalidParameter(f"--prefix {args.prefix[:20]}...: the frame names would be {longest} characters, "
                               f"longer than file systems take (255); give a shorter prefix")
    _check_files(args)
    if not args.force:
        names = [frame_name(args.prefix, i, float(t), args.format) for i, t in enumerate(times)]
        for name in (*names, manifest_name(args.prefix)):
            if os.path.lexists(os.path.join(args.output, name)):
                raise BipcadError(f"{os.path.join(args.output, name)} already exists; pass --force to overwrite")
    for flag, key, _, _ in _FILES:
        path = getattr(args, key, None)
        if path and os.path.dirname(os.path.abspath(path)) == os.path.abspath(args.output) and \
                os.path.basename(path).startswith(args.prefix + "_"):
            raise InvalidParameter(f"{flag} {path}: its name looks like a frame's ({args.prefix}_...); name it "
                                   f"otherwise")
    threads = getattr(args, "threads", None)
    if threads is not None and threads < 1:
        raise InvalidParameter(f"--threads {threads}: give at least 1")
    if getattr(args, "scheduler", None):
        if args.jobs not in (None, 1):
            raise InvalidParameter("--jobs and --scheduler: give one (a cluster's workers are its own)")
        return
    cores = os.cpu_count() or 1
    if args.jobs > min(len(times), cores):
        capped = max(1, min(len(times), cores))
        print(f"note: --jobs {args.jobs} capped at {capped} ({_count(len(times), 'frame')}, "
              f"{_count(cores, 'core')})")
        args.jobs = capped


def _scad_demo(path: str) -> str:
    """The demo file ``--scad LIB.scad`` writes beside the library: ``LIB-demo.scad``."""
    return plugin("openscad").demo_path(path)


def _check_scad_module(args) -> None:
    """``--scad-module NAME``: with ``--scad``, and an OpenSCAD identifier that is not a keyword
    or built-in (the library's every name starts with it)."""
    name = getattr(args, "scad_module", None)
    if name is None:
        return
    if not args.scad:
        raise InvalidParameter(f"--scad-module {name}: it names the module of the OpenSCAD library; give the "
                               f"library too (--scad FILE.scad --scad-module {name})")
    try:
        plugin("openscad").check_module(name)
    except InvalidParameter as exc:
        raise InvalidParameter(f"--scad-module {name!r}: {exc}") from None


def _check_files(args) -> None:
    """The output files (``--glb`` ... ``--scad``, and the library's demo beside it): writable,
    the right ending, not there without ``--force``, each its own."""
    _check_scad_module(args)
    seen = {}
    files = [(flag, getattr(args, key, None), ends, what) for flag, key, ends, what in _FILES]
    if getattr(args, "scad", None) and args.scad.lower().endswith(".scad"):
        files.append(("--scad", _scad_demo(args.scad), (".scad",), "the OpenSCAD library's demo"))
    for flag, path, ends, what in files:
        if not path:
            continue
        check_target(path, flag, args.force, ends, what)
        other = seen.setdefault(os.path.abspath(path), flag)
        if other != flag:
            raise InvalidParameter(f"{flag} {path}: {other} writes the same file; give each its own name")


#: bytes per triangle of a frame file, about: binary STL 50; 3MF (deflated XML) and STEP more
_BYTES_PER_TRIANGLE = {"stl": 50, "3mf": 60, "step": 400}


def _check_space(bip, times, args) -> None:
    """The frames of a BIP (their triangle count is the BIP's) fit on the output's disk."""
    import shutil

    pieces = getattr(bip, "pieces", [bip])
    triangles = max(len(p._triangles) for p in pieces)
    need = len(times) * (84 + _BYTES_PER_TRIANGLE.get(args.format, 50) * triangles)
    try:
        free = shutil.disk_usage(args.output).free
    except OSError:
        return
    if need > free:
        raise BipcadError(f"-o {args.output}: {_count(len(times), 'frame')} of about {triangles:,} triangles need "
                          f"about {_size(need)}, and only {_size(free)} is free there; free some space, write "
                          f"fewer frames (-t) or choose another folder")


def _size(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000


def _take_folders(txn, args) -> None:
    """Lock every folder the run writes in (the frames' first), before the work."""
    if getattr(args, "frames", True):
        txn.folder(args.output)
    for _, key, _, _ in _FILES:
        path = getattr(args, key, None)
        if path:
            txn.folder(os.path.dirname(os.path.abspath(path)))


def _export_frames(bip, exact, times, outdir, prefix, args, txn) -> dict:
    """Frames (STL or 3MF) and their manifest, by bipcad.export.frames, staged in ``txn``."""
    from bipcad.export.frames import export_frames

    if args.jobs < 1:
        raise InvalidParameter(f"--jobs {args.jobs}: give at least 1")
    threads = getattr(args, "threads", None)
    kw = dict(fmt=args.format, prefix=prefix, jobs=args.jobs, surface=getattr(args, "surface", False),
              force=args.force, progress=not args.quiet, exact=exact, transaction=txn, threads=threads)
    address = getattr(args, "scheduler", None)
    if not address:
        return export_frames(bip, times, outdir, **kw)
    from distributed import Client

    try:
        client = Client(address, timeout="10s")
    except OSError as exc:  # TimeoutError included
        raise BipcadError(f"--scheduler {address}: no Dask scheduler answered ({exc}); start one "
                          f"(dask scheduler, then dask worker ADDRESS) or check the address") from None
    with client:
        return export_frames(bip, times, outdir, **dict(kw, jobs=1), executor=client)


def _write_views(bip, glb=None, html=None, sheet=None, times=None, txn=None) -> list[tuple[str, str]]:
    """The glTF animation, the HTML viewer and the keyframe sheet, each when asked for
    (staged in ``txn``: in place only when the whole run commits)."""
    import warnings

    def where(path):
        return txn.stage(path) if txn is not None else path

    out = []
    if glb:
        from bipcad.export.gltf import write_glb

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            write_glb(bip, where(glb))
        for w in caught:
            print(f"note: {w.message}")
        out.append(("glTF", os.path.abspath(glb)))
    if html:
        from bipcad.export.viewer import write_html

        write_html(bip, where(html))
        out.append(("viewer", os.path.abspath(html)))
    if sheet:
        from bipcad.export.sheet import write_sheet

        # the sheet shows the frames' own t when they fit in a row, else five evenly
        write_sheet(bip, where(sheet), times=times if times is not None and 2 <= len(times) <= 9 else None)
        out.append(("sheet", os.path.abspath(sheet)))
    return out


def cmd_verify(args) -> int:
    """``bipcad verify``: each frame against an independent Minkowski engine, as a table,
    ``--json`` (stdout) and/or ``--junit FILE``; exit status 1 when a frame is past the
    tolerance."""
    from bipcad.verify import reference
    from bipcad.verify.regression import check_against_minkowski

    times = parse_times(args.t)
    if args.samples < 1:
        raise InvalidParameter(f"--samples {args.samples}: give at least 1 (default 4000)")
    if not (np.isfinite(args.tolerance) and args.tolerance >= 0):
        raise InvalidParameter(f"--tolerance {args.tolerance}: give a finite tolerance of 0 or more (e.g. 1e-6)")
    if args.junit:  # before any work: the file's place, its ending, not overwritten without --force
        check_target(args.junit, "--junit", args.force, (".xml",), "a JUnit XML file")
    say = (lambda *a, **k: None) if args.json else print  # --json: stdout holds only the JSON document
    if args.engine == "openscad":
        reference.openscad_binary()
    if len(args.controls) == 1 and is_model(args.controls[0]) and read_model(args.controls[0]).kind == "assembly":
        morph = load_assembly(read_model(args.controls[0]))
        for t in times:
            morph.local_times(float(t))
        say(f"{morph!r}, built in {morph.build_seconds:.3f} s; reference: {args.engine} (the union of the parts' "
            f"sums)")
    else:
        from bipcad.exact.exact_bip import ExactBIP

        bip = _build(args)
        for t in times:
            bip.weights(float(t))
        morph = ExactBIP.build(bip.controls, bip.basis)
        say(f"{morph!r}, built in {morph.build_seconds:.3f} s; reference: {args.engine}")
    say(f"{'t':>7} {'volume':>14} {'reference':>14} {'rel.diff':>9} {'hausdorff':>9} {'support':>9} "
        f"{'ours s':>8} {'ref s':>8}  ok")
    rows = []
    for t in times:
        (row,) = check_against_minkowski(morph, float(t), args.engine, args.tolerance, samples=args.samples)
        rows.append(row)
        m = row.measures()
        say(f"{row.t:7.4f} {row.volume:14.8g} {row.reference_volume:14.8g} {m['volume']:9.1e} "
            f"{m['hausdorff']:9.1e} {m['support']:9.1e} {row.seconds:8.3f} {row.reference_seconds:8.3f}  "
            f"{'yes' if row.passed(args.tolerance) else 'NO'}", flush=True)
    failed = [r for r in rows if not r.passed(args.tolerance)]
    say(f"hausdorff and support errors are relative to the bounding-box diagonal; tolerance {args.tolerance:g}")
    if args.junit:
        from bipcad.io.files import write_atomically

        os.makedirs(os.path.dirname(os.path.abspath(args.junit)), exist_ok=True)
        write_atomically(args.junit, _junit_xml(args, rows))
        say(f"wrote the JUnit XML report {args.junit} ({_count(len(rows), 'testcase')}, "
            f"{_count(len(failed), 'failure')})")
    if args.json:
        import json

        doc = {"command": "bipcad verify", "controls": list(args.controls), "engine": args.engine,
               "tolerance": args.tolerance, "samples": args.samples, "passed": not failed,
               "failures": len(failed), "frames": [r.as_dict(args.tolerance) for r in rows]}
        print(json.dumps(doc, indent=2, allow_nan=False))
    if failed:
        say(f"{len(failed)} of {len(times)} frames differ from the reference beyond the tolerance")
        for r in failed:
            say(r.report(args.tolerance))
        return 1
    return 0


def _junit_xml(args, rows) -> str:
    """``bipcad verify --junit``: a JUnit XML report, one testcase per ``t``; a failure holds
    the frame's diff (:meth:`bipcad.verify.checks.FrameCheck.report`)."""
    import datetime
    import xml.etree.ElementTree as ET

    from bipcad.core.version import __version__

    failed = [r for r in rows if not r.passed(args.tolerance)]
    total = sum(r.seconds + r.reference_seconds for r in rows)
    suite_name = f"bipcad verify {' '.join(args.controls)}"
    suites = ET.Element("testsuites", name="bipcad verify", tests=str(len(rows)), failures=str(len(failed)),
                        errors="0", time=f"{total:.3f}")
    suite = ET.SubElement(suites, "testsuite", name=suite_name, tests=str(len(rows)), failures=str(len(failed)),
                          errors="0", skipped="0", time=f"{total:.3f}", timestamp=datetime.datetime.now().replace(microsecond=0).isoformat())
    props = ET.SubElement(suite, "properties")
    for name, value in (("bipcad", __version__), ("engine", args.engine), ("tolerance", f"{args.tolerance:g}"),
                        ("samples", str(args.samples)), ("controls", " ".join(args.controls))):
        ET.SubElement(props, "property", name=name, value=value)
    for r in rows:
        case = ET.SubElement(suite, "testcase", classname=f"bipcad.verify.{args.engine}", name=f"t={r.t:.4f}",
                             time=f"{r.seconds + r.reference_seconds:.3f}")
        report = r.report(args.tolerance)
        if not r.passed(args.tolerance):
            fail = ET.SubElement(case, "failure", type="AssertionError", message=report.splitlines()[0] + " " +
                                 ", ".join(f"{k} {v:.2e}" for k, v in r.measures().items()
                                           if k in r.failures(args.tolerance)))
            fail.text = report
        ET.SubElement(case, "system-out").text = report
    ET.indent(suites)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, encoding="unicode") + "\n"


def cmd_info(args) -> int:
    path = args.file
    if path.endswith((".bip", ".npz")):
        from bipcad.minkowski.bip import BIP, PiecewiseBIP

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
    from bipcad.polyhedron.base import Polyhedron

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


def cmd_edit(args) -> int:
    from bipcad.cli.edit import serve

    if not args.model.endswith(".py"):
        raise InvalidParameter(f"{args.model}: bipcad edit takes a model file (a .py defining controls())")
    if not 0 <= args.port <= 65535:
        raise InvalidParameter(f"--port {args.port}: give a port number 0..65535 (0: a free one)")

    def ready(url, server):
        names = ", ".join(p["name"] for p in server.params) or "none"
        print(f"bipcad edit: {args.model} at {url} (parameters: {names}); open it in a browser, Ctrl-C stops",
              flush=True)

    try:
        serve(args.model, port=args.port, ready=ready)  # returns on Ctrl-C (SIGINT), SIGTERM or SIGHUP
    except (Stopped, KeyboardInterrupt):  # a signal before the server took them over
        pass
    except OSError as exc:
        raise BipcadError(f"bipcad edit: cannot listen on 127.0.0.1:{args.port} ({exc.strerror or exc}); "
                          f"pick another --port (0: a free one)") from None
    print("bipcad edit: stopped", file=sys.stderr)
    return 0


def cmd_demo(args) -> int:
    from bipcad.minkowski.bip import BIP
    fig4 = model("demo")  # models/fig4.py, registered in pyproject.toml

    times = parse_times(args.t)
    check_folder(args.output, "-o")
    save = os.path.join(args.output, "demo.bip")
    views = {"glb": os.path.join(args.output, "demo.glb"), "html": os.path.join(args.output, "demo.html"),
             "sheet": os.path.join(args.output, "demo-sheet.png")}
    if not args.force:
        from bipcad.export.frames import frame_name, manifest_name

        frames = [frame_name("frame", i, float(t), args.format) for i, t in enumerate(times)]
        for path in (save, *views.values(), *(os.path.join(args.output, n) for n in (*frames,
                                                                                       manifest_name("frame")))):
            if os.path.lexists(path):
                raise BipcadError(f"{path} already exists; pass --force to overwrite the demo output")
    cores = os.cpu_count() or 1
    args.jobs = max(1, min(args.jobs, len(times), cores))
    with Transaction(force=args.force) as txn:
        txn.folder(args.output)
        with model_errors("demo", "its model (models/fig4.py, build123d)"):
            controls = fig4.fig4_controls()
        bip = BIP.build(controls)
        exact = None
        if not bip.exact:  # the half-torus is not convex: the frames are the exact solids
            from bipcad.exact.exact_bip import ExactBIP

            exact = ExactBIP.build(bip.controls, bip.basis)
        names = [os.path.join(args.output, f"control_{i}_{c.name}.stl") for i, c in enumerate(controls)]
        if not args.force:
            for path in names:
                if os.path.lexists(path):
                    raise BipcadError(f"{path} already exists; pass --force to overwrite the demo output")
        for c, path in zip(controls, names):
            c.to_trimesh().export(txn.stage(path))
        bip.save(txn.stage(save))
        written = _write_views(bip, **views, txn=txn)
        done = _export_frames(bip, exact, times, args.output, "frame", args, txn)
        txn.commit()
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


class _Parser(argparse.ArgumentParser):
    """argparse, with its mistakes in one line like every other: ``bipcad: error: ...``
    and where to look (``bipcad morph --help``), exit status 2."""

    def error(self, message):
        self.exit(2, f"bipcad: error: {self.prog}: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="bipcad", description="Smooth metamorphoses of solids as Bezier curves "
                                 "of polyhedra (Rossignac & Kaul's BIPs).")
    sub = ap.add_subparsers(dest="command", required=True)

    m = sub.add_parser("morph", help="build a BIP from control meshes and write one STL per t")
    m.add_argument("controls", nargs="+", help="control mesh files (STL, OBJ, OFF, PLY, 3MF), OpenSCAD files "
                   "(part.scad, or lib.scad:module(args)), one model file (models/fig4.py: its controls(); "
                   "models/fig6.py: an assembly, its components(); or a call: "
                   "'models/fig3.py:fig3_controls(tilt=60)'), "
                   "or one saved .bip")
    m.add_argument("-t", default="0:1:11", help="start:stop:count, a list 0,0.5,1, or one value (default 0:1:11)")
    m.add_argument("-o", "--output", default=None,
                   help="folder for the frames (default: frames; a run that asks for --glb, --html, --sheet, "
                        "--save or --scad writes frames only with -o)")
    m.add_argument("--basis", default=None, help="bezier (default), bspline or linear")
    m.add_argument("--degree", type=int, default=None, help="B-spline degree (default 3)")
    m.add_argument("--knots", type=_knots, default=None,
                   help="B-spline knots, comma separated")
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
    m.add_argument("--sheet", default=None, help="also write a keyframe sheet (.png)")
    m.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    m.add_argument("--union-bodies", action="store_true",
                   help="a control file of several overlapping bodies is their union (refused otherwise)")
    m.add_argument("--max-triangles", type=_positive_int, default=None, metavar="N",
                   help="a model file's curved faces may be tessellated to about N triangles per control "
                        "(default 2,000,000; beyond that the estimate stops the run before the mesher)")
    m.add_argument("--precision", type=_length, default=None, metavar="LENGTH",
                   help="the control files' coordinates are accurate to this length (default: exact as "
                        "written; 32-bit floats for binary STL)")
    m.add_argument("--offsets", default=None, metavar="FILE",
                   help="move the controls first by the offsets the viewer saved (its \"Save offsets\": "
                        "one [x, y, z] per control)")
    m.set_defaults(func=cmd_morph)

    v = sub.add_parser("verify", help="compare exact frames with an independent Minkowski engine")
    v.add_argument("controls", nargs="+", help="control mesh files, one model file (an assembly's frames are "
                   "checked against the union of its parts' sums), or one saved .bip")
    v.add_argument("-t", default="0:1:5", help="start:stop:count, a list, or one value (default 0:1:5)")
    v.add_argument("--engine", choices=["manifold", "openscad"], default="manifold")
    v.add_argument("--tolerance", type=_tolerance, default=1e-6,
                   help="relative volume error, and Hausdorff/support error over the diagonal (default 1e-6)")
    v.add_argument("--samples", type=_positive_int, default=4000, help="surface samples per side for Hausdorff")
    v.add_argument("--basis", default=None)
    v.add_argument("--degree", type=int, default=None)
    v.add_argument("--knots", type=_knots, default=None)
    v.add_argument("--union-bodies", action="store_true", help="as for morph")
    v.add_argument("--max-triangles", type=_positive_int, default=None, metavar="N",
                   help="a model file's curved faces may be tessellated to about N triangles per control "
                        "(default 2,000,000; beyond that the estimate stops the run before the mesher)")
    v.add_argument("--precision", type=_length, default=None, metavar="LENGTH", help="as for morph")
    v.add_argument("--json", action="store_true",
                   help="print the results as one JSON document on stdout (nothing else), for CI")
    v.add_argument("--junit", default=None, metavar="FILE",
                   help="also write a JUnit XML report (.xml): one testcase per t, a failure holding the diff")
    v.add_argument("--force", action="store_true", help="overwrite an existing --junit file")
    v.set_defaults(func=cmd_verify)

    i = sub.add_parser("info", help="describe a mesh file, a saved BIP or a model file")
    i.add_argument("file")
    i.add_argument("--union-bodies", action="store_true", help="as for morph")
    i.add_argument("--max-triangles", type=_positive_int, default=None, metavar="N",
                   help="a model file's curved faces may be tessellated to about N triangles per control "
                        "(default 2,000,000; beyond that the estimate stops the run before the mesher)")
    i.add_argument("--precision", type=_length, default=None, metavar="LENGTH", help="as for morph")
    i.set_defaults(func=cmd_info)

    e = sub.add_parser("edit", help="serve a model file's morph on localhost: drag the controls, change its "
                                    "parameters, save the file, and the page follows")
    e.add_argument("model", help="a model file whose controls(**params) give the controls (models/fig4.py)")
    e.add_argument("--port", type=int, default=8765, help="the port on 127.0.0.1 (default 8765; 0: a free one)")
    e.set_defaults(func=cmd_edit)
    d = sub.add_parser("demo", help="the paper's Fig. 4: frames, manifest, .glb, HTML viewer and keyframe sheet")
    d.add_argument("-o", "--output", default="demo-out", help="output folder (default: demo-out)")
    d.add_argument("-t", default="0:1:11", help="frames (default 0:1:11)")
    d.add_argument("--format", choices=["stl", "3mf"], default="stl", help="frame file format (default: stl)")
    d.add_argument("--jobs", type=int, default=1, help="compute the frames in N processes (default 1)")
    d.add_argument("--force", action="store_true", help="overwrite an earlier demo's files")
    d.add_argument("-q", "--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)
    return ap


class Stopped(BaseException):
    """A signal (SIGTERM, SIGHUP, SIGINT) ended the run; not an ``Exception``, so that no
    ``except Exception`` on the way (a model file's) takes it for a failure of its own."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _stop(signum, frame):
    raise Stopped(signum)


def _plain(text: str) -> str:
    """An error message as a user reads it: the user's paths (not staging or ``.part``
    files), plain numbers (not ``np.float64(0.5)``), one line."""
    import re

    text = user_paths(text)
    text = re.sub(r"np\.(?:float|int|uint)\d*\(([^()]*)\)", r"\1", text)
    return " ".join(text.split())


def _os_error(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        where = exc.filename if exc.filename2 is None else f"{exc.filename} -> {exc.filename2}"
        hint = {28: "; free some space and run again (nothing was written)",
                13: "; choose a place you can write in", 30: "; choose a place you can write in",
                122: "; free some space and run again (nothing was written)"}.get(exc.errno, "")
        return f"{where}: {exc.strerror}{hint}"
    return str(exc)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line, as the errors are: not Python's source-line format."""
    print(f"bipcad: warning: {message}", file=file or sys.stderr)


def main(argv=None) -> int:
    import warnings

    with warnings.catch_warnings():  # restores Python's own format when main returns
        warnings.showwarning = _show_warning
        return _run(argv)


def _run(argv) -> int:
    import signal

    args = _parser().parse_args(argv)
    old = {}
    for name in ("SIGTERM", "SIGHUP", "SIGINT"):
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        try:
            old[sig] = signal.signal(sig, _stop)
        except (ValueError, OSError):  # not the main thread: leave the handlers alone
            break
    from bipcad.cli import modelfile

    earlier = {id(t) for t in Transaction.recent}  # an in-process caller's earlier runs
    limit = modelfile.MAX_TRIANGLES
    if getattr(args, "max_triangles", None):
        modelfile.MAX_TRIANGLES = args.max_triangles
    try:
        return args.func(args)
    except Stopped as exc:
        name = signal.Signals(exc.signum).name
        done = any(t.committed for t in Transaction.recent if id(t) not in earlier)
        print(f"bipcad: error: stopped by {name}" + (" after the outputs were written" if done else
              "; nothing was written (outputs are moved into place only when the whole run succeeds)"),
              file=sys.stderr)
        return 128 + exc.signum
    except (KeyboardInterrupt, SystemExit) as exc:  # raised by code we ran (a model file, a plugin)
        what = "KeyboardInterrupt" if isinstance(exc, KeyboardInterrupt) else f"SystemExit({exc.code!r})"
        print(f"bipcad: error: the run was stopped by {what} raised inside it; nothing was written",
              file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"bipcad: error: {_plain(_os_error(exc))}", file=sys.stderr)
        return 2
    except (BipcadError, MemoryError) as exc:
        text = str(exc) if not isinstance(exc, MemoryError) else (
            "out of memory; give fewer or coarser controls, or fewer frames (-t)")
        print(f"bipcad: error: {_plain(text)}", file=sys.stderr)
        return 2
    finally:
        modelfile.MAX_TRIANGLES = limit
        for sig, handler in old.items():
            try:
                signal.signal(sig, handler)
            except (ValueError, OSError, TypeError):
                pass


if __name__ == "__main__":
    sys.exit(main())
