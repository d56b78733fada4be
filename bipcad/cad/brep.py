"""CAD solids (OCP B-reps: build123d, CadQuery) to triangle arrays.

:func:`shape_to_meshes` tessellates any OCP-backed shape (build123d
``Part``/``Solid``/``Compound``, CadQuery ``Workplane``/``Shape``, or a raw
``OCP.TopoDS.TopoDS_Shape``) solid by solid. Planar B-rep faces come back as
single polygon faces once :class:`~bipcad.polyhedron.base.Polyhedron` merges
their coplanar triangles (a box is 6 faces, a face with a hole keeps its hole
loop); curved faces are tessellated to the given deflections (OCCT's
``linear_deflection`` and ``angular_deflection``), by default
:data:`RELATIVE_DEFLECTION` of the shape's bounding-box diagonal and
:data:`ANGULAR_DEFLECTION` radians, so the default scales with the part. The
way back, polygon faces to a B-rep solid, is :func:`bipcad.cad.solid.mesh_to_solid`.

Both libraries wrap ``OCP.TopoDS.TopoDS_Shape`` (``.wrapped``), so one path
serves both (docs/design.md, section 3). OCP is an optional dependency: importing this
module without it fails with the command that installs it.
"""
from __future__ import annotations

import math
import os
import warnings

import numpy as np

from bipcad.cad.compat import (box_corners, downcast, holds_nothing, indexed_shape_map, is_host_shape, support_note,
                               wrapped_shape)
from bipcad.core.errors import InvalidParameter, InvalidPolyhedron
from bipcad.core.polygons import diag_of

__all__ = ["require_ocp", "as_topods", "shape_to_meshes", "deflection_parameters", "absolute_deflection", "RELATIVE_DEFLECTION",
           "ANGULAR_DEFLECTION", "TRIANGLE_WARNING", "TessellationWarning"]


def require_ocp() -> None:
    """Import OCP (the CAD kernel, an optional dependency), or raise a clear error saying
    how to install it; called first by every function that needs OCCT."""
    try:
        import OCP  # noqa: F401
    except ImportError:  # the CAD extra is not installed
        raise InvalidPolyhedron(f"CAD shapes need the OCP kernel: pip install 'bipcad[build123d]' or "
                                f"'bipcad[cadquery]' (supported: {support_note()})") from None


def as_topods(shape):
    """The ``TopoDS_Shape`` behind a build123d or CadQuery object."""
    require_ocp()
    from OCP.TopoDS import TopoDS_Shape

    if isinstance(shape, TopoDS_Shape):
        return shape
    if hasattr(shape, "vals") and callable(shape.vals):  # a CadQuery Workplane
        vals = [v for v in shape.vals() if is_host_shape(v)]
        if not vals:
            raise InvalidPolyhedron("the Workplane holds no shape")
        if len(vals) == 1:
            return vals[0].wrapped
        from OCP.BRep import BRep_Builder
        from OCP.TopoDS import TopoDS_Compound

        comp, builder = TopoDS_Compound(), BRep_Builder()
        builder.MakeCompound(comp)
        for v in vals:
            builder.Add(comp, v.wrapped)
        return comp
    wrapped = wrapped_shape(shape)
    noun = type(shape).__name__
    article = 'an' if noun[:1].lower() in 'aeiou' else 'a'
    if is_host_shape(shape) and holds_nothing(shape):  # build123d's Part() before anything is added to it
        raise InvalidPolyhedron(f"{article} {noun} that is empty (no solid in it)")
    if isinstance(wrapped, TopoDS_Shape):
        return wrapped
    if isinstance(shape, (str, os.PathLike)):  # perhaps a file name: say how to read one
        raise InvalidPolyhedron(f"{os.fspath(shape)!r} is a string, not a CAD shape; to use a file, read it "
                                f"first: build123d's import_step(...) / CadQuery's cq.importers.importStep(...) "
                                f"for STEP, bipcad.Polyhedron.load(...) for a mesh (STL, OBJ, 3MF, ...)")
    raise InvalidPolyhedron(f"{article} {noun} is not a CAD shape (expected "
                            f"a build123d or CadQuery object, or an OCP TopoDS_Shape)")


