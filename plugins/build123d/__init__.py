"""build123d integration: ``Morph(a, b, c, d, t=0.5)`` is a part object like ``Box``.

Inside ``with BuildPart():`` it adds (or subtracts, intersects: ``mode``) the
solid ``S(t)`` of the BIP of its controls; on its own it is a build123d
``Part`` you can fillet, cut and export to STEP. Planar facets of ``S(t)`` are
merged into single planar faces.

    from build123d import *
    from bipcad.plugins.build123d import Morph

    with BuildPart() as p:
        Morph(Box(2, 1, 1), Sphere(1), Cone(1, 0, 2), Box(1, 1, 2), t=0.4)
    p.part.export_step("morph.step")   # build123d >= 0.10: export_step(p.part, "morph.step")
"""
from __future__ import annotations

from build123d import Align, BasePartObject, BuildPart, Mode, Solid
from build123d.geometry import RotationLike
from build123d.objects_part import tuplify, validate_inputs

from ..cad_common import morph_topods

__all__ = ["Morph"]


class Morph(BasePartObject):
    """The metamorphosis ``S(t)`` of any number of controls (a Bezier curve of solids).

    Parameters
    ----------
    *controls : build123d Part / Solid / Compound (a compound of several solids
        is taken as a decomposition of that control)
    t : float
        In [0, 1]: 0 gives the first control, 1 the last.
    tolerance, angular_tolerance : float
        Tessellation of curved control faces.
    rotation, align, mode : as for every build123d part object
    """

    _applies_to = [BuildPart._tag]

    def __init__(self, *controls, t: float = 0.5, tolerance: float = 1e-3, angular_tolerance: float = 0.1,
                 rotation: RotationLike = (0, 0, 0), align: Align | tuple[Align, Align, Align] | None = None,
                 mode: Mode = Mode.ADD):
        context = BuildPart._get_context(self)
        validate_inputs(context, self)
        self.t = t
        self.controls = controls
        solid = Solid(morph_topods(controls, t, tolerance, angular_tolerance))
        super().__init__(part=solid, rotation=rotation, align=tuplify(align, 3), mode=mode)
