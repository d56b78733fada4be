"""Build plates: the frames of a morph laid out side by side, ready to slice and print.

* :func:`pack` places the frames' bounding rectangles on a bed of ``X x Y``
  model units, in the order of ``t`` (left to right in shelves, front to back),
  ``gap`` apart and ``gap`` from the bed's edges; what does not fit starts the
  next plate. A frame whose footprint the bed cannot hold is refused, named.
* Each frame keeps its own orientation and is only translated: its lowest
  point rests on z = 0, its bounding rectangle at its place on the plate.
* :func:`plate_bytes` writes one plate: a 3MF package of one object per frame
  (named by its ``t``, and for an assembly by each part's own ``t``; the
  model's ``unit`` is millimetre, as slicers read it; exact coordinates), or a
  binary STL of separate bodies (each stored in 32-bit floats as a frame file
  is: :func:`~bipcad.export.float32.float32_solid`, and refused where
  :func:`~bipcad.export.float32.stored_loss` says the file would lose
  triangles, closure or volume; never written empty).
* :func:`plate_paths`: ``FILE.3mf``, then ``FILE-2.3mf``, ``FILE-3.3mf`` ...

:func:`bipcad.export.frames.export_frames` (``plate=``) computes the frames
once and writes the frame files and the plates in one transaction.
"""
from __future__ import annotations

import io
import os
import struct
import zipfile
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.export.float32 import float32_solid, stored_loss
from bipcad.export.meshfiles import _CONTENT_TYPES, _RELS, STL_TOLERANCE, check_frame

__all__ = ["DEFAULT_BED", "DEFAULT_GAP", "PLATE_FORMATS", "Placement", "PlateSpec", "plate_paths", "check_plate",
           "pack", "place", "plate_bytes", "object_name", "is_our_plate", "refuse_existing", "stage_plates"]

#: a common bed (Prusa i3 MK3: 250 x 210 mm), in model units
DEFAULT_BED = (250.0, 210.0)
#: between the frames, and from the bed's edges
DEFAULT_GAP = 5.0
PLATE_FORMATS = ("3mf", "stl")
#: the first bytes of a binary STL plate's header, and the 3MF model's Application metadata
_STL_HEADER = b"bipcad plate"


@dataclass(frozen=True)
class Placement:
    """Where one frame goes.

    Attributes
    ----------
    index : int
        The frame's index in the export.
    name : str
        The object's name on the plate.
    plate : int
        Which plate, from 0 (``FILE.3mf``); 1 is ``FILE-2.3mf``.
    offset : (3,) float
        The translation that places the frame (its lowest point onto z = 0).
    footprint : (2, 2) float
        ``[[xmin, ymin], [xmax, ymax]]`` of the placed frame on its plate.
    """

    index: int
    name: str
    plate: int
    offset: np.ndarray
    footprint: np.ndarray

    def record(self, path: str) -> dict:
        """The placement as the manifest lists it (``path``: its plate's file)."""
        return {"name": self.name, "plate": os.path.basename(path), "offset": self.offset.tolist(),
                "footprint": self.footprint.tolist()}


@dataclass(frozen=True)
class PlateSpec:
    """The plates an export writes: ``path`` (``FILE.3mf`` or ``FILE.stl``, further plates
    ``FILE-2.3mf`` ...), its ``fmt``, the ``bed`` (X, Y) and the ``gap``, checked
    (:func:`check_plate`; ``PlateSpec.of(path, bed, gap)``)."""

    path: str
    fmt: str
    bed: tuple
    gap: float

    @classmethod
    def of(cls, path, bed=DEFAULT_BED, gap=DEFAULT_GAP) -> "PlateSpec":
        """The spec of ``path``, its bed and gap checked."""
        fmt, bed, gap = check_plate(path, bed, gap)
        return cls(os.fspath(path), fmt, bed, gap)


def plate_paths(path, count: int) -> list[str]:
    """``FILE.3mf``, ``FILE-2.3mf``, ... ``count`` paths of the plates of ``path``."""
    path = os.fspath(path)
    stem, ext = os.path.splitext(path)
    return [path] + [f"{stem}-{k}{ext}" for k in range(2, count + 1)]


