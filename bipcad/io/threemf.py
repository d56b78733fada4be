"""Reading 3MF packages as the 3MF core and production specifications write them.

A 3MF file is a zip (an OPC package) whose root model part (named by the
``3dmodel`` relationship of ``_rels/.rels``) holds ``<object>`` resources — a
``<mesh>`` of vertices and triangles, or ``<components>`` placing other objects —
and a ``<build>`` whose items place objects. :func:`read_3mf` applies every
item's and component's ``transform`` exactly as written: the 3x4 matrix
``m00 m01 m02 m10 m11 m12 m20 m21 m22 m30 m31 m32`` maps a point ``p`` (a row)
to ``p @ [[m00 m01 m02] [m10 m11 m12] [m20 m21 m22]] + [m30 m31 m32]``, a
component's transform before its parent's (no snapping of near-rigid matrices
to rotations, which trimesh's scene graph does); a transform of negative
determinant reverses the triangles (the shape keeps a positive volume, core
spec 3.3). The ``unit`` of the model (millimeter by default, micron,
centimeter, inch, foot, meter) is converted to millimeters.

Production extension: an item's or a root component's ``p:path`` names another
model part of the package whose objects it places (its build is ignored; a
component with a path there is refused, as the specification requires).

Objects of type ``model`` and ``solidsupport`` are read; ``support`` and
``surface`` objects (not solids: the specification lets a consumer ignore
support) are left out with a warning; an item placing an ``other`` object, a
cycle of components, a missing object, a singular transform, a beam lattice
(geometry this reader does not build), a DOCTYPE, or XML that is not well
formed are refused, each in one line naming the file and the object.

Hostile input: the package's members inflate within
:data:`bipcad.io.limits.MAX_INFLATED_BYTES` (counted while they inflate), the
XML parser neither loads DTDs nor reaches the network, and the triangles the
build places (components may repeat an object many times) are counted before
anything is placed: at most :data:`bipcad.io.limits.MAX_PLACED_TRIANGLES`.
"""
from __future__ import annotations

import io
import warnings
import zipfile
from dataclasses import dataclass, field

import numpy as np

from bipcad.core.errors import InvalidPolyhedron
from bipcad.io import limits
from bipcad.io.text_meshes import MeshData

__all__ = ["read_3mf", "UNITS", "CORE_NAMESPACES"]

#: The core namespaces: 3MF 1.x, and the 0.93 draft (``2013/01``) lib3mf still reads.
CORE_NAMESPACES = ("http://schemas.microsoft.com/3dmanufacturing/core/2015/02",
                   "http://schemas.microsoft.com/3dmanufacturing/2013/01")
_PRODUCTION = "http://schemas.microsoft.com/3dmanufacturing/production/2015/06"
_BEAMS = "http://schemas.microsoft.com/3dmanufacturing/beamlattice/2017/02"
_SLICE = "http://schemas.microsoft.com/3dmanufacturing/slice/2015/07"
_RELS = "http://schemas.openxmlformats.org/package/2006/relationships"
_MODEL_REL = "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"
#: Millimeters per unit of each ``unit`` the core specification allows.
UNITS = {"micron": 1e-3, "millimeter": 1.0, "centimeter": 10.0, "inch": 25.4, "foot": 304.8, "meter": 1000.0}
_IMAGES = (".png", ".jpg", ".jpeg", ".gif", ".bmp", ".tif", ".tiff", ".webp")
_SOLID, _SKIPPED = ("model", "solidsupport"), ("support", "surface")
_TYPES = _SOLID + _SKIPPED + ("other",)


@dataclass
class _Object:
    """One ``<object>``: its type and a mesh, or components ``(part, objectid, matrix)``."""

    type: str
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    components: list = field(default_factory=list)


@dataclass
class _Model:
    """One model part: its unit and its objects by id."""

    unit: str
    objects: dict
    items: list  # (part, objectid, matrix, label); only the root's are used


