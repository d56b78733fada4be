"""The paper's Fig. 3: the linear metamorphosis between a cone and a half-sphere,
for two orientations of the cone (build123d).

Rossignac & Kaul 1994, Fig. 3: only the shapes and orientations of the controls
shape S(t); translating a control only translates S(t). ``fig3_controls(tilt)``
gives the cone (tilted by ``tilt`` degrees about y) and the half-sphere.

    bipcad morph models/fig3.py -t 0:1:5 -o frames                             # the upright cone
    bipcad morph 'models/fig3.py:fig3_controls(tilt=60)' -t 0:1:5 -o tilted    # the second orientation
"""
from __future__ import annotations

__all__ = ["fig3_controls", "controls"]

# tessellation for the command line: about 600 facets on the half-sphere
LINEAR_DEFLECTION = 0.01  # model units (OCCT's linear deflection)
ANGULAR_DEFLECTION = 0.3  # radians
TOLERANCE, ANGULAR_TOLERANCE = LINEAR_DEFLECTION, ANGULAR_DEFLECTION  # their old names


def fig3_controls(tilt: float = 0.0, radius: float = 1.0, height: float = 2.0, sphere_radius: float = 1.0,
                  spacing: float = 4.0):
    """Cone (base radius ``radius``, apex ``height`` up, tilted ``tilt`` degrees about
    y) and a half-sphere (flat side down), ``spacing`` apart along x.

    Returns
    -------
    list of build123d Part : cone, half-sphere
    """
    from build123d import Align, Box, Cone, Pos, Rot, Sphere

    cone = Rot(0, tilt, 0) * Cone(radius, 0.0, height, align=(Align.CENTER, Align.CENTER, Align.MIN))
    dome = Sphere(sphere_radius) - Pos(0, 0, -sphere_radius) * Box(3 * sphere_radius, 3 * sphere_radius,
                                                                  2 * sphere_radius)
    dome = Pos(spacing, 0, 0) * dome
    cone.label, dome.label = "cone", "half-sphere"
    return [cone, dome]


def controls():
    """The model-file entry point (upright cone)."""
    return fig3_controls()
