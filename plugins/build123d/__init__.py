"""build123d integration: ``Morph(a, b, c, d, t=0.5)`` is a part object like ``Box``.

Inside ``with BuildPart():`` it adds (or subtracts, intersects: ``mode``) the
solid ``S(t)`` of the BIP of its controls; on its own it is a build123d
``Part`` you can fillet, cut and export to STEP. Planar facets of ``S(t)`` are
merged into single planar faces. When ``S(t)`` is in several pieces (a
compound control whose solids stay apart) the part holds one solid per piece.

    from build123d import *
    from bipcad.plugins.build123d import Morph

    a, b, c = Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), Pos(6, 0, 0) * Box(1, 1, 2)
    with BuildPart() as p:
        Morph(a, b, c, t=0.4)
    export_step(p.part, "morph.step")

Build the controls outside the builder (as above), or with
``mode=Mode.PRIVATE``: objects created inside ``with BuildPart():`` are added
to it, so controls made there would end up in the part beside ``S(t)``.
"""
from __future__ import annotations

from build123d import Align, BasePartObject, BuildPart, Compound, Mode, Solid
from build123d.geometry import RotationLike

from bipcad.cad.compat import validate_part_object

from ..cad_common import BUILD123D, controls_of, flatten_controls, morph_topods, solids_of

__all__ = ["Morph"]


class Morph(BasePartObject):
    """The metamorphosis ``S(t)`` of any number of controls (a Bezier curve of solids).

    Parameters
    ----------
    *controls : build123d Part / Solid / Compound (a compound of several solids
        is taken as a decomposition of that control), as separate arguments
        ``Morph(a, b, c, t=0.4)`` or one list or tuple ``Morph([a, b, c], t=0.4)``.
        Make them outside the ``BuildPart`` context, or with ``mode=Mode.PRIVATE``:
        objects created inside a builder are added to it. A builder is not a
        shape: pass its part (``p.part``).
    t : float
        In [0, 1]: 0 gives the first control, 1 the last.
    linear_deflection, angular_deflection : float, optional
        Tessellation of curved control faces (OCCT's names): the largest distance
        (model units) and angle (radians) between a curved face and its facets.
        Default: ``bipcad.cad.brep.RELATIVE_DEFLECTION`` of each control's
        bounding-box diagonal, and ``bipcad.cad.brep.ANGULAR_DEFLECTION``.
    tolerance, angular_tolerance : float, optional
        The old names of ``linear_deflection`` and ``angular_deflection``.
    rotation, align, mode : as for every build123d part object

    The part is one solid, or one solid per piece when ``S(t)`` falls apart
    (``Morph(...).solids()``).

    Raises
    ------
    bipcad.InvalidParameter, bipcad.InvalidPolyhedron
        A mistake, named with its fix: ``t`` given without its keyword
        (``Morph(a, b, 0.4)``: write ``t=0.4``), fewer than two controls, an
        empty ``Part()``, a builder instead of its ``.part``, a deflection that is
        not a positive number (the message names the parameter).
    """

    _applies_to = [BuildPart._tag]

    def __init__(self, *controls, t: float = 0.5, linear_deflection: float | None = None,
                 angular_deflection: float | None = None, rotation: RotationLike = (0, 0, 0),
                 align: Align | tuple[Align, Align, Align] | None = None, mode: Mode = Mode.ADD,
                 tolerance: float | None = None, angular_tolerance: float | None = None):
        validate_part_object(self)
        controls = tuple(flatten_controls(controls, BUILD123D))
        self.t = t
        self.controls = controls
        shape = morph_topods(controls, t, linear_deflection, angular_deflection, tolerance=tolerance,
                             angular_tolerance=angular_tolerance, call=BUILD123D)
        pieces = solids_of(shape)
        part = Solid(pieces[0]) if len(pieces) == 1 else Compound([Solid(s) for s in pieces])
        super().__init__(part=part, rotation=rotation, align=align, mode=mode)

    def _repr_html_(self):
        """The morph inline in a notebook: the viewer with its ``t`` slider, opened at this part's ``t``
        (its AGREL surface, which draws as ``S(t)``: :mod:`bipcad.export.notebook`)."""
        from bipcad.export.notebook import part_html

        return part_html(lambda: controls_of(self.controls, call=BUILD123D), self.t, "Morph")
