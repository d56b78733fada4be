"""Writing files so that a failure never leaves a partial one behind."""
from __future__ import annotations

import os
import tempfile

__all__ = ["write_atomically", "temporary_beside", "as_new_file"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def as_new_file(fd: int) -> None:
    """Give a temporary file (``mkstemp`` makes them 0600) the permissions an
    ordinary new file gets, 0666 less the umask, before it is renamed into place."""
    os.fchmod(fd, 0o666 & ~_umask())


def temporary_beside(folder: str, name: str) -> tuple[int, str]:
    """A temporary file in ``folder`` for what will become ``name``: ``(fd, path)``,
    hidden (``.name.…part``) and with ordinary file permissions."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".part")
    as_new_file(fd)
    return fd, tmp


def write_atomically(path, data: bytes | str) -> str:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then
    rename it into place: readers see the old file or the whole new one, never half.

    Returns
    -------
    path : str
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = temporary_beside(folder, os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
