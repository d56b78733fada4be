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
* STL, PLY, 3MF, glb / glTF go through trimesh (``process=False``).
* OFF is read here in full: ``#`` comments anywhere, blank lines, the header
  variants ``OFF``, ``COFF``, ``NOFF``, ``CNOFF``, ``STOFF``, ``nOFF`` (with
  dimension 3), counts on the header line or the next, per-vertex normals,
  colours and texture coordinates (ignored), per-face colours (ignored),
  polygon faces of mixed sizes. 4D files (``4OFF``) and binary OFF are refused.
* OBJ is read here too: trimesh triangulates n-gons by fans, which is wrong
  for non-convex polygon faces, and renumbers vertices that carry texture
  coordinates. Only ``v`` and ``f`` lines matter (negative indices, ``i/j/k``
  forms, ``\\`` continuations); everything else is ignored.

Text is decoded as UTF-8 when it is valid UTF-8, else as Latin-1 (which maps
every byte), so comments in any 8-bit encoding load: the geometry of every
text mesh format is plain ASCII.

Every failure is one :class:`~bipcad.core.errors.InvalidPolyhedron` whose message
starts with the path: ``"part.stl: no such file"``, ``"x.obj is not a mesh
file (...)"``, ``"part.stl: the file is empty"``, ``"a.obj: the file
contains no triangles"``.
"""
from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass

import numpy as np

from bipcad.core.errors import InvalidPolyhedron

__all__ = ["MeshData", "read_mesh", "read_off", "parse_off", "parse_obj", "MESH_EXTENSIONS"]

#: File extensions :func:`read_mesh` reads (lower case, with the dot).
MESH_EXTENSIONS = (".stl", ".obj", ".off", ".ply", ".3mf", ".glb", ".gltf")


@dataclass(frozen=True)
class MeshData:
    """The geometry of a mesh file, as written.

    Attributes
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64, or list of (k,) int64
        Triangles, or polygons (for OFF / OBJ files with faces of more than
        three vertices), indexing ``vertices``.
    precision : str or None
        ``"float32"`` when the file stores 32-bit floats, None when the
        numbers are exact as written.
    format : str
        ``"stl-binary"``, ``"stl-ascii"``, ``"obj"``, ``"off"``,
        ``"ply-binary"``, ``"ply-ascii"``, ``"3mf"``, ``"glb"`` or ``"gltf"``.
    """

    vertices: np.ndarray
    faces: object
    precision: str | None
    format: str

    @property
    def is_triangles(self) -> bool:
        """True when ``faces`` is an (m, 3) array of triangles."""
        return isinstance(self.faces, np.ndarray)

    @property
    def n_faces(self) -> int:
        return len(self.faces)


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
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise InvalidPolyhedron(f"{path}: the file cannot be read ({exc.strerror or exc})") from None
    if len(data) == 0:
        raise InvalidPolyhedron(f"{path}: the file is empty")
    if ext == ".off":
        mesh = parse_off(_decode(data), path)
    elif ext == ".obj":
        mesh = parse_obj(_decode(data), path)
    elif ext == ".stl":
        mesh = _read_stl(path, data)
    elif ext == ".ply":
        mesh = _read_ply(path, data)
    elif ext == ".3mf":
        mesh = _with_trimesh(path, path, "3mf", None, "3mf")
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


# ---------------------------------------------------------------- text


def _decode(data: bytes) -> str:
    """UTF-8 when valid (a BOM dropped), else Latin-1: every byte maps, and the
    geometry of text mesh formats is ASCII."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _looks_binary(text: str) -> bool:
    return "\x00" in text[:4096]


def _faces_out(faces: list, lens: np.ndarray):
    """(m, 3) int64 when every face is a triangle, else a list of (k,) int64."""
    if len(faces) and np.all(lens == 3):
        return np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return [np.asarray(f, dtype=np.int64) for f in faces]


_OFF_HEADER = re.compile(r"^(ST)?(C)?(N)?(4)?(n)?OFF$")