def read_3mf(path: str, data: bytes) -> MeshData:
    """The triangles a 3MF package's build places, in millimeters, as written.

    Parameters
    ----------
    path : str
        The file, for the messages.
    data : bytes
        Its bytes (already read within :data:`bipcad.io.limits.MAX_MESH_BYTES`).

    Returns
    -------
    MeshData
        Every placed mesh's vertices (transformed) and triangles, one body after
        another; ``precision`` None (text numbers, exact as written).

    Raises
    ------
    InvalidPolyhedron
        One line starting with the path, for a package that is not a 3MF file
        or places nothing bipcad can read as a solid.
    """
    parts = _package(path, data)
    root = _root_part(path, parts)
    models = {root: _parse_model(path, root, parts[root], True)}
    unit = models[root].unit
    placements = _placements(path, models, parts, root)
    if not placements:
        raise InvalidPolyhedron(f"{path}: the file contains no triangles (its build places no mesh)")
    vertices, triangles, offset = [], [], 0
    for obj, matrix in placements:
        with np.errstate(over="ignore", invalid="ignore"):  # a 1e300 scale: refused after, by the range check
            vertices.append(obj.vertices @ matrix[:3] + matrix[3])
        tri = obj.triangles if np.linalg.slogdet(matrix[:3])[0] > 0 else obj.triangles[:, ::-1]
        triangles.append(tri + offset)
        offset += len(obj.vertices)
    v = np.concatenate(vertices)
    if UNITS[unit] != 1.0:
        with np.errstate(over="ignore"):
            v = v * UNITS[unit]
    return MeshData(v, np.concatenate(triangles), None, "3mf")


# ---------------------------------------------------------------- the package


