"""The lock of an output folder (``.bipcad.lock``), for :class:`bipcad.io.transactions.Transaction`.

The file is created exclusively and held with ``flock``, so that a killed owner releases
it; it is never opened through a link, and a link, a FIFO or a folder there is refused. A
killed owner's file is removed and made anew, never written into. Two guards keep a dead
run's lock from refusing the next run for good:

* a process forked while a lock is held (a worker of a process pool) closes its copy at
  once (``os.register_at_fork``), so only the run itself holds it;
* a lock still held whose owner (the pid written in it) is gone, held by processes it left
  behind, is taken over: removed and made anew, with the folder itself ``flock``-ed
  meanwhile so that two runs never both take it over.
"""
from __future__ import annotations

import errno
import fcntl
import os
import stat

from bipcad.core.errors import BipcadError

__all__ = ["take_lock", "release_lock", "lock_error", "Busy", "LOCK_NAME"]

LOCK_NAME = ".bipcad.lock"
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_HELD: dict[int, str] = {}  # fd -> lock path: the locks this process holds


class Busy(BipcadError):
    """Another bipcad run holds the lock of an output folder."""


def _forget_in_child() -> None:
    """In a forked child: close its copies of the parent's locks (the parent keeps them)."""
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_in_child)


def _alive(pid: int) -> bool:
    """A process ``pid`` exists (one of another user's counts)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _not_a_lock(lock: str, mode: int) -> BipcadError:
    kind = ("a symbolic link" if stat.S_ISLNK(mode) else "a folder" if stat.S_ISDIR(mode)
            else "a named pipe (FIFO)" if stat.S_ISFIFO(mode) else "not a regular file")
    return BipcadError(f"{lock} is {kind}, not a bipcad lock file; remove it and run again (bipcad neither "
                       f"follows nor writes into it)")


def _open_lock(lock: str) -> tuple[int, bool] | None:
    """The lock file of a folder, never through a link: ``(fd, True)`` for a new one this run
    made (read-write), ``(fd, False)`` for one already there (a regular file, read-only: it is
    never written into), None if it went away meanwhile. Anything but a regular file is refused."""
    try:
        return os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o644), True
    except FileExistsError:
        pass
    except OSError as exc:
        raise lock_error(lock, exc) from None
    try:
        mode = os.lstat(lock).st_mode
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(mode):
        raise _not_a_lock(lock, mode)
    try:  # O_NONBLOCK: a FIFO put there meanwhile does not hang the run
        fd = os.open(lock, os.O_RDONLY | _NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # made a link meanwhile
            raise _not_a_lock(lock, stat.S_IFLNK) from None
        raise BipcadError(f"{lock}: cannot open this lock file ({exc.strerror}); remove it if no bipcad run "
                          f"is writing there") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise _not_a_lock(lock, mode)
    return fd, False


#: What to do when the lock cannot be made, held or written, by the system's error number.
_FIXES = {errno.ENOSPC: "the disk is full: free some space and run again",
          errno.EDQUOT: "the disk quota is used up: free some space and run again",
          errno.EMFILE: "this process has too many files open: raise the limit (ulimit -n 1024) and run again",
          errno.ENFILE: "the system has too many files open: close some programs and run again",
          errno.EINVAL: "the file system there takes no locks (flock): choose another output folder",
          errno.ENOLCK: "the file system there takes no locks (flock): choose another output folder",
          errno.EROFS: "the file system is read-only: choose a place you can write in",
          errno.EACCES: "the folder is not writable: choose a place you can write in"}


def lock_error(lock: str, exc: OSError) -> BipcadError:
    """An OSError met on the lock file as one line: the path, the system's words, the fix.

    Parameters
    ----------
    lock : str
        The lock file's path.
    exc : OSError
    """
    fix = _FIXES.get(exc.errno, "remove it if no bipcad run is writing there, and run again")
    return BipcadError(f"{lock}: cannot take this lock file ({exc.strerror or exc}); {fix}")


def _same_file(path: str, fd: int) -> bool:
    """``path`` (not followed) is still the file open as ``fd``."""
    try:
        a, b = os.lstat(path), os.fstat(fd)
    except FileNotFoundError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _unlink(lock: str) -> None:
    """Remove a lock file a run that has ended left (gone already: nothing to do)."""
    try:
        os.unlink(lock)
    except FileNotFoundError:
        pass
    except OSError as exc:
        raise BipcadError(f"{lock}: a lock left by a bipcad run that has ended cannot be removed "
                          f"({exc.strerror}); remove it and run again") from None


def _owner(fd: int) -> str:
    """The pid written in a lock file ('' if none can be read)."""
    try:
        return os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return ""


def _take_over(folder: str, lock: str, fd: int) -> bool:
    """Remove ``lock`` (open as ``fd``) if its owner's pid is gone although the lock is held
    (by processes the owner left behind); the folder is ``flock``-ed meanwhile, so that of
    two runs doing this only one removes that file. True if removed."""
    owner = _owner(fd)
    if not owner.isdigit() or int(owner) == os.getpid() or _alive(int(owner)):
        return False
    try:
        dfd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | _NOFOLLOW)
    except OSError:
        return False
    try:
        fcntl.flock(dfd, fcntl.LOCK_EX)
        if not _same_file(lock, fd):  # taken over by another run meanwhile
            return True
        _unlink(lock)
        return True
    finally:
        os.close(dfd)  # releases the folder's flock


def take_lock(folder: str, attempts: int = 20) -> tuple[str, int]:
    """Lock ``folder`` for this run: ``(lock path, fd)``, released by :func:`release_lock`.

    Raises
    ------
    Busy
        A live bipcad run holds it (its pid is named).
    BipcadError
        Something other than a regular file is there, or it cannot be opened or removed.
    """
    lock = os.path.join(folder, LOCK_NAME)
    for _ in range(attempts):
        opened = _open_lock(lock)
        if opened is None:
            continue  # released meanwhile: try again
        fd, made = opened
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                _abandon(lock, fd, made)
                raise lock_error(lock, exc) from None
            owner = _owner(fd)
            taken = _take_over(folder, lock, fd)
            os.close(fd)
            if taken:
                continue
            who = f" (pid {owner})" if owner.isdigit() else ""
            raise Busy(f"{folder}: another bipcad run{who} is writing there; wait for it to finish "
                       f"(or choose another output folder)") from None
        if not _same_file(lock, fd):  # the file was removed by its owner between our open and flock
            os.close(fd)
            continue
        if not made:  # a lock left by a run that is gone: removed, never written into; ours made anew
            try:
                _unlink(lock)
            finally:
                os.close(fd)
            continue
        try:
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except OSError as exc:  # a full disk: the empty file this run made is not left behind
            _abandon(lock, fd, made)
            raise lock_error(lock, exc) from None
        _HELD[fd] = lock
        return lock, fd
    raise Busy(f"{folder}: could not take the lock {lock}; try again")


def _abandon(lock: str, fd: int, made: bool) -> None:
    """Close ``fd``, and remove ``lock`` where this run made it and it is still that file."""
    try:
        if made and _same_file(lock, fd):
            os.unlink(lock)
    except OSError:
        pass
    finally:
        os.close(fd)


def release_lock(lock: str, fd: int) -> None:
    """Remove ``lock`` if it is still the file held as ``fd`` (nothing else put there is
    removed) and close it; nothing in a forked child, whose copy is closed already."""
    if _HELD.pop(fd, None) is None:
        return
    if _same_file(lock, fd):
        try:
            os.unlink(lock)
        except OSError:
            pass
    os.close(fd)

