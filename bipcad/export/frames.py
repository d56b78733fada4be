"""Frame sequences: one STL, 3MF or STEP file per ``t`` of any
:class:`~bipcad.core.morph.Morph`, and a JSON manifest.

* :func:`export_frames` takes a Morph and writes its ``frame_arrays(t)``; it
  never builds one. Convex controls: the BIP itself (``bipcad.BIP.build``);
  the exact solid ``S(t)`` of any controls: an
  :class:`~bipcad.exact.exact_bip.ExactBIP` (``bipcad.ExactBIP.build``); the
  paper's AGREL display surface of non-convex controls: their BIP with
  ``surface=True``; an :class:`~bipcad.exact.assembly.Assembly`
  (``models/fig6.py``): the union of its parts' exact solids, each part at its
  own ``t`` (a morph with ``local_times(t)``: the manifest lists the parts,
  their windows and per frame their ``local_t`` and weights);
* names are deterministic: ``{prefix}_{i:04d}_t{t:.4f}.{stl|3mf|step}``, and
  the manifest ``{prefix}-manifest.json`` lists per frame ``t``, the weights
  of every control, the volume (``null`` for an open AGREL surface), the
  triangle count and the file name;
* the frames are computed by any :class:`concurrent.futures.Executor`
  (``jobs=N`` makes a process pool) or a Dask ``distributed.Client``
  (:mod:`bipcad.export.workers`: the morph crosses to each worker once, the
  workers are pinned to their share of the cores); the workers only compute
  and return the file's bytes (:mod:`bipcad.export.meshfiles`); this process
  writes them. ``docs/distributed.md`` shows a Dask ``LocalCluster`` and a
  remote cluster;
* all or nothing (:class:`bipcad.io.transactions.Transaction`): the output folder is
  locked against a second run (``.bipcad.lock``), each frame is written into
  a private staging folder beside the frames (``.bipcad-staging-PID-…``);
  only when every frame has succeeded are they moved into place with the
  manifest. When a frame fails (or a signal stops the run) the staging
  folder is removed and the error raised; nothing of this call is left
  behind, and a later export removes staging a killed one left. With
  ``force`` the frames the previous manifest lists and this export does not
  rewrite are removed, so the manifest lists exactly what is there;
* every frame is checked before it is written: finite coordinates, and for
  STL coordinates that 32-bit floats hold within
  :data:`~bipcad.export.meshfiles.STL_TOLERANCE` of the frame's size (else
  use 3MF); the manifest is strict JSON (no NaN);
* ``plate=FILE.3mf`` (or ``.stl``) also lays the frames out on build plates
  (:mod:`bipcad.export.plate`), in the same transaction, from the same frames
  (the workers return their arrays too); ``outdir=None`` writes only the
  plates. Every footprint is checked against the bed before any frame is
  computed (the exact bounding boxes of :mod:`bipcad.export.curves`);
* the manifest gives per frame its exact bounding box (``bounds``) and, with
  ``plate``, where it went; and ``curves``, the volume and bounding size over
  ``t`` that the keyframe sheet draws (:func:`bipcad.export.curves.curves`).

Same bytes serial or parallel, whichever executor.
"""
from __future__ import annotations

import json
import os
import sys
from concurrent.futures import Executor, as_completed
from dataclasses import asdict, dataclass

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.core.morph import Morph
from bipcad.io.transactions import Transaction
from bipcad.export._common import has_parts
from bipcad.export.curves import bounds_at, curves
from bipcad.export.meshfiles import FORMATS, mesh_bytes, render_frame, threemf_bytes
from bipcad.export.plate import (DEFAULT_BED, DEFAULT_GAP, PlateSpec, object_name, pack, refuse_existing,
                                 stage_plates)
from bipcad.export.workers import (Dispatch, SharedMorph, check_threads, morph_payload, process_pool, stop_pool,
                                   worker_cores)

__all__ = ["FORMATS", "frame_name", "manifest_name", "Frame", "render_frame", "export_frames",
           "mesh_bytes", "threemf_bytes", "process_pool", "worker_cores", "SharedMorph"]


