"""Bezier Interpolating Polyhedra: build once, animate by weighted sums.

A :class:`BIP` stores, per vertex, one reference into each control's vertex
array (paper section 2, footnote 2), and per face a constant normal and a
loop. Animation is the paper's section 3: (a) the weights for ``t``, (b) the
control points scaled by them, (c) per vertex the sum of its referenced
scaled points. The gather of (c) does not depend on ``t``, so it is done once
at build time; a frame is then one small matrix product.

A B-spline basis with several knot spans gives a :class:`PiecewiseBIP`: one
BIP per span over the controls active there, chosen by ``t``.
"""
from __future__ import annotations

import json
import os
import time

import numpy as np

from bipcad.core.bases import Span, resolve_basis
from bipcad.minkowski.construct import Structure, agrel_structure, convex_structure, hull_structure
from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.minkowski.gauss import GaussMap
from bipcad.polyhedron.base import Polyhedron
from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["BIP", "PiecewiseBIP", "build"]

_FORMAT = "bipcad-bip"
_VERSION = 2  # 2: the arrays' names and SHA-256 in the metadata


def _as_controls(controls) -> list[Polyhedron]:
    controls = list(controls)
    if len(controls) < 1:
        raise InvalidParameter("a BIP needs at least one control polyhedron")
    out = []
    for i, c in enumerate(controls):
        if isinstance(c, Polyhedron):
            out.append(c)
        elif isinstance(c, (str, os.PathLike)):
            out.append(Polyhedron.load(c))
        elif hasattr(c, "vertices") and hasattr(c, "faces"):  # a trimesh.Trimesh
            out.append(Polyhedron.from_mesh(np.asarray(c.vertices), np.asarray(c.faces), name=f"control {i}"))
        else:
            raise InvalidParameter(f"control {i} is a {type(c).__name__}; give a Polyhedron, a mesh file path "
                                   f"or a trimesh.Trimesh")
    return out


