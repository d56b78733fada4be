"""CAD solids (OCP B-reps: build123d, CadQuery) to polyhedra and back.

* :func:`shape_to_meshes` tessellates any OCP-backed shape (build123d
  ``Part``/``Solid``/``Compound``, CadQuery ``Workplane``/``Shape``, or a raw
  ``OCP.TopoDS.TopoDS_Shape``) solid by solid. Planar B-rep faces come back
  as single polygon faces once :class:`~bipcad.polyhedron.base.Polyhedron` merges
  their coplanar triangles (a box is 6 faces, a face with a hole keeps its
  hole loop); curved faces are tessellated to the given deflections (OCCT's
  ``linear_deflection`` and ``angular_deflection``), by default
  :data:`RELATIVE_DEFLECTION` of the shape's bounding-box diagonal and
  :data:`ANGULAR_DEFLECTION` radians, so the default scales with the part.
* :func:`mesh_to_solid` builds an OCP solid with one planar face per polygon
  face of a polyhedron (outer loop and holes), assembled directly from shared
  vertices and edges into closed shells (no sewing): one solid per connected
  piece of the surface, a cavity as an inner shell of the solid around it,
  and a ``TopoDS_Compound`` of the solids when there are several.

Both libraries wrap ``OCP.TopoDS.TopoDS_Shape`` (``.wrapped``), so one path
serves both (docs/design.md, section 3). OCP is an optional dependency: importing this
module without it fails with the command that installs it.
"""
from __future__ import annotations

import gc
import math
import os
import warnings

import numpy as np

from bipcad.core.errors import InvalidParameter, InvalidPolyhedron

__all__ = ["as_topods", "shape_to_meshes", "deflection_parameters", "absolute_deflection", "mesh_to_solid",
           "OCCT_CONFUSION", "RELATIVE_DEFLECTION", "ANGULAR_DEFLECTION", "TRIANGLE_WARNING", "TessellationWarning"]


def _ocp():
    try:
        import OCP  # noqa: F401
    except ImportError:  # the CAD extra is not installed
        raise InvalidPolyhedron("CAD shapes need the OCP kernel: pip install 'bipcad[cad]' "
                                "(build123d 0.10, cadquery 2.7, cadquery-ocp 7.8)") from None


