"""The ``bipcad`` program: its arguments parsed, the command run, and every way a run
can end said in one line.

A user's mistake (a missing file, a bad mesh, a bad ``-t``) prints one line
``bipcad: error: ...`` and exits with status 2; no traceback. A signal ends the
run with status ``128 + signal``, saying whether the outputs were written.
"""
from __future__ import annotations

import sys

from bipcad.core.errors import BipcadError
from bipcad.io.transactions import Transaction, user_paths
from bipcad.cli import modelfile
from bipcad.cli.verify import cmd_verify
from bipcad.cli.demo import cmd_demo
from bipcad.cli.edit import cmd_edit
from bipcad.cli.info import cmd_info
from bipcad.cli.interrupts import Stopped, stopping_on_signals
from bipcad.cli.morph import cmd_morph
from bipcad.cli.parser import build_parser

__all__ = ["main"]

#: each command's function, by the name :func:`bipcad.cli.parser.build_parser` gives it
COMMANDS = {"morph": cmd_morph, "verify": cmd_verify, "info": cmd_info, "edit": cmd_edit, "demo": cmd_demo}


def main(argv=None) -> int:
    """The ``bipcad`` command (``bipcad.cli:main``, ``python -m bipcad``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``bipcad`` (default ``sys.argv[1:]``).

    Returns
    -------
    int : the exit status: 0, 1 (``verify``: a frame past the tolerance), 2 (a mistake or
        an error, said in one line on stderr) or ``128 + signal`` (stopped by a signal)
    """
    import warnings

    with warnings.catch_warnings():  # restores Python's own format when main returns
        warnings.showwarning = _show_warning
        return _run(argv)


def _run(argv) -> int:
    """Parse, run the command, and turn what ends it into a status and one line."""
    import signal

    args = build_parser().parse_args(argv)
    earlier = {id(t) for t in Transaction.recent}  # an in-process caller's earlier runs
    limit = modelfile.MAX_TRIANGLES
    if getattr(args, "max_triangles", None):
        modelfile.MAX_TRIANGLES = args.max_triangles
    try:
        with stopping_on_signals():
            return COMMANDS[args.command](args)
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


def _plain(text: str) -> str:
    """An error message as a user reads it: the user's paths (not staging or ``.part``
    files), plain numbers (not ``np.float64(0.5)``), one line."""
    import re

    text = user_paths(text)
    text = re.sub(r"np\.(?:float|int|uint)\d*\(([^()]*)\)", r"\1", text)
    return " ".join(text.split())


def _os_error(exc: OSError) -> str:
    """An OSError as one line: the path(s), the system's words, and what to do."""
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
