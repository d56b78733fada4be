"""The saved-BIP file (``.bip``): one compressed ``.npz`` archive.

The archive holds each control's B-rep (vertices, face normals, loops,
triangles: the vertex indices the BIP's tuples refer to must survive), each
piece's structure, and a JSON ``meta`` array: the format's name and version,
the basis, the controls' names and tolerances, each piece's span, and (from
version 2) the arrays' names and their SHA-256. Reading checks every array
against the others before any object is made from it, so that a damaged or
foreign file is one :class:`~bipcad.core.errors.BipcadError` that says what is
wrong, never a numpy error from deep inside a later call. Then, whatever the
version (a checksum only says the arrays are those written, not that what
wrote them was bipcad), the geometry: each control is a sound solid
(:func:`~bipcad.polyhedron.soundness.brep_problem`) and each piece what a BIP
must be (:func:`~bipcad.minkowski.soundness.piece_problem`: closed and facing
out, its faces in the planes of their normals, the support identity), so that
mirrored, moved or zeroed arrays are refused, not turned into frames inside out.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np

from bipcad.core.bases import Span, resolve_basis
from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.core.tolerance import Tolerance
from bipcad.minkowski.construct import Structure
from bipcad.minkowski.soundness import piece_problem
from bipcad.polyhedron.base import Polyhedron
from bipcad.polyhedron.soundness import brep_problem

__all__ = ["write_bip", "read_bip", "SavedPiece"]

_FORMAT = "bipcad-bip"
_VERSION = 2  # 2: the arrays' names and SHA-256 in the metadata
_CONTROL_ARRAYS = ("vertices", "normals", "loops", "loop_sizes", "face_loops", "triangles", "triangle_faces")
_PIECE_ARRAYS = ("tuples", "loops", "offsets", "normals")
_GENERIC_FRACTION = 0.5 + 1 / (7 * np.pi)  # of a piece's span: where its geometry is checked on load


@dataclass(frozen=True)
class SavedPiece:
    """One piece of a saved BIP, as read back.

    Attributes
    ----------
    span : Span
    structure : Structure
    exact : bool
    """

    span: Span
    structure: Structure
    exact: bool


def _checksum(arrays: dict) -> str:
    """SHA-256 over every array's name, dtype, shape and bytes (sorted by name)."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_bip(pieces, path) -> None:
    """Write BIP pieces (controls included) to one ``.npz`` file, atomically: a
    temporary file beside ``path``, flushed to disk, then renamed over it; a
    failure (a full disk) leaves an existing file as it was.

    Parameters
    ----------
    pieces : sequence of BIP
        Over the same controls and basis (one, or a PiecewiseBIP's pieces).
    path : str or PathLike
    """
    ctrl = pieces[0].controls
    arrays = {}
    meta = {"format": _FORMAT, "version": _VERSION, "basis": pieces[0].basis.describe(),
            "controls": [], "tolerances": [], "pieces": []}
    for i, c in enumerate(ctrl):
        _put_control(arrays, i, c)
        meta["controls"].append(c.name)
        meta["tolerances"].append([c.tolerance.relative, c.tolerance.angle, c.tolerance.absolute])
    for j, p in enumerate(pieces):
        s = p.structure
        arrays[f"p{j}_tuples"] = np.asarray(s.tuples, dtype=np.int64)
        arrays[f"p{j}_loops"] = np.asarray(s.loops, dtype=np.int64)
        arrays[f"p{j}_offsets"] = np.asarray(s.offsets, dtype=np.int64)
        arrays[f"p{j}_normals"] = np.asarray(s.normals, dtype=float)
        meta["pieces"].append({"start": float(p.span.start), "stop": float(p.span.stop),
                               "controls": [int(c) for c in p.span.controls], "exact": bool(p.exact),
                               "closed": bool(s.closed)})
    bad = [name for name, a in arrays.items() if a.dtype.kind == "f" and not np.isfinite(a).all()]
    if bad:
        raise BipcadError(f"{os.fspath(path)}: not saved: the BIP holds NaN or infinite numbers ({bad[0]}); "
                          f"build it again from the control files")
    meta["arrays"] = sorted(arrays)
    meta["sha256"] = _checksum(arrays)
    arrays["meta"] = np.frombuffer(json.dumps(meta, allow_nan=False).encode(), dtype=np.uint8)
    from bipcad.io.transactions import write_with

    # np.savez would append ".npz" to other names: write into an open file
    write_with(path, lambda fh: np.savez_compressed(fh, **arrays))