def parse_off(text: str, path: str = "<off>") -> MeshData:
    """Parse the text of an OFF file.

    Parameters
    ----------
    text : str
    path : str
        Named in error messages.

    Returns
    -------
    MeshData
        ``format = "off"``, ``precision = None``.
    """
    # (line number, tokens) of every line that has something besides comments
    split = (line.split("#", 1)[0].split() for line in text.splitlines()) if "#" in text else \
        (line.split() for line in text.splitlines())
    lines = [(no, words) for no, words in enumerate(split, 1) if words]
    if not lines:
        raise InvalidPolyhedron(f"{path}: the file contains no triangles (only comments and blank lines)")
    pos = 0
    no, words = lines[0]
    head = words[0]
    dim = 3
    if head.endswith("OFF"):
        m = _OFF_HEADER.match(head)
        if m is None:
            raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: unknown OFF header {head!r})")
        rest = words[1:]
        if rest and rest[0].upper() == "BINARY":
            raise InvalidPolyhedron(f"{path}: binary OFF is not supported; write the file as text OFF")
        if m.group(5):  # nOFF: the dimension comes next
            if not rest:
                pos += 1
                if pos >= len(lines):
                    raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: nOFF without a dimension)")
                no, rest = lines[pos]
            dim = _int(rest[0], path, no, "the nOFF dimension")
            rest = rest[1:]
        if m.group(4):
            dim += 1
        if dim != 3:
            raise InvalidPolyhedron(f"{path}: line {no}: {head} gives {dim}-dimensional vertices; "
                                    "bipcad reads 3D OFF files only")
        if rest:
            counts = rest
        else:
            pos += 1
            if pos >= len(lines):
                raise InvalidPolyhedron(f"{path}: the file contains no triangles (the OFF header has no counts)")
            no, counts = lines[pos]
    elif re.fullmatch(r"[+-]?\d+", head):  # header keyword left out (Geomview allows it)
        counts = words
    else:
        raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: starts with {head[:20]!a}, not OFF)")
    if _looks_binary(text):
        raise InvalidPolyhedron(f"{path} is not a mesh file (binary data where OFF text was expected)")
    if len(counts) < 2:
        raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: the OFF counts need vertices and faces)")
    n_v = _int(counts[0], path, no, "the vertex count")
    n_f = _int(counts[1], path, no, "the face count")
    if n_v < 0 or n_f < 0:
        raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: negative counts)")
    pos += 1
    body = lines[pos:]
    if n_f == 0:
        raise InvalidPolyhedron(f"{path}: the file contains no triangles (the header gives 0 faces)")
    fast = _off_fast(body, n_v, n_f)
    if fast is not None:
        return MeshData(fast[0], fast[1], None, "off")
    # vertices: the first three numbers of each vertex line (normals, colours,
    # texture coordinates after them are ignored); a vertex may run over lines
    it = iter(body)
    promised = f"the header gives {n_v} vertices and {n_f} faces"
    vertices = np.empty((n_v, 3))
    for i in range(n_v):
        toks, first = _take(it, 3, path, f"{promised}; it ends in vertex {i}")
        try:
            vertices[i] = [float(x) for x in toks[:3]]
        except ValueError:
            raise InvalidPolyhedron(f"{path}: line {first}: vertex {i} has a coordinate that is not a number "
                                    f"({' '.join(toks[:3])!r})") from None
    faces, lens = [], np.empty(n_f, dtype=np.int64)
    for j in range(n_f):
        toks, first = _take(it, 1, path, f"{promised}; it ends in face {j}")
        k = _int(toks[0], path, first, f"the vertex count of face {j}")
        if k < 3:
            raise InvalidPolyhedron(f"{path}: line {first}: face {j} has {k} vertices; a face needs at least 3")
        if len(toks) < 1 + k:
            more, _ = _take(it, 1 + k - len(toks), path, f"{promised}; it ends in face {j}")
            toks = toks + more
        try:
            idx = [int(x) for x in toks[1:1 + k]]  # anything after them is a colour
        except ValueError:
            raise InvalidPolyhedron(f"{path}: line {first}: face {j} has an index that is not an integer") from None
        bad = [x for x in idx if not 0 <= x < n_v]
        if bad:
            raise InvalidPolyhedron(f"{path}: line {first}: face {j} refers to vertex {bad[0]}, "
                                    f"but the file has vertices 0..{n_v - 1}")
        faces.append(idx)
        lens[j] = k
    return MeshData(vertices, _faces_out(faces, lens), None, "off")


def _off_fast(body, n_v: int, n_f: int):
    """(vertices, faces) when every vertex and face has a line of its own and
    nothing is wrong; None sends the caller to the line-by-line reader (which
    also words the errors)."""
    if len(body) < n_v + n_f:
        return None
    vl, fl = body[:n_v], body[n_v:n_v + n_f]
    if any(len(w) < 3 for _, w in vl):
        return None
    try:
        vertices = np.array([w[:3] for _, w in vl], dtype=float).reshape(n_v, 3)
        if all(w[0] == "3" for _, w in fl) and all(len(w) >= 4 for _, w in fl):
            faces = np.array([w[1:4] for _, w in fl], dtype=np.int64).reshape(n_f, 3)
            lens = np.full(n_f, 3)
            flat = faces.ravel()
        else:
            lens = np.array([int(w[0]) for _, w in fl], dtype=np.int64)
            if lens.min() < 3 or any(len(w) < 1 + k for (_, w), k in zip(fl, lens)):
                return None
            faces = [np.array(w[1:1 + k], dtype=np.int64) for (_, w), k in zip(fl, lens)]
            flat = np.concatenate(faces)
    except ValueError:
        return None
    if flat.min() < 0 or flat.max() >= n_v:
        return None
    return vertices, faces if isinstance(faces, np.ndarray) else _faces_out(faces, lens)


