"""Every path a ``bipcad morph`` run writes, checked before anything is built or written
(folders, endings, files that would be overwritten, the disk's room for the frames),
and the folders locked for the run."""
from __future__ import annotations

import os

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.io.transactions import check_folder, check_target
from bipcad.io.registry import plugin
from bipcad.cli.wording import count, size

__all__ = ["VIEWS", "FILES", "check_before_building", "check_plate_flags", "check_scheduler", "check_files", "scad_demo", "check_space",
           "take_folders"]


#: the views a run may write: (flag, args attribute, endings, what it is)
VIEWS = (("--glb", "glb", (".glb",), "a binary glTF"), ("--html", "html", (".html", ".htm"), "an HTML page"),
         ("--sheet", "sheet", (".png",), "a PNG image"))
#: every single file a run may write, the views first: (flag, args attribute, endings, what it is)
FILES = (*VIEWS, ("--save", "save", (".bip", ".npz"), "a saved BIP"),
         ("--scad", "scad", (".scad",), "an OpenSCAD library"),
         ("--plate", "plate", (".3mf", ".stl"), "a build plate (.3mf or .stl)"))

#: bytes per triangle of a frame file, about: binary STL 50; 3MF (deflated XML) and STEP more
_BYTES_PER_TRIANGLE = {"stl": 50, "3mf": 60, "step": 400}


def check_before_building(args, times) -> None:
    """The flags' mistakes and every output path (folders, endings, files that would be
    overwritten), before anything is built or written; ``--jobs`` capped at what helps.

    Parameters
    ----------
    args : argparse.Namespace
        ``bipcad morph``'s, after :func:`bipcad.cli.morph.frame_outputs`.
    times : (T,) float
    """
    if args.jobs < 1:
        raise InvalidParameter(f"--jobs {args.jobs}: give at least 1")
    check_plate_flags(args)
    if not getattr(args, "frames", True):  # only --glb / --html / --sheet / --save / --scad / --plate
        check_files(args)
        return
    _check_frame_names(args, times)
    check_files(args)
    _check_frames_free(args, times)
    threads = getattr(args, "threads", None)
    if threads is not None and threads < 1:
        raise InvalidParameter(f"--threads {threads}: give at least 1")
    if getattr(args, "scheduler", None):
        if args.jobs not in (None, 1):
            raise InvalidParameter("--jobs and --scheduler: give one (a cluster's workers are its own)")
        check_scheduler(args.scheduler)
        return
    cores = os.cpu_count() or 1
    if args.jobs > min(len(times), cores):
        capped = max(1, min(len(times), cores))
        print(f"note: --jobs {args.jobs} capped at {capped} ({count(len(times), 'frame')}, "
              f"{count(cores, 'core')})")
        args.jobs = capped


def check_plate_flags(args) -> None:
    """``--bed`` and ``--gap`` come with ``--plate``; a plate is of solids (no ``--surface``), and
    neither it nor a further plate of its name (``FILE-2.3mf``) is there without ``--force``.

    Parameters
    ----------
    args : argparse.Namespace
        ``plate``, ``bed``, ``gap``, ``surface``, ``force``; ``bed`` and ``gap`` get their defaults.
    """
    from bipcad.export.plate import DEFAULT_BED, DEFAULT_GAP, PlateSpec, refuse_existing

    plate = getattr(args, "plate", None)
    for flag, key in (("--bed", "bed"), ("--gap", "gap")):
        if getattr(args, key, None) is not None and not plate:
            raise InvalidParameter(f"{flag} shapes the build plate, and this run writes none; add --plate FILE.3mf "
                                   f"(or FILE.stl), or leave {flag} out")
    if not plate:
        return
    if getattr(args, "surface", False):
        raise InvalidParameter("--plate lays out printable solids; --surface writes the AGREL display surface, "
                               "which is not one: leave --surface out")
    args.bed = DEFAULT_BED if getattr(args, "bed", None) is None else args.bed
    args.gap = DEFAULT_GAP if getattr(args, "gap", None) is None else args.gap
    check_target(plate, "--plate", args.force, (".3mf", ".stl"), "a build plate (.3mf or .stl)")
    refuse_existing(PlateSpec.of(plate, args.bed, args.gap), args.force)


def check_scheduler(address: str) -> None:
    """``--scheduler`` is a Dask scheduler's address (``tcp://host:8786``), refused in one line
    before anything is built; whether a scheduler answers there is seen when it is reached.

    Parameters
    ----------
    address : str
    """
    try:
        from distributed.comm.addressing import get_address_host_port, normalize_address, parse_address
    except ImportError:  # reported where the cluster is reached
        return
    try:
        normal = normalize_address(address)
        if parse_address(normal)[0] in ("tcp", "tls", "ws", "wss"):
            get_address_host_port(normal)
    except (ValueError, TypeError) as exc:
        raise InvalidParameter(f"--scheduler {address!r}: not a Dask scheduler's address ({exc}); give one "
                               f"like tcp://192.168.1.5:8786") from None


