"""Where frames are computed: a process pool, any executor or a Dask cluster.

The morph is pickled once (:func:`morph_payload`) and sent to each worker once,
never per frame: the pool :func:`process_pool` makes hands it to its
initializer, a Dask client scatters it to every worker (``broadcast=True``),
any other process executor reads it from one temporary file; each worker
unpickles it once and keeps it under its content key (SHA-256 of the pickle).
Each worker of :func:`process_pool` and of a Dask client is pinned to its share
of its machine's cores (:func:`worker_cores`), which is what sizes manifold3d's
thread pool there (see :func:`process_pool`; Dask workers get their previous
CPU set back after the export). ``docs/distributed.md`` shows a Dask
``LocalCluster`` and a remote cluster.
"""
from __future__ import annotations

import hashlib
import multiprocessing
import os
import pickle
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from collections import OrderedDict
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.export.meshfiles import render_frame

__all__ = ["morph_payload", "SharedMorph", "worker_cores", "check_threads", "process_pool", "stop_pool", "Dispatch"]

# A worker keeps the morphs it was sent under their content key (the SHA-256 of their
# pickle), so a morph crosses to each worker once and every frame after that names it.
_MORPHS: "OrderedDict[str, object]" = OrderedDict()
_MORPHS_KEEP = 2  # the morphs a long-lived worker (a Dask cluster's) keeps
_MORPHS_LOCK = threading.Lock()
_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_WATCH_S = 0.5  # how often a worker looks whether its parent is still there
# Whether this process was forked by its parent's main thread (set in the parent just before a
# fork): PR_SET_PDEATHSIG fires when the forking *thread* ends, so only then is it set.
_FORKED_FROM_MAIN = [True]


def _before_fork() -> None:
    _FORKED_FROM_MAIN[0] = threading.current_thread() is threading.main_thread()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_before_fork)


