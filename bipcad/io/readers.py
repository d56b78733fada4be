"""Reading mesh files: vertices, faces, and the precision the format carries.

:func:`read_mesh` is the one entry point. It returns the file's geometry as
written (no welding, no cleaning: that is the ingestion pipeline's work) in a
:class:`MeshData`, together with what the *format* says about precision:

* binary STL, binary PLY with ``float`` vertex properties, glTF / glb
  accessors store 32-bit floats: ``precision = "float32"``;
* text formats (ASCII STL, OBJ, OFF, ASCII PLY, 3MF) are exact as written,
  and so is binary PLY with ``double`` (or integer) coordinates:
  ``precision = None``.

Readers
-------
* STL, PLY, glb / glTF go through trimesh (``process=False``).
* 3MF is read here (:mod:`bipcad.io.threemf`): build items, components and
  transforms applied exactly as the core and production specifications write
  them, the model's unit converted to millimeters.
* OFF and OBJ are read here in full (:mod:`bipcad.io.text_meshes`: polygon
  faces stay polygons, every header variant and index form, comments).

Text is decoded as UTF-8 when it is valid UTF-8, else as Latin-1 (which maps
every byte), so comments in any 8-bit encoding load: the geometry of every
text mesh format is plain ASCII.

Every failure is one :class:`~bipcad.core.errors.InvalidPolyhedron` whose message
starts with the path: ``"part.stl: no such file"``, ``"x.obj is not a mesh
file (...)"``, ``"part.stl: the file is empty"``, ``"a.obj: the file
contains no triangles"``. Only regular files are read (a FIFO or a device is
refused before it is opened), of at most :data:`bipcad.io.limits.MAX_MESH_BYTES`;
a 3MF archive's members inflate to at most
:data:`bipcad.io.limits.MAX_INFLATED_BYTES`.
"""
from __future__ import annotations

import io
import os

import numpy as np

from bipcad.core.errors import InvalidPolyhedron
from bipcad.io import limits
from bipcad.io.text_meshes import MeshData, decode_text, looks_binary, parse_obj, parse_off
from bipcad.io.threemf import read_3mf

__all__ = ["MeshData", "read_mesh", "read_off", "parse_off", "parse_obj", "MESH_EXTENSIONS"]

#: File extensions :func:`read_mesh` reads (lower case, with the dot).
MESH_EXTENSIONS = (".stl", ".obj", ".off", ".ply", ".3mf", ".glb", ".gltf")


