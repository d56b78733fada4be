"""Bounds on what bipcad reads: regular files only, of a bounded size, archives
whose members inflate to a bounded size, and numbers within a range.

A FIFO given as a control blocks a read for ever, ``/dev/zero`` never ends, and a
5 MB zip of 5 GB of zeros inflates to 5 GB: each is refused here, in one line that
names the file, before it is read (or, for an archive, while it inflates). The
bounds are module constants, so that a caller (or a test) can raise or lower them.
"""
from __future__ import annotations

import os
import stat

import numpy as np

from bipcad.core.errors import BipcadError

__all__ = ["MAX_COORDINATE", "MIN_SIZE", "SCALE_RANGE", "MAX_MESH_BYTES", "MAX_OFFSETS_BYTES", "MAX_INFLATED_BYTES",
           "MAX_PLACED_TRIANGLES", "regular_file", "read_bounded", "inflated", "within_range"]

#: The largest coordinate (or offset) taken: the norms of cross products of coordinates (their
#: fourth powers, squared lengths of normals) stay finite; a cube at 1e99 overflowed in them.
MAX_COORDINATE = 1e75
#: The smallest size (bounding-box diagonal) of a mesh taken: 32-bit floats keep all their digits
#: above 1e-31 (their smallest normal number over their precision), and the cube of a size (a
#: volume) and the tolerances' products stay normal 64-bit floats.
MIN_SIZE = 1e-30
#: The scale factors taken (a turn's ``scale``): a unit control stays within :data:`MAX_COORDINATE`
#: and above sizes that float precision can still tell apart.
SCALE_RANGE = (1e-30, 1e30)
#: The largest control mesh file read (bytes): 1 GiB, some 20 million triangles of binary STL.
MAX_MESH_BYTES = 1 << 30
#: The largest offsets file read (bytes): the viewer writes some 100 bytes a control.
MAX_OFFSETS_BYTES = 16 << 20
#: The most one archive's members (a ``.bip``, a ``.3mf``) may inflate to, in all (bytes).
MAX_INFLATED_BYTES = 2 << 30
#: The most triangles (and the most vertices) a 3MF build may place, its components' repeats counted
#: (a few objects placed by nested components can place billions): 50 million, what 2 GiB of 3MF
#: triangles hold.
MAX_PLACED_TRIANGLES = 50_000_000
_CHUNK = 1 << 20
_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))


def within_range(vertices: np.ndarray, where: str, error=BipcadError) -> None:
    """Refuse, in one line naming ``where`` and the range, a mesh with a coordinate beyond
    +-:data:`MAX_COORDINATE` or a size (bounding-box diagonal) below :data:`MIN_SIZE`.

    Parameters
    ----------
    vertices : (n, 3) float, finite
    where : str
        The message's prefix (``"cube.obj: "``).
    error : type
        The :class:`~bipcad.core.errors.BipcadError` subclass to raise.
    """
    if len(vertices) == 0:
        return
    far = np.abs(vertices).max(axis=1)
    if far.max() > MAX_COORDINATE:
        i = int(np.argmax(far > MAX_COORDINATE))
        raise error(f"{where}vertex {i} has a coordinate of {float(far[i]):g}, outside the +-{MAX_COORDINATE:g} "
                    f"bipcad takes; scale the model down (change its units)")
    size = float(np.linalg.norm(np.ptp(vertices, axis=0)))  # coordinates within range: no overflow
    if size < MIN_SIZE:
        raise error(f"{where}the mesh is {size:g} across, below the {MIN_SIZE:g} bipcad takes (a size "
                    f"float precision cannot tell apart from zero); scale the model up (change its units)")


def _kind(mode: int) -> str:
    return next((what for test, what in _KINDS if test(mode)), "not a regular file")


def _size(n: int) -> str:
    """A byte count in words: ``"16 MiB (16,777,216 bytes)"``."""
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            return f"{n / (1 << shift):.3g} {unit} ({n:,} bytes)"
    return f"{n:,} bytes"