class BIP:
    """A BIP over one polynomial piece (a Bezier curve or one B-spline span).

    Attributes
    ----------
    controls : list of Polyhedron
    basis : Bernstein or BSpline
    span : Span
        The parameter interval and the controls active on it.
    structure : Structure
        Vertex tuples, face loops, constant normals.
    exact : bool
        True when every control is convex: then the BIP is exactly the
        boundary of ``S(t)``, a closed polyhedron. Otherwise it is the paper's
        AGREL surface (correct for display, not a solid).
    """

    def __init__(self, controls, basis, span: Span, structure: Structure, exact: bool, build_seconds: float = 0.0):
        self.controls = list(controls)
        self.basis = basis
        self.span = span
        self.structure = structure
        self.exact = exact
        self.build_seconds = build_seconds
        active = list(span.controls)
        # (K, V, 3): the referenced point of each active control, for every BIP vertex
        self._points = np.stack([self.controls[c].vertices[structure.tuples[:, j]] for j, c in enumerate(active)])
        self._triangles, self._triangle_face = structure.triangles()

    # ---------------------------------------------------------------- build
    @classmethod
    def build(cls, controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None):
        """Build the BIP of control polyhedra.

        Parameters
        ----------
        controls : sequence of Polyhedron (or mesh paths, or trimesh meshes)
        basis : None, "bezier", "bspline", "linear", or a basis object
            Default: Bezier of degree ``len(controls) - 1``.
        tolerance : Tolerance

        Returns
        -------
        BIP, or PiecewiseBIP when the basis has several spans.
        """
        start = time.perf_counter()
        ctrl = _as_controls(controls)
        b = resolve_basis(basis, degree, knots)
        # decisions about the sum are only as fine as the coarsest control's data
        tolerance = Tolerance.loosest(tolerance, *(c.tolerance for c in ctrl))
        spans = b.spans(len(ctrl))
        maps = [GaussMap.of(c) for c in ctrl]
        pieces = [cls._build_span(ctrl, maps, b, s, tolerance) for s in spans]
        total = time.perf_counter() - start  # Gaussian maps and all spans
        if len(pieces) == 1:
            pieces[0].build_seconds = total
            return pieces[0]
        out = PiecewiseBIP(pieces)
        out.build_seconds = total
        return out

    @classmethod
    def _build_span(cls, ctrl, maps, basis, span: Span, tol: Tolerance) -> "BIP":
        start = time.perf_counter()
        sub = [maps[i] for i in span.controls]
        exact = all(ctrl[i].is_convex for i in span.controls)
        s = convex_structure(sub, tol) if exact else \
            agrel_structure(sub, tol, [ctrl[i].is_convex for i in span.controls])
        if exact and not s.closed:
            # noisy input made the tolerance decisions disagree: take the hull route
            mid = 0.5 * (span.start + span.stop)
            s = hull_structure(sub, basis.weights(mid, len(ctrl))[list(span.controls)])
            if not s.closed:
                raise BipcadError("internal error: the BIP of convex controls is not closed; please report "
                                  "this with the control meshes")
        return cls(ctrl, basis, span, s, exact, time.perf_counter() - start)

    # ------------------------------------------------------------ evaluate
    @property
    def n_vertices(self) -> int:
        return len(self.structure.tuples)

    @property
    def n_faces(self) -> int:
        return self.structure.n_faces

    @property
    def normals(self) -> np.ndarray:
        """(F, 3) float: the constant face normals (paper section 2)."""
        return self.structure.normals

    def weights(self, t) -> np.ndarray:
        """Weights of the active controls: (k,) for scalar ``t``, (T, k) for an array."""
        w = self.basis.weights(t, len(self.controls))
        if len(self.span.controls) == len(self.controls):
            return w
        return w[..., list(self.span.controls)]

    def _check_t(self, t) -> None:
        if isinstance(t, (float, int)) and self.span.start <= t <= self.span.stop:
            return
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if np.any((tt < self.span.start) | (tt > self.span.stop)):
            bad = tt[(tt < self.span.start) | (tt > self.span.stop)][0]
            raise InvalidParameter(f"t = {bad:g} is outside this BIP's span [{self.span.start:g}, "
                                   f"{self.span.stop:g}]")

    def evaluate(self, t) -> np.ndarray:
        """Vertex positions at ``t``.

        Parameters
        ----------
        t : float or (T,) float

        Returns
        -------
        positions : (V, 3) float for scalar ``t``, else (T, V, 3) float
        """
        self._check_t(t)
        return self._positions(self.weights(t))

    def _positions(self, w: np.ndarray) -> np.ndarray:
        K, V, _ = self._points.shape
        flat = self._points.reshape(K, V * 3)
        if np.ndim(w) == 1:
            # one frame: einsum beats a BLAS call whose threads fight over busy cores
            return np.einsum("k,kj->j", w, flat).reshape(V, 3)
        return (w @ flat).reshape(len(w), V, 3)

    def mesh(self, t):
        """The BIP at ``t`` as a ``trimesh.Trimesh``.

        Where a weight is zero (the ends of the span) the faces that collapse
        are dropped and coincident vertices merged, so ``mesh(0)`` of a convex
        BIP is the first control as a closed mesh.
        """
        import trimesh

        v, tri = self._mesh_arrays(float(t))
        return trimesh.Trimesh(v, tri, process=False)

    @property
    def domain(self) -> tuple[float, float]:
        """(start, stop): this piece's parameter interval."""
        return self.span.start, self.span.stop

    def frame(self, t):
        """:meth:`mesh` (the :class:`~bipcad.core.morph.Morph` name)."""
        return self.mesh(t)

    def frame_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3) float, triangles (T, 3) int) of :meth:`mesh`: the closed
        ``S(t)`` for convex controls, the AGREL surface otherwise."""
        return self._mesh_arrays(float(t))

    def surface_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """What a viewer draws at ``t``: the BIP itself, as :meth:`frame_arrays`."""
        return self._mesh_arrays(float(t))

    def _mesh_arrays(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        self._check_t(t)
        w = self.weights(t)
        v = self._positions(w)
        tri = self._triangles
        zero = w == 0
        if zero.any():
            # collapse vertices that differ only in zero-weight controls
            live = self.structure.tuples[:, ~zero]
            _, first, inverse = np.unique(live, axis=0, return_index=True, return_inverse=True)
            inverse = inverse.reshape(-1)
            tri = inverse[tri]
            tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
            v = v[first]
        return v, tri

    def support_faces(self) -> np.ndarray:
        """(F,) bool: the faces that lie in ``S(t)``'s supporting plane of their normal for every t.

        A face whose feature of every control is at that control's support height
        along the face normal, ``n . F_k = h_{P_k}(n)``, lies in the plane
        ``n . x = sum_k w_k h_{P_k}(n) = h_{S(t)}(n)`` (support functions add), and
        inside ``S(t)``: so it is on the boundary of ``S(t)`` at every t. Every face
        of a convex BIP is one; of an AGREL surface these are the faces a display
        can trust to be visible wherever nothing else of the shape is in front
        (the surplus faces beneath them touch them from inside; a viewer that pulls
        these faces forward by a polygon offset keeps surplus faces from winning
        samples along such contacts). Decided from the controls alone, once.
        """
        s = self.structure
        first = s.tuples[s.loops[s.offsets[:-1]]]  # one vertex tuple per face
        active = [self.controls[c] for c in self.span.controls]
        tol = Tolerance.loosest(TOL, *(c.tolerance for c in active))
        on = np.ones(s.n_faces, dtype=bool)
        for j, c in enumerate(active):
            height = np.einsum("ij,ij->i", s.normals, c.vertices[first[:, j]])
            on &= height >= c.support(s.normals) - tol.linear(c.vertices)
        return on

    def support(self, directions, t) -> np.ndarray:
        """Support function of the evaluated BIP vertices, ``max_v u . v(t)``."""
        return (np.asarray(directions, dtype=float) @ self.evaluate(t).T).max(axis=-1)

    def expected_support(self, directions, t) -> np.ndarray:
        """``sum_i w_i(t) h_{P_i}(u)``: the support function of ``S(t)`` (docs/design.md, section 1)."""
        w = self.weights(t)
        d = np.asarray(directions, dtype=float)
        return sum(wi * self.controls[c].support(d) for wi, c in zip(w, self.span.controls))

    def __repr__(self) -> str:
        kind = "exact convex" if self.exact else "AGREL surface"
        return (f"<BIP {kind}: {len(self.span.controls)} controls, {self.n_vertices} vertices, "
                f"{self.n_faces} faces, t in [{self.span.start:g}, {self.span.stop:g}]>")

    # ------------------------------------------------------------- storage
    def save(self, path) -> None:
        """Write this BIP (controls included) to one ``.npz`` file."""
        _save([self], path)

    @staticmethod
    def load(path):
        """Read a BIP or PiecewiseBIP written by :meth:`save`."""
        return _load(path)


class PiecewiseBIP:
    """A B-spline BIP: one :class:`BIP` per knot span, picked by ``t``."""

    def __init__(self, pieces: list[BIP]):
        self.pieces = list(pieces)
        self.controls = pieces[0].controls
        self.basis = pieces[0].basis
        self.exact = all(p.exact for p in pieces)
        self.build_seconds = sum(p.build_seconds for p in pieces)

    @property
    def domain(self) -> tuple[float, float]:
        return self.pieces[0].span.start, self.pieces[-1].span.stop

    def piece(self, t: float) -> BIP:
        """The BIP of the span containing ``t`` (a knot belongs to the span on its right)."""
        t = float(t)
        lo, hi = self.domain
        if not lo <= t <= hi:
            raise InvalidParameter(f"t = {t:g} is outside the B-spline domain [{lo:g}, {hi:g}]")
        for p in self.pieces:
            if t < p.span.stop:
                return p
        return self.pieces[-1]

    def evaluate(self, t) -> np.ndarray:
        """Vertex positions; an array of ``t`` must lie in one span (vertex counts differ between spans)."""
        if np.ndim(t) == 0:
            return self.piece(t).evaluate(t)
        tt = np.asarray(t, dtype=float)
        owners = {id(self.piece(x)) for x in tt}
        if len(owners) > 1:
            raise InvalidParameter("these t values fall in different knot spans, whose BIPs have different "
                                   "vertices; evaluate them one at a time or use .mesh(t)")
        return self.piece(tt[0]).evaluate(tt)

    def mesh(self, t):
        return self.piece(t).mesh(t)

    def frame(self, t):
        return self.piece(t).mesh(t)

    def frame_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`BIP.frame_arrays` of the span that holds ``t``."""
        return self.piece(t).frame_arrays(t)

    def surface_arrays(self, t) -> tuple[np.ndarray, np.ndarray]:
        return self.piece(t).surface_arrays(t)

    def weights(self, t):
        return self.basis.weights(t, len(self.controls))

    def support(self, directions, t):
        return self.piece(t).support(directions, t)

    def support_faces(self) -> list:
        """:meth:`BIP.support_faces` of every piece, in order."""
        return [p.support_faces() for p in self.pieces]

    def expected_support(self, directions, t):
        return self.piece(t).expected_support(directions, t)

    @property
    def n_vertices(self) -> int:
        return sum(p.n_vertices for p in self.pieces)

    @property
    def n_faces(self) -> int:
        return sum(p.n_faces for p in self.pieces)

    def __repr__(self) -> str:
        return f"<PiecewiseBIP {self.basis!r}: {len(self.pieces)} spans, {self.n_faces} faces in all>"

    def save(self, path) -> None:
        _save(self.pieces, path)

    load = staticmethod(BIP.load)