def _put_control(arrays: dict, i: int, c: Polyhedron) -> None:
    """Control ``i``'s B-rep as arrays ``c{i}_*``: the vertex indices the tuples refer to survive."""
    loops = [lp for face in c.face_loops for lp in face]
    arrays[f"c{i}_vertices"] = np.asarray(c.vertices, dtype=float)
    arrays[f"c{i}_normals"] = np.asarray(c.face_normals, dtype=float)
    arrays[f"c{i}_loops"] = np.concatenate(loops).astype(np.int64)
    arrays[f"c{i}_loop_sizes"] = np.array([len(lp) for lp in loops], dtype=np.int64)
    arrays[f"c{i}_face_loops"] = np.array([len(face) for face in c.face_loops], dtype=np.int64)
    arrays[f"c{i}_triangles"] = np.asarray(c.triangles, dtype=np.int64)
    arrays[f"c{i}_triangle_faces"] = np.asarray(c.triangle_faces, dtype=np.int64)


class _Damaged(Exception):
    """Why a file is not a sound saved BIP (becomes one BipcadError)."""


def _sniff(path: str) -> str | None:
    """What a file that is not a zip archive looks like it is, in words (None: nothing known)."""
    with open(path, "rb") as fh:
        head = fh.read(512)
    size = os.path.getsize(path)
    if head.lstrip().lower().startswith(b"solid") or (
            size >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little")):
        return "it is an STL mesh, not a saved BIP; give mesh files as controls (bipcad morph A.stl B.stl ...)"
    for magic, what in ((b"ply", "a PLY mesh"), (b"OFF", "an OFF mesh"), (b"glTF", "a glTF model"),
                        (b"\x93NUMPY", "a single numpy array (.npy)"), (b"\x89PNG", "a PNG image")):
        if head.startswith(magic):
            return f"it is {what}, not a saved BIP"
    if not head:
        return "the file is empty"
    return None


def _index_array(data: dict, name: str, ndim: int, bound: int | None = None, low: int = 0) -> np.ndarray:
    a = data[name]
    if a.dtype.kind not in "iu" or a.ndim != ndim:
        raise _Damaged(f"array {name} is {a.dtype} of shape {a.shape}, expected {ndim}-D integers")
    if a.size and (a.min() < low or (bound is not None and a.max() >= bound)):
        raise _Damaged(f"array {name} holds indices outside [{low}, {bound})")
    return a


def _float_array(data: dict, name: str, width: int = 3) -> np.ndarray:
    a = data[name]
    if a.dtype.kind != "f" or a.ndim != 2 or a.shape[1] != width:
        raise _Damaged(f"array {name} is {a.dtype} of shape {a.shape}, expected (N, {width}) floats")
    if not np.isfinite(a).all():
        raise _Damaged(f"array {name} holds NaN or infinite numbers")
    return a


def read_bip(path, assemble):
    """Read a file written by :func:`write_bip`.

    Parameters
    ----------
    path : str or PathLike
    assemble : callable
        ``assemble(controls, basis, pieces)`` with a list of Polyhedron, the
        basis and a list of :class:`SavedPiece`: the object to return. It runs
        inside the error handling (arrays it cannot take make a damaged file).

    Raises
    ------
    BipcadError
        No such file, a folder, another kind of file, or a damaged archive
        (the message says what is wrong and how to make the file again).
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BipcadError(f"{path}: no such file")
    if os.path.isdir(path):
        raise BipcadError(f"{path}: is a folder, not a saved BIP (.bip) file")
    from bipcad.io.limits import regular_file

    regular_file(path, "a saved BIP (.bip) file")  # a FIFO would block the first read for ever
    fix = f"; save the BIP again (bipcad morph CONTROLS --save {os.path.basename(path)})"
    try:
        return assemble(*_read(path))
    except _Refused as exc:
        raise BipcadError(str(exc)) from None
    except _Damaged as exc:
        reason = str(exc)
        if getattr(exc, "other_format", False):
            fix = ""
    except (KeyError, IndexError, TypeError, ValueError, OSError, EOFError, AttributeError, OverflowError,
            MemoryError) as exc:  # anything a damaged archive can raise on the way
        reason = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # zlib.error, zipfile.BadZipFile and the like
        reason = f"{type(exc).__name__}: {exc}"
    raise BipcadError(f"{path}: damaged or not a bipcad file ({reason}){fix}")


def _read(path: str) -> tuple[list[Polyhedron], object, list[SavedPiece]]:
    """(controls, basis, pieces) of a sound file; :class:`_Damaged` otherwise."""
    meta, data = _open_archive(path)
    names, tols, pms = meta.get("controls"), meta.get("tolerances"), meta.get("pieces")
    if not (isinstance(names, list) and isinstance(tols, list) and isinstance(pms, list) and names
            and len(tols) == len(names) and pms):
        raise _Damaged("its metadata lists no controls or no pieces")
    ctrl = [_read_control(data, i, name, tols[i]) for i, name in enumerate(names)]
    try:
        basis = resolve_basis(meta.get("basis"))
    except (InvalidParameter, KeyError, TypeError) as exc:
        raise _Damaged(f"its basis {meta.get('basis')!r} is not one bipcad knows ({exc})") from None
    pieces = [_read_piece(data, j, pm, ctrl) for j, pm in enumerate(pms)]
    for j, p in enumerate(pieces):
        _check_piece(j, p, ctrl, basis)
    return ctrl, basis, pieces


def _check_piece(j: int, p: SavedPiece, ctrl: list[Polyhedron], basis) -> None:
    """Piece ``j``'s geometry: what a BIP must satisfy
    (:func:`~bipcad.minkowski.soundness.piece_problem`), at a generic ``t`` of its span."""
    active = list(p.span.controls)
    t = p.span.start + _GENERIC_FRACTION * (p.span.stop - p.span.start)
    w = np.asarray(basis.weights(t, len(ctrl)), dtype=float)
    if not (np.isfinite(w).all() and np.all(w[active] > 0)):
        raise _Damaged(f"piece {j}'s controls {active} are not those the basis weighs on its span")
    problem = piece_problem(p.structure, [ctrl[c] for c in active], w[active], p.exact)
    if problem:
        raise _Damaged(f"piece {j}: {problem}")


def _open_archive(path: str) -> tuple[dict, dict]:
    """(metadata, arrays by name) of a bipcad archive whose names and checksum match."""
    import zipfile

    if not zipfile.is_zipfile(path):
        other = _sniff(path)
        exc = _Damaged(other or "not a saved BIP: not a complete zip archive (truncated, or another kind of file)")
        exc.other_format = bool(other) and other != "the file is empty"
        raise exc
    with zipfile.ZipFile(path) as archive:
        data = _arrays(archive, path)  # reads (and CRC-checks) every array
    if "meta" not in data:
        raise _Damaged("not a saved BIP: no bipcad metadata in the archive")
    try:
        meta = json.loads(bytes(data.pop("meta")).decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise _Damaged("its metadata is not JSON") from None
    if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
        raise _Damaged("not a saved BIP: the metadata names no bipcad BIP")
    version = meta.get("version")
    if version not in (1, _VERSION):
        raise _Damaged(f"format version {version!r}; this bipcad reads versions 1 to {_VERSION} "
                       f"(a newer bipcad wrote it?)")
    if version >= 2:
        if sorted(data) != meta.get("arrays"):
            missing = sorted(set(meta.get("arrays") or ()) - set(data))
            raise _Damaged(f"missing array {missing[0]}" if missing else "the arrays are not those saved")
        if _checksum(data) != meta.get("sha256"):
            raise _Damaged("the checksum of its arrays does not match the one saved with them")
    return meta, data


class _Refused(BipcadError):
    """An archive larger than bipcad inflates (a bomb): refused as it is, not as damaged."""


def _arrays(archive, path: str) -> dict:
    """The arrays of an ``.npz`` archive by name (as ``np.load`` names them), inflated
    within :data:`bipcad.io.limits.MAX_INFLATED_BYTES`, each array's shape checked
    against its bytes before it is made."""
    import io

    from bipcad.io.limits import inflated

    data = {}
    for name, raw in inflated(archive, path, _Refused):
        if not name.endswith(".npy"):
            data[name] = raw
            continue
        fh = io.BytesIO(raw)
        fmt = np.lib.format
        header = fmt.read_array_header_1_0 if fmt.read_magic(fh) == (1, 0) else fmt.read_array_header_2_0
        shape, _, dtype = header(fh)
        if dtype.hasobject or int(np.prod(shape, dtype=object)) * dtype.itemsize > len(raw) - fh.tell():
            raise _Damaged(f"array {name[:-4]} declares shape {shape} of {dtype}, more than its bytes hold")
        fh.seek(0)
        data[name[:-4]] = np.lib.format.read_array(fh, allow_pickle=False)
    return data


def _read_control(data: dict, i: int, name, tol) -> Polyhedron:
    """Control ``i`` from its arrays, each checked against the others."""
    for key in _CONTROL_ARRAYS:
        if f"c{i}_{key}" not in data:
            raise _Damaged(f"missing array c{i}_{key}")
    vertices = _float_array(data, f"c{i}_vertices")
    normals = _float_array(data, f"c{i}_normals")
    nv, nf = len(vertices), len(normals)
    loops = _index_array(data, f"c{i}_loops", 1, nv)
    sizes = _index_array(data, f"c{i}_loop_sizes", 1, None, 3)
    per_face = _index_array(data, f"c{i}_face_loops", 1, None, 1)
    triangles = _index_array(data, f"c{i}_triangles", 2, nv)
    tri_faces = _index_array(data, f"c{i}_triangle_faces", 1, nf)
    if (nv < 4 or nf < 4 or int(sizes.sum()) != len(loops) or len(per_face) != nf
            or int(per_face.sum()) != len(sizes) or triangles.shape[1:] != (3,)
            or len(tri_faces) != len(triangles)):
        raise _Damaged(f"control {i}'s arrays do not fit together")
    if not (isinstance(tol, list) and len(tol) == 3 and all(isinstance(x, (int, float)) and np.isfinite(x)
                                                            and x >= 0 for x in tol)):
        raise _Damaged(f"control {i}'s tolerance is {tol!r}")
    split = np.split(loops, np.cumsum(sizes)[:-1])
    face_loops, k = [], 0
    for n in per_face.tolist():
        face_loops.append(tuple(split[k:k + n]))
        k += n
    poly = Polyhedron(vertices, normals, face_loops, triangles, tri_faces, Tolerance(*tol),
                      name if isinstance(name, str) or name is None else str(name))
    problem = brep_problem(poly)
    if problem:
        raise _Damaged(f"control {i}: {problem}")
    return poly


def _read_piece(data: dict, j: int, pm, ctrl: list[Polyhedron]) -> SavedPiece:
    """Piece ``j`` from its metadata ``pm`` and arrays, checked against the controls."""
    for key in _PIECE_ARRAYS:
        if f"p{j}_{key}" not in data:
            raise _Damaged(f"missing array p{j}_{key}")
    if not (isinstance(pm, dict) and isinstance(pm.get("controls"), list) and pm["controls"]
            and all(isinstance(c, int) and 0 <= c < len(ctrl) for c in pm["controls"])
            and all(isinstance(pm.get(k), (int, float)) and np.isfinite(pm[k]) for k in ("start", "stop"))
            and pm["start"] < pm["stop"]):
        raise _Damaged(f"piece {j}'s span is {pm!r}")
    active = pm["controls"]
    tuples = data[f"p{j}_tuples"]
    if tuples.dtype.kind not in "iu" or tuples.ndim != 2 or tuples.shape[1] != len(active) or not len(tuples):
        raise _Damaged(f"array p{j}_tuples is {tuples.dtype} of shape {tuples.shape}, expected (V, "
                       f"{len(active)}) integers")
    for k, c in enumerate(active):
        col = tuples[:, k]
        if col.min() < 0 or col.max() >= len(ctrl[c].vertices):
            raise _Damaged(f"array p{j}_tuples refers to vertices control {c} does not have")
    sloops = _index_array(data, f"p{j}_loops", 1, len(tuples))
    offsets = _index_array(data, f"p{j}_offsets", 1)
    snormals = _float_array(data, f"p{j}_normals")
    if (len(offsets) != len(snormals) + 1 or offsets[0] != 0 or offsets[-1] != len(sloops)
            or np.any(np.diff(offsets) < 3)):
        raise _Damaged(f"piece {j}'s face loops do not fit together")
    s = Structure(tuples, sloops, offsets, snormals, bool(pm.get("closed")))
    return SavedPiece(Span(pm["start"], pm["stop"], tuple(active)), s, bool(pm.get("exact")))
