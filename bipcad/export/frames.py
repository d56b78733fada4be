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
* all or nothing: each frame is written to a temporary file in the output
  folder; only when every frame has succeeded are they renamed into place
  (then the manifest). When a frame fails, every temporary file is removed
  and the error raised; nothing of this call is left behind.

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
from ..files import temporary_beside

__all__ = ["FORMATS", "frame_name", "manifest_name", "Frame", "frame_source", "render_frame", "export_frames",
           "mesh_bytes", "threemf_bytes"]

FORMATS = ("stl", "3mf", "step")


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
    """Compute one frame and its file bytes (what a worker runs; module level so it pickles)."""
    mesh = maker.mesh(float(t))
    watertight = bool(mesh.is_watertight)
    return {"data": mesh_bytes(mesh, fmt, name), "volume": float(mesh.volume) if watertight else None,
            "triangles": int(len(mesh.faces)), "watertight": watertight}


# ----------------------------------------------------------------- export
def _atomic_write(folder: str, name: str, data: bytes, created: list[str]) -> str:
    fd, tmp = temporary_beside(folder, name)  # ordinary permissions, not mkstemp's 0600
    created.append(tmp)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    return tmp


def export_frames(source, times, outdir, *, fmt: str = "stl", prefix: str = "frame", executor: Executor | None = None,
                  jobs: int = 1, surface: bool = False, force: bool = False, progress: bool = True,
                  manifest: bool = True, basis=None, exact=None) -> dict:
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
    targets = names + ([manifest_name(prefix)] if manifest else [])
    existing = [n for n in targets if os.path.exists(os.path.join(outdir, n))]
    if existing and not force:
        also = f" ({len(existing)} of the files do)" if len(existing) > 1 else ""
        raise BipcadError(f"{os.path.join(outdir, existing[0])} already exists{also}; "
                          f"pass --force (force=True) to overwrite")
    os.makedirs(outdir, exist_ok=True)
    from tqdm import tqdm

    own = None
    if executor is None and jobs > 1:
        executor = own = ProcessPoolExecutor(max_workers=int(jobs))
    created: list[str] = []  # temporary files of this call
    done: dict[int, tuple[str, dict]] = {}
    current = [None]  # the frame being collected, for the error message
    bar = tqdm(total=len(times), desc="frames", unit="frame", disable=not progress, file=sys.stderr)
    try:
        if executor is None:
            for i, t in enumerate(times):
                current[0] = i
                r = render_frame(maker, float(t), fmt, names[i][:-len(fmt) - 1])
                done[i] = (_atomic_write(outdir, names[i], r.pop("data"), created), r)
                bar.update(1)
        else:
            futures = {executor.submit(render_frame, maker, float(t), fmt, names[i][:-len(fmt) - 1]): i
                       for i, t in enumerate(times)}
            try:
                for fut in as_completed(futures):
                    current[0] = i = futures[fut]
                    r = fut.result()
                    done[i] = (_atomic_write(outdir, names[i], r.pop("data"), created), r)
                    bar.update(1)
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        current[0] = None
        frames = [Frame(i, float(times[i]), [list(map(float, w)) for w in weights[i]] if assembly is not None
                        else [float(w) for w in weights[i]], done[i][1]["volume"],
                        done[i][1]["triangles"], done[i][1]["watertight"], names[i]) for i in range(len(times))]
        if assembly is not None:
            records = [asdict(f) | {"local_t": local[f.index]} for f in frames]
            doc = {"format": "bipcad-frames", "version": 1, "file_format": fmt, "kind": "assembly of exact solids",
                   "components": [{"name": n, "window": [c.start, c.end], "basis": b.basis.describe(),
                                   "controls": [p.name or f"control {k}" for k, p in enumerate(b.controls)]}
                                  for n, c, b in zip(assembly.names, assembly.components, assembly.bips)],
                   "frames": records}
        else:
            if bip is not None:
                controls = [c.name or f"control {k}" for k, c in enumerate(bip.controls)]
            else:
                controls = [p[0].name or f"control {k}" for k, p in enumerate(maker.exact.pieces)]
            agrel = bip is not None and not bip.exact and surface
            doc = {"format": "bipcad-frames", "version": 1, "file_format": fmt,
                   "kind": "AGREL surface" if agrel else "exact solid", "basis": maker.basis.describe(),
                   "controls": controls, "frames": [asdict(f) for f in frames]}
        if manifest:
            man_tmp = _atomic_write(outdir, manifest_name(prefix), (json.dumps(doc, indent=1) + "\n").encode(),
                                    created)
        # every frame succeeded: rename into place (the manifest last)
        moved = []
        try:
            for i in range(len(times)):
                final = os.path.join(outdir, names[i])
                os.replace(done[i][0], final)
                moved.append(final)
            if manifest:
                os.replace(man_tmp, os.path.join(outdir, manifest_name(prefix)))
        except BaseException:
            for path in moved:
                if os.path.exists(path):
                    os.unlink(path)
            raise
    except BaseException as exc:
        for path in created:
            if os.path.exists(path):
                os.unlink(path)
        if current[0] is None or isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        i = current[0]
        raise BipcadError(f"frame {i} (t = {times[i]:g}) failed, so no file of this export was kept: "
                          f"{type(exc).__name__}: {exc}") from exc
    finally:
        bar.close()
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
    doc["files"] = [os.path.join(outdir, n) for n in names]
    if manifest:
        doc["manifest"] = os.path.join(outdir, manifest_name(prefix))
    return doc