def build(controls, basis=None, tolerance: Tolerance = TOL, degree=None, knots=None):
    """Shorthand for :meth:`BIP.build`."""
    return BIP.build(controls, basis, tolerance, degree, knots)


def _checksum(arrays: dict) -> str:
    """SHA-256 over every array's name, dtype, shape and bytes (sorted by name)."""
    import hashlib

    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _save(pieces: list[BIP], path) -> None:
    """Write the BIP atomically: a temporary file beside ``path``, flushed to disk, then
    renamed over it; a failure (a full disk) leaves an existing file as it was."""
    ctrl = pieces[0].controls
    arrays = {}
    meta = {"format": _FORMAT, "version": _VERSION, "basis": pieces[0].basis.describe(),
            "controls": [], "tolerances": [], "pieces": []}
    for i, c in enumerate(ctrl):
        # the B-rep itself, so that vertex indices (the tuples' references) survive
        loops = [lp for face in c.face_loops for lp in face]
        arrays[f"c{i}_vertices"] = np.asarray(c.vertices, dtype=float)
        arrays[f"c{i}_normals"] = np.asarray(c.face_normals, dtype=float)
        arrays[f"c{i}_loops"] = np.concatenate(loops).astype(np.int64)
        arrays[f"c{i}_loop_sizes"] = np.array([len(lp) for lp in loops], dtype=np.int64)
        arrays[f"c{i}_face_loops"] = np.array([len(face) for face in c.face_loops], dtype=np.int64)
        arrays[f"c{i}_triangles"] = np.asarray(c.triangles, dtype=np.int64)
        arrays[f"c{i}_triangle_faces"] = np.asarray(c.triangle_faces, dtype=np.int64)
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
    from bipcad.io.files import write_with

    # np.savez would append ".npz" to other names: write into an open file
    write_with(path, lambda fh: np.savez_compressed(fh, **arrays))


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


