"""What the build123d and CadQuery plugins share: CAD controls in, S(t) as a planar-faced B-rep out
(one solid, or a compound of solids when S(t) is in several pieces)."""
from __future__ import annotations

import numpy as np

from bipcad.errors import InvalidParameter, InvalidPolyhedron
from bipcad.polyhedron import Polyhedron

__all__ = ["controls_of", "morph_topods", "solids_of"]


def controls_of(shapes, linear_deflection: float | None = None, angular_deflection: float | None = None, *,
                tolerance: float | None = None, angular_tolerance: float | None = None) -> list:
    """Each CAD control as a Polyhedron (a compound of several solids: its pieces), tessellated
    to ``linear_deflection`` / ``angular_deflection`` (see :func:`bipcad.brep.shape_to_meshes`:
    by default relative to each control's size; ``tolerance`` / ``angular_tolerance`` are the
    old names)."""
    from bipcad.brep import deflection_parameters

    lin, ang = deflection_parameters(linear_deflection, angular_deflection, tolerance, angular_tolerance)
    if len(shapes) < 2:
        raise InvalidParameter(f"a morph needs at least two controls, got {len(shapes)}")
    out = []
    for i, s in enumerate(shapes):
        if isinstance(s, Polyhedron):
            out.append(s)
            continue
        try:
            pieces = Polyhedron.from_shape(s, lin, ang, pieces=True, name=f"control {i}")
        except InvalidPolyhedron as exc:  # say which control, counting from 0 as Python does
            text = str(exc)
            raise InvalidPolyhedron(text if text.startswith(f"control {i}") else f"control {i}: {text}") from None
        out.append(pieces[0] if len(pieces) == 1 else pieces)
    return out


def morph_topods(shapes, t: float, linear_deflection: float | None = None, angular_deflection: float | None = None,
                 basis=None, *, tolerance: float | None = None, angular_tolerance: float | None = None):
    """``S(t)`` of CAD controls as an OCP B-rep with coplanar facets merged into planar faces: a
    ``TopoDS_Solid``, or a ``TopoDS_Compound`` of solids when ``S(t)`` is in several pieces (a
    decomposed control whose pieces stay apart). See :func:`bipcad.brep.mesh_to_solid`; the
    controls are tessellated as by :func:`controls_of`."""
    from bipcad.brep import solid_polyhedron
    from bipcad.solid import ExactBIP

    t = float(t)
    exact = ExactBIP.build(controls_of(shapes, linear_deflection, angular_deflection, tolerance=tolerance,
                                       angular_tolerance=angular_tolerance), basis)
    v, tri = exact.solid_arrays(t)
    return solid_polyhedron(np.asarray(v), np.asarray(tri), name="S(t)").to_shape()


def solids_of(shape) -> list:
    """The ``TopoDS_Solid`` of :func:`morph_topods`, or those of its compound, in order."""
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopoDS import TopoDS, TopoDS_Iterator

    if shape.ShapeType() == TopAbs_SOLID:
        return [shape]
    out, it = [], TopoDS_Iterator(shape)
    while it.More():
        out.append(TopoDS.Solid_s(it.Value()))
        it.Next()
    return out