def as_topods(shape):
    """The ``TopoDS_Shape`` behind a build123d or CadQuery object."""
    _ocp()
    from OCP.TopoDS import TopoDS_Shape

    if isinstance(shape, TopoDS_Shape):
        return shape
    if hasattr(shape, "vals") and callable(shape.vals):  # a CadQuery Workplane
        vals = [v for v in shape.vals() if hasattr(v, "wrapped")]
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
    wrapped = getattr(shape, "wrapped", None)
    if isinstance(wrapped, TopoDS_Shape):
        return wrapped
    if isinstance(shape, (str, os.PathLike)):  # perhaps a file name: say how to read one
        raise InvalidPolyhedron(f"{os.fspath(shape)!r} is a string, not a CAD shape; to use a file, read it "
                                f"first: build123d's import_step(...) / CadQuery's cq.importers.importStep(...) "
                                f"for STEP, bipcad.Polyhedron.load(...) for a mesh (STL, OBJ, 3MF, ...)")
    noun = type(shape).__name__
    raise InvalidPolyhedron(f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun} is not a CAD shape (expected "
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
    lo_hi = np.array(box.Get(), dtype=float)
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
    _ocp()
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    s = as_topods(shape)
    solids = []
    exp = TopExp_Explorer(s, TopAbs_SOLID)
    while exp.More():
        solids.append(TopoDS.Solid_s(exp.Current()))
        exp.Next()
    if not solids:
        raise InvalidPolyhedron(f"the shape is a {_kind(s)} with no solid in it; bipcad needs closed solids "
                                f"(extrude a face, or make a solid from a closed shell)")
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
    scaled by ``factor``, a power of two."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools
    from OCP.gp import gp_Pnt, gp_Trsf
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_FORWARD, TopAbs_REVERSED
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedMapOfShape
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    trsf = gp_Trsf()
    trsf.SetScale(gp_Pnt(0.0, 0.0, 0.0), factor)
    copy = BRepBuilderAPI_Transform(solid, trsf, True).Shape()
    BRepTools.Clean_s(copy)  # a copy of a meshed shape may keep its triangulation
    BRepMesh_IncrementalMesh(copy, lin * factor, False, ang, True)
    verts, tris, base = [], [], 0
    edges, chains, ident = TopTools_IndexedMapOfShape(), {}, TopLoc_Location()
    fexp = TopExp_Explorer(copy, TopAbs_FACE)
    while fexp.More():
        face = TopoDS.Face_s(fexp.Current())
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
        eexp = TopExp_Explorer(face, TopAbs_EDGE)
        while eexp.More():  # the nodes of each edge of this face, in the edge's own order
            edge = TopoDS.Edge_s(eexp.Current())
            polygon = BRep_Tool.PolygonOnTriangulation_s(edge, tri, loc)
            if polygon is not None:
                key = edges.Add(edge.Located(ident).Oriented(TopAbs_FORWARD))
                chains.setdefault(key, []).append(
                    base - 1 + np.array([polygon.Node(i) for i in range(1, polygon.NbNodes() + 1)], dtype=np.int64))
            eexp.Next()
        verts.append(pts)
        tris.append(t + base)
        base += n
        fexp.Next()
    v, tri = np.concatenate(verts), np.concatenate(tris)
    # join the copies of each edge's nodes; a copy must lie where the first one does (far
    # closer than any two nodes of a mesh), else it is left to the polyhedron's weld
    near = 1e-9 * max(float(np.linalg.norm(np.ptp(v, axis=0))), np.finfo(float).tiny)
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
    return v / factor, tri  # dividing by a power of two is exact


def _loop_half_edges(poly):
    """The loops of ``poly`` as half-edges, in loop order, each matched to its edge.

    Edges are paired as :class:`~bipcad.polyhedron.base.Polyhedron` pairs them (so
    ``edges`` equals ``poly.edges``): edge ``k`` runs ``edges[k, 0] ->
    edges[k, 1]`` in one loop and the other way in another.

    Returns
    -------
    u, v : (H,) int, the vertices each half-edge runs from and to
    face : (H,) int, the face whose loop it belongs to
    loop_start : (L + 1,) int, the half-edges of loop k are ``loop_start[k]:loop_start[k + 1]``
    loop_face : (L,) int, the face of each loop (a face's outer loop comes first)
    edge : (H,) int, the edge each half-edge runs
    forward : (H,) bool, the half-edge runs its edge ``edges[k, 0] -> edges[k, 1]``
    edges : (E, 2) int
    """
    heads, sizes, loop_face = [], [], []
    for f, loops in enumerate(poly.face_loops):
        for lp in loops:
            heads.append(lp)
            sizes.append(len(lp))
            loop_face.append(f)
    u = np.concatenate(heads).astype(np.int64)
    sizes = np.asarray(sizes, dtype=np.int64)
    loop_start = np.concatenate([[0], np.cumsum(sizes)])
    nxt = np.arange(1, len(u) + 1)
    nxt[loop_start[1:] - 1] = loop_start[:-1]  # the last half-edge of a loop closes it
    v = u[nxt]
    loop_face = np.asarray(loop_face, dtype=np.int64)
    face = np.repeat(loop_face, sizes)
    n_v = len(poly.vertices)
    key = np.minimum(u, v) * n_v + np.maximum(u, v)
    order = np.lexsort((u > v, key))  # per key: the half running u < v first
    key_s = key[order]
    if len(key_s) % 2 or np.any(key_s[0::2] != key_s[1::2]):
        raise InvalidPolyhedron("the face loops of the polyhedron do not pair their edges")
    first, second = order[0::2], order[1::2]
    edges = np.stack([u[first], v[first]], axis=1)
    edge = np.empty(len(u), dtype=np.int64)
    edge[first] = np.arange(len(first))
    edge[second] = np.arange(len(first))
    forward = np.zeros(len(u), dtype=bool)
    forward[first] = True
    return u, v, face, loop_start, loop_face, edge, forward, edges


def mesh_to_solid(poly):
    """An OCP solid (or compound of solids) with one planar face per polygon face of ``poly``.

    The B-rep is assembled directly, without sewing: one ``TopoDS_Vertex`` per
    polyhedron vertex, one straight ``TopoDS_Edge`` per polyhedron edge (shared
    by its two faces, which run it in opposite directions, with its curve on
    each face's plane stored), one wire per loop, one face per polygon face on
    its plane, one closed shell per connected piece of the surface (faces
    joined through shared edges). Tolerances are ``1e-9`` of the part's size,
    raised where a face's vertices lie off its plane by more (points read from
    a 32-bit STL file are planar to a few units of their last digit only).

    A shell facing outward bounds a solid; a shell facing inward (a cavity)
    becomes an inner shell of the solid whose outer shell is the nearest one
    around it. A polyhedron in several pieces (the ``S(t)`` of a morph whose
    result falls apart) gives a ``TopoDS_Compound`` of its solids.

    Parameters
    ----------
    poly : Polyhedron

    Returns
    -------
    TopoDS_Solid
        When the surface is one connected shell (or one shell with cavities).
    TopoDS_Compound
        Of one ``TopoDS_Solid`` per outward shell, when there are several.

    Raises
    ------
    InvalidPolyhedron
        When the loops do not pair their edges, the shells do not nest as the
        boundary of a solid (a cavity inside no solid, a shell inside another
        facing the same way), or the shape is not valid (BRepCheck).
    """
    _ocp()
    from OCP.BRepCheck import BRepCheck_Analyzer
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    x = np.asarray(poly.vertices, dtype=float)
    n_f = len(poly.face_loops)
    diag = float(np.linalg.norm(np.ptp(x, axis=0)))
    base = 1e-9 * max(diag, 1.0)
    u, v, face, loop_start, loop_face, edge, forward, edges = _loop_half_edges(poly)
    n_e = len(edges)

    # ---- one plane per face: the face's normal, midway between its vertices
    o = x.min(axis=0)  # areas and offsets about a point of the part, not the origin
    xo = x - o
    normals = np.array(poly.face_normals, dtype=float)
    newell = np.zeros((n_f, 3))  # twice the vector area of each face (holes count negative)
    np.add.at(newell, face, np.cross(xo[u], xo[v]))
    area2 = np.einsum("ij,ij->i", newell, normals)
    normals[area2 < 0] *= -1.0  # a plane must turn with its face's loops
    area2 = np.abs(area2)
    height = np.einsum("ij,ij->i", normals[face], xo[u])
    hi = np.full(n_f, -np.inf)
    lo = np.full(n_f, np.inf)
    np.maximum.at(hi, face, height)
    np.minimum.at(lo, face, height)
    offset = 0.5 * (hi + lo)
    flatness = 0.5 * (hi - lo)  # the farthest a vertex of the face lies off its plane
    centre = np.zeros((n_f, 3))
    np.add.at(centre, face, xo[u])
    centre /= np.bincount(face, minlength=n_f)[:, None]
    centre += (offset - np.einsum("ij,ij->i", centre, normals))[:, None] * normals
    # plane frames (x_dir, y_dir, normal), right-handed
    helper = np.zeros((n_f, 3))
    helper[np.arange(n_f), np.argmin(np.abs(normals), axis=1)] = 1.0
    x_dir = np.cross(helper, normals)
    x_dir /= np.linalg.norm(x_dir, axis=1)[:, None]
    y_dir = np.cross(normals, x_dir)
    # the divergence theorem over the faces: a negative volume is a shell turned inside out
    inside_out = float(np.dot(offset, area2)) < 0

    # ---- tolerances: tight, but never below the flatness of the faces an edge lies on
    e_tol = np.full(n_e, base)
    np.maximum.at(e_tol, edge, base + 1.5 * flatness[face])
    v_tol = np.full(len(x), base)
    np.maximum.at(v_tol, edges[:, 0], e_tol)
    np.maximum.at(v_tol, edges[:, 1], e_tol)

    # ---- edge geometry: the 3D line, and its image on each face's plane (same parameter)
    a = x[edges[:, 0]]
    length = np.linalg.norm(x[edges[:, 1]] - a, axis=1)
    if np.any(length <= base):
        raise InvalidPolyhedron(f"the polyhedron has an edge shorter than {base:.3g} (1e-9 of its size)")
    direction = (x[edges[:, 1]] - a) / length[:, None]
    rel = a[edge] - o - centre[face]
    start2d = np.stack([np.einsum("ij,ij->i", rel, x_dir[face]), np.einsum("ij,ij->i", rel, y_dir[face])], axis=1)
    dir2d = np.stack([np.einsum("ij,ij->i", direction[edge], x_dir[face]),
                      np.einsum("ij,ij->i", direction[edge], y_dir[face])], axis=1)
    by_edge = np.empty((n_e, 2), dtype=np.int64)  # the two half-edges of each edge, the forward one first
    by_edge[edge[forward], 0] = np.flatnonzero(forward)
    by_edge[edge[~forward], 1] = np.flatnonzero(~forward)
    # an edge one face runs both ways (a slit) would need a seam: leave its curves on the plane to OCCT
    two_faces = face[by_edge[:, 0]] != face[by_edge[:, 1]]

    # ---- shells: the faces joined through shared edges; solids: outward shells and the cavities in them
    n_shells, shell_of = connected_components(
        coo_matrix((np.ones(n_e), (face[by_edge[:, 0]], face[by_edge[:, 1]])), shape=(n_f, n_f)), directed=False)
    if n_shells == 1:
        solids = [[0]]
    else:
        volume6 = np.bincount(shell_of, weights=offset * area2, minlength=n_shells)  # 6 x signed volume
        solids = _nest_shells(poly, shell_of, volume6 if not inside_out else -volume6)

    # the build makes some ten OCP objects per edge, none of them in a reference cycle: the
    # cyclic garbage collector's passes over them would cost a third of the build
    collecting = gc.isenabled()
    gc.disable()
    try:
        shape = _assemble(x, v_tol, edges, a, direction, length, e_tol, by_edge, two_faces, face, start2d, dir2d,
                          centre + o, normals, x_dir, base, edge, forward, loop_start, loop_face, inside_out,
                          shell_of, solids)
    finally:
        if collecting:
            gc.enable()
    if not BRepCheck_Analyzer(shape).IsValid():
        raise InvalidPolyhedron("the CAD solid built from the polyhedron is not valid (BRepCheck)")
    return shape


def _winding_number(point, corners) -> float:
    """The winding number about ``point`` of closed triangles ``corners`` (T, 3, 3): the sum
    of their signed solid angles over 4 pi (Van Oosterom and Strackee's formula)."""
    a, b, c = (corners[:, k] - point for k in range(3))
    la, lb, lc = (np.linalg.norm(w, axis=1) for w in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
           + np.einsum("ij,ij->i", c, a) * lb)
    return float(2.0 * np.arctan2(det, den).sum() / (4.0 * np.pi))


def _nest_shells(poly, shell_of, volume6):
    """Which shells make which solid: a list, per solid, of its shells (outer shell first).

    ``volume6`` is six times each shell's signed volume, positive for a shell facing
    outward. Each shell is placed in the innermost shell around it (bounding boxes
    first, then the winding number of one of its vertices: the shells of a valid
    polyhedron do not cross, so one vertex tells). An outward shell must lie in no
    shell or in a cavity; a cavity in an outward shell, whose solid it joins."""
    n = len(volume6)
    tri_shell = shell_of[poly.triangle_faces]
    corners = poly.vertices[poly.triangles]  # (T, 3, 3)
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    np.minimum.at(lo, tri_shell, corners.min(axis=1))
    np.maximum.at(hi, tri_shell, corners.max(axis=1))
    probe = np.empty((n, 3))
    probe[tri_shell] = corners[:, 0]  # a vertex of each shell (any one will do)
    # box r holds box s: only then can shell r hold shell s
    holds = np.all(lo[:, None] <= lo[None], axis=2) & np.all(hi[None] <= hi[:, None], axis=2)
    np.fill_diagonal(holds, False)
    size = np.abs(volume6)
    parent = np.full(n, -1, dtype=np.int64)
    # the triangles of each shell as one slice of a sort (not a pass over all per pair)
    by_shell = np.argsort(tri_shell, kind="stable")
    bounds = np.searchsorted(tri_shell[by_shell], np.arange(n + 1))
    for r, s in zip(*np.nonzero(holds)):
        if (parent[s] < 0 or size[r] < size[parent[s]]) and \
                abs(_winding_number(probe[s], corners[by_shell[bounds[r]:bounds[r + 1]]])) > 0.5:
            parent[s] = r  # the smallest shell around s so far: shells that do not cross nest
    outward = volume6 > 0
    solids, index = [], {}
    for s in np.flatnonzero(outward):
        if parent[s] >= 0 and outward[parent[s]]:
            raise InvalidPolyhedron("the polyhedron has a shell inside another shell that faces the same way "
                                    "(outward); a solid in a solid must lie in a cavity (a shell facing inward)")
        index[s] = len(solids)
        solids.append([int(s)])
    for s in np.flatnonzero(~outward):
        if parent[s] < 0 or not outward[parent[s]]:
            where = "in no other shell" if parent[s] < 0 else "directly inside another cavity"
            raise InvalidPolyhedron(f"the polyhedron has a cavity (a shell facing inward) {where}; "
                                    f"a cavity must lie inside a solid")
        solids[index[parent[s]]].append(int(s))
    return solids


def _assemble(x, v_tol, edges, a, direction, length, e_tol, by_edge, two_faces, face, start2d, dir2d, origins, normals,
              x_dir, base, edge, forward, loop_start, loop_face, inside_out, shell_of, solids):
    """The OCP shapes of :func:`mesh_to_solid`, from its arrays: ``solids`` lists the
    shells (labels of ``shell_of``, the shell of each face) of each solid, outer shell first."""
    from OCP.BRep import BRep_Builder
    from OCP.Geom import Geom_Line, Geom_Plane
    from OCP.Geom2d import Geom2d_Line
    from OCP.gp import gp_Ax3, gp_Dir, gp_Dir2d, gp_Pln, gp_Pnt, gp_Pnt2d
    from OCP.TopoDS import (TopoDS_Compound, TopoDS_Edge, TopoDS_Face, TopoDS_Shell, TopoDS_Solid, TopoDS_Vertex,
                            TopoDS_Wire)

    B = BRep_Builder()
    faces = []
    for c, n, d in zip(origins.tolist(), normals.tolist(), x_dir.tolist()):
        fc = TopoDS_Face()
        B.MakeFace(fc, Geom_Plane(gp_Pln(gp_Ax3(gp_Pnt(*c), gp_Dir(*n), gp_Dir(*d)))), base)
        faces.append(fc)
    verts = []
    for p, t in zip(x.tolist(), v_tol.tolist()):
        vx = TopoDS_Vertex()
        B.MakeVertex(vx, gp_Pnt(*p), t)
        verts.append(vx)
    shapes = []  # per edge: (reversed, forward)
    face_l, vt, s2, d2 = face.tolist(), v_tol.tolist(), start2d.tolist(), dir2d.tolist()
    for (i, j), p, d, n, t, (h0, h1), pc in zip(edges.tolist(), a.tolist(), direction.tolist(), length.tolist(),
                                                e_tol.tolist(), by_edge.tolist(), two_faces.tolist()):
        e = TopoDS_Edge()
        B.MakeEdge(e, Geom_Line(gp_Pnt(*p), gp_Dir(*d)), t)
        if pc:
            B.UpdateEdge(e, Geom2d_Line(gp_Pnt2d(*s2[h0]), gp_Dir2d(*d2[h0])), faces[face_l[h0]], t)
            B.UpdateEdge(e, Geom2d_Line(gp_Pnt2d(*s2[h1]), gp_Dir2d(*d2[h1])), faces[face_l[h1]], t)
        B.Range(e, 0.0, n)
        vi, vj = verts[i], verts[j]
        B.Add(e, vi)  # a new vertex is FORWARD: the start of the edge
        B.Add(e, vj.Reversed())
        B.UpdateVertex(vi, 0.0, e, vt[i])
        B.UpdateVertex(vj, n, e, vt[j])
        shapes.append((e.Reversed(), e))

    half = [shapes[k][fw] for k, fw in zip(edge.tolist(), forward.tolist())]
    starts = loop_start.tolist()
    for k, f in enumerate(loop_face.tolist()):  # a face's outer loop comes first
        w = TopoDS_Wire()
        B.MakeWire(w)
        for h in half[starts[k]:starts[k + 1]]:
            B.Add(w, h)
        w.Closed(True)
        B.Add(faces[f], w)
    if len(solids) == 1 and len(solids[0]) == 1:  # one connected surface: all the faces make the shell
        shell = TopoDS_Shell()
        B.MakeShell(shell)
        for fc in faces:
            B.Add(shell, fc)
        shell.Closed(True)
        solid = TopoDS_Solid()
        B.MakeSolid(solid)
        B.Add(solid, shell.Reversed() if inside_out else shell)
        return solid
    shells = []
    for _ in range(int(shell_of.max()) + 1):
        shell = TopoDS_Shell()
        B.MakeShell(shell)
        shells.append(shell)
    for fc, s in zip(faces, shell_of.tolist()):
        B.Add(shells[s], fc)
    out = []
    for members in solids:  # its outer shell, then its cavities (their faces already face into the cavity)
        solid = TopoDS_Solid()
        B.MakeSolid(solid)
        for s in members:
            shells[s].Closed(True)
            B.Add(solid, shells[s].Reversed() if inside_out else shells[s])
        out.append(solid)
    if len(out) == 1:
        return out[0]
    comp = TopoDS_Compound()
    B.MakeCompound(comp)
    for solid in out:
        B.Add(comp, solid)
    return comp


#: OCCT's ``Precision::Confusion()``: points closer than this (model units) are one point to
#: its B-rep checks and to a STEP reader, so an edge that short makes an invalid face.
OCCT_CONFUSION = 1e-7


