"""The child process in which ``bipcad edit`` runs a model file's code.

Every line of a model (its top level and ``controls()``) runs in one child process,
never in the server: a model that loops, exits or eats memory cannot freeze or end the
server. The child has a time limit per job (``--model-timeout``) and a memory limit
(``RLIMIT_AS``, ``--model-memory``); past either, or when a newer save makes its job
stale, it is killed and a fresh one takes the next job. It dies with the server
(``PR_SET_PDEATHSIG``, as the frame workers of :mod:`bipcad.export.workers` do).
"""
from __future__ import annotations

import asyncio
import os
import signal

from bipcad.core.errors import BipcadError

__all__ = ["ModelRunner", "Superseded", "default_memory_mb", "DEFAULT_TIMEOUT"]

DEFAULT_TIMEOUT = 120.0  # seconds a model's job may run (bipcad edit --model-timeout)


class Superseded(Exception):
    """The job was stopped because a newer one (a newer save) makes it stale."""


def default_memory_mb() -> int:
    """Half of this machine's memory, in MB (``bipcad edit --model-memory``'s default)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2 // 2**20)
    except (ValueError, OSError, AttributeError):
        return 4096


def _parameters(path: str):
    from bipcad.cli.edit_model import model_parameters

    return model_parameters(path)


def _build(path: str, values: dict, turns):
    from bipcad.cli.edit_model import build_morph

    return build_morph(path, values, turns)


_JOBS = {"parameters": _parameters, "build": _build}


def _limit_memory(mb: int | None) -> None:
    if mb:
        import resource

        limit = int(mb) * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _answer(name: str, args: tuple):
    """What the child sends back for one job: ``("ok", value)``, ``("error", line)`` or ``("memory", None)``."""
    try:
        return "ok", _JOBS[name](*args)
    except MemoryError:
        return "memory", None
    except BipcadError as exc:
        return "error", str(exc)
    except BaseException as exc:  # the model's own mistake, in one line
        return "error", f"{os.path.basename(str(args[0]))}: {type(exc).__name__}: {exc}"


def _child(conn, memory_mb) -> None:
    """The child's loop: die with the server, take the memory limit, answer jobs until the pipe closes."""
    from bipcad.export.workers import _die_with_parent, _worker_signals

    _worker_signals()
    _die_with_parent()
    _limit_memory(memory_mb)
    while True:
        try:
            name, args = conn.recv()
        except (EOFError, OSError):
            os._exit(0)
        reply = _answer(name, args)
        try:
            conn.send(reply)
        except MemoryError:
            conn.send(("memory", None))
        except Exception as exc:  # a result that does not pickle
            conn.send(("error", f"{os.path.basename(str(args[0]))}: its result cannot be sent back ({exc})"))


def _ended(code) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class ModelRunner:
    """Runs model jobs, one at a time, in a child process with a time and a memory limit.

    Parameters
    ----------
    path : str
        The model file (named in the messages).
    timeout : float
        Seconds one job may run before the child is killed (``--model-timeout``).
    memory_mb : int
        The child's address-space limit in MB (``--model-memory``; 0: none).
    """

    def __init__(self, path: str, timeout: float = DEFAULT_TIMEOUT, memory_mb: int | None = None):
        self.name = os.path.basename(path)
        self.timeout = float(timeout)
        self.memory_mb = default_memory_mb() if memory_mb is None else int(memory_mb)
        self._proc = self._conn = None
        self._lock = None
        self._stale = False
        self._closed = False

    def _start(self) -> None:
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self._conn, theirs = ctx.Pipe()
        self._proc = ctx.Process(target=_child, args=(theirs, self.memory_mb), name="bipcad-edit-model",
                                 daemon=True)
        self._proc.start()
        theirs.close()

    def kill(self) -> None:
        """End the child now (the next job starts a fresh one)."""
        proc, conn, self._proc, self._conn = self._proc, self._conn, None, None
        if proc is not None:
            proc.kill()
            proc.join(1.0)
        if conn is not None:
            conn.close()

    def close(self) -> None:
        """End the child for good: a job in flight raises :class:`Superseded`, and so does any later one."""
        self._closed = True
        if not self._busy():
            self.kill()

    def _busy(self) -> bool:
        """A job is in flight: its child is killed (it then ends the job itself, and tears the child down)."""
        if self._lock is not None and self._lock.locked() and self._proc is not None:
            self._stale = True
            self._proc.kill()
            return True
        return False

    def interrupt(self) -> None:
        """Stop the job in flight, if any (it raises :class:`Superseded`)."""
        self._busy()

    async def call(self, job: str, *args):
        """Run ``job`` ("parameters" or "build") on ``args`` in the child; its value.

        Raises
        ------
        BipcadError
            The model failed, ran past the time or memory limit, or ended the child (one line).
        Superseded
            :meth:`interrupt` stopped it.
        """
        if self._lock is None:
            self._lock = asyncio.Lock()
        async with self._lock:
            if self._closed:
                raise Superseded()
            self._stale = False
            if self._proc is None or not self._proc.is_alive():
                self.kill()
                self._start()
            try:
                return await self._run(job, args)
            except BaseException:
                self.kill()  # stale, cancelled, or past a limit: a fresh child takes the next job
                raise

    async def _run(self, job: str, args: tuple):
        self._conn.send((job, args))
        what = await self._readable()
        if what == "timeout":
            raise BipcadError(f"{self.name}: still running after {self.timeout:g} s; stopped (raise --model-timeout)")
        if self._stale:
            raise Superseded()
        try:
            if what == "ended":
                raise EOFError
            kind, value = await asyncio.get_running_loop().run_in_executor(None, self._conn.recv)
        except (EOFError, OSError):
            if self._stale:
                raise Superseded() from None
            self._proc.join(1.0)
            raise BipcadError(f"{self.name}: the model ended its build process ({_ended(self._proc.exitcode)}); "
                              f"a model must not exit or crash") from None
        if kind == "memory":
            raise BipcadError(f"{self.name}: the build ran out of memory past the --model-memory limit of "
                              f"{self.memory_mb} MB; stopped (raise --model-memory)")
        if kind == "error":
            raise BipcadError(value)
        return value

    async def _readable(self) -> str:
        """"reply" once the child answers, "ended" if it ends first, "timeout" past the limit."""
        loop = asyncio.get_running_loop()
        done = loop.create_future()

        def seen(what):
            if not done.done():
                done.set_result(what)

        conn, sentinel = self._conn.fileno(), self._proc.sentinel
        loop.add_reader(conn, seen, "reply")
        loop.add_reader(sentinel, seen, "ended")
        try:
            what = await asyncio.wait_for(done, self.timeout)
        except asyncio.TimeoutError:
            return "timeout"
        finally:
            loop.remove_reader(conn)
            loop.remove_reader(sentinel)
        if what == "ended" and self._conn.poll():
            return "reply"  # it answered, then ended
        return what