def frame_name(prefix: str, index: int, t: float, ext: str) -> str:
    """``frame_0003_t0.3000.stl``: index first, so names sort in order for any t."""
    return f"{prefix}_{index:04d}_t{t:.4f}.{ext}"


def manifest_name(prefix: str) -> str:
    """``frame-manifest.json`` for the prefix ``frame``."""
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


@dataclass(frozen=True)
class _Plan:
    """What an export writes, decided (and every ``t`` checked) before any file is touched.

    Attributes
    ----------
    morph : Morph
        What renders the frames.
    times : (T,) float
    names : list of str
        The frames' file names, in order.
    fmt : str
    surface : bool
        Render ``surface_arrays`` instead of ``frame_arrays``.
    header : dict
        The manifest's keys before ``frames``.
    records : list of dict
        Per frame, its ``weights`` (and for a morph of parts ``local_t``).
    files : bool
        Write the frame files (False: the frames only go on the plate).
    plate : PlateSpec or None
        The build plates asked for (:class:`bipcad.export.plate.PlateSpec`).
    """

    morph: object
    times: np.ndarray
    names: list
    fmt: str
    surface: bool
    header: dict
    records: list
    files: bool = True
    plate: object = None

    def stem(self, i: int) -> str:
        """Frame ``i``'s name without its extension (the object's name in its file)."""
        return self.names[i][:-len(self.fmt) - 1]


# ------------------------------------------------------------------ plan
def _as_morph(source, basis=None):
    """``source`` when it is a :class:`Morph`; else an error that says what to pass."""
    if isinstance(source, Morph):
        return source
    if isinstance(source, (list, tuple)):
        b = "" if basis is None else ", basis"
        raise InvalidParameter(f"export_frames takes a Morph, not a sequence of controls: pass "
                               f"bipcad.BIP.build(controls{b}) for convex controls, or "
                               f"bipcad.ExactBIP.build(controls{b}) for their exact solids")
    raise InvalidParameter(f"export_frames takes a Morph (a BIP, PiecewiseBIP, ExactBIP, Assembly, or an object "
                           f"with controls, domain, weights(t) and frame_arrays(t)), not a "
                           f"{type(source).__name__}")


def _kind(morph, surface: bool) -> str:
    """The manifest's ``kind``; refuses what would not give the frames asked for."""
    if has_parts(morph):
        if surface:
            raise InvalidParameter("an assembly's frames are its exact solids; surface=True is for one BIP")
        return "assembly of exact solids"
    if getattr(morph, "exact", True) is False:  # a BIP of non-convex controls: its frames are its AGREL surface
        if not surface:
            raise InvalidParameter("the frames of a BIP of non-convex controls are its AGREL display surface, not "
                                   "solids: pass bipcad.ExactBIP.build(bip.controls, bip.basis) for the exact "
                                   "solids, or surface=True for the surface")
        return "AGREL surface"
    return "exact solid"


def _names_of(controls) -> list[str]:
    """The controls' names, ``control k`` for one without."""
    return [getattr(c, "name", None) or f"control {k}" for k, c in enumerate(controls)]


def _header(morph, fmt: str, kind: str) -> dict:
    """The manifest's keys before ``frames``: the controls, or a morph of parts' components."""
    head = {"format": "bipcad-frames", "version": 1, "file_format": fmt, "kind": kind}
    if has_parts(morph):
        head["components"] = [{"name": n, "window": [c.start, c.end], "basis": b.basis.describe(),
                               "controls": _names_of(b.controls)}
                              for n, c, b in zip(morph.names, morph.components, morph.bips)]
        return head
    basis = getattr(morph, "basis", None)
    head["basis"] = basis.describe() if hasattr(basis, "describe") else None
    head["controls"] = _names_of(morph.controls)
    return head


def _records(morph, times: np.ndarray) -> list[dict]:
    """Per frame its weights (a morph of parts: per part, and each part's ``local_t``); checks every t."""
    if has_parts(morph):
        return [{"weights": [[float(x) for x in w] for w in morph.weights(float(t))],
                 "local_t": morph.local_times(float(t)).tolist()} for t in times]
    out = [{"weights": [float(x) for x in np.ravel(morph.weights(float(t)))]} for t in times]
    lo, hi = morph.domain
    bad = times[(times < lo) | (times > hi)]
    if len(bad):
        raise InvalidParameter(f"t = {bad[0]:g} is outside the morph's domain [{lo:g}, {hi:g}]")
    return out


