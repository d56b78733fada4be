"""``bipcad verify``: each frame of the exact morph against an independent Minkowski
engine, as a table, ``--json`` (stdout) and/or ``--junit FILE``.

The command's module; the frame checks it runs are the stage :mod:`bipcad.verify`'s
(imported absolutely, so the two names never clash).
"""
from __future__ import annotations

import os

import numpy as np

from bipcad.core.errors import InvalidParameter
from bipcad.io.transactions import check_target
from bipcad.cli.controls import build_bip
from bipcad.cli.modelfile import is_model, load_assembly, read_model
from bipcad.cli.parser import parse_times
from bipcad.cli.wording import count

__all__ = ["cmd_verify", "junit_xml"]


def cmd_verify(args) -> int:
    """``bipcad verify``: exit status 1 when a frame is past the relative tolerance
    (``--rel-tol``, old name ``--tolerance``).

    Parameters
    ----------
    args : argparse.Namespace
        As :func:`bipcad.cli.parser.build_parser` gives for ``verify``.

    Returns
    -------
    int : 0 when every frame passes, 1 when one does not
    """
    times = parse_times(args.t)
    _check_args(args)
    say = (lambda *a, **k: None) if args.json else print  # --json: stdout holds only the JSON document
    if args.engine == "openscad":
        from bipcad.verify import reference

        reference.openscad_binary()
    morph = _build_morph(args, times, say)
    rows = _check_frames(morph, times, args, say)
    failed = [r for r in rows if not r.passed(args.rel_tol)]
    say(f"hausdorff and support errors are relative to the bounding-box diagonal; tolerance {args.rel_tol:g}")
    if args.junit:
        from bipcad.io.transactions import write_atomically

        os.makedirs(os.path.dirname(os.path.abspath(args.junit)), exist_ok=True)
        write_atomically(args.junit, junit_xml(args, rows))
        say(f"wrote the JUnit XML report {args.junit} ({count(len(rows), 'testcase')}, "
            f"{count(len(failed), 'failure')})")
    if args.json:
        import json

        doc = {"command": "bipcad verify", "controls": list(args.controls), "engine": args.engine,
               "tolerance": args.rel_tol, "samples": args.samples, "passed": not failed,
               "failures": len(failed), "frames": [r.as_dict(args.rel_tol) for r in rows]}
        print(json.dumps(doc, indent=2, allow_nan=False))
    if failed:
        say(f"{len(failed)} of {len(times)} frames differ from the reference beyond the tolerance")
        for r in failed:
            say(r.report(args.rel_tol))
        return 1
    return 0


def _check_args(args) -> None:
    """``--samples``, ``--rel-tol`` and the ``--junit`` file, before any work (its place, its
    ending, not overwritten without ``--force``)."""
    if args.samples < 1:
        raise InvalidParameter(f"--samples {args.samples}: give at least 1 (default 4000)")
    if not (np.isfinite(args.rel_tol) and args.rel_tol >= 0):
        raise InvalidParameter(f"--tolerance {args.rel_tol}: give a finite tolerance of 0 or more (e.g. 1e-6)")
    if args.junit:
        check_target(args.junit, "--junit", args.force, (".xml",), "a JUnit XML file")


def _build_morph(args, times, say):
    """The exact morph checked: a model file's Assembly, else the ExactBIP of the controls'
    BIP; every ``t`` is checked against its domain before the exact build."""
    if len(args.controls) == 1 and is_model(args.controls[0]) and read_model(args.controls[0]).kind == "assembly":
        morph = load_assembly(read_model(args.controls[0]))
        for t in times:
            morph.local_times(float(t))
        say(f"{morph!r}, built in {morph.build_seconds:.3f} s; reference: {args.engine} (the union of the parts' "
            f"sums)")
        return morph
    from bipcad.exact.exact_bip import ExactBIP

    bip = build_bip(args)
    for t in times:
        bip.weights(float(t))
    morph = ExactBIP.build(bip.controls, bip.basis)
    say(f"{morph!r}, built in {morph.build_seconds:.3f} s; reference: {args.engine}")
    return morph


def _check_frames(morph, times, args, say) -> list:
    """One :class:`bipcad.verify.checks.FrameCheck` per ``t``, each a row of the table."""
    from bipcad.verify.regression import check_against_minkowski

    say(f"{'t':>7} {'volume':>14} {'reference':>14} {'rel.diff':>9} {'hausdorff':>9} {'support':>9} "
        f"{'ours s':>8} {'ref s':>8}  ok")
    rows = []
    for t in times:
        (row,) = check_against_minkowski(morph, float(t), args.engine, args.rel_tol, samples=args.samples)
        rows.append(row)
        m = row.measures()
        say(f"{row.t:7.4f} {row.volume:14.8g} {row.reference_volume:14.8g} {m['volume']:9.1e} "
            f"{m['hausdorff']:9.1e} {m['support']:9.1e} {row.seconds:8.3f} {row.reference_seconds:8.3f}  "
            f"{'yes' if row.passed(args.rel_tol) else 'NO'}", flush=True)
    return rows


def junit_xml(args, rows) -> str:
    """``bipcad verify --junit``: a JUnit XML report, one testcase per ``t``; a failure holds
    the frame's diff (:meth:`bipcad.verify.checks.FrameCheck.report`).

    Parameters
    ----------
    args : argparse.Namespace
        ``verify``'s: ``controls``, ``engine``, ``rel_tol``, ``samples``.
    rows : list of (T,) FrameCheck
        One per ``t``, in order.

    Returns
    -------
    str : the XML document
    """
    import datetime
    import xml.etree.ElementTree as ET

    from bipcad.core.version import __version__

    failed = [r for r in rows if not r.passed(args.rel_tol)]
    total = sum(r.seconds + r.reference_seconds for r in rows)
    suite_name = f"bipcad verify {' '.join(args.controls)}"
    suites = ET.Element("testsuites", name="bipcad verify", tests=str(len(rows)), failures=str(len(failed)),
                        errors="0", time=f"{total:.3f}")
    suite = ET.SubElement(suites, "testsuite", name=suite_name, tests=str(len(rows)), failures=str(len(failed)),
                          errors="0", skipped="0", time=f"{total:.3f}",
                          timestamp=datetime.datetime.now().replace(microsecond=0).isoformat())
    props = ET.SubElement(suite, "properties")
    for name, value in (("bipcad", __version__), ("engine", args.engine), ("tolerance", f"{args.rel_tol:g}"),
                        ("samples", str(args.samples)), ("controls", " ".join(args.controls))):
        ET.SubElement(props, "property", name=name, value=value)
    for r in rows:
        case = ET.SubElement(suite, "testcase", classname=f"bipcad.verify.{args.engine}", name=f"t={r.t:.4f}",
                             time=f"{r.seconds + r.reference_seconds:.3f}")
        report = r.report(args.rel_tol)
        if not r.passed(args.rel_tol):
            fail = ET.SubElement(case, "failure", type="AssertionError", message=report.splitlines()[0] + " " +
                                 ", ".join(f"{k} {v:.2e}" for k, v in r.measures().items()
                                           if k in r.failures(args.rel_tol)))
            fail.text = report
        ET.SubElement(case, "system-out").text = report
    ET.indent(suites)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(suites, encoding="unicode") + "\n"