def regular_file(path, what: str, error=BipcadError) -> os.stat_result:
    """The status of ``path``, once it is known to be a regular file (``os.stat``, which
    opens nothing: a FIFO is refused before anything waits on it).

    Parameters
    ----------
    path : str or PathLike
    what : str
        What the file should be, for the message (``"a mesh file"``).
    error : type
        The :class:`~bipcad.core.errors.BipcadError` subclass to raise.
    """
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except OSError as exc:
        raise error(f"{path}: the file cannot be read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: is {_kind(st.st_mode)}, not {what}; give a regular file")
    return st


def read_bounded(path, limit: int, what: str, error=BipcadError) -> bytes:
    """The bytes of the regular file ``path``, refused (one line naming the file and
    the bound) where it is not a regular file or holds more than ``limit`` bytes.

    Parameters
    ----------
    path : str or PathLike
    limit : int
        Bytes (one of this module's constants).
    what : str
        What the file should be, for the messages (``"an offsets file"``).
    error : type
        The :class:`~bipcad.core.errors.BipcadError` subclass to raise.
    """
    path = os.fspath(path)
    regular_file(path, what, error)
    try:  # O_NONBLOCK: a FIFO put in its place since the stat does not block the open
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as exc:
        raise error(f"{path}: the file cannot be read ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{path}: is {_kind(st.st_mode)}, not {what}; give a regular file")
        if st.st_size > limit:
            raise error(_too_big(path, what, st.st_size, limit))
        parts, total, want = [], 0, st.st_size + 1  # its size, then (a file that grows) a chunk at a time
        while chunk := fh.read(min(want, limit + 1 - total)):
            parts.append(chunk)
            total += len(chunk)
            if total > limit:
                raise error(_too_big(path, what, total, limit))
            want = _CHUNK
    return b"".join(parts)


def _too_big(path: str, what: str, size: int, limit: int) -> str:
    return (f"{path}: {_size(size)}, more than the {_size(limit)} bipcad reads as {what}; "
            f"give a smaller file")


def inflated(archive, path, error=BipcadError, keep=True):
    """The members of an open ``zipfile.ZipFile``, inflated in chunks, one at a time:
    refused where their declared sizes (before anything inflates) or the bytes they
    inflate to (while they inflate) pass :data:`MAX_INFLATED_BYTES` in all.

    Parameters
    ----------
    archive : zipfile.ZipFile
    path : str or PathLike
        The archive's file, for the message.
    error : type
        The :class:`~bipcad.core.errors.BipcadError` subclass to raise.
    keep : bool or callable
        False: inflate only to count (the caller reads the archive again); each
        member's bytes are then ``b""``. A callable of the member's name: keep
        the members it is true of (the others are inflated only to count).

    Yields
    ------
    (str, bytes) : each member's name and bytes
    """
    limit, path = MAX_INFLATED_BYTES, os.fspath(path)
    members = archive.infolist()
    declared = sum(max(0, info.file_size) for info in members)
    if declared > limit:
        raise error(_bomb(path, f"its members declare {_size(declared)} inflated", limit))
    total = 0
    for info in members:
        parts, want = [], keep(info.filename) if callable(keep) else keep
        with archive.open(info) as fh:
            while chunk := fh.read(_CHUNK):
                total += len(chunk)
                if total > limit:
                    raise error(_bomb(path, "its members inflate to more than they declare", limit))
                if want:
                    parts.append(chunk)
        yield info.filename, b"".join(parts)


def _bomb(path: str, what: str, limit: int) -> str:
    return (f"{path}: {what}; bipcad inflates at most {_size(limit)} from one archive: a damaged or hostile "
            f"file (a zip bomb), or, if it is sound, one to read with bipcad.io.limits.MAX_INFLATED_BYTES raised")