def _kind(shape) -> str:
    from OCP.TopAbs import TopAbs_ShapeEnum

    names = {TopAbs_ShapeEnum.TopAbs_COMPOUND: "compound", TopAbs_ShapeEnum.TopAbs_COMPSOLID: "compsolid",
             TopAbs_ShapeEnum.TopAbs_SOLID: "solid", TopAbs_ShapeEnum.TopAbs_SHELL: "shell",
             TopAbs_ShapeEnum.TopAbs_FACE: "face", TopAbs_ShapeEnum.TopAbs_WIRE: "wire",
             TopAbs_ShapeEnum.TopAbs_EDGE: "edge", TopAbs_ShapeEnum.TopAbs_VERTEX: "vertex"}
    return names.get(shape.ShapeType(), str(shape.ShapeType()))


#: The default linear deflection, as a fraction of the shape's bounding-box diagonal
#: (Sphere(8): 0.055 mm, 0.7 % of the radius, under 2 pixels on a 500-pixel sphere).
#: ``Box(20, 10, 10)`` -> ``Sphere(8)`` in mm: the sphere 1,490 faces, ``Morph`` at
#: t = 0.5 1,592 faces in 0.35 s (a fraction of 1e-3: 2,836 / 2,975 faces in 0.6 s;
#: the old absolute 1e-3 mm and 0.1 rad: 80,114 / 80,538 faces in 28 s; see
#: ``bench/bench_cad.py --cases tessellation``). Scale-free: a part in metres and the
#: same part in millimetres get the same tessellation.
RELATIVE_DEFLECTION = 2e-3
#: The default angular deflection (radians) between neighbouring facets of a curved
#: face: about 17 degrees, six facets to a quarter-round fillet however small. With
#: RELATIVE_DEFLECTION it leaves a large curved face to the linear deflection
#: (Sphere(8): 0.2 rad gave 2,022 triangles, 0.3 and 0.5 gave 1,490 / 1,486).
ANGULAR_DEFLECTION = 0.3
#: A control tessellated to more triangles than this gets a warning (slow BIPs).
TRIANGLE_WARNING = 50_000


class TessellationWarning(UserWarning):
    """A CAD control was tessellated to very many triangles."""


def deflection_parameters(linear_deflection=None, angular_deflection=None, tolerance=None, angular_tolerance=None):
    """The tessellation parameters a caller gave, under the new names or the old ones.

    ``tolerance`` and ``angular_tolerance`` are the old names of ``linear_deflection``
    and ``angular_deflection``; giving a parameter under both names is an error.

    Returns
    -------
    linear_deflection : float or None
        None: :data:`RELATIVE_DEFLECTION` of the shape's bounding-box diagonal
        (see :func:`absolute_deflection`).
    angular_deflection : float or None
        None: :data:`ANGULAR_DEFLECTION`.

    Raises
    ------
    InvalidParameter
        Naming the parameter: a value under both names, or one that is not a
        positive finite number.
    """
    out = []
    for new, old, nv, ov in (("linear_deflection", "tolerance", linear_deflection, tolerance),
                             ("angular_deflection", "angular_tolerance", angular_deflection, angular_tolerance)):
        if nv is not None and ov is not None:
            raise InvalidParameter(f"{new} and {old} are the same parameter ({old} is its old name); give only "
                                   f"{new}")
        name, value = (new, nv) if ov is None else (old, ov)
        if value is not None:
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise InvalidParameter(f"{name} must be a positive number, got {value!r}") from None
            if not (math.isfinite(value) and value > 0):
                raise InvalidParameter(f"{name} must be a positive finite number, got {value:g}")
        out.append(value)
    return out[0], out[1]


def absolute_deflection(shape, linear_deflection=None) -> float:
    """``linear_deflection`` in model units: as given, or with None
    :data:`RELATIVE_DEFLECTION` times the diagonal of the shape's bounding box
    (the shape's own tolerances left out, so the default scales with the part
    and nothing else)."""
    if linear_deflection is not None:
        return float(linear_deflection)
    return RELATIVE_DEFLECTION * _diagonal(as_topods(shape))


