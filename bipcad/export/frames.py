"""Frame sequences: one STL or 3MF file per ``t``, and a JSON manifest.

* names are deterministic: ``{prefix}_{i:04d}_t{t:.4f}.{stl|3mf}``, and the
  manifest ``{prefix}-manifest.json`` lists per frame ``t``, the weights of
  every control, the volume (``null`` for an open AGREL surface), the
  triangle count and the file name;
* frames of convex controls are the closed BIP; frames of non-convex
  controls are the exact solid ``S(t)`` (:class:`bipcad.exact.exact_bip.ExactBIP`)
  unless ``surface=True`` asks for the paper's AGREL display surface;
  frames of an :class:`~bipcad.exact.assembly.Assembly` (``models/fig6.py``) are
  the union of its parts' exact solids, each part at its own ``t`` (the
  manifest lists the parts, their windows and per frame their ``local_t``
  and weights);
* the frames are computed by any :class:`concurrent.futures.Executor`
  (``jobs=N`` makes a process pool) or a Dask ``distributed.Client``: the
  workers only compute and return the file's bytes; this process writes them.
  The morph is pickled once here and sent to each worker once, never per
  frame: ``jobs=N`` hands it to the pool's initializer, a Dask client
  scatters it to every worker (``broadcast=True``), any other process
  executor reads it from one temporary file; each worker unpickles it once and
  keeps it under its content key (SHA-256 of the pickle). Each worker of the
  pool ``jobs=N`` makes (or :func:`process_pool`) and of a Dask client is
  pinned to its share of its machine's cores (``threads``), which is what
  sizes manifold3d's thread pool there (see :func:`process_pool`; Dask
  workers get their previous CPU set back after the export).
  ``docs/distributed.md`` shows a Dask ``LocalCluster`` and a remote cluster;
* all or nothing (:class:`bipcad.io.files.Transaction`): the output folder is
  locked against a second run (``.bipcad.lock``), each frame is written into
  a private staging folder beside the frames (``.bipcad-staging-PID-…``);
  only when every frame has succeeded are they moved into place with the
  manifest. When a frame fails (or a signal stops the run) the staging
  folder is removed and the error raised; nothing of this call is left
  behind, and a later export removes staging a killed one left;
* every frame is checked before it is written: finite coordinates, and for
  STL coordinates that 32-bit floats hold within :data:`STL_TOLERANCE` of
  the frame's size (else use 3MF); the manifest is strict JSON (no NaN).

The 3MF writer is our own (a fixed zip timestamp, no random UUIDs), so the
same frame always gives the same bytes, serial or parallel.
"""
from __future__ import annotations

import hashlib
import io
import json
import multiprocessing
import os
import pickle
import shutil
import socket
import sys
import tempfile
import threading
import zipfile
from collections import OrderedDict
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter

__all__ = ["FORMATS", "frame_name", "manifest_name", "Frame", "frame_source", "render_frame", "export_frames",
           "mesh_bytes", "threemf_bytes", "process_pool", "worker_cores", "SharedMorph"]

FORMATS = ("stl", "3mf", "step")
# binary STL holds 32-bit floats: a frame is refused when storing it moves a vertex by more
# than this fraction of the frame's size (the float32 rounding of a part far from the origin)
STL_TOLERANCE = 1e-5


def frame_name(prefix: str, index: int, t: float, ext: str) -> str:
    """``frame_0003_t0.3000.stl``: index first, so names sort in order for any t."""
    return f"{prefix}_{index:04d}_t{t:.4f}.{ext}"


def manifest_name(prefix: str) -> str:
    return f"{prefix}-manifest.json"


@dataclass
class Frame:
    """One written frame, as listed in the manifest."""

    index: int
    t: float
    weights: list
    volume: float | None
    triangles: int
    watertight: bool
    file: str


