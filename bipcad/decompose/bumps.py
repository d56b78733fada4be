"""Bumps of rounding: reflex edges far shallower than every other.

A surface written with rounded numbers is bent wherever four corners that were
one plane no longer are: a quad becomes two triangles with an edge between them,
reflex on half of them, a few 1e-5 deep. Taken at the default tolerance (1e-9 of
the diagonal, since text is exact as written) every such edge is a feature that
the exact convex decomposition must cut; an OpenSCAD ring written to 3MF
(``far-out-ring.3mf``, 768 bumps of 1.5e-7 to 1.5e-4 below 768 edges of 0.019
and more) ran away that way. Said accurate to a few 1e-5 (``precision``), the
same file decomposes into 64 pieces in 0.8 s.

:func:`rounding_bumps` finds such edges where they are set apart from the rest
by a wide gap in depth, so that an error can say what they are and how to say
the file's precision.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.polygons import diag_of

__all__ = ["Bumps", "reflex_depths", "rounding_bumps"]


def reflex_depths(poly) -> np.ndarray:
    """How deep each reflex edge is: the farthest that either face's corners lie
    beyond the plane of the other face.

    Parameters
    ----------
    poly : Polyhedron

    Returns
    -------
    depths : (r,) float
        One per reflex edge (``poly.edge_convexity < -poly.tolerance.angle``), in
        the order of ``poly.edges``.
    """
    reflex = np.flatnonzero(poly.edge_convexity < -poly.tolerance.angle)
    corners = [np.concatenate(loops) for loops in poly.face_loops]
    depths = np.empty(len(reflex))
    for k, e in enumerate(reflex):
        a, b = poly.edge_faces[e]
        over_a = poly.vertices[corners[b]] @ poly.face_normals[a] - poly.face_offsets[a]
        over_b = poly.vertices[corners[a]] @ poly.face_normals[b] - poly.face_offsets[b]
        depths[k] = max(over_a.max(), over_b.max())
    return depths


@dataclass(frozen=True)
class Bumps:
    """Reflex edges set apart as rounding.

    Attributes
    ----------
    count : int
        How many reflex edges are bumps.
    reflex : int
        How many reflex edges the part has.
    shallowest, deepest : float
        The depths of the bumps (model units).
    next_feature : float
        The depth of the shallowest reflex edge that is not a bump.
    precision : float
        A precision (``Polyhedron.load(..., precision=)``) whose tolerance floor
        (four times it) takes in the deepest bump: a quarter of it, rounded up
        to one significant digit.
    """

    count: int
    reflex: int
    shallowest: float
    deepest: float
    next_feature: float
    precision: float


_GAP = 10.0  # the bumps are at least this many times shallower than every other reflex edge
_SMALL = 1e-5  # and at most this much of the part's diagonal deep,
_FLOORS = 10.0  # or this many times the tolerance the part was read with


def rounding_bumps(poly) -> Bumps | None:
    """The reflex edges that look like bumps of rounding, or None.

    The reflex edges' depths (:func:`reflex_depths`) are sorted; where the widest
    gap between two consecutive depths is at least ``_GAP`` times and all below it
    are at most ``_SMALL`` of the diagonal deep, or ``_FLOORS`` times the part's own
    tolerance (a file read as coarser than exact: far-out-ring.off's 3-decimal
    bumps, 4.5e-4 to 1.5e-3 deep, are 3.8e-5 of its diagonal and within 4 floors of
    its 32-bit reading), the edges below it are bumps. A part whose reflex edges are
    all that shallow has no gap to tell them by, and gives None too: nothing says
    which of them were meant.
    """
    depths = np.sort(reflex_depths(poly))
    depths = depths[depths > 0]
    if len(depths) < 2:
        return None
    ratio = depths[1:] / depths[:-1]
    cut = int(np.argmax(ratio))
    small = max(_SMALL * diag_of(poly.vertices), _FLOORS * poly.tolerance.linear(poly.vertices))
    if ratio[cut] < _GAP or depths[cut] > small:
        return None
    quarter = depths[cut] / 4.0
    exponent = int(np.floor(np.log10(quarter)))
    precision = float(f"{int(np.ceil(quarter / 10.0 ** exponent))}e{exponent}")  # 3e-05, not 3.0000000000000004e-05
    return Bumps(cut + 1, len(depths), float(depths[0]), float(depths[cut]), float(depths[cut + 1]), precision)