def _diagonal(s) -> float:
    """The diagonal of a ``TopoDS_Shape``'s bounding box: OCCT's box from the B-rep's own
    geometry (exact for planes, cylinders, spheres; from the poles of a B-spline, up to
    a tenth larger on a sweep or a torus), without the shape's absolute tolerances, so
    that it scales with the part exactly. OCCT's optimal box is not scale-free (a loft:
    1.3e-5 apart between mm and m) and took 0.8 s on a plate with 45 holes (this: 1 ms)."""
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.Add_s(s, box, False)  # False: not from a triangulation the shape may carry
    if box.IsVoid():
        raise InvalidPolyhedron(f"the shape is a {_kind(s)} with nothing in it to tessellate")
    lo_hi = box_corners(box)
    diag = float(np.linalg.norm(lo_hi[3:] - lo_hi[:3] - 2.0 * box.GetGap()))  # the gap: the tolerances
    if not (math.isfinite(diag) and diag > 0):
        raise InvalidPolyhedron("the shape has no extent to tessellate (a zero bounding box)")
    return diag


def shape_to_meshes(shape, linear_deflection: float | None = None, angular_deflection: float | None = None,
                    name: str | None = None, *, tolerance: float | None = None,
                    angular_tolerance: float | None = None):
    """Tessellate each solid of a CAD shape (OCCT's ``BRepMesh_IncrementalMesh``).

    Parameters
    ----------
    shape : build123d / CadQuery object or TopoDS_Shape
    linear_deflection : float, optional
        Largest distance between a curved face and its facets (model units).
        Default: :data:`RELATIVE_DEFLECTION` of the shape's bounding-box diagonal.
    angular_deflection : float, optional
        Largest angle between neighbouring facets of a curved face (radians).
        Default: :data:`ANGULAR_DEFLECTION`.
    name : str, optional
        What the warning calls the shape (default: its type).
    tolerance, angular_tolerance : float, optional
        The old names of ``linear_deflection`` and ``angular_deflection``.

    Returns
    -------
    meshes : list of ((V, 3) float, (T, 3) int), one per solid, outward triangles

    Warns
    -----
    TessellationWarning
        When the shape comes out as more than :data:`TRIANGLE_WARNING` triangles.

    Raises
    ------
    InvalidParameter
        For a deflection that is not a positive finite number, or given under
        both its names.
    InvalidPolyhedron
        When the shape holds no solid (a face, a wire, an open shell).
    """
    lin, ang = deflection_parameters(linear_deflection, angular_deflection, tolerance, angular_tolerance)
    require_ocp()
    s = as_topods(shape)
    solids = _solids(s)
    diag = _diagonal(s)
    lin = RELATIVE_DEFLECTION * diag if lin is None else lin
    ang = ANGULAR_DEFLECTION if ang is None else ang
    # mesh a copy scaled by a power of two to about unit size (exact both ways): OCCT's mesher
    # has thresholds in absolute units, so the same loft in mm and in m gave 690 and 692
    # triangles; the copy also leaves the caller's shape without this call's triangulation
    factor = 2.0 ** -round(math.log2(diag))
    out = [_mesh_solid(solid, factor, lin, ang) for solid in solids]
    count = sum(len(t) for _, t in out)
    if count > TRIANGLE_WARNING:
        label = name or type(shape).__name__
        warnings.warn(f"{label}: tessellated to {count:,} triangles (linear_deflection {lin:.3g}, angular_deflection "
                      f"{ang:g}); a larger linear_deflection gives fewer and a faster BIP", TessellationWarning,
                      stacklevel=_caller_level())
    return out


def _solids(s) -> list:
    """The solids (``TopoDS_Solid``) of a shape, in the order OCCT explores them.

    Raises
    ------
    InvalidPolyhedron
        When the shape holds no solid.
    """
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    solids = []
    exp = TopExp_Explorer(s, TopAbs_SOLID)
    while exp.More():
        solids.append(downcast(exp.Current(), "Solid"))
        exp.Next()
    if not solids:
        raise InvalidPolyhedron(f"the shape is a {_kind(s)} with no solid in it; bipcad needs closed solids "
                                f"(extrude a face, or make a solid from a closed shell)")
    return solids


def _caller_level() -> int:
    """The ``stacklevel`` of the first caller outside bipcad (and its plugins), for a warning
    raised here: it points at the user's line, whichever entry point they called."""
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    roots = (here + os.sep, os.path.join(os.path.dirname(here), "plugins") + os.sep)
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(roots):
        frame, level = frame.f_back, level + 1
    return level


