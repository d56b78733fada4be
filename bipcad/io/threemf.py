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
_CHUNK = 1 << 20  # rows of a mesh turned into numbers at once
_FEED = 1 << 16  # bytes of XML given to the parser at once (lines of megabytes stay within its limits)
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
    models = {root: _parse_model(path, root, parts, True)}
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
                    parts[name.lstrip("/").lower()] = (name.lstrip("/"), member)
    except InvalidPolyhedron:  # a zip bomb, worded by limits.inflated
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, NotImplementedError, RuntimeError) as exc:
        raise InvalidPolyhedron(f"{path} is not a mesh file (a damaged zip archive: {exc})") from None
    return parts


def _root_part(path: str, parts: dict) -> str:
    """The root model part: the target of ``_rels/.rels``'s 3dmodel relationship
    (or, with no such relationship, the package's one model part)."""
    rels = parts.get("_rels/.rels")
    targets = _parse(path, rels[0], rels[1], _Relationships()) if rels is not None else []
    if targets:
        target = targets[0].lstrip("/").lower()
        if target not in parts:
            raise InvalidPolyhedron(f"{path}: the root model part {targets[0]!r} that _rels/.rels names is not in "
                                    f"the package")
        return target
    models = sorted(name for name in parts if name.endswith(".model"))
    if len(models) == 1:
        return models[0]
    raise InvalidPolyhedron(f"{path} is not a mesh file (no 3D model part: _rels/.rels names none, and the "
                            f"package holds {len(models)} .model parts)")


class _Target:
    """A parser target (lxml calls ``start``, ``end``, ``doctype``, ``close``): no tree is built."""

    where = ""

    def doctype(self, *_) -> None:
        """Refuse a DOCTYPE: no 3MF part has one (and entities are refused with it)."""
        raise InvalidPolyhedron(f"{self.where}has a DOCTYPE, which 3MF parts do not have; refused")

    def end(self, tag) -> None:
        """An element ends."""

    def close(self):
        """What the parse returns."""
        return self


class _Relationships(_Target):
    """The targets of an OPC relationships part's 3dmodel relationships."""

    def __init__(self):
        self.targets = []

    def start(self, tag, attrib) -> None:
        """An element starts: a ``Relationship`` of the 3dmodel type is kept."""
        if tag == f"{{{_RELS}}}Relationship" and attrib.get("Type") == _MODEL_REL and attrib.get("Target"):
            self.targets.append(attrib["Target"])

    def close(self) -> list:
        """The targets, in order."""
        return self.targets


def _parse(path: str, part: str, data: bytes, target: _Target):
    """Feed a part's XML to ``target`` a block at a time, parsed without DTDs, entities or the
    network; XML that is not well formed is refused."""
    from lxml import etree

    target.where = f"{path}: {part} "
    parser = etree.XMLParser(target=target, resolve_entities=False, no_network=True, load_dtd=False,
                             huge_tree=False)
    try:
        for i in range(0, len(data), _FEED):
            parser.feed(data[i:i + _FEED])
        return parser.close()
    except etree.XMLSyntaxError as exc:
        why = getattr(exc, "msg", None) or str(exc)  # without lxml's "(<string>, line n)"
        raise InvalidPolyhedron(f"{path} is not a mesh file ({part} is not well-formed XML: {why})") from None


# ---------------------------------------------------------------- one model part


def _parse_model(path: str, part: str, parts: dict, is_root: bool) -> _Model:
    """A model part's unit, objects and build items (``part``: its lower-case name in
    ``parts``), streamed: no tree is kept."""
    label, data = parts[part]
    state = _parse(path, label, data, _PartReader(path, part, label, is_root))
    if state.unit is None:
        raise InvalidPolyhedron(f"{path} is not a mesh file ({label} has no <model> element)")
    return _Model(state.unit, state.objects, state.items)


