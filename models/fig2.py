"""The paper's Fig. 2: the linear Minkowski combination (A + B) / 2 of two tori (build123d).

Rossignac & Kaul 1994, Fig. 2: two tori A and B; S(1/2) is their Minkowski
combination. Both are non-convex, so bipcad's exact S(t) is the union of the
convex BIPs of their pieces (one piece per step around each torus).

    bipcad morph models/fig2.py -t 0.5 -o frames
"""
from __future__ import annotations

__all__ = ["fig2_controls", "controls"]

# tessellation for the command line: each torus cuts into one convex piece per step around
# it, and the exact solid unions every pair, so a coarse torus keeps frames quick
LINEAR_DEFLECTION = 0.05  # model units (OCCT's linear deflection)
ANGULAR_DEFLECTION = 0.5  # radians
TOLERANCE, ANGULAR_TOLERANCE = LINEAR_DEFLECTION, ANGULAR_DEFLECTION  # their old names


def fig2_controls(major_a: float = 2.0, minor_a: float = 0.6, major_b: float = 1.5, minor_b: float = 0.5,
                  tilt_b: float = 90.0, spacing: float = 6.0):
    """Torus A in the xy-plane, torus B turned ``tilt_b`` degrees about x, ``spacing`` apart.

    Returns
    -------
    list of build123d Part : A, B
    """
    from build123d import Pos, Rot, Torus

    a, b = Torus(major_a, minor_a), Pos(spacing, 0, 0) * Rot(tilt_b, 0, 0) * Torus(major_b, minor_b)
    a.label, b.label = "torus A", "torus B"
    return [a, b]


def controls():
    """The model-file entry point (tessellated at ``LINEAR_DEFLECTION``)."""
    return fig2_controls()