def morph_payload(morph) -> tuple[str, bytes]:
    """The morph pickled once: (content key: the SHA-256 of the pickle, bytes)."""
    try:
        data = pickle.dumps(morph, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        raise BipcadError(f"the morph cannot be sent to worker processes ({type(exc).__name__}: {exc}); "
                          f"compute the frames in this process (jobs=1) or a thread pool") from exc
    return hashlib.sha256(data).hexdigest(), data


def _morph(key: str, data: bytes | None = None, path: str | None = None):
    """This worker's morph of ``key``: kept from an earlier frame, else unpickled from
    ``data`` or from the file ``path`` (once per worker: the lock makes a worker's other
    threads wait for the first one's load)."""
    with _MORPHS_LOCK:
        morph = _MORPHS.get(key)
        if morph is not None:
            _MORPHS.move_to_end(key)
            return morph
        if data is None:
            if path is None:
                raise BipcadError(f"morph {key[:12]} was never sent to this worker ({socket.gethostname()}, "
                                  f"pid {os.getpid()})")
            try:
                with open(path, "rb") as fh:
                    data = fh.read()
            except FileNotFoundError:
                raise BipcadError(f"the morph's file {path} is not on this worker ({socket.gethostname()}): "
                                  f"for workers on other machines pass a dask distributed.Client as the "
                                  f"executor (it scatters the morph to them), or set TMPDIR to a folder "
                                  f"they all share") from None
        if hashlib.sha256(data).hexdigest() != key:
            raise BipcadError(f"morph {key[:12]}: the bytes this worker got are not the ones sent")
        morph = pickle.loads(data)
        _MORPHS[key] = morph
        while len(_MORPHS) > _MORPHS_KEEP:
            _MORPHS.popitem(last=False)
        return morph


class SharedMorph:
    """A morph that travels by its content key: pickling it sends ``(key, path)``
    (about 200 bytes), and a worker unpickles it as the morph itself, loaded from
    ``path`` the first time and kept after that (or installed by the pool's initializer,
    ``path=None``).

    Parameters
    ----------
    key : str
        SHA-256 of the morph's pickle.
    path : str, optional
        A file holding that pickle, readable by the workers.
    """

    def __init__(self, key: str, path: str | None = None):
        self.key = key
        self.path = path

    def __reduce__(self):
        return (_morph, (self.key, None, self.path))


def _render_scattered(key: str, data: bytes, t: float, fmt: str, name: str, surface: bool = False,
                      arrays: bool = False) -> dict:
    """A Dask task: ``data`` is the worker's copy of the scattered pickle (one per worker)."""
    return render_frame(_morph(key, data), t, fmt, name, surface, arrays)


def _cpus() -> list[int]:
    """The cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return sorted(os.sched_getaffinity(0))
    return list(range(os.cpu_count() or 1))


def worker_cores(cpus, workers: int, slot: int, threads: int | None = None) -> list[int]:
    """The cores worker ``slot`` of ``workers`` on one machine is pinned to.

    Parameters
    ----------
    cpus : sequence of int
        The machine's cores (its CPU affinity set).
    workers : int
        Workers on that machine.
    slot : int
        This worker's index among them (taken modulo ``workers``).
    threads : int, optional
        Cores per worker; default ``len(cpus) // workers`` (at least 1). Capped at
        ``len(cpus)``; more workers than cores share them round-robin.

    Returns
    -------
    list of int : ``threads`` cores, consecutive in ``cpus`` (wrapping around)

    Examples
    --------
    >>> worker_cores(range(16), 2, 1)
    [8, 9, 10, 11, 12, 13, 14, 15]
    >>> worker_cores([0, 1], 4, 3)
    [1]
    """
    cpus = sorted(int(c) for c in cpus)
    if not cpus:
        raise InvalidParameter("no cores to pin a worker to")
    if int(workers) != workers or workers < 1:
        raise InvalidParameter(f"workers must be a positive integer, got {workers!r}")
    share = max(1, len(cpus) // int(workers)) if threads is None else check_threads(threads)
    share = min(share, len(cpus))
    start = (int(slot) % int(workers)) * share
    return [cpus[(start + k) % len(cpus)] for k in range(share)]


def check_threads(threads) -> int:
    """``threads`` as an int, refused unless a positive integer."""
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InvalidParameter(f"threads must be a positive integer or None, got {threads!r}")
    return int(threads)


def _pin(cores) -> list[int] | None:
    """Confine every thread of this process to ``cores`` (threads made later inherit it).
    Returns the previous set (None where the platform has no CPU affinity)."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    before = sorted(os.sched_getaffinity(0))
    cores = set(int(c) for c in cores)
    try:
        tids = [int(x) for x in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            os.sched_setaffinity(tid, cores)
        except OSError:  # a thread that ended meanwhile
            pass
    return before


def _die_with_parent() -> None:
    """End this worker when the run that started it ends, even by SIGKILL: on Linux
    ``PR_SET_PDEATHSIG`` (the kernel sends SIGKILL when the forking thread ends), and
    everywhere a daemon thread that exits once the parent pid changes (the worker was handed
    to init) or the run's end of multiprocessing's sentinel pipe closes: a forkserver
    worker's parent is the forkserver, which lives on as long as its workers do."""
    parent = os.getppid()
    if sys.platform.startswith("linux") and _FORKED_FROM_MAIN[0]:
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    run = multiprocessing.parent_process()

    def watch():
        while os.getppid() == parent and (run is None or run.is_alive()):
            if run is None:
                time.sleep(_WATCH_S)
            else:
                run.join(_WATCH_S)  # returns early once the sentinel reads end-of-file
        os._exit(1)

    threading.Thread(target=watch, name="bipcad-parent-watch", daemon=True).start()


def _worker_signals() -> None:
    """A worker leaves SIGINT and SIGHUP (sent to the whole group by a terminal) to the run,
    which stops its workers itself, and ends at SIGTERM (a forked worker would otherwise
    inherit the run's handler and raise in the middle of reading its next task)."""
    for name, handler in (("SIGINT", signal.SIG_IGN), ("SIGHUP", signal.SIG_IGN), ("SIGTERM", signal.SIG_DFL)):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), handler)


def _init_worker(slots, cpus, workers, threads, key, data) -> None:
    """A pool worker's start: die with its parent, its signals set, take a slot, pin to its
    cores (before manifold3d's first use, which sizes its thread pool from them), unpickle
    the morph once."""
    _worker_signals()
    _die_with_parent()
    if slots is not None:
        with slots.get_lock():
            slot = slots.value
            slots.value += 1
        _pin(worker_cores(cpus, workers, slot, threads))
    if key is not None:
        _morph(key, data)


