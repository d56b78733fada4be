"""Writing files so that a failure never leaves a partial one behind.

* :func:`write_atomically` / :func:`write_with`: one file through a temporary
  beside it, flushed to disk (``fsync``) and renamed over the target; a failure
  (a full disk, a signal) leaves the old file, if any, as it was.
* :class:`Transaction`: several files in several folders as one change. Every
  folder is locked (``.bipcad.lock``, created exclusively, held with ``flock``
  so that a killed owner releases it; a killed owner's file is removed and made
  anew, never written into; a link, a FIFO or a folder there is refused; a
  lock whose owner died but left processes holding it is taken over: see
  :mod:`bipcad.io.locks`), every
  output is written into a private staging folder beside its target
  (``.bipcad-staging-PID-sSTART-XXXX``: the owner's pid and start time), and
  :meth:`Transaction.commit` moves them all into place at the end (signals
  held off meanwhile; a failing move puts back what it replaced).
  :meth:`Transaction.abort` removes every staged file. A later transaction in
  the same folder removes staging left by a killed run whose process is gone.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import tempfile

from bipcad.core.errors import BipcadError
from bipcad.io.locks import LOCK_NAME, Busy, _alive, release_lock, take_lock

__all__ = ["write_atomically", "write_with", "temporary_beside", "as_new_file", "Transaction", "Busy",
           "check_target", "check_folder", "LOCK_NAME", "STAGING_PREFIX", "user_paths", "fsync_folder"]

STAGING_PREFIX = ".bipcad-staging-"
#: ``.bipcad-staging-<pid>-s<start>-<random>``: the owner's pid and its start time (a reused pid
#: is told from the owner; ``-s<start>`` is absent where the system does not tell it)
_STAGING = re.compile(re.escape(STAGING_PREFIX) + r"(\d+)-(?:s(\d+)-)?")
_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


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


def fsync_folder(folder: str) -> None:
    """Make a rename in ``folder`` durable (best effort: some file systems refuse)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_with(path, writer) -> str:
    """Call ``writer(fh)`` on a temporary file beside ``path``, flush it to disk, then
    rename it over ``path``. On any failure the temporary file is removed and an
    existing ``path`` is left untouched; an ``OSError`` names ``path`` (not the
    temporary file).

    Returns
    -------
    path : str
    """
    path = os.fspath(path)
    real = os.path.realpath(path) if os.path.islink(path) else path  # a link: write the file it names
    folder = os.path.dirname(os.path.abspath(real))
    try:
        fd, tmp = temporary_beside(folder, os.path.basename(real))
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, path) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, real)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError) and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror, path) from None
        raise
    fsync_folder(folder)
    return path