def _check_frame_names(args, times) -> None:
    """``--prefix`` is a name, ``-o`` a folder, and the frames' names fit a file system."""
    from bipcad.export.frames import frame_name

    if not args.prefix or os.sep in args.prefix or "/" in args.prefix or args.prefix.startswith("."):
        raise InvalidParameter(f"--prefix {args.prefix!r}: a file name prefix, not a path or a hidden name "
                               f"(-o sets the folder)")
    if not args.output.strip():
        raise InvalidParameter(f"-o {args.output!r}: give a folder for the frames (e.g. -o frames)")
    check_folder(args.output, "-o")
    lengths = [len(frame_name(args.prefix, len(times) - 1, float(t), args.format).encode()) for t in times]
    longest = max(lengths)
    worst = float(times[lengths.index(longest)])
    if longest - len(args.prefix.encode()) > 255 - 16 - 8:  # t's own digits fill the name: -t is wrong
        raise InvalidParameter(f"-t {worst:g}: a t this far out gives a frame name of {longest} characters "
                               f"(it carries t to 4 decimals); t runs over the morph's domain, [0, 1] for the "
                               f"default Bezier basis")
    if longest > 255 - 16:  # the file system's limit on a name, less room for a temporary's suffix
        raise InvalidParameter(f"--prefix {args.prefix[:20]}...: the frame names would be {longest} characters, "
                               f"longer than file systems take (255); give a shorter prefix")


def _check_frames_free(args, times) -> None:
    """No frame (nor the manifest) is there without ``--force``, and no other output
    file is named like a frame in the frames' folder."""
    from bipcad.export.frames import frame_name, manifest_name

    if not args.force:
        names = [frame_name(args.prefix, i, float(t), args.format) for i, t in enumerate(times)]
        for name in (*names, manifest_name(args.prefix)):
            if os.path.lexists(os.path.join(args.output, name)):
                raise BipcadError(f"{os.path.join(args.output, name)} already exists; pass --force to overwrite")
    for flag, key, _, _ in FILES:
        path = getattr(args, key, None)
        if path and os.path.dirname(os.path.abspath(path)) == os.path.abspath(args.output) and \
                os.path.basename(path).startswith(args.prefix + "_"):
            raise InvalidParameter(f"{flag} {path}: its name looks like a frame's ({args.prefix}_...); name it "
                                   f"otherwise")


def scad_demo(path: str) -> str:
    """The demo file ``--scad LIB.scad`` writes beside the library: ``LIB-demo.scad``.

    Parameters
    ----------
    path : str
        The library's path.

    Returns
    -------
    str
    """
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


def check_files(args) -> None:
    """The output files (``--glb`` ... ``--scad``, and the library's demo beside it): writable,
    the right ending, not there without ``--force``, each its own.

    Parameters
    ----------
    args : argparse.Namespace
        ``bipcad morph``'s: the attributes of :data:`FILES`, ``scad_module``, ``force``.
    """
    _check_scad_module(args)
    seen = {}
    files = [(flag, getattr(args, key, None), ends, what) for flag, key, ends, what in FILES]
    if getattr(args, "scad", None) and args.scad.lower().endswith(".scad"):
        files.append(("--scad", scad_demo(args.scad), (".scad",), "the OpenSCAD library's demo"))
    for flag, path, ends, what in files:
        if not path:
            continue
        check_target(path, flag, args.force, ends, what)
        other = seen.setdefault(os.path.abspath(path), flag)
        if other != flag:
            raise InvalidParameter(f"{flag} {path}: {other} writes the same file; give each its own name")


def check_space(bip, times, args) -> None:
    """The frames of a BIP (their triangle count is the BIP's) fit on the output's disk.

    Parameters
    ----------
    bip : BIP or PiecewiseBIP
        Its frames are its own meshes (convex controls, or ``--surface``).
    times : (T,) float
    args : argparse.Namespace
        ``output`` (the folder) and ``format``.
    """
    import shutil

    pieces = getattr(bip, "pieces", [bip])
    triangles = max(len(p._triangles) for p in pieces)
    need = len(times) * (84 + _BYTES_PER_TRIANGLE.get(args.format, 50) * triangles)
    try:
        free = shutil.disk_usage(args.output).free
    except OSError:
        return
    if need > free:
        raise BipcadError(f"-o {args.output}: {count(len(times), 'frame')} of about {triangles:,} triangles need "
                          f"about {size(need)}, and only {size(free)} is free there; free some space, write "
                          f"fewer frames (-t) or choose another folder")


def take_folders(txn, args) -> None:
    """Lock every folder the run writes in (the frames' first), before the work.

    Parameters
    ----------
    txn : bipcad.io.transactions.Transaction
    args : argparse.Namespace
        ``frames``, ``output`` and the attributes of :data:`FILES`.
    """
    if getattr(args, "frames", True):
        txn.folder(args.output)
    for _, key, _, _ in FILES:
        path = getattr(args, key, None)
        if path:
            txn.folder(os.path.dirname(os.path.abspath(path)))
