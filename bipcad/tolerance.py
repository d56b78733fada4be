"""One tolerance object for the whole package.

Every geometric decision that needs an epsilon (are two triangles coplanar, are
two normals the same direction, is an edge convex) reads it from a
:class:`Tolerance`, so a caller changes them in one place and two parts of the
code never disagree about what "equal" means.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tolerance:
    """Tolerances used by bipcad.

    Attributes
    ----------
    relative : float
        Linear tolerance as a fraction of a model's bounding-box diagonal.
        Points closer than ``relative * diagonal`` to a plane lie on it.
    angle : float
        Angular tolerance in radians: two unit normals closer than this are
        one direction; an edge whose dihedral deviates less than this from flat
        is flat.
    """

    relative: float = 1e-9
    angle: float = 1e-9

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
        return self.relative * (diagonal if diagonal > 0 else 1.0)

    @property
    def chord(self) -> float:
        """Chord length on the unit sphere that matches :attr:`angle`."""
        return 2.0 * np.sin(0.5 * self.angle)


#: The default used everywhere a tolerance is not given explicitly.
TOL = Tolerance()