def write_atomically(path, data: bytes | str) -> str:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then
    rename it into place: readers see the old file or the whole new one, never half.

    Returns
    -------
    path : str
    """
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    return write_with(path, lambda fh: fh.write(raw))


# ------------------------------------------------------------------ checks
def _first_existing(path: str) -> str:
    p = os.path.abspath(path)
    while not os.path.lexists(p):
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    return p


def _where(flag: str | None, path: str) -> str:
    return f"{flag} {path}" if flag else path


def check_folder(path, flag: str | None = None) -> None:
    """``path`` is, or can be made, a folder we can write in (nothing is created)."""
    path = os.fspath(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise BipcadError(f"{_where(flag, path)}: is a file, not a folder; give a folder for the output "
                          f"(it is created if missing)")
    base = _first_existing(path)
    if not os.path.isdir(base):
        raise BipcadError(f"{_where(flag, path)}: {base} is a file, not a folder; choose another output folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise BipcadError(f"{_where(flag, path)}: cannot write in {base} (permission denied); choose a folder "
                          f"you can write in")


def check_target(path, flag: str | None = None, force: bool = False, endings=None, what: str = "") -> None:
    """An output file that can be written: the right ending, not a folder, its folder
    possible, not there already unless ``force`` (nothing is created)."""
    path = os.fspath(path)
    if endings and not path.lower().endswith(tuple(endings)):
        raise BipcadError(f"{_where(flag, path)}: it writes {what or 'a ' + endings[0] + ' file'}; give a file "
                          f"name ending in {endings[0]}")
    if os.path.isdir(path):
        raise BipcadError(f"{_where(flag, path)}: is a folder; give a file name")
    base = _first_existing(os.path.dirname(os.path.abspath(path)))
    if not os.path.isdir(base):
        raise BipcadError(f"{_where(flag, path)}: {base} is a file, not a folder; choose another place for it")
    if not os.access(base, os.W_OK | os.X_OK):
        raise BipcadError(f"{_where(flag, path)}: cannot write in {base} (permission denied); choose a folder "
                          f"you can write in")
    if os.path.lexists(path) and not force:
        raise BipcadError(f"{path} already exists; pass --force to overwrite")


# ------------------------------------------------------------- transaction
class _HeldSignals:
    """Hold SIGINT, SIGTERM and SIGHUP off while files are moved (delivered after)."""

    def __enter__(self):
        try:
            self.old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        except (AttributeError, ValueError, OSError):
            self.old = None
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self.old)
        return False


def _start_time(pid: int) -> str:
    """The start time of process ``pid`` in clock ticks since boot (Linux's ``/proc``), or ''
    where it cannot be read: with the pid, it names one process (a pid is reused)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().rpartition(b")")[2].split()
        return fields[19].decode("ascii") if len(fields) > 19 and fields[19].isdigit() else ""
    except OSError:
        return ""


def _staging_prefix() -> str:
    """This run's staging folders' prefix: its pid, and its start time where known."""
    start = _start_time(os.getpid())
    return f"{STAGING_PREFIX}{os.getpid()}-" + (f"s{start}-" if start else "")


def _owner_alive(pid: int, start: str | None) -> bool:
    """The run that made a staging folder is alive: its pid is, and (where the name has it)
    that pid's process started when the owner did (not a later process given its pid)."""
    if not _alive(pid):
        return False
    now = _start_time(pid) if start else ""
    return not now or now == start


def remove_stale(folder: str) -> list[str]:
    """Remove the staging folders in ``folder`` whose owner process is gone; returns them."""
    gone = []
    try:
        names = os.listdir(folder)
    except OSError:
        return gone
    for name in names:
        m = _STAGING.match(name)
        if m and not _owner_alive(int(m.group(1)), m.group(2)):
            shutil.rmtree(os.path.join(folder, name), ignore_errors=True)
            gone.append(os.path.join(folder, name))
    return gone


class Transaction:
    """Files in several folders written as one change (see the module's docstring).

    ``with Transaction(force) as txn:`` then ``staged = txn.stage(target)`` for
    each output (write there), ``txn.remove(path)`` for a file the change
    deletes, and ``txn.commit()``; leaving the block without a commit aborts.

    Attributes
    ----------
    targets : dict
        Target path -> staged path.
    stale : list of str
        Staging folders of killed runs removed on the way.
    removed : list of str
        After :meth:`commit`: the files given to :meth:`remove` that it deleted.
    """

    recent: list["Transaction"] = []  # for error messages: staged paths back to the user's

    def __init__(self, force: bool = False):
        self.force = force
        self.targets: dict[str, str] = {}
        self.folders: dict[str, str] = {}  # folder -> its staging folder
        self.stale: list[str] = []
        self._locks: list[tuple[str, int]] = []
        self._made: list[str] = []
        self._remove: list[str] = []
        self.removed: list[str] = []  # the files given to remove() that the commit deleted
        self._keep: set[str] = set()  # staging folders holding the only copy of a file (a failed undo)
        self.committed = False
        self.closed = False
        Transaction.recent = [t for t in Transaction.recent if not t.closed][-8:] + [self]

    # -------------------------------------------------------------- begin
    def folder(self, folder) -> str:
        """Take ``folder`` in: created if missing (removed again on abort), locked,
        stale staging removed. Returns its staging folder."""
        folder = os.path.abspath(os.fspath(folder))
        if folder in self.folders:
            return self.folders[folder]
        with _HeldSignals():  # a signal now would leave a lock or a staging folder unrecorded
            self._make(folder)
            self._lock(folder)
            self.stale += remove_stale(folder)
            stage = tempfile.mkdtemp(prefix=_staging_prefix(), dir=folder)
            self.folders[folder] = stage
        return stage

    def _make(self, folder: str) -> None:
        missing = []
        p = folder
        while not os.path.isdir(p):
            if os.path.lexists(p):
                raise BipcadError(f"{p} is a file, not a folder; choose another output folder")
            missing.append(p)
            p = os.path.dirname(p)
        for p in reversed(missing):
            try:
                os.mkdir(p)
                self._made.append(p)
            except FileExistsError:
                pass

    def _lock(self, folder: str) -> None:
        self._locks.append(take_lock(folder))

    def stage(self, path) -> str:
        """Where to write what becomes ``path`` at :meth:`commit`."""
        path = os.path.abspath(os.fspath(path))
        if os.path.islink(path):  # a link: the file it names is what changes
            path = os.path.realpath(path)
        if path not in self.targets:
            stage = self.folder(os.path.dirname(path))
            self.targets[path] = os.path.join(stage, os.path.basename(path))
        return self.targets[path]

    def remove(self, path) -> None:
        """Delete ``path`` (a file) as part of the change."""
        path = os.path.abspath(os.fspath(path))
        self.folder(os.path.dirname(path))
        if path not in self._remove and path not in self.targets:
            self._remove.append(path)

    # ------------------------------------------------------------- finish
    def commit(self) -> list[str]:
        """Move every staged file into place, delete the files given to :meth:`remove`,
        release the folders. All or nothing: a failing move puts back what was moved.

        Returns
        -------
        paths : list of str, the targets written
        """
        with _HeldSignals():
            try:
                for target, staged in self.targets.items():
                    if not os.path.isfile(staged):
                        raise BipcadError(f"internal error: {target} was not written; please report this")
                    if os.path.lexists(target) and not self.force:
                        raise BipcadError(f"{target} already exists (made while this run worked); pass "
                                          f"--force to overwrite")
                backups: list[tuple[str, str]] = []  # (target, its old file kept in staging)
                placed: list[str] = []
                try:
                    for path in [*self.targets, *self._remove]:
                        if os.path.lexists(path):
                            old = os.path.join(self.folders[os.path.dirname(path)], ".old")
                            os.makedirs(old, exist_ok=True)
                            keep = os.path.join(old, os.path.basename(path))
                            os.replace(path, keep)
                            backups.append((path, keep))
                    for target, staged in self.targets.items():
                        os.replace(staged, target)
                        placed.append(target)
                except BaseException as exc:
                    for target in placed:
                        try:
                            os.replace(target, self.targets[target])
                        except OSError:
                            pass
                    lost = []
                    for path, keep in reversed(backups):
                        try:
                            os.replace(keep, path)
                        except OSError:
                            lost.append((path, keep))
                    if lost:  # never delete the only copy: keep the staging folder and say where it is
                        self._keep = {os.path.dirname(os.path.dirname(k)) for _, k in lost}
                        raise BipcadError(f"{lost[0][0]} could not be put back after a failed move ({exc}); "
                                          f"the previous file is {lost[0][1]}: move it back by hand") from exc
                    raise
                for folder in self.folders:
                    fsync_folder(folder)
                self.removed = [p for p, _ in backups if p in self._remove]
                self.committed = True
            except BaseException:
                self._close()
                raise
            self._close()
        return list(self.targets)

    def abort(self) -> None:
        """Remove every staged file and the folders this transaction made; release the locks."""
        with _HeldSignals():
            self._close()

    def _close(self) -> None:
        if self.closed:
            return
        for stage in self.folders.values():
            if stage not in self._keep:
                shutil.rmtree(stage, ignore_errors=True)
        for lock, fd in reversed(self._locks):
            release_lock(lock, fd)
        self._locks = []
        if not self.committed:
            for p in reversed(self._made):
                try:
                    os.rmdir(p)
                except OSError:
                    pass
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if not self.closed:
            self.abort()
        return False

    def user_path(self, text: str) -> str:
        """``text`` with staged paths replaced by the targets they stand for."""
        for target, staged in sorted(self.targets.items(), key=lambda kv: -len(kv[1])):
            text = text.replace(staged, target)
        for folder, stage in self.folders.items():
            if stage not in self._keep:  # a kept staging folder is named as it is: a file is there
                text = text.replace(stage + os.sep, folder + os.sep).replace(stage, folder)
        return text


def user_paths(text: str) -> str:
    """An error message with the staging paths of recent transactions replaced by the user's."""
    for t in reversed(Transaction.recent):
        text = t.user_path(text)
    # a temporary file's name ``.name.XXXX.part`` stands for ``name``
    return re.sub(r"(^|/)\.([^/\s'\"]+?)\.[A-Za-z0-9_]{6,}\.part\b", r"\1\2", text)
