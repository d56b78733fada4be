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
        Points closer than ``relative * diagonal`` to a plane lie on it. The
        default 1e-6 absorbs what mesh files lose (OBJ and PLY keep 8 to 10
        digits, STL 32-bit floats) while staying far below any real facet of
        a tessellated surface (a million-triangle sphere bends by 1e-5).
    angle : float
        Angular tolerance in radians: two unit normals closer than this are
        one direction; an edge whose dihedral deviates less than this from flat
        is flat.
    absolute : float
        A floor for the linear tolerance, in model units (see
        :meth:`adapted_to`).
    """

    relative: float = 1e-6
    angle: float = 1e-6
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

        STL files hold 32-bit floats: far from the origin their rounding is a
        few 1e-7 of the coordinates, more than ``relative`` of a small part.
        Points that are all exact 32-bit floats get an absolute floor of a few
        32-bit units of their largest coordinate.
        """
        p = np.asarray(points, dtype=float)
        if len(p) == 0 or not np.array_equal(p.astype(np.float32).astype(float), p):
            return self
        floor = 16.0 * float(np.finfo(np.float32).eps) * float(np.abs(p).max())
        return replace(self, absolute=max(self.absolute, floor)) if floor > self.absolute else self

    @staticmethod
    def loosest(*tolerances: "Tolerance") -> "Tolerance":
        """The tolerance that accepts what any of the given ones accepts."""
        return Tolerance(max(t.relative for t in tolerances), max(t.angle for t in tolerances),
                         max(t.absolute for t in tolerances))

    @property
    def chord(self) -> float:
        """Chord length on the unit sphere that matches :attr:`angle`."""
        return 2.0 * np.sin(0.5 * self.angle)


#: The default used everywhere a tolerance is not given explicitly.
TOL = Tolerance()
