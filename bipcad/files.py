"""Writing files so that a failure never leaves a partial one behind."""
from __future__ import annotations

import os
import tempfile

__all__ = ["write_atomically"]


def write_atomically(path, data: bytes | str) -> str:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then
    rename it into place: readers see the old file or the whole new one, never half.

    Returns
    -------
    path : str
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