# ---------------------------------------------------------------- writers
def threemf_bytes(vertices: np.ndarray, triangles: np.ndarray, name: str = "frame") -> bytes:
    """A 3MF package (core spec) of one mesh, byte-for-byte reproducible."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(triangles, dtype=np.int64)
    verts = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in v.tolist())
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in f.tolist())
    safe = "".join(ch for ch in name if ch.isalnum() or ch in "._- ")
    model = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<model unit="millimeter" xml:lang="en-US" '
             'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
             '<metadata name="Application">bipcad</metadata>'
             f'<resources><object id="1" type="model" name="{safe}"><mesh><vertices>{verts}</vertices>'
             f'<triangles>{tris}</triangles></mesh></object></resources>'
             '<build><item objectid="1"/></build></model>\n')
    types = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
             '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
             '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
             '</Types>\n')
    rels = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
            '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
            'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>\n')
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for path, text in (("[Content_Types].xml", types), ("_rels/.rels", rels), ("3D/3dmodel.model", model)):
            info = zipfile.ZipInfo(path, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, text.encode("utf-8"))
    return out.getvalue()


def mesh_bytes(mesh, fmt: str, name: str = "frame") -> bytes:
    """A trimesh as binary STL (trimesh's writer, deterministic), 3MF (:func:`threemf_bytes`) or STEP."""
    if fmt == "stl":
        return mesh.export(file_type="stl")
    if fmt == "3mf":
        return threemf_bytes(mesh.vertices, mesh.faces, name)
    if fmt == "step":  # a B-rep with planar faces (needs the CAD extra: OCP)
        from bipcad.export.step import step_bytes

        return step_bytes(np.asarray(mesh.vertices), np.asarray(mesh.faces), name)
    raise InvalidParameter(f"unknown frame format {fmt!r}; choose one of {', '.join(FORMATS)}")


# ----------------------------------------------------------------- source
class _ExactFrames:
    """The exact solid of non-convex controls, as a frame maker: :meth:`ExactBIP.solid`
    (which is the control itself where one control has all the weight)."""

    def __init__(self, exact, controls=None):
        self.exact = exact
        self.controls = controls
        self.basis = exact.basis
        self.n_controls = exact.n_controls

    def mesh(self, t: float):
        return self.exact.solid(t)


def frame_source(source, surface: bool = False, basis=None, exact=None):
    """What computes a frame: ``(maker, bip)`` where ``maker.mesh(t)`` returns a trimesh.

    ``source``: a BIP or PiecewiseBIP, an :class:`~bipcad.exact.exact_bip.ExactBIP`, an
    :class:`~bipcad.exact.assembly.Assembly` (the union of its parts), or a sequence of controls (built here with ``basis``). Convex controls: the
    BIP's own mesh; non-convex: the ExactBIP's solid, or with ``surface`` the
    AGREL surface. ``bip`` is None when an ExactBIP was given. ``exact``: an
    ExactBIP already built for the BIP's controls (else built here).
    """
    from bipcad.exact.assembly import Assembly
    from bipcad.minkowski.bip import BIP, PiecewiseBIP
    from bipcad.exact.exact_bip import ExactBIP

    if isinstance(source, Assembly):  # its mesh(t) is the union of its parts' exact solids
        if surface:
            raise InvalidParameter("an assembly's frames are its exact solids; surface=True is for one BIP")
        return source, None
    if isinstance(source, ExactBIP):
        if surface:
            raise InvalidParameter("an ExactBIP has no AGREL surface; give the BIP for surface=True")
        return _ExactFrames(source), None
    if not isinstance(source, (BIP, PiecewiseBIP)):
        source = BIP.build(source, basis)
    if source.exact or surface:
        return source, source
    if exact is None:
        exact = ExactBIP.build(source.controls, source.basis)
    return _ExactFrames(exact, source.controls), source


def render_frame(maker, t: float, fmt: str, name: str) -> dict:
    """Compute one frame and its file bytes (what a worker runs; module level so it pickles).
    Refused (:class:`BipcadError`) when its coordinates are not finite, or when the format
    cannot hold them within :data:`STL_TOLERANCE` of its size."""
    mesh = maker.mesh(float(t))
    _check_frame(mesh, fmt)
    watertight = bool(mesh.is_watertight)
    volume = float(mesh.volume) if watertight else None
    if volume is not None and not np.isfinite(volume):
        raise BipcadError(f"its volume is {volume}; nothing was written: rebuild the BIP from the control files")
    return {"data": mesh_bytes(mesh, fmt, name), "volume": volume,
            "triangles": int(len(mesh.faces)), "watertight": watertight}


# ---------------------------------------------------------------- workers
# A worker keeps the morphs it was sent under their content key (the SHA-256 of their
# pickle), so a morph crosses to each worker once and every frame after that names it.
_MORPHS: "OrderedDict[str, object]" = OrderedDict()
_MORPHS_KEEP = 2  # the morphs a long-lived worker (a Dask cluster's) keeps
_MORPHS_LOCK = threading.Lock()


def _payload(maker) -> tuple[str, bytes]:
    """The morph pickled once: (content key, bytes)."""
    try:
        data = pickle.dumps(maker, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError) as exc:
        raise BipcadError(f"the morph cannot be sent to worker processes ({type(exc).__name__}: {exc}); "
                          f"compute the frames in this process (jobs=1) or a thread pool") from exc
    return hashlib.sha256(data).hexdigest(), data


def _morph(key: str, data: bytes | None = None, path: str | None = None):
    """This worker's morph of ``key``: kept from an earlier frame, else unpickled from
    ``data`` or from the file ``path`` (once per worker: the lock makes a worker's other
    threads wait for the first one's load)."""
    with _MORPHS_LOCK:
        maker = _MORPHS.get(key)
        if maker is not None:
            _MORPHS.move_to_end(key)
            return maker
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
        maker = pickle.loads(data)
        _MORPHS[key] = maker
        while len(_MORPHS) > _MORPHS_KEEP:
            _MORPHS.popitem(last=False)
        return maker


class SharedMorph:
    """A frame maker that travels by its content key: pickling it sends ``(key, path)``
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


def _render_scattered(key: str, data: bytes, t: float, fmt: str, name: str) -> dict:
    """A Dask task: ``data`` is the worker's copy of the scattered pickle (one per worker)."""
    return render_frame(_morph(key, data), t, fmt, name)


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
    share = max(1, len(cpus) // int(workers)) if threads is None else _threads(threads)
    share = min(share, len(cpus))
    start = (int(slot) % int(workers)) * share
    return [cpus[(start + k) % len(cpus)] for k in range(share)]


def _threads(threads) -> int:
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


def _init_worker(slots, cpus, workers, threads, key, data) -> None:
    """A pool worker's start: take a slot, pin to its cores (before manifold3d's first
    use, which sizes its thread pool from them), unpickle the morph once."""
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
    share = min(max(1, len(cpus) // int(jobs)) if threads is None else _threads(threads), len(cpus))
    key, data = _morph_payload if _morph_payload is not None else (None, None)
    if not pin:
        return ProcessPoolExecutor(max_workers=int(jobs), initializer=_init_worker,
                                   initargs=(None, cpus, int(jobs), share, key, data))
    ctx = _pool_context(share)
    slots = ctx.Value("i", 0)
    return ProcessPoolExecutor(max_workers=int(jobs), mp_context=ctx, initializer=_init_worker,
                               initargs=(slots, cpus, int(jobs), share, key, data))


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


class _Dispatch:
    """How the frames reach the executor: submits one task per frame, each naming the
    morph, which crossed to each worker once; :meth:`close` releases it."""

    def __init__(self, executor, maker, threads, pin=True, payload=None):
        self.executor, self.maker = executor, maker
        self._close = []
        try:
            self._setup(executor, maker, threads, pin, payload)
        except BaseException:  # a pinned worker or a file left behind by a half-made dispatch
            self.close()
            raise

    def _setup(self, executor, maker, threads, pin, payload) -> None:
        self.client = _dask_client(executor)
        if isinstance(executor, ThreadPoolExecutor):  # this process: the morph itself, never pickled
            self.args = lambda t, fmt, name: (render_frame, maker, t, fmt, name)
            return
        key, data = payload if payload is not None else _payload(maker)
        self.key = key
        if self.client is not None:  # Dask: the pickle scattered to every worker once
            restore = _dask_pin(self.client, threads) if pin else []
            self._close.append(lambda: _dask_unpin(self.client, restore))
            shared = self.client.scatter(data, broadcast=True, hash=False)
            self._close.append(shared.release)
            if hasattr(executor, "scatter"):  # a Client: its concurrent.futures face
                self.executor = executor.get_executor(pure=False)
            self.args = lambda t, fmt, name: (_render_scattered, key, shared, t, fmt, name)
            return
        if getattr(executor, "_bipcad_morph", None) == key:  # our own pool's initializer has it
            self.args = lambda t, fmt, name: (render_frame, SharedMorph(key), t, fmt, name)
            return
        folder = tempfile.mkdtemp(prefix="bipcad-morph-")  # any other executor: one file, read once per worker
        self._close.append(lambda: shutil.rmtree(folder, ignore_errors=True))
        path = os.path.join(folder, key + ".pickle")
        with open(path, "wb") as fh:
            fh.write(data)
        handle = SharedMorph(key, path)
        self.args = lambda t, fmt, name: (render_frame, handle, t, fmt, name)

    def submit(self, t: float, fmt: str, name: str):
        fn, *args = self.args(t, fmt, name)
        return self.executor.submit(fn, *args)

    def close(self) -> None:
        """Release the scattered morph, give the Dask workers their cores back, remove the file."""
        while self._close:
            self._close.pop()()


# ----------------------------------------------------------------- export
def _write_staged(stage: str, name: str, data: bytes) -> str:
    """One file into the staging folder, flushed to disk (moved into place at commit)."""
    path = os.path.join(stage, name)
    try:
        with open(path, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:  # named by the staged path, which error messages map back to the user's
        raise OSError(exc.errno, exc.strerror, path) from None
    return path


def _previous_frames(outdir: str, prefix: str, names: list[str]) -> list[str]:
    """The frames the folder's previous manifest lists that this export does not rewrite
    (``force``: the new manifest lists exactly what is in the folder)."""
    try:
        with open(os.path.join(outdir, manifest_name(prefix)), encoding="utf-8") as fh:
            doc = json.load(fh)
        listed = [f.get("file") for f in doc.get("frames", [])]
    except (OSError, ValueError, AttributeError, TypeError):
        return []
    keep = set(names)
    out = []
    for n in listed:
        if (isinstance(n, str) and n not in keep and os.path.basename(n) == n and n.startswith(prefix + "_")
                and n.rsplit(".", 1)[-1] in FORMATS and os.path.isfile(os.path.join(outdir, n))):
            out.append(os.path.join(outdir, n))
    return out


def export_frames(source, times, outdir, *, fmt: str = "stl", prefix: str = "frame", executor: Executor | None = None,
                  jobs: int = 1, surface: bool = False, force: bool = False, progress: bool = True,
                  manifest: bool = True, basis=None, exact=None, transaction=None, threads: int | None = None,
                  pin: bool = True) -> dict:
    """Write one frame file per ``t`` (and the manifest) into ``outdir``.

    Parameters
    ----------
    source : BIP, PiecewiseBIP, ExactBIP, Assembly or sequence of controls
    times : (T,) float
        For an Assembly: its shared time (each frame lists every part's own ``local_t``).
    outdir : folder, created if missing
    fmt : "stl", "3mf" or "step"
    executor : concurrent.futures.Executor or distributed.Client, optional
        Computes the frames: a process or thread pool, a Dask ``Client`` or its
        ``get_executor()``. The morph is pickled once and crosses to each
        worker once (a Dask client scatters it to every worker; another
        process executor reads it from one temporary file, in ``TMPDIR``,
        which its workers must see); a thread pool uses it as it is. Default:
        ``jobs`` processes (:func:`process_pool`, the morph handed to its
        initializer), or this process for 1. Same bytes as serial, whichever.
    jobs : int
        Processes of the pool made when no ``executor`` is given.
    surface : bool
        Non-convex controls: the AGREL display surface instead of the exact solid.
    force : bool
        Overwrite existing files of the same names.
    progress : bool
        A tqdm progress bar on stderr.
    manifest : bool
        Also write ``{prefix}-manifest.json``.
    basis : basis for a sequence of controls
    exact : ExactBIP, optional
        Already built for a BIP of non-convex controls (else built here).
    threads : int, optional
        manifold3d threads per worker process, for the pool ``jobs`` makes and
        the workers of a Dask client: each worker is pinned to that many cores
        of its machine, distinct ones while there are enough (manifold3d
        sizes its thread pool from them; it has no setting of its own).
        Default: the machine's cores divided by its workers (at least 1).
        A Dask worker gets its previous cores back after the export; one
        that already ran manifold3d keeps its thread pool's size, confined
        to its cores. Another executor's workers are left as they are (make
        it with :func:`process_pool` to pin them).
    pin : bool
        False: pin no worker (``threads`` then does nothing).
    transaction : bipcad.io.files.Transaction, optional
        Stage the files in the caller's transaction (moved into place when
        it commits, with the caller's other outputs). By default the export
        is its own transaction: ``outdir`` is locked against other runs, the
        files are staged beside it and moved in at the end; with ``force``
        the frames the previous manifest lists and this export does not
        rewrite are removed, so the manifest lists exactly what is there.

    Returns
    -------
    dict : the manifest (``frames`` lists :class:`Frame` records as dicts; ``files`` the written paths)

    Raises
    ------
    BipcadError
        A file exists and ``force`` is not set; or a frame failed (nothing
        of this call is left in ``outdir``); or the morph cannot be pickled
        for worker processes.

    Examples
    --------
    Two processes, each on half of this machine's cores; a Dask cluster, local
    or by its scheduler's address (``docs/distributed.md``)::

        export_frames(exact, np.linspace(0, 1, 9), "frames/", jobs=2)

        from distributed import Client, LocalCluster
        with LocalCluster(n_workers=2, threads_per_worker=1) as cluster, Client(cluster) as client:
            export_frames(exact, np.linspace(0, 1, 9), "frames/", executor=client)
        with Client("tcp://scheduler.example:8786") as client:
            export_frames(exact, np.linspace(0, 1, 101), "frames/", executor=client)
    """
    fmt = fmt.lower().lstrip(".")
    if fmt not in FORMATS:
        raise InvalidParameter(f"unknown frame format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if int(jobs) != jobs or jobs < 1:
        raise InvalidParameter(f"jobs must be a positive integer, got {jobs!r}")
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.ndim != 1 or len(times) == 0:
        raise InvalidParameter("give at least one t")
    from bipcad.exact.assembly import Assembly

    maker, bip = frame_source(source, surface, basis, exact)
    assembly = maker if isinstance(maker, Assembly) else None
    if assembly is not None:  # per frame: each part's own t and weights (checks every t first)
        local = [assembly.local_times(float(t)).tolist() for t in times]
        weights = [[w.tolist() for w in assembly.weights(float(t))] for t in times]
    else:
        n_controls = maker.n_controls if bip is None else len(bip.controls)
        weights = maker.basis.weights(times, n_controls).reshape(len(times), n_controls)  # checks every t first
    outdir = os.fspath(outdir)
    names = [frame_name(prefix, i, float(t), fmt) for i, t in enumerate(times)]
    if len(set(names)) != len(names):
        raise InvalidParameter("two frames would get the same file name")
    from bipcad.io.files import Transaction

    own_txn = transaction is None
    txn = Transaction(force=force) if own_txn else transaction
    try:
        if own_txn:
            targets = names + ([manifest_name(prefix)] if manifest else [])
            existing = [n for n in targets if os.path.exists(os.path.join(outdir, n))]
            if existing and not force:
                also = f" ({len(existing)} of the files do)" if len(existing) > 1 else ""
                raise BipcadError(f"{os.path.join(outdir, existing[0])} already exists{also}; "
                                  f"pass --force (force=True) to overwrite")
        stage = txn.folder(outdir)  # made if missing, locked; this export's files are written there
        if force and manifest:  # the previous run's frames go with its manifest
            for old in _previous_frames(outdir, prefix, names):
                txn.remove(old)
        staged = [txn.stage(os.path.join(outdir, n)) for n in names]
        doc = _render_all(maker, bip, assembly, times, weights, local if assembly is not None else None, fmt,
                          names, prefix, stage, staged, executor, jobs, progress, surface, threads, pin)
        if manifest:
            text = json.dumps(doc, indent=1, allow_nan=False) + "\n"  # always valid JSON: no NaN in it
            _write_staged(stage, manifest_name(prefix), text.encode())
            txn.stage(os.path.join(outdir, manifest_name(prefix)))
        if own_txn:
            txn.commit()
    except BaseException:
        if own_txn:
            txn.abort()
        raise
    doc["files"] = [os.path.join(outdir, n) for n in names]
    if manifest:
        doc["manifest"] = os.path.join(outdir, manifest_name(prefix))
    return doc


def _check_frame(mesh, fmt: str) -> None:
    """A frame's coordinates are finite, and storable in the file format within tolerance."""
    v = np.asarray(mesh.vertices, dtype=float)
    if not np.isfinite(v).all():
        raise BipcadError("its vertices hold NaN or infinite coordinates (a damaged BIP or control?); "
                          "nothing was written: rebuild the BIP from the control files")
    if fmt == "stl" and len(v):
        lost = float(np.abs(v.astype(np.float32).astype(float) - v).max())
        size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
        if lost > STL_TOLERANCE * size:
            reach = float(np.abs(v).max())
            raise BipcadError(f"binary STL stores 32-bit floats, which would move its vertices by up to "
                              f"{lost:.2g} ({lost / size if size else float('inf'):.1g} of its size: its "
                              f"coordinates reach {reach:.3g}); use --format 3mf (format='3mf': exact "
                              f"coordinates), or move the controls nearer the origin")


def _render_all(maker, bip, assembly, times, weights, local, fmt, names, prefix, stage, staged, executor, jobs,
                progress, surface, threads=None, pin=True) -> dict:
    from tqdm import tqdm

    own = dispatch = payload = None
    if threads is not None:
        _threads(threads)
    if executor is None and jobs > 1:  # the morph pickled once, unpickled once by each worker's initializer
        payload = _payload(maker)
        executor = own = process_pool(int(jobs), threads, pin=pin, _morph_payload=payload)
        own._bipcad_morph = payload[0]
    done: dict[int, dict] = {}
    current = [None]  # the frame being collected, for the error message
    bar = tqdm(total=len(times), desc="frames", unit="frame", disable=not progress, file=sys.stderr)

    def keep(i, r):
        _write_staged(stage, names[i], r.pop("data"))
        done[i] = r
        bar.update(1)

    try:
        if executor is None:
            for i, t in enumerate(times):
                current[0] = i
                keep(i, render_frame(maker, float(t), fmt, names[i][:-len(fmt) - 1]))
        else:
            dispatch = _Dispatch(executor, maker, threads, pin, payload)
            futures = {dispatch.submit(float(t), fmt, names[i][:-len(fmt) - 1]): i for i, t in enumerate(times)}
            try:
                for fut in as_completed(futures):
                    current[0] = i = futures[fut]
                    keep(i, fut.result())
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        current[0] = None
    except BaseException as exc:
        if current[0] is None or not isinstance(exc, Exception):
            raise
        i = current[0]
        if isinstance(exc, BipcadError):
            raise type(exc)(f"frame {i} (t = {times[i]:g}): {exc}") from None
        if isinstance(exc, OSError) and exc.errno is not None:
            raise
        raise BipcadError(f"frame {i} (t = {times[i]:g}) failed, so no file of this export was kept: "
                          f"{type(exc).__name__}: {exc}") from exc
    finally:
        bar.close()
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
        if dispatch is not None:
            dispatch.close()
    frames = [Frame(i, float(times[i]), [list(map(float, w)) for w in weights[i]] if assembly is not None
                    else [float(w) for w in weights[i]], done[i]["volume"],
                    done[i]["triangles"], done[i]["watertight"], names[i]) for i in range(len(times))]
    if assembly is not None:
        records = [asdict(f) | {"local_t": local[f.index]} for f in frames]
        return {"format": "bipcad-frames", "version": 1, "file_format": fmt, "kind": "assembly of exact solids",
                "components": [{"name": n, "window": [c.start, c.end], "basis": b.basis.describe(),
                                "controls": [p.name or f"control {k}" for k, p in enumerate(b.controls)]}
                               for n, c, b in zip(assembly.names, assembly.components, assembly.bips)],
                "frames": records}
    if bip is not None:
        controls = [c.name or f"control {k}" for k, c in enumerate(bip.controls)]
    else:
        controls = [p[0].name or f"control {k}" for k, p in enumerate(maker.exact.pieces)]
    agrel = bip is not None and not bip.exact and surface
    return {"format": "bipcad-frames", "version": 1, "file_format": fmt,
            "kind": "AGREL surface" if agrel else "exact solid", "basis": maker.basis.describe(),
            "controls": controls, "frames": [asdict(f) for f in frames]}