def check_plate(path, bed=DEFAULT_BED, gap=DEFAULT_GAP) -> tuple[str, tuple[float, float], float]:
    """The plate's format from its ending, and the bed and gap checked.

    Parameters
    ----------
    path : str
        ``FILE.3mf`` or ``FILE.stl``.
    bed : (float, float)
        The bed's X and Y, positive and finite.
    gap : float
        Positive and finite (touching bodies would make one non-manifold solid of two).

    Returns
    -------
    (fmt, bed, gap)
    """
    fmt = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
    if fmt not in PLATE_FORMATS:
        raise InvalidParameter(f"--plate {path}: a plate is a .3mf (one object per frame) or an .stl (one file of "
                               f"separate bodies); give a file name ending in .3mf or .stl")
    try:
        bx, by = (float(x) for x in bed)
    except (TypeError, ValueError):
        raise InvalidParameter(f"--bed {bed!r}: give the bed's size as X,Y (e.g. 250,210)") from None
    if not (np.isfinite([bx, by]).all() and bx > 0 and by > 0):
        raise InvalidParameter(f"--bed {bx:g},{by:g}: the bed's size must be two positive numbers (e.g. 250,210)")
    try:
        g = float(gap)
    except (TypeError, ValueError):
        raise InvalidParameter(f"--gap {gap!r}: give a positive distance (e.g. 5)") from None
    if not (np.isfinite(g) and g > 0):
        raise InvalidParameter(f"--gap {gap!r}: give a positive distance (frames that touch would print as one "
                               f"solid)")
    return fmt, (bx, by), g


def pack(sizes, bed=DEFAULT_BED, gap=DEFAULT_GAP, names=None) -> list[tuple[int, float, float]]:
    """Shelf packing, in the given order: each rectangle's plate and lower-left corner.

    Parameters
    ----------
    sizes : (N, 2) float
        Each frame's footprint, X by Y.
    bed : (float, float)
    gap : float
        Between rectangles, and from the bed's edges.
    names : list of str, optional
        Named in the error for a rectangle the bed cannot hold.

    Returns
    -------
    list of (plate, x, y)

    Raises
    ------
    BipcadError
        A rectangle larger than the bed less the gap at its edges.
    """
    bx, by = bed
    out = []
    plate, x, y, row = 0, gap, gap, 0.0  # row: the height of the current shelf
    for i, (sx, sy) in enumerate(np.asarray(sizes, dtype=float).reshape(-1, 2)):
        if sx + 2 * gap > bx or sy + 2 * gap > by:
            name = names[i] if names else f"frame {i}"
            raise BipcadError(f"the frame {name} is {sx:.4g} x {sy:.4g}: larger than the bed ({bx:g} x {by:g}, less a gap of "
                              f"{gap:g} at each edge); give a larger bed (--bed X,Y) or a smaller gap (--gap), or "
                              f"scale the controls")
        if x + sx + gap > bx:  # the next shelf
            x, y, row = gap, y + row + gap, 0.0
        if y + sy + gap > by:  # the next plate
            plate, x, y, row = plate + 1, gap, gap, 0.0
        out.append((plate, x, y))
        x += sx + gap
        row = max(row, sy)
    return out


def object_name(t: float, parts=None) -> str:
    """A frame's object name: ``t0.2500``; an assembly's adds each part at its own ``t``,
    ``t0.4000 (top t0.3000, leg t1.0000)``.

    Parameters
    ----------
    t : float
    parts : list of (str, float), optional
        Each part's name and local ``t``.
    """
    name = f"t{t:.4f}"
    if parts:
        name += " (" + ", ".join(f"{n} t{lt:.4f}" for n, lt in parts) + ")"
    return name


def place(frames, names, bed=DEFAULT_BED, gap=DEFAULT_GAP) -> list[Placement]:
    """Lay out ``frames`` on plates (:func:`pack`): each rests on z = 0, none overlap.

    Parameters
    ----------
    frames : list of ((V, 3) float, (T, 3) int)
        The frames' own coordinates.
    names : list of str
        The objects' names (:func:`object_name`).
    bed, gap : as for :func:`pack`

    Returns
    -------
    list of :class:`Placement`, in the frames' order
    """
    lows, highs = [], []
    for (v, tri), name in zip(frames, names):
        v = np.asarray(v, dtype=float)
        if len(tri) == 0 or len(v) == 0:
            raise BipcadError(f"{name}: the frame has no triangles; nothing was written")
        lows.append(v.min(axis=0))
        highs.append(v.max(axis=0))
    lo, hi = np.array(lows), np.array(highs)
    spots = pack(hi[:, :2] - lo[:, :2], bed, gap, names)
    out = []
    for i, (plate, x, y) in enumerate(spots):
        offset = np.array([x, y, 0.0]) - lo[i]
        foot = np.array([[x, y], [x + hi[i, 0] - lo[i, 0], y + hi[i, 1] - lo[i, 1]]])
        out.append(Placement(i, names[i], plate, offset, foot))
    return out