def _pool_context(share: int):
    """``fork`` where each worker has one core (cheap; a forked manifold3d runs on one
    thread), else ``forkserver``: a fresh process whose manifold3d sizes its thread pool
    from the cores it is pinned to (a forked copy keeps its parent's)."""
    methods = multiprocessing.get_all_start_methods()
    if share == 1 and "fork" in methods and sys.platform.startswith("linux"):
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def process_pool(jobs: int, threads: int | None = None, *, pin: bool = True, _morph_payload=None):
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``jobs`` workers, each pinned
    to its own ``threads`` cores, for :func:`export_frames` (``jobs=N`` makes one itself).

    manifold3d 3.5.5 has no setting for its threads (no ``set_max_parallelism``; its
    module exposes only ``ExecutionContext``, for progress and cancelling): its oneTBB,
    linked into the module, sizes its thread pool from the CPU affinity set of the process
    at its first use. So each worker is pinned, in the pool's initializer before any
    frame, to ``threads`` consecutive cores of this process's set (:func:`worker_cores`).

    Parameters
    ----------
    jobs : int
        Worker processes.
    threads : int, optional
        Cores (so manifold3d threads) per worker; default this machine's cores // ``jobs``
        (at least 1). Workers with one core each are forked; with more they start from the
        ``forkserver`` (a forked manifold3d keeps its parent's thread pool), which re-imports
        the calling script: guard it with ``if __name__ == "__main__":``, as Python's
        multiprocessing asks.
    pin : bool
        False: no pinning (a forked pool, manifold3d as the process would run it).

    Returns
    -------
    ProcessPoolExecutor : shut it down (``with`` block) when done

    Examples
    --------
    >>> with process_pool(2) as pool:                           # doctest: +SKIP
    ...     export_frames(exact, np.linspace(0, 1, 9), "out/", executor=pool)
    """
    if int(jobs) != jobs or jobs < 1:
        raise InvalidParameter(f"jobs must be a positive integer, got {jobs!r}")
    cpus = _cpus()
    share = min(max(1, len(cpus) // int(jobs)) if threads is None else check_threads(threads), len(cpus))
    key, data = _morph_payload if _morph_payload is not None else (None, None)
    if not pin:
        return ProcessPoolExecutor(max_workers=int(jobs), initializer=_init_worker,
                                   initargs=(None, cpus, int(jobs), share, key, data))
    ctx = _pool_context(share)
    slots = ctx.Value("i", 0)
    return ProcessPoolExecutor(max_workers=int(jobs), mp_context=ctx, initializer=_init_worker,
                               initargs=(slots, cpus, int(jobs), share, key, data))


def _end(processes, seconds: float) -> list:
    """Wait up to ``seconds`` in all for ``processes`` to end; returns those still running."""
    end = time.monotonic() + seconds
    for p in processes:
        p.join(max(0.0, end - time.monotonic()))
    return [p for p in processes if p.is_alive()]


def stop_pool(pool, grace: float = 5.0) -> list[int]:
    """Shut down a :func:`process_pool` without waiting on its workers for ever: unstarted
    frames are cancelled, the workers get ``grace`` seconds to end, then SIGTERM and, a
    second later, SIGKILL (a stopped or stuck worker ends too); one line on stderr names
    the workers so stopped. Returns their pids."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    stuck = _end(processes, grace)
    for p in stuck:
        p.terminate()
    for p in _end(stuck, 1.0):
        p.kill()
    _end(stuck, 1.0)
    if manager is not None:
        manager.join(1.0)  # it joins the workers itself; gone now, it ends
    if stuck:
        pids = ", ".join(str(p.pid) for p in stuck)
        print(f"bipcad: note: stopped {len(stuck)} worker process{'es' if len(stuck) > 1 else ''} "
              f"(pid {pids}) that had not ended {grace:g} s after the frames were done or stopped",
              file=sys.stderr, flush=True)
    return [p.pid for p in stuck]


def _dask_client(executor):
    """The ``distributed.Client`` behind ``executor`` (a Client or its ``get_executor()``), else None."""
    if not type(executor).__module__.split(".")[0] == "distributed":
        return None
    if hasattr(executor, "scatter") and hasattr(executor, "get_executor"):
        return executor
    client = getattr(executor, "_client", None)  # distributed.cfexecutor.ClientExecutor
    return client if hasattr(client, "scatter") else None


def _worker_cpus() -> tuple[str, int, list[int]]:
    """Run on a Dask worker: (machine, pid, cores)."""
    return socket.gethostname(), os.getpid(), _cpus()


def _dask_pin(client, threads) -> list[tuple[str, list[int]]]:
    """Pin each worker process of a Dask cluster to its share of its machine's cores;
    returns (worker, previous cores) to restore. Workers in this process
    (``processes=False``) are left alone."""
    info = client.run(_worker_cpus)
    here = (socket.gethostname(), os.getpid())
    machines: dict[str, list[str]] = {}
    for addr, (host, pid, _) in info.items():
        if (host, pid) != here:
            machines.setdefault(host, []).append(addr)
    restore = []
    try:
        for host, addrs in machines.items():
            addrs.sort()
            for slot, addr in enumerate(addrs):
                cores = worker_cores(info[addr][2], len(addrs), slot, threads)
                before = client.run(_pin, cores, workers=[addr]).get(addr)
                if before is not None:
                    restore.append((addr, before))
    except BaseException:
        _dask_unpin(client, restore)
        raise
    return restore


def _dask_unpin(client, restore) -> None:
    for addr, before in restore:
        try:
            client.run(_pin, before, workers=[addr])
        except Exception:  # a worker that left the cluster
            pass


class Dispatch:
    """How the frames reach the executor: submits one task per frame, each naming the
    morph, which crossed to each worker once; :meth:`close` releases it.

    Parameters
    ----------
    executor : concurrent.futures.Executor or distributed.Client
    morph : Morph
    threads : int or None
        Cores per Dask worker (``pin``).
    pin : bool
        Pin a Dask client's workers to their share of their machine's cores.
    payload : (str, bytes), optional
        :func:`morph_payload` of ``morph``, when already made (our own pool's initializer has it).
    """

    def __init__(self, executor, morph, threads, pin=True, payload=None):
        self.executor, self.morph = executor, morph
        self._close = []
        try:
            self._setup(executor, morph, threads, pin, payload)
        except BaseException:  # a pinned worker or a file left behind by a half-made dispatch
            self.close()
            raise

    def _setup(self, executor, morph, threads, pin, payload) -> None:
        self.client = _dask_client(executor)
        if isinstance(executor, ThreadPoolExecutor):  # this process: the morph itself, never pickled
            self.task = (render_frame, morph)
            return
        key, data = payload if payload is not None else morph_payload(morph)
        self.key = key
        if self.client is not None:  # Dask: the pickle scattered to every worker once
            restore = _dask_pin(self.client, threads) if pin else []
            self._close.append(lambda: _dask_unpin(self.client, restore))
            shared = self.client.scatter(data, broadcast=True, hash=False)
            self._close.append(shared.release)
            if hasattr(executor, "scatter"):  # a Client: its concurrent.futures face
                self.executor = executor.get_executor(pure=False)
            self.task = (_render_scattered, key, shared)
            return
        if getattr(executor, "_bipcad_morph", None) == key:  # our own pool's initializer has it
            self.task = (render_frame, SharedMorph(key))
            return
        folder = tempfile.mkdtemp(prefix="bipcad-morph-")  # any other executor: one file, read once per worker
        self._close.append(lambda: shutil.rmtree(folder, ignore_errors=True))
        path = os.path.join(folder, key + ".pickle")
        with open(path, "wb") as fh:
            fh.write(data)
        self.task = (render_frame, SharedMorph(key, path))

    def submit(self, t: float, fmt: str, name: str, surface: bool = False, arrays: bool = False):
        """One frame's task (:func:`~bipcad.export.meshfiles.render_frame`); returns its future."""
        fn, *head = self.task
        return self.executor.submit(fn, *head, t, fmt, name, surface, arrays)

    def close(self) -> None:
        """Release the scattered morph, give the Dask workers their cores back, remove the file."""
        while self._close:
            self._close.pop()()
