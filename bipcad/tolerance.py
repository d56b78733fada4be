"""One tolerance object for the whole package.

Every geometric decision that needs an epsilon (are two triangles coplanar, are
two normals the same direction, is an edge convex) reads it from a
:class:`Tolerance`, so a caller changes them in one place and two parts of the
code never disagree about what "equal" means.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Tolerance:
    """Tolerances used by bipcad.

    Attributes
    ----------
    relative : float
        Linear tolerance as a fraction of a model's bounding-box diagonal.
        Points closer than ``relative * diagonal`` to a plane lie on it. It
        must stay below the bend between neighbouring facets of the finest
        tessellation we accept: a cylinder of 5,000 segments bends by 2e-7 of
        its radius, so a looser default would merge its whole side into one
        "face". Data stored with fewer digits gets a floor of its own
        (:meth:`adapted_to`).
    angle : float
        Angular tolerance in radians: two unit normals closer than this are
        one direction; an edge whose dihedral deviates less than this from flat
        is flat.
    absolute : float
        A floor for the linear tolerance, in model units (see
        :meth:`adapted_to`).
    """

    relative: float = 1e-9
    angle: float = 1e-9
    absolute: float = 0.0

    def linear(self, points: np.ndarray) -> float:
        """Absolute linear tolerance for a set of points.

        Parameters
        ----------
        points : (n, 3) float

        Returns
        -------
        tol : float
            ``relative`` times the bounding-box diagonal (at least ``relative``
            for a degenerate point set).
        """
        points = np.asarray(points, dtype=float)
        if len(points) == 0:
            return self.relative
        diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
        return max(self.relative * (diagonal if diagonal > 0 else 1.0), self.absolute)

    def adapted_to(self, points: np.ndarray) -> "Tolerance":
        """This tolerance, loosened to the precision the points were stored in.

        Mesh files lose digits: STL holds 32-bit floats, OBJ and PLY writers
        often keep 8 to 10 significant digits. A planar quad read back from
        such a file is planar only to its last digit, so a 1e-9 test would
        split it into two triangles meeting at a slightly reflex edge and call
        a sphere non-convex. The points' precision is detected (exact 32-bit
        floats, or decimals of at most 12 significant digits) and the linear
        tolerance gets a floor of a few units of their last place.
        """
        p = np.asarray(points, dtype=float)
        if len(p) == 0:
            return self
        scale = float(np.abs(p).max())
        if scale == 0:
            return self
        if np.array_equal(p.astype(np.float32).astype(float), p):
            unit = float(np.finfo(np.float32).eps)
        else:
            unit = None
            for digits in range(6, 13):
                if np.allclose(_round_significant(p, digits), p, rtol=0, atol=1e-15 * scale):
                    unit = 10.0 ** (1 - digits)
                    break
            if unit is None:
                return self
        floor = 16.0 * unit * scale
        return replace(self, absolute=floor) if floor > self.absolute else self

    @staticmethod
    def loosest(*tolerances: "Tolerance") -> "Tolerance":
        """The tolerance that accepts what any of the given ones accepts."""
        return Tolerance(max(t.relative for t in tolerances), max(t.angle for t in tolerances),
                         max(t.absolute for t in tolerances))

    @property
    def chord(self) -> float:
        """Chord length on the unit sphere that matches :attr:`angle`."""
        return 2.0 * np.sin(0.5 * self.angle)


def _round_significant(x: np.ndarray, digits: int) -> np.ndarray:
    """``x`` rounded to ``digits`` significant decimal digits."""
    mag = np.floor(np.log10(np.where(x == 0, 1.0, np.abs(x))))
    factor = 10.0 ** (digits - 1 - mag)
    return np.round(x * factor) / factor


#: The default used everywhere a tolerance is not given explicitly.
TOL = Tolerance()
