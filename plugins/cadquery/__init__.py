"""CadQuery integration: importing this module registers ``Workplane.morph``.

    import cadquery as cq
    import bipcad.plugins.cadquery  # noqa: F401  (registers the method)

    a = cq.Workplane().box(2, 1, 1)
    b = cq.Workplane().sphere(1)
    shape = a.morph(b, cq.Workplane().box(1, 1, 2), t=0.5)   # the current solid is the first control

It returns a new Workplane holding the solid ``S(t)`` (planar facets merged into
planar faces), so chains go on: ``.faces(">Z").workplane().hole(0.2)``.
"""
from __future__ import annotations

import cadquery as cq

from ..cad_common import morph_topods

__all__ = ["morph"]


def morph(self: cq.Workplane, *controls, t: float = 0.5, tolerance: float = 1e-3,
          angular_tolerance: float = 0.1) -> cq.Workplane:
    """``S(t)`` of the BIP whose first control is this Workplane's solid and whose
    other controls are ``controls`` (Workplanes or Shapes)."""
    solid = cq.Solid(morph_topods([self, *controls], t, tolerance, angular_tolerance))
    return self.newObject([solid])


cq.Workplane.morph = morph