def read_mesh(path) -> MeshData:
    """Read a mesh file (STL, OBJ, OFF, PLY, 3MF, glb / glTF).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    MeshData

    Raises
    ------
    InvalidPolyhedron
        When the file is missing, a folder, empty, of an unknown kind, not a
        mesh file of its kind, or holds no faces; the message starts with the
        path.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".scad":
        raise InvalidPolyhedron(f"{path}: an OpenSCAD source is rendered by Polyhedron.load, not read as a mesh file")
    if not os.path.exists(path):
        raise InvalidPolyhedron(f"{path}: no such file")
    if os.path.isdir(path):
        raise InvalidPolyhedron(f"{path}: is a folder, not a mesh file")
    if ext not in MESH_EXTENSIONS:
        kinds = ", ".join(MESH_EXTENSIONS)
        raise InvalidPolyhedron(f"{path}: unknown mesh file type {ext or '(no extension)'!r} (bipcad reads {kinds})")
    data = limits.read_bounded(path, limits.MAX_MESH_BYTES, "a mesh file", InvalidPolyhedron)
    if len(data) == 0:
        raise InvalidPolyhedron(f"{path}: the file is empty")
    if ext == ".off":
        mesh = parse_off(decode_text(data), path)
    elif ext == ".obj":
        mesh = parse_obj(decode_text(data), path)
    elif ext == ".stl":
        mesh = _read_stl(path, data)
    elif ext == ".ply":
        mesh = _read_ply(path, data)
    elif ext == ".3mf":
        mesh = read_3mf(path, data)
    else:  # glb, gltf: POSITION accessors are 32-bit floats
        mesh = _with_trimesh(path, path, ext[1:], "float32", ext[1:])
    return _checked(mesh, path)


def read_off(path):
    """An OFF file as a ``trimesh.Trimesh``, polygon faces triangulated.

    Kept for the callers of ``bipcad.verify.reference.read_off``; new code uses
    :func:`read_mesh`.

    Returns
    -------
    trimesh.Trimesh
    """
    import trimesh

    from bipcad.core.polygons import triangles_from_faces

    mesh = read_mesh(path) if os.fspath(path).lower().endswith(".off") else None
    if mesh is None:
        raise InvalidPolyhedron(f"{os.fspath(path)} is not a mesh file (not an .off file)")
    tri, _ = triangles_from_faces(mesh.vertices, mesh.faces, f"{os.fspath(path)}: ")
    return trimesh.Trimesh(mesh.vertices, tri, process=False)


# ---------------------------------------------------------------- through trimesh


def _read_stl(path: str, data: bytes) -> MeshData:
    """Binary when the size matches the header's triangle count (binary headers
    may start with 'solid' too), ASCII when the file starts with 'solid'."""
    count = int(np.frombuffer(data[80:84], dtype="<u4")[0]) if len(data) >= 84 else -1
    if count >= 0 and len(data) == 84 + 50 * count:
        if count == 0:
            raise InvalidPolyhedron(f"{path}: the file contains no triangles (a binary STL with 0 triangles)")
        return _with_trimesh(path, path, "stl", "float32", "stl-binary")
    text = decode_text(data)
    if text.lstrip()[:5].lower() == "solid" and not looks_binary(text):
        return _with_trimesh(path, io.BytesIO(text.encode("utf-8")), "stl", None, "stl-ascii")
    if count >= 0:
        why = (f"a binary STL's header gives {count} triangles, {84 + 50 * count} bytes, "
               f"but the file has {len(data)} bytes; an ASCII STL starts with 'solid'")
    else:
        why = f"{len(data)} bytes, shorter than a binary STL header, and not ASCII STL"
    raise InvalidPolyhedron(f"{path} is not a mesh file ({why})")


_PLY_FLOAT32 = {"float", "float32"}


def _read_ply(path: str, data: bytes) -> MeshData:
    """PLY through trimesh; the header tells binary from ASCII and the type of
    the vertex coordinates."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise InvalidPolyhedron(f"{path} is not a mesh file (a PLY file starts with 'ply' and has an 'end_header')")
    header = data[:end].decode("latin-1").splitlines()
    fmt, element, types = None, None, {}
    for line in header:
        w = line.split()
        if not w:
            continue
        if w[0] == "format" and len(w) > 1:
            fmt = w[1]
        elif w[0] == "element" and len(w) > 1:
            element = w[1]
        elif w[0] == "property" and element == "vertex" and len(w) == 3 and w[2] in ("x", "y", "z"):
            types[w[2]] = w[1]
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InvalidPolyhedron(f"{path} is not a mesh file (PLY format {fmt!r})")
    if fmt == "ascii":
        return _with_trimesh(path, io.BytesIO(data), "ply", None, "ply-ascii")
    f32 = any(t in _PLY_FLOAT32 for t in types.values())
    return _with_trimesh(path, io.BytesIO(data), "ply", "float32" if f32 else None, "ply-binary")


def _with_trimesh(path: str, source, file_type: str, precision, fmt: str) -> MeshData:
    import trimesh

    try:  # a 3MF / glTF transform scaling by 1e300 overflows: refused after, by the range check
        with np.errstate(over="ignore", invalid="ignore"):
            mesh = trimesh.load(source, file_type=file_type, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for a broken file
        msg = str(exc).strip() or type(exc).__name__
        raise InvalidPolyhedron(f"{path} is not a mesh file ({type(exc).__name__}: {msg[:200]})") from None
    faces = getattr(mesh, "faces", None)
    if faces is None or len(faces) == 0:
        raise InvalidPolyhedron(f"{path}: the file contains no triangles")
    return MeshData(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64), precision, fmt)


def _checked(mesh: MeshData, path: str) -> MeshData:
    """Finite coordinates, (n, 3) shapes, indices in range."""
    v = mesh.vertices
    if v.ndim != 2 or v.shape[1] != 3:
        raise InvalidPolyhedron(f"{path}: vertices of shape {v.shape}, expected (n, 3)")
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    if len(bad):
        raise InvalidPolyhedron(f"{path}: vertex {bad[0]} has a coordinate that is not finite ({v[bad[0]]})")
    if mesh.is_triangles and len(mesh.faces):
        f = mesh.faces
        if f.min() < 0 or f.max() >= len(v):
            j = int(np.flatnonzero((f < 0).any(axis=1) | (f >= len(v)).any(axis=1))[0])
            raise InvalidPolyhedron(f"{path}: face {j} refers to a vertex outside 0..{len(v) - 1}")
    return mesh