def _model_xml(objects) -> str:
    """The 3MF model part: one mesh object per frame, each a build item, names as XML attributes."""
    res, items = [], []
    for k, (name, v, tri) in enumerate(objects, start=1):
        verts = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in v.tolist())
        tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in tri.tolist())
        res.append(f'<object id="{k}" type="model" name={quoteattr(name)}><mesh><vertices>{verts}</vertices>'
                   f'<triangles>{tris}</triangles></mesh></object>')
        items.append(f'<item objectid="{k}"/>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<model unit="millimeter" xml:lang="en-US" '
            'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
            '<metadata name="Application">bipcad</metadata><metadata name="Title">bipcad plate</metadata>'
            f'<resources>{"".join(res)}</resources><build>{"".join(items)}</build></model>\n')


def _slicer_names(objects) -> str:
    """PrusaSlicer's own part (``Metadata/Slic3r_PE_model.config``) naming each object: without it,
    PrusaSlicer 2.5 names the object of a one-object 3MF after the file, not after its name.
    Other readers ignore the part."""
    rows = []
    for k, (name, _, tri) in enumerate(objects, start=1):
        rows.append(f' <object id="{k}" instances_count="1">\n  <metadata type="object" key="name" '
                    f'value={quoteattr(name)}/>\n  <volume firstid="0" lastid="{len(tri) - 1}">\n   '
                    f'<metadata type="volume" key="name" value={quoteattr(name)}/>\n  </volume>\n </object>\n')
    return '<?xml version="1.0" encoding="UTF-8"?>\n<config>\n' + "".join(rows) + "</config>\n"


def _zip(model: str, names: str) -> bytes:
    """A 3MF package of the model part (and PrusaSlicer's names), byte-for-byte reproducible."""
    types = _CONTENT_TYPES.replace("</Types>", '<Default Extension="config" ContentType="text/xml"/></Types>')
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for path, text in (("[Content_Types].xml", types), ("_rels/.rels", _RELS),
                           ("3D/3dmodel.model", model), ("Metadata/Slic3r_PE_model.config", names)):
            info = zipfile.ZipInfo(path, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, text.encode("utf-8"))
    return out.getvalue()


def _stl_body(name: str, v: np.ndarray, tri: np.ndarray, volume) -> np.ndarray:
    """One body as the STL stores it: (T, 3, 3) float32 corners, checked as a frame file is."""
    lost = float(np.abs(v.astype(np.float32).astype(float) - v).max())
    size = float(np.linalg.norm(np.ptp(v, axis=0)))
    if lost > STL_TOLERANCE * size:
        raise BipcadError(f"{name}: at its place on the STL plate, 32-bit floats would move its vertices by up to "
                          f"{lost:.2g} ({lost / size if size else float('inf'):.1g} of its size); nothing was "
                          f"written: write a .3mf plate (exact coordinates)")
    if volume is not None:
        v, tri = float32_solid(v, tri)
        loss = stored_loss(v, tri, volume)
        if loss is not None:
            extent = float(np.ptp(v, axis=0).min()) if len(v) else 0.0
            raise BipcadError(f"{name}: binary STL stores 32-bit floats, which would {loss} (its volume is "
                              f"{volume:.3g}, its thinnest extent {extent:.3g}); nothing was written: write a "
                              f".3mf plate (exact coordinates)")
    return np.asarray(v, dtype=float)[np.asarray(tri, dtype=np.int64)].astype(np.float32)


