"""CAD solids (OCP B-reps: build123d, CadQuery) to polyhedra and back.

* :func:`shape_to_meshes` tessellates any OCP-backed shape (build123d
  ``Part``/``Solid``/``Compound``, CadQuery ``Workplane``/``Shape``, or a raw
  ``OCP.TopoDS.TopoDS_Shape``) solid by solid. Planar B-rep faces come back
  as single polygon faces once :class:`~bipcad.polyhedron.Polyhedron` merges
  their coplanar triangles (a box is 6 faces, a face with a hole keeps its
  hole loop); curved faces are tessellated to the given tolerances.
* :func:`mesh_to_solid` builds an OCP solid with one planar face per polygon
  face of a polyhedron (outer loop and holes), sewn into a closed shell.

Both libraries wrap ``OCP.TopoDS.TopoDS_Shape`` (``.wrapped``), so one path
serves both (DESIGN section 3). OCP is an optional dependency: importing this
module without it fails with the command that installs it.
"""
from __future__ import annotations

import numpy as np

from .errors import InvalidPolyhedron

__all__ = ["as_topods", "shape_to_meshes", "mesh_to_solid", "step_bytes"]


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
    raise InvalidPolyhedron(f"a {type(shape).__name__} is not a CAD shape (expected a build123d or CadQuery "
                            f"object, or an OCP TopoDS_Shape)")


def _kind(shape) -> str:
    from OCP.TopAbs import TopAbs_ShapeEnum

    names = {TopAbs_ShapeEnum.TopAbs_COMPOUND: "compound", TopAbs_ShapeEnum.TopAbs_COMPSOLID: "compsolid",
             TopAbs_ShapeEnum.TopAbs_SOLID: "solid", TopAbs_ShapeEnum.TopAbs_SHELL: "shell",
             TopAbs_ShapeEnum.TopAbs_FACE: "face", TopAbs_ShapeEnum.TopAbs_WIRE: "wire",
             TopAbs_ShapeEnum.TopAbs_EDGE: "edge", TopAbs_ShapeEnum.TopAbs_VERTEX: "vertex"}
    return names.get(shape.ShapeType(), str(shape.ShapeType()))


def shape_to_meshes(shape, tolerance: float = 1e-3, angular_tolerance: float = 0.1):
    """Tessellate each solid of a CAD shape.

    Parameters
    ----------
    shape : build123d / CadQuery object or TopoDS_Shape
    tolerance : float
        Largest distance between a curved face and its facets (model units).
    angular_tolerance : float
        Largest angle between neighbouring facets of a curved face (radians).

    Returns
    -------
    meshes : list of ((V, 3) float, (T, 3) int), one per solid, outward triangles

    Raises
    ------
    InvalidPolyhedron
        When the shape holds no solid (a face, a wire, an open shell).
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.BRepTools import BRepTools
    from OCP.TopAbs import TopAbs_FACE, TopAbs_REVERSED, TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopLoc import TopLoc_Location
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
    if tolerance <= 0 or angular_tolerance <= 0:
        raise InvalidPolyhedron("tolerance and angular_tolerance must be positive")
    out = []
    for solid in solids:
        # a shape keeps the finest triangulation it was ever given, and BRepMesh
        # will not coarsen it: drop it so this call's tolerances are the ones used
        BRepTools.Clean_s(solid)
        BRepMesh_IncrementalMesh(solid, tolerance, False, angular_tolerance, True)
        verts, tris, base = [], [], 0
        fexp = TopExp_Explorer(solid, TopAbs_FACE)
        while fexp.More():
            face = TopoDS.Face_s(fexp.Current())
            loc = TopLoc_Location()
            tri = BRep_Tool.Triangulation_s(face, loc)
            if tri is None:
                raise InvalidPolyhedron("a face of the shape could not be tessellated")
            trsf = loc.Transformation()
            n = tri.NbNodes()
            pts = np.array([tri.Node(i).Transformed(trsf).Coord() for i in range(1, n + 1)], dtype=float)
            t = np.array([tri.Triangle(i).Get() for i in range(1, tri.NbTriangles() + 1)], dtype=np.int64) - 1
            if face.Orientation() == TopAbs_REVERSED:
                t = t[:, ::-1]
            verts.append(pts)
            tris.append(t + base)
            base += n
            fexp.Next()
        out.append((np.concatenate(verts), np.concatenate(tris)))
    return out


def mesh_to_solid(poly):
    """An OCP ``TopoDS_Solid`` with one planar face per polygon face of ``poly``.

    Parameters
    ----------
    poly : Polyhedron

    Returns
    -------
    TopoDS_Solid
    """
    _ocp()
    from OCP.BRepBuilderAPI import (BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon, BRepBuilderAPI_MakeSolid,
                                    BRepBuilderAPI_Sewing)
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.gp import gp_Pnt
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    pts = [gp_Pnt(*map(float, p)) for p in poly.vertices]
    diag = float(np.linalg.norm(np.ptp(poly.vertices, axis=0)))
    sew = BRepBuilderAPI_Sewing(1e-9 * max(diag, 1.0))
    for face in poly.faces:
        wires = []
        for loop in face.loops:
            mk = BRepBuilderAPI_MakePolygon()
            for i in loop:
                mk.Add(pts[int(i)])
            mk.Close()
            wires.append(mk.Wire())
        mf = BRepBuilderAPI_MakeFace(wires[0], True)
        for w in wires[1:]:
            mf.Add(w)
        if not mf.IsDone():
            raise InvalidPolyhedron("could not make a planar CAD face from a face of the polyhedron")
        sew.Add(mf.Face())
    sew.Perform()
    sewn = sew.SewedShape()
    exp = TopExp_Explorer(sewn, TopAbs_SHELL)
    if not exp.More():
        raise InvalidPolyhedron("the faces did not sew into a closed shell")
    solid = BRepBuilderAPI_MakeSolid(TopoDS.Shell_s(exp.Current())).Solid()
    from OCP.BRepLib import BRepLib

    BRepLib.OrientClosedSolid_s(solid)
    if not BRepCheck_Analyzer(solid).IsValid():
        raise InvalidPolyhedron("the CAD solid built from the polyhedron is not valid (BRepCheck)")
    return solid


def step_bytes(vertices: np.ndarray, triangles: np.ndarray, name: str = "frame") -> bytes:
    """A closed triangle mesh as a STEP file (AP214) of one solid whose coplanar
    triangles are merged into planar faces."""
    import os
    import tempfile

    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from .polyhedron import Polyhedron

    _ocp()
    solid = mesh_to_solid(Polyhedron.from_mesh(vertices, triangles, name=name))
    writer = STEPControl_Writer()
    writer.Transfer(solid, STEPControl_AsIs)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, f"{name}.step")
        if writer.Write(path) != IFSelect_RetDone:
            raise InvalidPolyhedron("the STEP writer failed")
        with open(path, "rb") as fh:
            return fh.read()