def _package(path: str, data: bytes) -> dict:
    """The package's parts but images (thumbnails, textures) by lower-case name
    (OPC part names are case-insensitive), inflated within the limits."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise InvalidPolyhedron(f"{path} is not a mesh file (not a zip archive, which a 3MF file is: {exc})") from None
    wanted = lambda name: not name.lower().endswith(_IMAGES) and not name.endswith("/")  # noqa: E731
    parts = {}
    try:
        with archive:
            for name, member in limits.inflated(archive, path, InvalidPolyhedron, keep=wanted):
                if wanted(name):
                    parts[name.lstrip("/").lower()] = member
    except InvalidPolyhedron:  # a zip bomb, worded by limits.inflated
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, NotImplementedError, RuntimeError) as exc:
        raise InvalidPolyhedron(f"{path} is not a mesh file (a damaged zip archive: {exc})") from None
    return parts


def _root_part(path: str, parts: dict) -> str:
    """The root model part: the target of ``_rels/.rels``'s 3dmodel relationship
    (or, with no such relationship, the package's one model part)."""
    rels = parts.get("_rels/.rels")
    if rels is not None:
        for _, el in _elements(path, "_rels/.rels", rels):
            if el.tag == f"{{{_RELS}}}Relationship" and el.get("Type") == _MODEL_REL:
                target = (el.get("Target") or "").lstrip("/").lower()
                if target not in parts:
                    raise InvalidPolyhedron(f"{path}: the root model part {el.get('Target')!r} that _rels/.rels "
                                            f"names is not in the package")
                return target
    models = sorted(name for name in parts if name.endswith(".model"))
    if len(models) == 1:
        return models[0]
    raise InvalidPolyhedron(f"{path} is not a mesh file (no 3D model part: _rels/.rels names none, and the "
                            f"package holds {len(models)} .model parts)")


def _elements(path: str, part: str, data: bytes):
    """``(event, element)`` of a part's XML, parsed without DTDs or the network;
    a DOCTYPE (which no 3MF part has) or XML that is not well formed is refused."""
    from lxml import etree

    parse = etree.iterparse(io.BytesIO(data), events=("start", "end"), resolve_entities=False,
                            no_network=True, load_dtd=False, huge_tree=False, remove_comments=True)
    first = True
    try:
        for event, el in parse:
            if first:
                first = False
                if el.getroottree().docinfo.doctype:
                    raise InvalidPolyhedron(f"{path}: {part} has a DOCTYPE, which 3MF parts do not have; refused")
            yield event, el
    except etree.XMLSyntaxError as exc:
        raise InvalidPolyhedron(f"{path} is not a mesh file ({part} is not well-formed XML: {exc})") from None


# ---------------------------------------------------------------- one model part


def _parse_model(path: str, part: str, data: bytes, is_root: bool) -> _Model:
    """A model part's unit, objects and build items, streamed (each vertex and
    triangle element is freed once read)."""
    state = _PartReader(path, part, is_root)
    for event, el in _elements(path, part, data):
        state.feed(event, el)
    if state.unit is None:
        raise InvalidPolyhedron(f"{path} is not a mesh file ({part} has no <model> element)")
    return _Model(state.unit, state.objects, state.items)


class _PartReader:
    """The state of one model part's stream of XML events."""

    def __init__(self, path: str, part: str, is_root: bool):
        self.path, self.part, self.is_root = path, part, is_root
        self.unit, self.ns, self.objects, self.items = None, None, {}, []
        self._object = None  # (id, type, xs, ys, zs, v1s, v2s, v3s, components, beams)

    def where(self) -> str:
        """The message's prefix: the file, and the part when it is not the root."""
        return f"{self.path}: " if self.is_root else f"{self.path}: {self.part}: "

    def feed(self, event: str, el) -> None:
        """Take one ``start`` or ``end`` event."""
        ns, _, local = el.tag.rpartition("}")
        ns = ns[1:]
        if self.unit is None:
            self._model(el, ns, local)
            return
        if event == "start":
            if ns == self.ns and local == "object":
                self._start_object(el)
            elif ns == _BEAMS and local == "beam" and self._object is not None:
                self._object[9].append(1)
            return
        if ns != self.ns:
            return
        if local == "vertex" and self._object is not None:
            o = self._object
            o[2].append(el.get("x"))
            o[3].append(el.get("y"))
            o[4].append(el.get("z"))
            _free(el)
        elif local == "triangle" and self._object is not None:
            o = self._object
            o[5].append(el.get("v1"))
            o[6].append(el.get("v2"))
            o[7].append(el.get("v3"))
            _free(el)
        elif local == "component" and self._object is not None:
            self._object[8].append(self._reference(el, f"a component of object {self._object[0]}"))
        elif local == "object" and self._object is not None:
            self._end_object()
        elif local == "item":
            self.items.append(self._reference(el, f"build item {len(self.items) + 1}") + (len(self.items) + 1,))

    def _model(self, el, ns: str, local: str) -> None:
        if local != "model" or ns not in CORE_NAMESPACES:
            raise InvalidPolyhedron(f"{self.path} is not a mesh file ({self.part}'s root element is {el.tag!r}, "
                                    f"not a 3MF <model>)")
        self.ns, unit = ns, el.get("unit", "millimeter")
        if unit not in UNITS:
            raise InvalidPolyhedron(f"{self.where()}unit {unit!r} is not a 3MF unit (one of {', '.join(UNITS)})")
        self.unit = unit

    def _start_object(self, el) -> None:
        oid, kind = el.get("id"), el.get("type", "model")
        if oid is None:
            raise InvalidPolyhedron(f"{self.where()}an <object> has no id")
        if kind not in _TYPES:
            raise InvalidPolyhedron(f"{self.where()}object {oid} has type {kind!r}, not a 3MF object type "
                                    f"(one of {', '.join(_TYPES)})")
        if el.get(f"{{{_SLICE}}}meshresolution") == "lowres":
            raise InvalidPolyhedron(f"{self.where()}object {oid}'s mesh is a low-resolution stand-in for its "
                                    f"slices (3MF slice extension), which bipcad does not read")
        self._object = (oid, kind, [], [], [], [], [], [], [], [])

    def _end_object(self) -> None:
        oid, kind, xs, ys, zs, v1, v2, v3, components, beams = self._object
        self._object = None
        if oid in self.objects:
            raise InvalidPolyhedron(f"{self.where()}two objects have the id {oid}")
        if beams:
            raise InvalidPolyhedron(f"{self.where()}object {oid} is a beam lattice ({len(beams)} beams, the 3MF "
                                    f"beam lattice extension), which bipcad does not read")
        obj = _Object(kind, components=components)
        if xs or v1 or not components:
            obj.vertices = _numbers(self, oid, "vertex", (xs, ys, zs), ("x", "y", "z"), float)
            obj.triangles = _numbers(self, oid, "triangle", (v1, v2, v3), ("v1", "v2", "v3"), np.int64)
            bad = (obj.triangles < 0) | (obj.triangles >= len(obj.vertices))
            if bad.any():
                j = int(np.flatnonzero(bad.any(axis=1))[0])
                raise InvalidPolyhedron(f"{self.where()}object {oid}: triangle {j} refers to a vertex outside "
                                        f"0..{len(obj.vertices) - 1}")
        self.objects[oid] = obj

    def _reference(self, el, what: str) -> tuple:
        """``(part, objectid, matrix)`` of an item or a component."""
        oid = el.get("objectid")
        if oid is None:
            raise InvalidPolyhedron(f"{self.where()}{what} has no objectid")
        target = el.get(f"{{{_PRODUCTION}}}path")
        if target is not None and not self.is_root:
            raise InvalidPolyhedron(f"{self.where()}{what} has a path (production extension), which only the "
                                    f"root model part may have")
        part = self.part if target is None else target.lstrip("/").lower()
        return part, oid, _matrix(self.where(), what, el.get("transform"))


def _free(el) -> None:
    """Drop a read element and its earlier siblings (the stream keeps no tree)."""
    el.clear()
    parent = el.getparent()
    if parent is not None:
        while el.getprevious() is not None:
            del parent[0]


def _numbers(reader: _PartReader, oid: str, what: str, columns, names, dtype) -> np.ndarray:
    """An ``(n, 3)`` array of one object's vertex coordinates or triangle indices."""
    for col, name in zip(columns, names):
        if None in col:
            i = col.index(None)
            raise InvalidPolyhedron(f"{reader.where()}object {oid}: {what} {i} has no {name}")
    try:
        return np.array(columns, dtype=dtype).T.reshape(-1, 3)
    except (ValueError, OverflowError):
        for col, name in zip(columns, names):
            for i, text in enumerate(col):
                try:
                    np.array([text], dtype=dtype)
                except (ValueError, OverflowError):
                    raise InvalidPolyhedron(f"{reader.where()}object {oid}: {what} {i} has {name}={text!r}, "
                                            f"not a number") from None
        raise


def _matrix(where: str, what: str, text: str | None) -> np.ndarray:
    """A 4x3 matrix (rows m0*, m1*, m2*, then the translation) from a ``transform``."""
    if text is None:
        return np.vstack([np.eye(3), np.zeros(3)])
    words = text.split()
    try:
        values = [float(w) for w in words]
    except ValueError:
        values = None
    if values is None or len(values) != 12 or not np.isfinite(values).all():
        raise InvalidPolyhedron(f"{where}{what} has transform {text[:120]!r}; a 3MF transform is 12 finite "
                                f"numbers (m00 m01 m02 m10 m11 m12 m20 m21 m22 m30 m31 m32)")
    m = np.array(values).reshape(4, 3)
    if np.linalg.slogdet(m[:3])[0] == 0:
        raise InvalidPolyhedron(f"{where}{what} has a singular transform {text[:120]!r} (it flattens the object)")
    return m


# ---------------------------------------------------------------- the build


def _placements(path: str, models: dict, parts: dict, root: str) -> list:
    """``(mesh object, 4x3 matrix)`` for every mesh the build places, in order:
    each item's components expanded depth first, a component's matrix before
    its parent's; counted first, within :data:`bipcad.io.limits.MAX_PLACED_TRIANGLES`."""
    counts, skipped, out = {}, [0], []
    items = models[root].items
    total = sum(_count(path, models, parts, root, (part, oid), counts, f"build item {number}")
                for part, oid, _, number in items)
    if total > limits.MAX_PLACED_TRIANGLES:
        raise InvalidPolyhedron(f"{path}: its build places {total:,} triangles (components repeat objects), more "
                                f"than the {limits.MAX_PLACED_TRIANGLES:,} bipcad reads (bipcad.io.limits."
                                f"MAX_PLACED_TRIANGLES); a damaged or hostile file, or one to read with it raised")
    for part, oid, matrix, number in items:
        if _lookup(path, models, parts, root, part, oid, f"build item {number}").type == "other":
            raise InvalidPolyhedron(f"{path}: build item {number} places object {oid} of type 'other', which "
                                    f"3MF build items must not")
        stack = [(part, oid, matrix)]
        while stack:
            part, oid, m = stack.pop()
            obj = models[part].objects[oid]
            if obj.components:
                stack.extend((p, o, _compose(c, m)) for p, o, c in reversed(obj.components))
            if obj.vertices is not None and len(obj.triangles):
                if obj.type in _SOLID:
                    out.append((obj, m))
                else:
                    skipped[0] += 1
    if skipped[0]:
        warnings.warn(f"{path}: left out {skipped[0]} placed {'/'.join(_SKIPPED)} meshes (not solids)", stacklevel=4)
    return out


def _compose(child: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """The matrix of ``child`` then ``parent`` (row points: ``p @ C + c``, then ``@ P + p``)."""
    return np.vstack([child[:3] @ parent[:3], child[3] @ parent[:3] + parent[3]])


def _lookup(path: str, models: dict, parts: dict, root: str, part: str, oid: str, what: str) -> _Object:
    """The object ``oid`` of model part ``part`` (parsed on first use)."""
    if part not in models:
        if part not in parts:
            raise InvalidPolyhedron(f"{path}: {what} refers to the model part {part!r}, which is not in the package")
        models[part] = _parse_model(path, part, parts[part], False)
        if models[part].unit != models[root].unit:
            raise InvalidPolyhedron(f"{path}: {part} is in {models[part].unit}, the root model in "
                                    f"{models[root].unit}; bipcad does not guess how they combine")
    obj = models[part].objects.get(oid)
    if obj is None:
        where = "" if part == root else f" in {part}"
        raise InvalidPolyhedron(f"{path}: {what} refers to object {oid}{where}, which the file does not define")
    return obj


def _count(path: str, models: dict, parts: dict, root: str, key: tuple, counts: dict, what: str) -> int:
    """The triangles object ``key`` = (part, id) places, its components' included
    (memoized; a cycle of components is refused)."""
    stack, on_path = [(key, False, what)], set()
    while stack:
        (part, oid), done, what = stack.pop()
        if (part, oid) in counts and not done:
            continue
        obj = _lookup(path, models, parts, root, part, oid, what)
        if done:
            on_path.discard((part, oid))
            own = 0 if obj.triangles is None else len(obj.triangles)
            counts[(part, oid)] = own + sum(counts[(p, o)] for p, o, _ in obj.components)
            continue
        on_path.add((part, oid))
        stack.append(((part, oid), True, what))
        for p, o, _ in obj.components:
            if (p, o) in on_path:
                raise InvalidPolyhedron(f"{path}: object {oid}'s components place object {o}, which holds "
                                        f"object {oid} (a cycle of components)")
            if (p, o) not in counts:
                stack.append(((p, o), False, f"a component of object {oid}"))
    return counts[key]
