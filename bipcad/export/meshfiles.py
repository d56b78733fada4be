"""One frame as file bytes: binary STL, 3MF or STEP, checked before it is written.

:func:`render_frame` is what a worker runs: it asks the morph for the frame's
arrays (:meth:`~bipcad.core.morph.Morph.frame_arrays`, or
:meth:`~bipcad.core.morph.Morph.surface_arrays` for a display surface), checks
them and returns the file's bytes with the numbers the manifest lists.

The 3MF writer is our own (a fixed zip timestamp, no random UUIDs), so the
same frame always gives the same bytes, serial or parallel.
"""
from __future__ import annotations

import io
import zipfile

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.core.polygons import diag_of
from bipcad.export.float32 import float32_solid, stored_loss

__all__ = ["FORMATS", "STL_TOLERANCE", "threemf_bytes", "mesh_bytes", "render_frame", "check_frame"]

FORMATS = ("stl", "3mf", "step")
# binary STL holds 32-bit floats: a frame is refused when storing it moves a vertex by more
# than this fraction of the frame's size (the float32 rounding of a part far from the origin)
STL_TOLERANCE = 1e-5

_CONTENT_TYPES = ('<?xml version="1.0" encoding="UTF-8"?>\n'
                  '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
                  '<Default Extension="rels" '
                  'ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
                  '<Default Extension="model" '
                  'ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
                  '</Types>\n')
_RELS = ('<?xml version="1.0" encoding="UTF-8"?>\n'
         '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
         '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
         'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>\n')


def _model_xml(vertices: np.ndarray, triangles: np.ndarray, name: str) -> str:
    """The 3MF model part: one object, one build item."""
    verts = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in vertices.tolist())
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in triangles.tolist())
    safe = "".join(ch for ch in name if ch.isalnum() or ch in "._- ")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<model unit="millimeter" xml:lang="en-US" '
            'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
            '<metadata name="Application">bipcad</metadata>'
            f'<resources><object id="1" type="model" name="{safe}"><mesh><vertices>{verts}</vertices>'
            f'<triangles>{tris}</triangles></mesh></object></resources>'
            '<build><item objectid="1"/></build></model>\n')


def threemf_bytes(vertices: np.ndarray, triangles: np.ndarray, name: str = "frame") -> bytes:
    """A 3MF package (core spec) of one mesh, byte-for-byte reproducible.

    Parameters
    ----------
    vertices : (V, 3) float
    triangles : (T, 3) int
    name : str
        The object's name (characters other than letters, digits and ``._- `` dropped).

    Returns
    -------
    bytes : the zip package
    """
    model = _model_xml(np.asarray(vertices, dtype=float), np.asarray(triangles, dtype=np.int64), name)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for path, text in (("[Content_Types].xml", _CONTENT_TYPES), ("_rels/.rels", _RELS),
                           ("3D/3dmodel.model", model)):
            info = zipfile.ZipInfo(path, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, text.encode("utf-8"))
    return out.getvalue()


def mesh_bytes(mesh, fmt: str, name: str = "frame") -> bytes:
    """A trimesh as binary STL (trimesh's writer, deterministic), 3MF (:func:`threemf_bytes`) or STEP.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    fmt : "stl", "3mf" or "step"
    name : str
        The object's name in a 3MF or STEP file.
    """
    if fmt == "stl":
        return mesh.export(file_type="stl")
    if fmt == "3mf":
        return threemf_bytes(mesh.vertices, mesh.faces, name)
    if fmt == "step":  # a B-rep with planar faces (needs the CAD extra: OCP)
        from bipcad.export.step import step_bytes

        return step_bytes(np.asarray(mesh.vertices), np.asarray(mesh.faces), name)
    raise InvalidParameter(f"unknown frame format {fmt!r}; choose one of {', '.join(FORMATS)}")


