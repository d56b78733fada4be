"""``bipcad morph``: build the morph of the controls once (a BIP, the ExactBIP of
non-convex controls, or a model file's Assembly), then write what was asked for:
the frames and their manifest, the glTF / HTML / sheet views, the saved BIP, the
OpenSCAD library. One transaction: every output moves into place only when the
whole run succeeds."""
from __future__ import annotations

import os
from dataclasses import dataclass

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.io.transactions import Transaction
from bipcad.io.registry import plugin
from bipcad.cli.controls import at_least_two, build_bip
from bipcad.cli.modelfile import is_model, load_assembly, load_model, read_model
from bipcad.cli.parser import parse_times
from bipcad.cli.targets import FILES, check_before_building, check_space, scad_demo, take_folders
from bipcad.cli.wording import count, describe_kind

__all__ = ["cmd_morph", "frame_outputs", "write_views", "write_frames", "sheet_volumes"]


def frame_outputs(args) -> None:
    """Which outputs the run writes: frames in ``-o`` when it is given, or when nothing else is
    asked for (``-o frames``); a run that asks for ``--glb``, ``--html``, ``--sheet``, ``--save``,
    ``--scad`` or ``--plate`` without ``-o`` writes only those (``args.frames`` False). A flag that
    only shapes the frames (``--format``, ``--prefix``, ``--jobs``, ``--surface``) in a run without
    frames is a mistake, named with the fix (``--jobs``, ``--scheduler`` and ``--threads`` compute
    a plate's frames).

    Parameters
    ----------
    args : argparse.Namespace
        ``bipcad morph``'s; sets ``frames`` (bool) and the defaults of ``output``,
        ``format``, ``prefix`` and ``jobs``.
    """
    others = [flag for flag, key, _, _ in FILES if getattr(args, key, None)]
    args.frames = args.output is not None or not others
    if not args.frames:
        computing = () if getattr(args, "plate", None) else (("--jobs", "jobs"), ("--scheduler", "scheduler"),
                                                             ("--threads", "threads"))  # a plate's frames use them
        given = [flag for flag, key in (("--format", "format"), ("--prefix", "prefix"), *computing)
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


@dataclass(frozen=True)
class _Written:
    """What one BIP's run wrote (staged until its transaction commits)."""

    bip: object  #: the BIP (or PiecewiseBIP) built
    views: list  #: [(kind, absolute path)] of the views written
    done: dict | None  #: export_frames' manifest, or None for a run without frames


def cmd_morph(args) -> int:
    """``bipcad morph``: the frames (and views, saved BIP, OpenSCAD library) of a morph.

    Parameters
    ----------
    args : argparse.Namespace
        As :func:`bipcad.cli.parser.build_parser` gives for ``morph``.

    Returns
    -------
    int : the exit status, 0
    """
    times = parse_times(args.t)
    frame_outputs(args)
    check_before_building(args, times)  # a mistake in the flags costs no build, and writes nothing
    model = read_model(args.controls[0]) if len(args.controls) == 1 and is_model(args.controls[0]) else None
    assembly = model is not None and model.kind == "assembly"  # morphing parts on one clock (models/fig6.py)
    if assembly:
        _check_assembly_flags(args, times)
    with Transaction(force=args.force) as txn:
        take_folders(txn, args)  # locked before any work: a second run into these folders is refused now
        if assembly:
            return _morph_assembly(args, times, model, txn)
        written = _morph_bip(args, times, model, txn)
        txn.commit()
    if args.frames:
        print(describe_kind(written.bip, args.surface))
    if args.scad:
        print(f"wrote the OpenSCAD library {args.scad} (use <{os.path.basename(args.scad)}> then "
              f"{args.scad_module or 'bip'}(t);) and its demo {scad_demo(args.scad)}")
    _report_frames(args, written.done, txn)
    if args.save:
        print(f"saved the BIP to {args.save}")
    for kind, path in written.views:
        print(f"{kind:<8}: {path}")
    return 0


def _morph_bip(args, times, model, txn) -> _Written:
    """One BIP's run: built once (and its ExactBIP once, for exact frames of non-convex
    controls), every output staged in ``txn``."""
    from bipcad.minkowski.bip import BIP

    if model is not None:
        bip = BIP.build(at_least_two(load_model(model), model.spec), basis=args.basis, degree=args.degree,
                        knots=args.knots)
    else:
        bip = build_bip(args)
    print(f"built {bip!r} in {bip.build_seconds:.3f} s")
    if args.save:
        bip.save(txn.stage(args.save))
    # the views need only the BIP: cheap, so before the exact solids and the frames (a view that
    # cannot be made, e.g. --html of 16 controls, costs no frame work); the sheet after the frames,
    # whose exact volumes its chart shows
    views = write_views(bip, args.glb, args.html, None, times, txn)
    exact = None
    solids = args.frames or getattr(args, "plate", None)
    sheet_solids = args.sheet and not bip.exact  # its chart's volumes: the exact solids'
    if (solids or sheet_solids) and not (bip.exact or args.surface):  # without frames, --scad builds what it needs
        from bipcad.exact.exact_bip import ExactBIP

        exact = ExactBIP.build(bip.controls, bip.basis)
        print(f"built {exact!r} in {exact.build_seconds:.3f} s")
    if args.scad:
        write_library = plugin("openscad").write_library
        # the demo's Customizer opens at the one -t given, else mid-way
        write_library(exact or bip, txn.stage(args.scad), t=float(times[0]) if len(times) == 1 else 0.5,
                      force=True, module=args.scad_module or "bip", demo=txn.stage(scad_demo(args.scad)))
    done = None
    if solids:
        if exact is None and args.frames:
            check_space(bip, times, args)
        done = write_frames(exact if exact is not None else bip, times, args.output if args.frames else None,
                            args.prefix, args, txn)
    if args.sheet:
        views += write_views(bip, sheet=args.sheet, times=times, txn=txn, volumes=sheet_volumes(done, exact, times))
    return _Written(bip, views, done)


def sheet_volumes(done, exact, times):
    """The exact volumes the sheet's chart shows, as ``(t, volume)``: the frames' (their manifest
    ``done``), else those of ``exact``'s solids at the sheet's ``t``; None when neither (the
    sheet computes them itself for a morph whose frames are solids).

    Parameters
    ----------
    done : dict or None
        :func:`write_frames`' manifest.
    exact : ExactBIP or None
    times : (T,) float
        The run's ``-t``: the sheet shows them when ``2 <= T <= 9``, else five evenly.
    """
    import numpy as np

    if done is not None and all(f["volume"] is not None for f in done["frames"]):
        return [f["t"] for f in done["frames"]], [f["volume"] for f in done["frames"]]
    if exact is None:
        return None
    from bipcad.export.curves import frame_volumes

    at = times if 2 <= len(times) <= 9 else np.linspace(*exact.domain, 5)
    return at, frame_volumes(exact, at)


def _report_frames(args, done, txn) -> None:
    """The lines that say which frames were written, and what the run removed."""
    if done is None:  # a run of --glb / --html / --sheet / --save / --scad only
        return
    _report_plates(done, txn)
    if not done["files"]:  # only the plate
        return
    print(f"wrote {count(len(done['files']), args.format.upper() + ' frame')} to {args.output} (manifest "
          f"{os.path.basename(done['manifest'])})")
    removed = [p for p in txn.removed if os.path.dirname(p) == os.path.abspath(args.output)
               and os.path.basename(p).startswith(args.prefix + "_")]
    if removed:
        print(f"removed the previous run's {count(len(removed), 'frame')} that this run did not rewrite "
              f"(listed in its manifest)")
    if txn.stale:
        print(f"note: removed staging left by {count(len(txn.stale), 'killed run')}")


def _report_plates(done, txn) -> None:
    """Which plates were written, and how many frames each holds (frames that did not fit on the
    first went on further plates); the earlier run's further plates that this one removed."""
    plates = done.get("plates") or []
    if not plates:
        return
    stem = os.path.splitext(os.path.abspath(plates[0]))[0] + "-"
    gone = [os.path.basename(p) for p in txn.removed if p.startswith(stem)]
    held = [sum(1 for f in done["frames"] if f["plate"]["plate"] == os.path.basename(p)) for p in plates]
    print(f"wrote the build plate {plates[0]} ({count(held[0], 'frame')})")
    if len(plates) > 1:
        print(f"note: {count(sum(held[1:]), 'frame')} did not fit on one plate; they went on "
              + ", ".join(f"{p} ({count(h, 'frame')})" for p, h in zip(plates[1:], held[1:])))
    if gone:
        print(f"removed the earlier run's {count(len(gone), 'further plate')} that this run did not rewrite: "
              + ", ".join(gone))


def _check_assembly_flags(args, times) -> None:
    """The flags that are for one BIP, refused for an assembly; its ``t`` over [0, 1]."""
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
    views = write_views(assembly, args.glb, args.html, None, times, txn)
    plate = getattr(args, "plate", None)
    done = (write_frames(assembly, times, args.output if args.frames else None, args.prefix, args, txn)
            if args.frames or plate else None)
    if args.sheet:
        views += write_views(assembly, sheet=args.sheet, times=times, txn=txn,
                             volumes=sheet_volumes(done, None, times))
    txn.commit()
    if args.frames:
        print("exact: each frame is the union of the parts' closed solids, each part at its own t")
    _report_frames(args, done, txn)
    for kind, out in views:
        print(f"{kind:<8}: {out}")
    return 0


def write_frames(morph, times, outdir, prefix, args, txn) -> dict:
    """Frames (STL, 3MF or STEP) and their manifest, by :func:`bipcad.export.frames.export_frames`,
    staged in ``txn``; on a Dask cluster with ``--scheduler``.

    Parameters
    ----------
    morph : BIP, PiecewiseBIP, ExactBIP or Assembly
        Built already: each frame is its solid (a BIP of non-convex controls: its AGREL
        surface, for ``--surface``).
    times : (T,) float
    outdir : str or None
        The frames' folder; None: no frame files (``--plate`` without ``-o``).
    prefix : str
        The frames' file name prefix.
    args : argparse.Namespace
        ``format``, ``jobs``, ``force``, ``quiet``; optionally ``threads``, ``scheduler``, ``surface``,
        ``plate``, ``bed`` and ``gap``.
    txn : bipcad.io.transactions.Transaction

    Returns
    -------
    dict : the manifest, with ``files`` (T paths) and ``manifest`` (its path)
    """
    from bipcad.export.frames import export_frames

    if args.jobs < 1:
        raise InvalidParameter(f"--jobs {args.jobs}: give at least 1")
    kw = dict(fmt=args.format, prefix=prefix, jobs=args.jobs, force=args.force, progress=not args.quiet,
              transaction=txn, threads=getattr(args, "threads", None), surface=getattr(args, "surface", False))
    if getattr(args, "plate", None):
        kw.update(plate=args.plate, bed=args.bed, gap=args.gap)
    address = getattr(args, "scheduler", None)
    if not address:
        return export_frames(morph, times, outdir, **kw)
    from distributed import Client

    try:
        client = Client(address, timeout="10s")
    except OSError as exc:  # TimeoutError included
        raise BipcadError(f"--scheduler {address}: no Dask scheduler answered ({exc}); start one "
                          f"(dask scheduler, then dask worker ADDRESS) or check the address") from None
    with client:
        return export_frames(morph, times, outdir, **dict(kw, jobs=1), executor=client)


def write_views(morph, glb=None, html=None, sheet=None, times=None, txn=None, volumes=None) -> list[tuple[str, str]]:
    """The glTF animation, the HTML viewer and the keyframe sheet, each when asked for
    (staged in ``txn``: in place only when the whole run commits).

    Parameters
    ----------
    morph : BIP, PiecewiseBIP or Assembly
    glb, html, sheet : str, optional
        Where to write each view (``--glb``, ``--html``, ``--sheet``).
    times : (T,) float, optional
        The frames' ``t``: the sheet shows them when ``2 <= T <= 9``, else five evenly.
    txn : bipcad.io.transactions.Transaction, optional
    volumes : (t, volume), optional
        Exact frames' volumes for the sheet's chart (:func:`sheet_volumes`).

    Returns
    -------
    list of (kind, absolute path) : one per view written, ``kind`` ``glTF``, ``viewer`` or ``sheet``
    """
    import warnings

    def where(path):
        return txn.stage(path) if txn is not None else path

    out = []
    if glb:
        from bipcad.export.gltf import write_glb

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            write_glb(morph, where(glb))
        for w in caught:
            print(f"note: {w.message}")
        out.append(("glTF", os.path.abspath(glb)))
    if html:
        from bipcad.export.viewer import write_html

        write_html(morph, where(html))
        out.append(("viewer", os.path.abspath(html)))
    if sheet:
        from bipcad.export.sheet import write_sheet

        write_sheet(morph, where(sheet), times=times if times is not None and 2 <= len(times) <= 9 else None,
                    volumes=volumes)
        out.append(("sheet", os.path.abspath(sheet)))
    return out