def _take(it, n: int, path: str, what: str):
    """The tokens of the next line, followed by more lines while fewer than ``n``."""
    try:
        first, toks = next(it)
        while len(toks) < n:
            toks = toks + next(it)[1]
    except StopIteration:
        raise InvalidPolyhedron(f"{path}: the file ends early ({what})") from None
    return toks, first


def _int(word: str, path: str, no: int, what: str) -> int:
    try:
        return int(word)
    except ValueError:
        raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: {what} {word[:20]!r} is not an integer)") \
            from None


def parse_obj(text: str, path: str = "<obj>") -> MeshData:
    """Parse the text of a Wavefront OBJ file (its ``v`` and ``f`` lines).

    Parameters
    ----------
    text : str
    path : str
        Named in error messages.

    Returns
    -------
    MeshData
        ``format = "obj"``, ``precision = None``; polygon faces stay polygons.
    """
    if _looks_binary(text):
        raise InvalidPolyhedron(f"{path} is not a mesh file (binary data where OBJ text was expected)")
    text = text.replace("\\\r\n", " ").replace("\\\n", " ")  # line continuations
    verts, v_lines, faces, lens = [], [], [], []
    for no, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0]
        words = line.split()
        if not words:
            continue
        key = words[0]
        if key == "v":
            if len(words) < 4:
                raise InvalidPolyhedron(f"{path}: line {no}: a vertex needs three coordinates")
            verts.append(words[1:4])
            v_lines.append(no)
        elif key in ("f", "fo"):
            if len(words) < 4:
                raise InvalidPolyhedron(f"{path}: line {no}: a face needs at least 3 vertices, "
                                        f"this one has {len(words) - 1}")
            n = len(verts)
            idx = []
            for w in words[1:]:
                try:
                    i = int(w.split("/", 1)[0])
                except ValueError:
                    raise InvalidPolyhedron(f"{path}: line {no}: face index {w!r} is not an integer") from None
                if i == 0:
                    raise InvalidPolyhedron(f"{path}: line {no}: face index 0 (OBJ counts vertices from 1)")
                idx.append(i - 1 if i > 0 else n + i)
                if idx[-1] < 0:
                    raise InvalidPolyhedron(f"{path}: line {no}: face index {w!r} points before the first vertex")
            faces.append((no, idx))
            lens.append(len(idx))
    if not verts and not faces:
        raise InvalidPolyhedron(f"{path} is not a mesh file (no vertex 'v' or face 'f' lines)")
    if not faces:
        raise InvalidPolyhedron(f"{path}: the file contains no triangles ({len(verts)} vertices, no faces)")
    try:
        vertices = np.array(verts, dtype=float).reshape(-1, 3)
    except ValueError:
        for no, w in zip(v_lines, verts):
            try:
                [float(x) for x in w]
            except ValueError:
                raise InvalidPolyhedron(f"{path}: line {no}: a vertex coordinate is not a number "
                                        f"({' '.join(w)!r})") from None
        raise
    n = len(vertices)
    for no, idx in faces:
        if max(idx) >= n:
            raise InvalidPolyhedron(f"{path}: line {no}: a face refers to vertex {max(idx) + 1}, "
                                    f"but the file has {n} vertices")
    return MeshData(vertices, _faces_out([f for _, f in faces], np.asarray(lens)), None, "obj")


# ---------------------------------------------------------------- through trimesh


def _read_stl(path: str, data: bytes) -> MeshData:
    """Binary when the size matches the header's triangle count (binary headers
    may start with 'solid' too), ASCII when the file starts with 'solid'."""
    count = int(np.frombuffer(data[80:84], dtype="<u4")[0]) if len(data) >= 84 else -1
    if count >= 0 and len(data) == 84 + 50 * count:
        if count == 0:
            raise InvalidPolyhedron(f"{path}: the file contains no triangles (a binary STL with 0 triangles)")
        return _with_trimesh(path, path, "stl", "float32", "stl-binary")
    text = _decode(data)
    if text.lstrip()[:5].lower() == "solid" and not _looks_binary(text):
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

    try:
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