def _load(path):
    path = os.fspath(path)
    if not os.path.exists(path):
        raise BipcadError(f"{path}: no such file")
    if os.path.isdir(path):
        raise BipcadError(f"{path}: is a folder, not a saved BIP (.bip) file")
    fix = f"; save the BIP again (bipcad morph CONTROLS --save {os.path.basename(path)})"
    try:
        return _read(path)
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


def _read(path: str):
    import zipfile

    if not zipfile.is_zipfile(path):
        other = _sniff(path)
        exc = _Damaged(other or "not a saved BIP: not a complete zip archive (truncated, or another kind of file)")
        exc.other_format = bool(other) and other != "the file is empty"
        raise exc
    with np.load(path, allow_pickle=False) as npz:
        if "meta" not in npz.files:
            raise _Damaged("not a saved BIP: no bipcad metadata in the archive")
        data = {name: npz[name] for name in npz.files}  # reads (and CRC-checks) every array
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
    names, tols, pms = meta.get("controls"), meta.get("tolerances"), meta.get("pieces")
    if not (isinstance(names, list) and isinstance(tols, list) and isinstance(pms, list) and names
            and len(tols) == len(names) and pms):
        raise _Damaged("its metadata lists no controls or no pieces")
    ctrl = []
    for i, name in enumerate(names):
        for key in ("vertices", "normals", "loops", "loop_sizes", "face_loops", "triangles", "triangle_faces"):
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
        tol = tols[i]
        if not (isinstance(tol, list) and len(tol) == 3 and all(isinstance(x, (int, float)) and np.isfinite(x)
                                                                and x >= 0 for x in tol)):
            raise _Damaged(f"control {i}'s tolerance is {tol!r}")
        split = np.split(loops, np.cumsum(sizes)[:-1])
        face_loops, k = [], 0
        for n in per_face.tolist():
            face_loops.append(tuple(split[k:k + n]))
            k += n
        ctrl.append(Polyhedron(vertices, normals, face_loops, triangles, tri_faces, Tolerance(*tol),
                               name if isinstance(name, str) or name is None else str(name)))
    try:
        basis = resolve_basis(meta.get("basis"))
    except (InvalidParameter, KeyError, TypeError) as exc:
        raise _Damaged(f"its basis {meta.get('basis')!r} is not one bipcad knows ({exc})") from None
    pieces = []
    for j, pm in enumerate(pms):
        for key in ("tuples", "loops", "offsets", "normals"):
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
        span = Span(pm["start"], pm["stop"], tuple(active))
        pieces.append(BIP(ctrl, basis, span, s, bool(pm.get("exact"))))
    return pieces[0] if len(pieces) == 1 else PiecewiseBIP(pieces)
