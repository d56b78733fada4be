"""One tolerance object for the whole package.

Every geometric decision that needs an epsilon (are two triangles coplanar, are
two normals the same direction, is an edge convex) reads it from a
:class:`Tolerance`, so a caller changes them in one place and two parts of the
code never disagree about what "equal" means.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bipcad.core.errors import InvalidParameter
from bipcad.core.polygons import diag_of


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
        (:meth:`for_precision`).
    angle : float
        Angular tolerance in radians: two unit normals closer than this are
        one direction; an edge whose dihedral deviates less than this from flat
        is flat.
    absolute : float
        A floor for the linear tolerance, in model units (see
        :meth:`for_precision`).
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
        diagonal = diag_of(points)
        return max(self.relative * (diagonal if diagonal > 0 else 1.0), self.absolute)

    def for_precision(self, points: np.ndarray, precision=None) -> "Tolerance":
        """This tolerance, with a floor for data stored with fewer digits.

        The precision comes from the file format, never from counting digits:
        round decimals are exact data (a 0.05 ridge written as ``1000.05`` is a
        ridge). A 32-bit float (binary STL, binary PLY of ``float``, glTF)
        holds about 7 digits: a planar quad read back from one is planar only
        to its last bit, so the linear tolerance gets a floor of a few units
        in the last place of the largest coordinate.

        Parameters
        ----------
        points : (n, 3) float
        precision : None, "float32" or float
            ``None``: exact as written. ``"float32"``: 32-bit floats. A float:
            each coordinate is accurate to that length (model units); the floor
            is four times it.
        """
        if precision is None:
            return self
        p = np.asarray(points, dtype=float)
        if isinstance(precision, str):
            if precision != "float32":
                raise InvalidParameter(f"unknown precision {precision!r}; did you mean 'float32'?")
            scale = float(np.abs(p).max()) if len(p) else 0.0
            # a coordinate is rounded by half a unit in its last place, at most eps * scale / 2;
            # four units leave room for the plane through rounded points to tilt
            floor = 4.0 * float(np.finfo(np.float32).eps) * scale
        else:
            accuracy = float(precision)
            if not np.isfinite(accuracy) or accuracy < 0:
                raise InvalidParameter(f"precision must be a non-negative length, got {precision!r}")
            # each coordinate off by up to `accuracy` puts a point up to sqrt(3) times that off
            # its plane, and the plane through such points tilts as much again
            floor = 4.0 * accuracy
        return replace(self, absolute=floor) if floor > self.absolute else self

    def scaled(self, factor: float) -> "Tolerance":
        """The same tolerance for the part scaled by ``factor`` (the absolute floor
        is a length in model units and scales with the part)."""
        return replace(self, absolute=self.absolute * abs(float(factor))) if self.absolute else self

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
