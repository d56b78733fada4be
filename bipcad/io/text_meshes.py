"""The geometry of mesh files as written (:class:`MeshData`), and the two text
formats read here in full.

* OFF: ``#`` comments anywhere, blank lines, the header variants ``OFF``,
  ``COFF``, ``NOFF``, ``CNOFF``, ``STOFF``, ``nOFF`` (with dimension 3), counts
  on the header line or the next, per-vertex normals, colours and texture
  coordinates (ignored), per-face colours (ignored), polygon faces of mixed
  sizes. 4D files (``4OFF``) and binary OFF are refused.
* OBJ: trimesh triangulates n-gons by fans, which is wrong for non-convex
  polygon faces, and renumbers vertices that carry texture coordinates. Only
  ``v`` and ``f`` lines matter (negative indices, ``i/j/k`` forms, ``\\``
  continuations); everything else is ignored.

Text is decoded as UTF-8 when it is valid UTF-8, else as Latin-1
(:func:`decode_text`). :func:`bipcad.io.readers.read_mesh` is the entry point
that reads a file.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from bipcad.core.errors import InvalidPolyhedron

__all__ = ["MeshData", "parse_off", "parse_obj", "decode_text", "looks_binary"]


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
        """The number of faces (triangles or polygons) as the file gives them."""
        return len(self.faces)


def decode_text(data: bytes) -> str:
    """UTF-8 when valid (a BOM dropped), else Latin-1: every byte maps, and the
    geometry of text mesh formats is ASCII."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def looks_binary(text: str) -> bool:
    """True when decoded text holds a NUL byte near its start: binary data, not a text mesh."""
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
    pos, no, counts = _off_header(lines, path)
    if looks_binary(text):
        raise InvalidPolyhedron(f"{path} is not a mesh file (binary data where OFF text was expected)")
    if len(counts) < 2:
        raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: the OFF counts need vertices and faces)")
    n_v = _int(counts[0], path, no, "the vertex count")
    n_f = _int(counts[1], path, no, "the face count")
    if n_v < 0 or n_f < 0:
        raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: negative counts)")
    _off_counts_fit(n_v, n_f, len(text), path, no)
    body = lines[pos + 1:]
    if n_f == 0:
        raise InvalidPolyhedron(f"{path}: the file contains no triangles (the header gives 0 faces)")
    fast = _off_fast(body, n_v, n_f)
    if fast is not None:
        return MeshData(fast[0], fast[1], None, "off")
    it = iter(body)
    promised = f"the header gives {n_v} vertices and {n_f} faces"
    vertices = _off_vertices(it, n_v, path, promised)
    faces, lens = _off_faces(it, n_v, n_f, path, promised)
    return MeshData(vertices, _faces_out(faces, lens), None, "off")


#: The fewest characters an OFF vertex ("0 0 0" and a separator) and face ("3 0 1 2" and one) take.
_OFF_VERTEX_CHARS, _OFF_FACE_CHARS = 6, 8


def _off_counts_fit(n_v: int, n_f: int, size: int, path: str, no: int) -> None:
    """Refuse header counts the text is too short to hold, before anything is made for
    them (a header that claims 353,535,235,358 vertices would ask for 7.72 TiB)."""
    need = _OFF_VERTEX_CHARS * n_v + _OFF_FACE_CHARS * n_f - 1
    if need > size:
        raise InvalidPolyhedron(
            f"{path} is not a mesh file (line {no}: the header gives {n_v:,} vertices and {n_f:,} faces, which "
            f"take at least {need:,} characters, but the file has {size:,}; its counts are wrong, or it is cut "
            f"short)")


def _off_header(lines: list, path: str):
    """The OFF header: where the counts are and what they are.

    Parameters
    ----------
    lines : list of (int, list of str), the line number and tokens of each line with any

    Returns
    -------
    pos : int, the index in ``lines`` of the line holding the counts
    no : int, its line number
    counts : list of str, its tokens
    """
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
            return pos, no, rest
        pos += 1
        if pos >= len(lines):
            raise InvalidPolyhedron(f"{path}: the file contains no triangles (the OFF header has no counts)")
        no, counts = lines[pos]
        return pos, no, counts
    if re.fullmatch(r"[+-]?\d+", head):  # header keyword left out (Geomview allows it)
        return pos, no, words
    raise InvalidPolyhedron(f"{path} is not a mesh file (line {no}: starts with {head[:20]!a}, not OFF)")


def _off_vertices(it, n_v: int, path: str, promised: str) -> np.ndarray:
    """(n_v, 3) float: the first three numbers of each vertex line (normals, colours,
    texture coordinates after them are ignored); a vertex may run over lines."""
    vertices = np.empty((n_v, 3))
    for i in range(n_v):
        toks, first = _take(it, 3, path, f"{promised}; it ends in vertex {i}")
        try:
            vertices[i] = [float(x) for x in toks[:3]]
        except ValueError:
            raise InvalidPolyhedron(f"{path}: line {first}: vertex {i} has a coordinate that is not a number "
                                    f"({' '.join(toks[:3])!r})") from None
    return vertices


def _off_faces(it, n_v: int, n_f: int, path: str, promised: str):
    """The faces after the vertices: a list of lists of vertex indices, and (n_f,) int
    their sizes (a colour after the indices is ignored; a face may run over lines)."""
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
    return faces, lens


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
    if looks_binary(text):
        raise InvalidPolyhedron(f"{path} is not a mesh file (binary data where OBJ text was expected)")
    text = text.replace("\\\r\n", " ").replace("\\\n", " ")  # line continuations
    verts, v_lines, faces = _obj_records(text, path)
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
    lens = np.asarray([len(idx) for _, idx in faces])
    return MeshData(vertices, _faces_out([f for _, f in faces], lens), None, "obj")


def _obj_records(text: str, path: str):
    """The ``v`` and ``f`` lines of OBJ text (continuations joined).

    Returns
    -------
    verts : list of list of str, the three coordinates of each vertex, as written
    v_lines : list of int, the line number of each vertex
    faces : list of (int, list of int), the line number and the 0-based vertices of each face
    """
    verts, v_lines, faces = [], [], []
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
            faces.append((no, _obj_face(words[1:], len(verts), path, no)))
    return verts, v_lines, faces


def _obj_face(words: list, n: int, path: str, no: int) -> list:
    """The 0-based vertices of a face's ``i``, ``i/j`` or ``i/j/k`` words, ``n`` vertices
    read so far (a negative index counts back from the last of them)."""
    idx = []
    for w in words:
        try:
            i = int(w.split("/", 1)[0])
        except ValueError:
            raise InvalidPolyhedron(f"{path}: line {no}: face index {w!r} is not an integer") from None
        if i == 0:
            raise InvalidPolyhedron(f"{path}: line {no}: face index 0 (OBJ counts vertices from 1)")
        idx.append(i - 1 if i > 0 else n + i)
        if idx[-1] < 0:
            raise InvalidPolyhedron(f"{path}: line {no}: face index {w!r} points before the first vertex")
    return idx