class _Rows:
    """One mesh's vertices (x y z) or triangles (v1 v2 v3) as read, turned into numbers a
    million rows at a time (the strings of a large mesh are not all kept)."""

    def __init__(self, where: str, what: str, names: tuple, dtype):
        self.where, self.what, self.names, self.dtype = where, what, names, dtype
        self.columns, self.done, self.count = ([], [], []), [], 0

    def add(self, attrib) -> None:
        """Take one ``<vertex>`` or ``<triangle>`` element's three attributes."""
        for column, name in zip(self.columns, self.names):
            column.append(attrib.get(name))
        if len(self.columns[0]) >= _CHUNK:
            self._flush()

    def __len__(self) -> int:
        return self.count + len(self.columns[0])

    def _flush(self) -> None:
        if self.columns[0]:
            self.done.append(self._numbers())
            self.count += len(self.columns[0])
            self.columns = ([], [], [])

    def array(self) -> np.ndarray:
        """``(n, 3)``: every row read."""
        self._flush()
        return np.concatenate(self.done) if self.done else np.zeros((0, 3), dtype=self.dtype)

    def _numbers(self) -> np.ndarray:
        for column, name in zip(self.columns, self.names):
            if None in column:
                raise InvalidPolyhedron(f"{self.where}{self.what} {self.count + column.index(None)} has no {name}")
        try:
            return np.array(self.columns, dtype=self.dtype).T.reshape(-1, 3)
        except (ValueError, OverflowError):
            for column, name in zip(self.columns, self.names):
                for i, text in enumerate(column):
                    try:
                        np.array([text], dtype=self.dtype)
                    except (ValueError, OverflowError):
                        raise InvalidPolyhedron(f"{self.where}{self.what} {self.count + i} has {name}={text!r}, "
                                                f"not a number") from None
            raise


@dataclass
class _Open:
    """The ``<object>`` being read."""

    id: str
    type: str
    vertices: _Rows
    triangles: _Rows
    components: list = field(default_factory=list)
    beams: int = 0


