"""CadQuery integration: importing this module registers ``Workplane.morph``.

    import cadquery as cq
    import bipcad.plugins.cadquery  # noqa: F401  (registers the method)

    a = cq.Workplane().box(2, 1, 1)
    b = cq.Workplane().sphere(1).translate((3, 0, 0))
    c = cq.Workplane().box(1, 1, 2).translate((6, 0, 0))
    shape = a.morph(b, c, t=0.5)   # the current solid is the first control

It returns a new Workplane holding the solid ``S(t)`` (planar facets merged into
planar faces), so chains go on: ``.faces(">Z").workplane().hole(0.2)``. A
Workplane holding several solids is one control in several pieces; when ``S(t)``
is in several pieces, the Workplane holds one solid per piece (``.vals()``).
"""
from __future__ import annotations

import cadquery as cq

from ..cad_common import CADQUERY, flatten_controls, morph_topods, solids_of

__all__ = ["morph"]


def morph(self: cq.Workplane, *controls, t: float = 0.5, linear_deflection: float | None = None,
          angular_deflection: float | None = None, tolerance: float | None = None,
          angular_tolerance: float | None = None) -> cq.Workplane:
    """``S(t)`` of the BIP whose first control is this Workplane's solid (or solids: one
    control in pieces) and whose other controls are ``controls`` (Workplanes or Shapes),
    as separate arguments ``a.morph(b, c, t=0.4)`` or one list ``a.morph([b, c], t=0.4)``.

    Curved control faces are tessellated to ``linear_deflection`` (model units) and
    ``angular_deflection`` (radians), OCCT's names; by default
    ``bipcad.cad.brep.RELATIVE_DEFLECTION`` of each control's bounding-box diagonal and
    ``bipcad.cad.brep.ANGULAR_DEFLECTION``. ``tolerance`` / ``angular_tolerance`` are
    their old names.

    The new Workplane holds one ``cq.Solid`` per piece of ``S(t)``: one, unless the
    pieces of a control stay apart.

    Raises
    ------
    bipcad.InvalidParameter, bipcad.InvalidPolyhedron
        A mistake, named with its fix: ``t`` without its keyword (write ``t=0.4``),
        no other control, an empty Workplane, a Sketch or Assembly instead of a
        solid, a deflection that is not a positive number (the message names the
        parameter)."""
    shape = morph_topods(flatten_controls(controls, CADQUERY, first=self), t, linear_deflection,
                         angular_deflection, tolerance=tolerance, angular_tolerance=angular_tolerance,
                         call=CADQUERY)
    return self.newObject([cq.Solid(s) for s in solids_of(shape)])


cq.Workplane.morph = morph
