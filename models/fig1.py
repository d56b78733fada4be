"""A four-control Bezier metamorphosis like the paper's Fig. 1 (build123d).

Rossignac & Kaul 1994, Fig. 1: the deformation of a solid as a Bezier curve
controlled by four polyhedra; the first and last are interpolated, the two in
between pull the shape along. Here: a block, a tall cylinder, a wide flat
box and a sphere.

    bipcad morph models/fig1.py -t 0:1:11 -o frames
"""
from __future__ import annotations

__all__ = ["fig1_controls", "controls"]

# tessellation for the command line: about 500 facets on the sphere
LINEAR_DEFLECTION = 0.01  # model units (OCCT's linear deflection)
ANGULAR_DEFLECTION = 0.3  # radians
TOLERANCE, ANGULAR_TOLERANCE = LINEAR_DEFLECTION, ANGULAR_DEFLECTION  # their old names


def fig1_controls(size: float = 2.0, spacing: float = 4.0):
    """Block, cylinder, flat plate, sphere along +x, ``spacing`` apart.

    Returns
    -------
    list of build123d Part
    """
    from build123d import Box, Cylinder, Pos, Sphere

    parts = [Box(size, size, size), Pos(spacing, 0, 0) * Cylinder(size / 4, 2 * size),
             Pos(2 * spacing, 0, 0) * Box(2 * size, 2 * size, size / 4), Pos(3 * spacing, 0, 0) * Sphere(size / 2)]
    for part, label in zip(parts, ("block", "cylinder", "plate", "sphere")):
        part.label = label  # names the controls in messages and manifests
    return parts


def controls():
    """The model-file entry point."""
    return fig1_controls()