def _plan(source, times, fmt: str, prefix: str, surface: bool, exact, basis, jobs: int, files: bool = True,
          plate=None) -> _Plan:
    """Check the arguments and every ``t`` (the morph's weights at each), before any file is touched."""
    fmt = fmt.lower().lstrip(".")
    if fmt not in FORMATS:
        raise InvalidParameter(f"unknown frame format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if int(jobs) != jobs or jobs < 1:
        raise InvalidParameter(f"jobs must be a positive integer, got {jobs!r}")
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.ndim != 1 or len(times) == 0:
        raise InvalidParameter("give at least one t")
    morph = _as_morph(source, basis)
    if exact is not None and not surface:  # the exact solids of the same controls, built by the caller
        morph = _as_morph(exact)
    kind = _kind(morph, surface)
    records = _records(morph, times)
    names = [frame_name(prefix, i, float(t), fmt) for i, t in enumerate(times)]
    if len(set(names)) != len(names):
        raise InvalidParameter("two frames would get the same file name")
    if plate is not None and surface:
        raise InvalidParameter("a plate holds printable solids; surface=True (--surface) gives the AGREL display "
                               "surface, which is not one: leave it out for the exact solids")
    return _Plan(morph, times, names, fmt, bool(surface), _header(morph, fmt, kind), records, files, plate)


# ---------------------------------------------------------------- render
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


def _render_here(plan: _Plan, keep, current: list) -> None:
    """Every frame in this process, in order."""
    for i, t in enumerate(plan.times):
        current[0] = i
        keep(i, render_frame(plan.morph, float(t), plan.fmt if plan.files else None, plan.stem(i), plan.surface,
                             plan.plate is not None))


def _render_on(plan: _Plan, executor, jobs: int, threads, pin: bool, keep, current: list) -> None:
    """Every frame on ``executor`` (None: a pool of ``jobs`` processes made here), kept as each completes."""
    own = payload = dispatch = None
    stopping = False
    if executor is None:  # the morph pickled once, unpickled once by each worker's initializer
        payload = morph_payload(plan.morph)
        executor = own = process_pool(int(jobs), threads, pin=pin, _morph_payload=payload)
        own._bipcad_morph = payload[0]
    try:
        dispatch = Dispatch(executor, plan.morph, threads, pin, payload)
        futures = {dispatch.submit(float(t), plan.fmt if plan.files else None, plan.stem(i), plan.surface,
                                   plan.plate is not None): i for i, t in enumerate(plan.times)}
        try:
            for fut in as_completed(futures):
                current[0] = i = futures[fut]
                keep(i, fut.result())
        except BaseException:
            for fut in futures:
                fut.cancel()
            stopping = True
            raise
    finally:
        if own is not None:  # bounded: a stopped or stuck worker is ended, and named
            stop_pool(own, grace=1.0 if stopping else 5.0)
        if dispatch is not None:
            dispatch.close()


def _frame_failed(exc: Exception, i: int, t: float):
    """What to raise for frame ``i``'s failure: (error, cause), or None to raise ``exc`` itself."""
    if isinstance(exc, BipcadError):
        return type(exc)(f"frame {i} (t = {t:g}): {exc}"), None
    if isinstance(exc, OSError) and exc.errno is not None:
        return None
    return BipcadError(f"frame {i} (t = {t:g}) failed, so no file of this export was kept: "
                       f"{type(exc).__name__}: {exc}"), exc


def _render(plan: _Plan, stage: str, executor, jobs: int, progress: bool, threads, pin: bool) -> list[dict]:
    """Compute every frame and write its file into ``stage``; returns per frame its
    ``volume``, ``triangles`` and ``watertight``. A failing frame is named in the error."""
    from tqdm import tqdm

    if threads is not None:
        check_threads(threads)
    done: dict[int, dict] = {}
    current = [None]  # the frame being collected, for the error message
    bar = tqdm(total=len(plan.times), desc="frames", unit="frame", disable=not progress, file=sys.stderr)

    def keep(i, r):
        data = r.pop("data")
        if plan.files:
            _write_staged(stage, plan.names[i], data)
        done[i] = r
        bar.update(1)

    try:
        if executor is None and jobs == 1:
            _render_here(plan, keep, current)
        else:
            _render_on(plan, executor, jobs, threads, pin, keep, current)
        current[0] = None
    except Exception as exc:
        failed = None if current[0] is None else _frame_failed(exc, current[0], float(plan.times[current[0]]))
        if failed is None:
            raise
        raise failed[0] from failed[1]
    finally:
        bar.close()
    return [done[i] for i in range(len(plan.times))]


# ------------------------------------------------------ commit, manifest
def _manifest(plan: _Plan, done: list[dict]) -> dict:
    """The manifest: ``plan.header``, a :class:`Frame` record per frame (with its exact bounding box,
    ``bounds``), and ``curves``: the volume and bounding size over ``t`` that the sheet draws
    (:func:`bipcad.export.curves.curves`, from these frames' volumes)."""
    frames = []
    for i, (t, rec, d) in enumerate(zip(plan.times, plan.records, done)):
        frame = Frame(i, float(t), rec["weights"], d["volume"], d["triangles"], d["watertight"], plan.names[i])
        frames.append(asdict(frame) | {k: v for k, v in rec.items() if k != "weights"}
                      | {"bounds": bounds_at(plan.morph, float(t)).tolist()})
    c = curves(plan.morph, plan.times, [d["volume"] for d in done])
    return dict(plan.header, frames=frames, curves=c.record())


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


def _refuse_existing(outdir: str, targets: list[str]) -> None:
    existing = [n for n in targets if os.path.exists(os.path.join(outdir, n))]
    if existing:
        also = f" ({len(existing)} of the files do)" if len(existing) > 1 else ""
        raise BipcadError(f"{os.path.join(outdir, existing[0])} already exists{also}; "
                          f"pass --force (force=True) to overwrite")


def _stage(txn, outdir: str, plan: _Plan, prefix: str, own: bool, force: bool, manifest: bool) -> str:
    """Lock ``outdir`` and stage every file of the export in ``txn``; returns the staging folder."""
    if own and not force:
        _refuse_existing(outdir, plan.names + ([manifest_name(prefix)] if manifest else []))
    stage = txn.folder(outdir)  # made if missing, locked; this export's files are written there
    if force and manifest:  # the previous run's frames go with its manifest
        for old in _previous_frames(outdir, prefix, plan.names):
            txn.remove(old)
    for n in plan.names:
        txn.stage(os.path.join(outdir, n))
    return stage


def _write_manifest(txn, stage: str, outdir: str, prefix: str, doc: dict) -> None:
    text = json.dumps(doc, indent=1, allow_nan=False) + "\n"  # always valid JSON: no NaN in it
    _write_staged(stage, manifest_name(prefix), text.encode())
    txn.stage(os.path.join(outdir, manifest_name(prefix)))


# ---------------------------------------------------------------- plates
def _object_names(plan: _Plan) -> list[str]:
    """The frames' names on a plate: their ``t``, and for a morph of parts each part's own."""
    if has_parts(plan.morph):
        return [object_name(float(t), list(zip(plan.morph.names, rec["local_t"])))
                for t, rec in zip(plan.times, plan.records)]
    return [object_name(float(t)) for t in plan.times]


def _check_fits(plan: _Plan) -> None:
    """Before any frame is computed: every frame's footprint (its exact bounding box, from the
    controls' boxes and the weights) fits the bed, else the error names the frame."""
    sizes = [np.ptp(bounds_at(plan.morph, float(t)), axis=0)[:2] for t in plan.times]
    pack(sizes, plan.plate.bed, plan.plate.gap, _object_names(plan))


def _plates(txn, plan: _Plan, done: list[dict], doc: dict) -> None:
    """Stage the plates of ``plan.plate`` in ``txn``; the manifest lists each frame's place."""
    frames = [(d.pop("vertices"), d.pop("faces")) for d in done]
    paths, placed = stage_plates(txn, plan.plate, frames, _object_names(plan), [d["volume"] for d in done])
    doc["plates"] = paths
    for rec, p in zip(doc["frames"], placed):
        rec["plate"] = p.record(paths[p.plate])


# ---------------------------------------------------------------- export
def _export(plan: _Plan, txn, outdir, prefix: str, own: bool, force: bool, manifest: bool, run) -> dict:
    """Stage everything of the export in ``txn`` (``run(stage)`` renders the frames); returns the manifest."""
    stage = None
    if plan.plate is not None:
        refuse_existing(plan.plate, force)
        _check_fits(plan)
        txn.folder(os.path.dirname(os.path.abspath(plan.plate.path)))  # locked before the work
    if plan.files:
        stage = _stage(txn, outdir, plan, prefix, own, force, manifest)
    done = run(stage)
    doc = _manifest(plan, done)
    if plan.plate is not None:
        _plates(txn, plan, done, doc)
    if plan.files and manifest:
        _write_manifest(txn, stage, outdir, prefix, doc)
    return doc


def export_frames(morph, times, outdir, *, fmt: str = "stl", prefix: str = "frame", executor: Executor | None = None,
                  jobs: int = 1, surface: bool = False, force: bool = False, progress: bool = True,
                  manifest: bool = True, basis=None, exact=None, transaction=None, threads: int | None = None,
                  pin: bool = True, plate=None, bed=DEFAULT_BED, gap: float = DEFAULT_GAP) -> dict:
    """Write one frame file per ``t`` (and the manifest) into ``outdir``, and the build plates
    of ``plate`` (see the module docstring and :mod:`bipcad.export.plate`).

    Parameters
    ----------
    morph : Morph
        A BIP or PiecewiseBIP (convex controls; non-convex with ``surface``), ExactBIP, Assembly or any
        :class:`~bipcad.core.morph.Morph`. Not a sequence of controls: ``bipcad.BIP.build(controls)``.
    times : (T,) float
        For an Assembly its shared time (each frame lists every part's own ``local_t``).
    outdir : folder, created if missing; None: no frame files (only the plates)
    fmt : "stl", "3mf" or "step"
    executor : concurrent.futures.Executor or distributed.Client, optional
        Computes the frames (:mod:`bipcad.export.workers`); default ``jobs`` processes, or this process for 1.
    surface, force, progress, manifest : bool
        ``morph.surface_arrays(t)`` (the AGREL display surface); overwrite files of the same names; a tqdm bar
        on stderr; write ``{prefix}-manifest.json``.
    basis : named in the error for a sequence of controls (a Morph has its own basis)
    exact : Morph, optional
        The exact solids of ``morph``'s controls (an ExactBIP): its frames are written unless ``surface``.
    threads, pin : int or None, bool
        Cores per worker of the pool ``jobs`` makes and of a Dask client, each pinned to its own.
    transaction : bipcad.io.transactions.Transaction, optional
        Stage the files in the caller's transaction; by default the export is its own.
    plate : str, optional
        ``FILE.3mf`` or ``FILE.stl``: the frames laid out on a ``bed`` (X, Y in model units), ``gap`` apart;
        what does not fit goes on ``FILE-2.3mf`` ... (the manifest's ``plates``).

    Returns
    -------
    dict : the manifest (``frames``: :class:`Frame` records as dicts, with ``plate``: where each went;
        ``files``: the written paths; ``plates``)
    """
    if outdir is None and plate is None:
        raise InvalidParameter("give outdir (the frames' folder), plate (a build plate), or both")
    spec = None if plate is None else PlateSpec.of(plate, bed, gap)
    plan = _plan(morph, times, fmt, prefix, surface, exact, basis, jobs, outdir is not None, spec)
    outdir = None if outdir is None else os.fspath(outdir)
    own = transaction is None
    txn = Transaction(force=force) if own else transaction
    try:
        doc = _export(plan, txn, outdir, prefix, own, force, manifest,
                      lambda stage: _render(plan, stage, executor, jobs, progress, threads, pin))
        if own:
            txn.commit()
    except BaseException:
        if own:
            txn.abort()
        raise
    doc["files"] = [os.path.join(outdir, n) for n in plan.names] if plan.files else []
    if manifest and plan.files:
        doc["manifest"] = os.path.join(outdir, manifest_name(prefix))
    return doc