def _stl(bodies) -> bytes:
    """A binary STL of separate bodies (normals computed from the stored corners)."""
    corners = np.concatenate(bodies) if bodies else np.zeros((0, 3, 3), np.float32)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]).astype(np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0).astype(np.float32)
    record = np.zeros(len(corners), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    record["n"], record["v"] = normals, corners
    header = (_STL_HEADER + f" of {len(bodies)} bodies".encode()).ljust(80, b" ")[:80]
    return header + struct.pack("<I", len(corners)) + record.tobytes()


def plate_bytes(fmt: str, objects, volumes=None) -> bytes:
    """One plate's file.

    Parameters
    ----------
    fmt : "3mf" or "stl"
    objects : list of (str, (V, 3) float, (T, 3) int)
        Each object's name and its placed coordinates.
    volumes : list of float or None, optional
        Each object's own volume: an STL body is refused when 32-bit floats lose it
        (:func:`~bipcad.export.float32.stored_loss`).

    Returns
    -------
    bytes
    """
    objects = [(n, np.asarray(v, dtype=float), np.asarray(t, dtype=np.int64)) for n, v, t in objects]
    if not objects or any(len(t) == 0 for _, _, t in objects):
        raise BipcadError("a plate with no triangles would be empty; nothing was written")
    if fmt == "3mf":
        return _zip(_model_xml(objects), _slicer_names(objects))
    if fmt == "stl":
        volumes = [None] * len(objects) if volumes is None else volumes
        return _stl([_stl_body(n, v, t, vol) for (n, v, t), vol in zip(objects, volumes)])
    raise InvalidParameter(f"unknown plate format {fmt!r}; choose one of {', '.join(PLATE_FORMATS)}")


def is_our_plate(path) -> bool:
    """True when ``path`` is a plate bipcad wrote (its STL header or its 3MF's metadata say so):
    a previous run's extra plate, which ``force`` may remove."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(len(_STL_HEADER))
        if head == _STL_HEADER:
            return True
        with zipfile.ZipFile(path) as z:
            text = z.read("3D/3dmodel.model")[:2000].decode("utf-8", "replace")
        return '<metadata name="Title">bipcad plate</metadata>' in text
    except (OSError, zipfile.BadZipFile, KeyError):
        return False


def _numbered(path) -> list[str]:
    """The files beside ``path`` named as its further plates (``FILE-2.3mf`` ...), in order."""
    import re

    folder, base = os.path.split(os.path.abspath(os.fspath(path)))
    stem, ext = os.path.splitext(base)
    pattern = re.compile(re.escape(stem) + r"-([0-9]+)" + re.escape(ext) + "$")
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    found = sorted((int(m.group(1)), n) for n in names if (m := pattern.match(n)) and int(m.group(1)) >= 2)
    return [os.path.join(folder, n) for _, n in found]


def refuse_existing(spec: PlateSpec, force: bool) -> None:
    """Before any work: without ``force`` neither the plate nor a further plate of its name
    (``FILE-2.3mf`` ...) may be there already."""
    if force:
        return
    there = [p for p in [os.path.abspath(spec.path), *_numbered(spec.path)] if os.path.lexists(p)]
    if there:
        also = f" (and {len(there) - 1} more of its plates)" if len(there) > 1 else ""
        raise BipcadError(f"{there[0]} already exists{also}; pass --force (force=True) to overwrite")


def stage_plates(txn, spec: PlateSpec, frames, names, volumes) -> tuple[list[str], list[Placement]]:
    """Lay out the frames and stage their plates in ``txn`` (an earlier run's further plates
    that this one does not rewrite are removed with them, when bipcad wrote them).

    Parameters
    ----------
    txn : bipcad.io.transactions.Transaction
    spec : PlateSpec
    frames : list of ((V, 3) float, (T, 3) int)
    names : list of str
        The objects' names.
    volumes : list of float or None
        Each frame's volume (an STL body is checked against it).

    Returns
    -------
    (paths, placements) : the plates staged, and where each frame went
    """
    for name, (v, _), volume in zip(names, frames, volumes):
        check_frame(v, None)
        if volume is None:
            raise BipcadError(f"the frame {name} is not a closed solid (its surface has open edges), and a plate "
                              f"holds printable solids; nothing was written")
    placed = place(frames, names, spec.bed, spec.gap)
    count = max(p.plate for p in placed) + 1
    paths = plate_paths(spec.path, count)
    for k, path in enumerate(paths):
        mine = [p for p in placed if p.plate == k]
        objects = [(p.name, np.asarray(frames[p.index][0], dtype=float) + p.offset, frames[p.index][1]) for p in mine]
        data = plate_bytes(spec.fmt, objects, [volumes[p.index] for p in mine])
        staged = txn.stage(path)
        with open(staged, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    written = {os.path.abspath(p) for p in paths}
    for old in _numbered(spec.path):
        if old not in written and is_our_plate(old):
            txn.remove(old)
    return paths, placed
