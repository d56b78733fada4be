"""The paper's Fig. 4: a block morphs into a half-torus through a sphere and a cone.

Rossignac & Kaul, "AGRELs and BIPs: Metamorphosis as a Bezier curve in the
space of polyhedra" (Eurographics 1994), Fig. 4: a cubic BIP whose four
control polyhedra are a block, a sphere, a cone and a half-torus (an arch).
The half-torus is not convex, so the BIP is the paper's AGREL display surface
and the exact solid S(t) comes from :class:`bipcad.solid.ExactBIP`.

These controls come from :mod:`bipcad.shapes` (tessellated primitives);
build123d versions of the same models arrive with the CAD front-end.
"""
from __future__ import annotations

import numpy as np

from bipcad import shapes

__all__ = ["fig4_controls", "controls"]


def fig4_controls(spacing: float = 3.5, segments: int = 24, block=(2.0, 1.0, 1.0), radius: float = 1.0,
                  cone_height: float = 2.0, torus_major: float = 1.2, torus_minor: float = 0.45,
                  torus_segments: int = 8):
    """The four controls of Fig. 4, left to right along +x, ``spacing`` apart.

    Parameters
    ----------
    spacing : float
        Distance between the controls' centres along x.
    segments : int
        Tessellation around the axis of the sphere and the cone (the sphere
        has ``segments // 2`` rings).
    block : (3,) float
        Edge lengths of the block.
    radius : float
        Radius of the sphere and of the cone's base.
    cone_height : float
    torus_major, torus_minor : float
        Radii of the half-torus, which stands upright as an arch in the
        xz-plane (its flat ends on z = 0).
    torus_segments : int
        Steps over the arch's 180 degrees (each one a convex piece of the
        exact solid).

    Returns
    -------
    list of bipcad.Polyhedron : block, sphere, cone, half-torus
    """
    arch = shapes.half_torus(torus_major, torus_minor, torus_segments, max(8, segments // 2))
    turn = np.eye(4)
    turn[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]  # +90 degrees about x: y >= 0 becomes z >= 0
    turn[:3, 3] = (3 * spacing, 0.0, 0.0)
    return [
        shapes.box(block, center=(0.0, 0.0, 0.0)),
        shapes.uv_sphere(radius, segments, max(4, segments // 2), center=(spacing, 0.0, 0.5)),
        shapes.cone(radius, cone_height, segments, center=(2 * spacing, 0.0, -0.5)),
        arch.transformed(turn),
    ]


def controls():
    """The model-file entry point: ``bipcad morph models/fig4.py -t 0:1:11 -o frames``."""
    return fig4_controls()