def _mesh_solid(solid, factor: float, lin: float, ang: float):
    """One solid's triangles, outward, with one vertex per mesh node: the copies of a
    node on an edge (one in each face's triangulation, which BRepMesh discretises
    once per edge) become one vertex through the edge's polygon on each face's
    triangulation, so the mesh closes whatever locations the faces carry (the
    faces of a build123d fillet give coordinates 1e-16 apart). Meshed on a copy
    scaled by ``factor``, a power of two.

    Returns
    -------
    vertices : (V, 3) float
    triangles : (T, 3) int
    """
    v, tri, chains = _face_triangles(_meshed_copy(solid, factor, lin, ang))
    v, tri = _join_edge_copies(v, tri, chains)
    return v / factor, tri  # dividing by a power of two is exact


def _meshed_copy(solid, factor: float, lin: float, ang: float):
    """A copy of ``solid`` scaled by ``factor``, meshed by ``BRepMesh_IncrementalMesh``."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools
    from OCP.gp import gp_Pnt, gp_Trsf

    trsf = gp_Trsf()
    trsf.SetScale(gp_Pnt(0.0, 0.0, 0.0), factor)
    copy = BRepBuilderAPI_Transform(solid, trsf, True).Shape()
    BRepTools.Clean_s(copy)  # a copy of a meshed shape may keep its triangulation
    BRepMesh_IncrementalMesh(copy, lin * factor, False, ang, True)
    return copy


def _face_triangles(shape):
    """The triangulation of each face of a meshed shape, one after another.

    Returns
    -------
    vertices : (V, 3) float, every face's nodes (a node on an edge once per face)
    triangles : (T, 3) int, outward
    chains : dict of int to list of (k,) int
        Per edge of the shape, the vertices of its nodes in each face's
        triangulation that has it, in the edge's own order.
    """
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location

    verts, tris, base = [], [], 0
    edges, chains = indexed_shape_map(), {}
    fexp = TopExp_Explorer(shape, TopAbs_FACE)
    while fexp.More():
        face = downcast(fexp.Current(), "Face")
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None:
            raise InvalidPolyhedron("a face of the shape could not be tessellated")
        to_model = loc.Transformation()
        n = tri.NbNodes()
        pts = np.array([tri.Node(i).Transformed(to_model).Coord() for i in range(1, n + 1)], dtype=float)
        t = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)], dtype=np.int64) - 1
        if face.Orientation() == TopAbs_REVERSED:
            t = t[:, ::-1]
        _edge_chains(face, tri, loc, base, edges, chains)
        verts.append(pts)
        tris.append(t + base)
        base += n
        fexp.Next()
    return np.concatenate(verts), np.concatenate(tris), chains


def _edge_chains(face, tri, loc, base: int, edges, chains: dict) -> None:
    """Add to ``chains`` the nodes of each edge of ``face`` on its triangulation ``tri``
    (numbered from ``base``), in the edge's own order; ``edges`` numbers the edges."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FORWARD
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location

    ident = TopLoc_Location()
    eexp = TopExp_Explorer(face, TopAbs_EDGE)
    while eexp.More():
        edge = downcast(eexp.Current(), "Edge")
        polygon = BRep_Tool.PolygonOnTriangulation_s(edge, tri, loc)
        if polygon is not None:
            key = edges.Add(edge.Located(ident).Oriented(TopAbs_FORWARD))
            chains.setdefault(key, []).append(
                base - 1 + np.array([polygon.Node(i) for i in range(1, polygon.NbNodes() + 1)], dtype=np.int64))
        eexp.Next()


def _join_edge_copies(v: np.ndarray, tri: np.ndarray, chains: dict):
    """One vertex for the copies of each edge node. A copy must lie where the first one
    does (far closer than any two nodes of a mesh), else it is left to the
    polyhedron's weld.

    Returns
    -------
    vertices : (V', 3) float
    triangles : (T, 3) int
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    near = 1e-9 * max(diag_of(v), np.finfo(float).tiny)
    pairs = []
    for copies in chains.values():
        first = copies[0]
        for other in copies[1:]:
            if len(other) == len(first) and np.abs(v[other] - v[first]).max() <= near:
                pairs.append(np.stack([first, other], axis=1))
    if pairs:
        ij = np.concatenate(pairs)
        _, label = connected_components(coo_matrix((np.ones(len(ij)), (ij[:, 0], ij[:, 1])), shape=(len(v), len(v))),
                                        directed=False)
        _, first_of, inverse = np.unique(label, return_index=True, return_inverse=True)
        v, tri = v[first_of], inverse.reshape(-1)[tri]
    return v, tri
