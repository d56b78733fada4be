"""The paper's Fig. 4: a block morphs into a half-torus through a sphere and a cone (build123d).

Rossignac & Kaul, "AGRELs and BIPs: Metamorphosis as a Bezier curve in the
space of polyhedra" (Eurographics 1994), Fig. 4: a cubic BIP whose four
control polyhedra are a block, a sphere, a cone and a half-torus (an arch).
The half-torus is not convex, so the BIP is the paper's AGREL display surface
and the exact solid S(t) comes from :class:`bipcad.exact.exact_bip.ExactBIP`.

    bipcad morph models/fig4.py -t 0:1:11 -o frames     # what `bipcad demo` runs

``fig4_parts`` gives the build123d solids; ``fig4_controls`` tessellates them
into the four control polyhedra. The same figure built from tessellated
primitives, without a CAD kernel, is :func:`bipcad.polyhedron.shapes.fig4_primitives`.
"""
from __future__ import annotations

__all__ = ["fig4_parts", "fig4_controls", "controls", "LINEAR_DEFLECTION", "ANGULAR_DEFLECTION",
           "TOLERANCE", "ANGULAR_TOLERANCE"]

# tessellation for the command line and the demo: the sphere comes out at about 500
# facets and the half-torus cuts into 16 convex pieces (one per step along the arch)
LINEAR_DEFLECTION = 0.02  # model units (OCCT's linear deflection)
ANGULAR_DEFLECTION = 0.4  # radians
TOLERANCE, ANGULAR_TOLERANCE = LINEAR_DEFLECTION, ANGULAR_DEFLECTION  # their old names

NAMES = ("block", "sphere", "cone", "half-torus")


def fig4_parts(spacing: float = 3.5, block=(2.0, 1.0, 1.0), radius: float = 1.0, cone_height: float = 2.0,
               torus_major: float = 1.2, torus_minor: float = 0.45):
    """The four controls of Fig. 4 as build123d solids, left to right along +x,
    ``spacing`` apart.

    Parameters
    ----------
    spacing : float
        Distance between the controls' centres along x.
    block : (3,) float
        Edge lengths of the block (centred on the origin).
    radius : float
        Radius of the sphere and of the cone's base.
    cone_height : float
        Height of the cone (apex up).
    torus_major, torus_minor : float
        Radii of the half-torus, which stands upright as an arch in the
        xz-plane with its flat ends on z = 0.

    Returns
    -------
    list of build123d Part : block, sphere, cone, half-torus
    """
    from build123d import Align, Box, Cone, Pos, Rot, Sphere, Torus

    if min(min(block), radius, cone_height, torus_minor) <= 0 or torus_major <= torus_minor:
        raise ValueError("fig4_parts: sizes must be positive and torus_major larger than torus_minor")
    reach = torus_major + torus_minor
    # keep the half y >= 0 (the cutting box overhangs, so no face of it is tangent to the
    # torus), then turn it +90 degrees about x: y >= 0 becomes z >= 0, an arch on z = 0
    half = Torus(torus_major, torus_minor) & Pos(0, (reach + 1) / 2, 0) * Box(3 * reach, reach + 1, 3 * reach)
    parts = [
        Box(*block),
        Pos(spacing, 0, 0.5) * Sphere(radius),
        Pos(2 * spacing, 0, -0.5) * Cone(radius, 0.0, cone_height, align=(Align.CENTER, Align.CENTER, Align.MIN)),
        Pos(3 * spacing, 0, 0) * Rot(90, 0, 0) * half,
    ]
    for part, label in zip(parts, NAMES):
        part.label = label
    return parts


def fig4_controls(linear_deflection: float | None = None, angular_deflection: float | None = None, *,
                  tolerance: float | None = None, angular_tolerance: float | None = None, **sizes):
    """The four control polyhedra of Fig. 4: :func:`fig4_parts` (``sizes`` go to
    it) tessellated to ``linear_deflection`` (model units, default
    ``LINEAR_DEFLECTION``) and ``angular_deflection`` (radians, default
    ``ANGULAR_DEFLECTION``); ``tolerance`` / ``angular_tolerance`` are their old names.

    Returns
    -------
    list of bipcad.Polyhedron : block, sphere, cone, half-torus
    """
    from bipcad import Polyhedron
    from bipcad.cad.brep import deflection_parameters

    lin, ang = deflection_parameters(linear_deflection, angular_deflection, tolerance, angular_tolerance)
    lin, ang = (LINEAR_DEFLECTION if lin is None else lin), (ANGULAR_DEFLECTION if ang is None else ang)
    return [Polyhedron.from_shape(p, lin, ang, name=n)
            for p, n in zip(fig4_parts(**sizes), NAMES)]


def controls(spacing: float = 3.5, radius: float = 1.0, cone_height: float = 2.0, torus_major: float = 1.2,
             torus_minor: float = 0.45):
    """The model-file entry point (tessellated at ``LINEAR_DEFLECTION``); its parameters
    are the inputs of ``bipcad edit models/fig4.py`` (see :func:`fig4_parts`)."""
    return fig4_parts(spacing, radius=radius, cone_height=cone_height, torus_major=torus_major,
                      torus_minor=torus_minor)
