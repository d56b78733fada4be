"""Frame sequences: one STL or 3MF file per ``t``, and a JSON manifest.

* names are deterministic: ``{prefix}_{i:04d}_t{t:.4f}.{stl|3mf}``, and the
  manifest ``{prefix}-manifest.json`` lists per frame ``t``, the weights of
  every control, the volume (``null`` for an open AGREL surface), the
  triangle count and the file name;
* frames of convex controls are the closed BIP; frames of non-convex
  controls are the exact solid ``S(t)`` (:class:`bipcad.solid.ExactBIP`)
  unless ``surface=True`` asks for the paper's AGREL display surface;
  frames of an :class:`~bipcad.assembly.Assembly` (``models/fig6.py``) are
  the union of its parts' exact solids, each part at its own ``t`` (the
  manifest lists the parts, their windows and per frame their ``local_t``
  and weights);
* the frames are computed by any :class:`concurrent.futures.Executor`
  (``jobs=N`` makes a process pool): the workers only compute and return the
  file's bytes, so an executor on other machines (a Dask cluster's) works
  unchanged; this process writes them;
* all or nothing (:class:`bipcad.files.Transaction`): the output folder is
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

import io
import json
import os
import sys
import zipfile
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import BipcadError, InvalidParameter

__all__ = ["FORMATS", "frame_name", "manifest_name", "Frame", "frame_source", "render_frame", "export_frames",
           "mesh_bytes", "threemf_bytes"]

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
        from ..brep import step_bytes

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

    ``source``: a BIP or PiecewiseBIP, an :class:`~bipcad.solid.ExactBIP`, an
    :class:`~bipcad.assembly.Assembly` (the union of its parts), or a sequence of controls (built here with ``basis``). Convex controls: the
    BIP's own mesh; non-convex: the ExactBIP's solid, or with ``surface`` the
    AGREL surface. ``bip`` is None when an ExactBIP was given. ``exact``: an
    ExactBIP already built for the BIP's controls (else built here).
    """
    from ..assembly import Assembly
    from ..bip import BIP, PiecewiseBIP
    from ..solid import ExactBIP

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
                  manifest: bool = True, basis=None, exact=None, transaction=None) -> dict:
    """Write one frame file per ``t`` (and the manifest) into ``outdir``.

    Parameters
    ----------
    source : BIP, PiecewiseBIP, ExactBIP, Assembly or sequence of controls
    times : (T,) float
        For an Assembly: its shared time (each frame lists every part's own ``local_t``).
    outdir : folder, created if missing
    fmt : "stl", "3mf" or "step"
    executor : concurrent.futures.Executor, optional
        Computes the frames (any executor: process or thread pool, a Dask
        cluster's). Default: ``jobs`` processes, or this process for 1.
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
    transaction : bipcad.files.Transaction, optional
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
        of this call is left in ``outdir``).
    """
    fmt = fmt.lower().lstrip(".")
    if fmt not in FORMATS:
        raise InvalidParameter(f"unknown frame format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if int(jobs) != jobs or jobs < 1:
        raise InvalidParameter(f"jobs must be a positive integer, got {jobs!r}")
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if times.ndim != 1 or len(times) == 0:
        raise InvalidParameter("give at least one t")
    from ..assembly import Assembly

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
    from ..files import Transaction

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
                          names, prefix, stage, staged, executor, jobs, progress, surface)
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
                progress, surface) -> dict:
    from tqdm import tqdm

    own = None
    if executor is None and jobs > 1:
        executor = own = ProcessPoolExecutor(max_workers=int(jobs))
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
            futures = {executor.submit(render_frame, maker, float(t), fmt, names[i][:-len(fmt) - 1]): i
                       for i, t in enumerate(times)}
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