class _PartReader(_Target):
    """The state of one model part's stream of XML elements (a parser target)."""

    def __init__(self, path: str, part: str, label: str, is_root: bool):
        self.path, self.part, self.label, self.is_root = path, part, label, is_root
        self.unit, self.ns, self.objects, self.items = None, None, {}, []
        self._object: _Open | None = None

    def prefix(self) -> str:
        """The message's prefix: the file, and the part when it is not the root."""
        return f"{self.path}: " if self.is_root else f"{self.path}: {self.label}: "

    def start(self, tag, attrib) -> None:
        """An element starts (its attributes are all it carries here)."""
        ns, _, local = tag.rpartition("}")
        ns, o = ns[1:], self._object
        if self.unit is None:
            self._model(tag, attrib, ns, local)
        elif ns == _BEAMS and local == "beam" and o is not None:
            o.beams += 1
        elif ns != self.ns:
            return
        elif local in ("vertex", "triangle") and o is not None:
            (o.vertices if local == "vertex" else o.triangles).add(attrib)
        elif local == "object":
            self._start_object(attrib)
        elif local == "component" and o is not None:
            o.components.append(self._reference(attrib, f"a component of object {o.id}"))
        elif local == "item":
            self.items.append(self._reference(attrib, f"build item {len(self.items) + 1}") + (len(self.items) + 1,))

    def end(self, tag) -> None:
        """An element ends: an ``<object>`` is complete."""
        if self._object is not None and tag == f"{{{self.ns}}}object":
            self._end_object()

    def _model(self, tag: str, attrib, ns: str, local: str) -> None:
        if local != "model" or ns not in CORE_NAMESPACES:
            raise InvalidPolyhedron(f"{self.path} is not a mesh file ({self.label}'s root element is {tag!r}, "
                                    f"not a 3MF <model>)")
        self.ns, unit = ns, attrib.get("unit", "millimeter")
        if unit not in UNITS:
            raise InvalidPolyhedron(f"{self.prefix()}unit {unit!r} is not a 3MF unit (one of {', '.join(UNITS)})")
        self.unit = unit

    def _start_object(self, attrib) -> None:
        oid, kind = attrib.get("id"), attrib.get("type", "model")
        if oid is None:
            raise InvalidPolyhedron(f"{self.prefix()}an <object> has no id")
        if kind not in _TYPES:
            raise InvalidPolyhedron(f"{self.prefix()}object {oid} has type {kind!r}, not a 3MF object type "
                                    f"(one of {', '.join(_TYPES)})")
        if attrib.get(f"{{{_SLICE}}}meshresolution") == "lowres":
            raise InvalidPolyhedron(f"{self.prefix()}object {oid}'s mesh is a low-resolution stand-in for its "
                                    f"slices (3MF slice extension), which bipcad does not read")
        where = f"{self.prefix()}object {oid}: "
        self._object = _Open(oid, kind, _Rows(where, "vertex", ("x", "y", "z"), float),
                             _Rows(where, "triangle", ("v1", "v2", "v3"), np.int64))

    def _end_object(self) -> None:
        o, self._object = self._object, None
        if o.id in self.objects:
            raise InvalidPolyhedron(f"{self.prefix()}two objects have the id {o.id}")
        if o.beams:
            raise InvalidPolyhedron(f"{self.prefix()}object {o.id} is a beam lattice ({o.beams} beams, the 3MF "
                                    f"beam lattice extension), which bipcad does not read")
        obj = _Object(o.type, components=o.components)
        if len(o.vertices) or len(o.triangles) or not o.components:
            obj.vertices, obj.triangles = o.vertices.array(), o.triangles.array()
            bad = (obj.triangles < 0) | (obj.triangles >= len(obj.vertices))
            if bad.any():
                j = int(np.flatnonzero(bad.any(axis=1))[0])
                raise InvalidPolyhedron(f"{self.prefix()}object {o.id}: triangle {j} refers to a vertex outside "
                                        f"0..{len(obj.vertices) - 1}")
        self.objects[o.id] = obj

    def _reference(self, attrib, what: str) -> tuple:
        """``(part, objectid, matrix)`` of an item or a component."""
        oid = attrib.get("objectid")
        if oid is None:
            raise InvalidPolyhedron(f"{self.prefix()}{what} has no objectid")
        target = attrib.get(f"{{{_PRODUCTION}}}path")
        if target is not None and not self.is_root:
            raise InvalidPolyhedron(f"{self.prefix()}{what} has a path (production extension), which only the "
                                    f"root model part may have")
        part = self.part if target is None else target.lstrip("/").lower()
        return part, oid, _matrix(self.prefix(), what, attrib.get("transform"))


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
    placed = [_count(path, models, parts, root, (part, oid), counts, f"build item {number}")
              for part, oid, _, number in items]
    for total, what in zip(np.sum(placed, axis=0, dtype=object) if placed else (), ("triangles", "vertices")):
        if total > limits.MAX_PLACED_TRIANGLES:
            raise InvalidPolyhedron(f"{path}: its build places {total:,} {what} (components repeat objects), more "
                                    f"than the {limits.MAX_PLACED_TRIANGLES:,} bipcad reads (bipcad.io.limits."
                                    f"MAX_PLACED_TRIANGLES); a damaged or hostile file, or one to read with it raised")
    for part, oid, matrix, number in items:
        stack = [(part, oid, matrix)]
        while stack:
            part, oid, m = stack.pop()
            obj = models[part].objects[oid]
            if obj.components:
                stack.extend((p, o, _compose(c, m)) for p, o, c in reversed(obj.components))
            if obj.vertices is not None and len(obj.triangles):
                if obj.type == "other":
                    raise InvalidPolyhedron(f"{path}: build item {number} places object {oid} of type 'other', "
                                            f"which 3MF build items must not, directly or through components")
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
        models[part] = _parse_model(path, part, parts, False)
        if models[part].unit != models[root].unit:
            raise InvalidPolyhedron(f"{path}: {parts[part][0]} is in {models[part].unit}, the root model in "
                                    f"{models[root].unit}; bipcad does not guess how they combine")
    obj = models[part].objects.get(oid)
    if obj is None:
        where = "" if part == root else f" in {parts[part][0]}"
        raise InvalidPolyhedron(f"{path}: {what} refers to object {oid}{where}, which the file does not define")
    return obj


def _count(path: str, models: dict, parts: dict, root: str, key: tuple, counts: dict, what: str) -> tuple:
    """The (triangles, vertices) object ``key`` = (part, id) places, its components'
    included (memoized, Python integers: no overflow; a cycle of components is refused)."""
    stack, on_path = [(key, False, what)], set()
    while stack:
        (part, oid), done, what = stack.pop()
        if (part, oid) in counts and not done:
            continue
        obj = _lookup(path, models, parts, root, part, oid, what)
        if done:
            on_path.discard((part, oid))
            own = (0, 0) if obj.triangles is None else (len(obj.triangles), len(obj.vertices))
            counts[(part, oid)] = tuple(own[i] + sum(counts[(p, o)][i] for p, o, _ in obj.components)
                                        for i in range(2))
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