def render_frame(morph, t: float, fmt: str | None, name: str, surface: bool = False, arrays: bool = False) -> dict:
    """Compute one frame and its file bytes (what a worker runs; module level so it pickles).

    Parameters
    ----------
    morph : Morph
        Its ``frame_arrays(t)`` give the frame (``surface_arrays(t)`` with ``surface``).
    t : float
    fmt : "stl", "3mf", "step" or None
        None: no file (``data`` None), for a frame that only goes on a plate.
    name : str
        The object's name inside the file.
    surface : bool
        Draw the morph's display surface instead of its frame.
    arrays : bool
        Also return the frame's own ``vertices`` and ``triangles`` (a plate places them).

    Returns
    -------
    dict : ``data`` (the file's bytes), ``volume`` (None unless watertight), ``triangles``, ``watertight``
        (and with ``arrays``: ``vertices``, ``faces``)

    Raises
    ------
    BipcadError
        Its coordinates are not finite, or the format cannot hold them within
        :data:`STL_TOLERANCE` of its size, or a closed frame stored as 32-bit floats
        would lose triangles, its closure or its volume (:func:`~bipcad.export.float32.stored_loss`).
    """
    import trimesh

    v, tri = (morph.surface_arrays if surface else morph.frame_arrays)(float(t))
    mesh = trimesh.Trimesh(v, tri, process=False)
    check_frame(mesh.vertices, fmt)
    watertight = bool(mesh.is_watertight)
    volume = float(mesh.volume) if watertight else None
    if volume is not None and not np.isfinite(volume):
        raise BipcadError(f"its volume is {volume}; nothing was written: rebuild the BIP from the control files")
    stored = mesh
    if fmt == "stl" and watertight:
        # the file holds 32-bit floats: its edges shorter than their rounding are collapsed
        # first, else 4 of the tests' 10 real-part frames came out of their files with edges
        # of four triangles (the manifest keeps the frame's own numbers)
        stored = trimesh.Trimesh(*float32_solid(mesh.vertices, mesh.faces), process=False)
        _refuse_loss(stored_loss(stored.vertices, stored.faces, volume), mesh.vertices, volume)
    out = {"data": None if fmt is None else mesh_bytes(stored, fmt, name), "volume": volume,
           "triangles": int(len(mesh.faces)), "watertight": watertight}
    if arrays:
        out.update(vertices=np.asarray(mesh.vertices, dtype=float), faces=np.asarray(mesh.faces, dtype=np.int64))
    return out


def check_frame(vertices, fmt: str) -> None:
    """A frame's coordinates (``vertices : (V, 3) float``) are finite, and storable in the
    file format ``fmt`` within :data:`STL_TOLERANCE` of the frame's size."""
    v = np.asarray(vertices, dtype=float)
    if not np.isfinite(v).all():
        raise BipcadError("its vertices hold NaN or infinite coordinates (a damaged BIP or control?); "
                          "nothing was written: rebuild the BIP from the control files")
    if fmt == "stl" and len(v):
        lost = float(np.abs(v.astype(np.float32).astype(float) - v).max())
        size = diag_of(v)
        if lost > STL_TOLERANCE * size:
            reach = float(np.abs(v).max())
            raise BipcadError(f"binary STL stores 32-bit floats, which would move its vertices by up to "
                              f"{lost:.2g} ({lost / size if size else float('inf'):.1g} of its size: its "
                              f"coordinates reach {reach:.3g}); use --format 3mf (format='3mf': exact "
                              f"coordinates), or move the controls nearer the origin")


def _refuse_loss(loss: str | None, vertices: np.ndarray, volume: float) -> None:
    """A frame whose binary STL would lose what :func:`~bipcad.export.float32.stored_loss`
    names is refused, pointing at 3MF, never written empty or open."""
    if loss is None:
        return
    extent = float(np.ptp(np.asarray(vertices, dtype=float), axis=0).min())
    raise BipcadError(f"binary STL stores 32-bit floats, which would {loss} (the frame's volume is {volume:.3g}, "
                      f"its thinnest extent {extent:.3g}); nothing was written: use --format 3mf (format='3mf': "
                      f"exact coordinates)")
