"""The one interface every metamorphosis implements.

:class:`~bipcad.minkowski.bip.BIP`, :class:`~bipcad.minkowski.bip.PiecewiseBIP`,
:class:`~bipcad.exact.exact_bip.ExactBIP` and
:class:`~bipcad.exact.assembly.Assembly` are each a :class:`Morph`; the
exporters, the checks and the command line take any Morph and never build
one. A user's own class that provides these members works with all of them.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Morph"]


@runtime_checkable
class Morph(Protocol):
    """A solid that changes with a parameter ``t`` over ``domain``.

    Attributes
    ----------
    controls : list
        The control solids (:class:`~bipcad.polyhedron.base.Polyhedron`); for
        an assembly, every component's controls in order.
    domain : (float, float)
        The interval of ``t``.

    Methods
    -------
    weights(t) -> (k,) float
        The weights at ``t`` of the k controls active there (an assembly:
        one array per component).
    frame_arrays(t) -> ((V, 3) float, (T, 3) int)
        The frame ``S(t)`` as vertices and outward triangles: the closed
        solid, except for a BIP of non-convex controls (``exact`` False),
        whose frames are its AGREL surface; an ExactBIP of the same
        controls gives their closed solids.
    frame(t) -> trimesh.Trimesh
        The same frame as a mesh.
    surface_arrays(t) -> ((V, 3) float, (T, 3) int)
        What a viewer draws at ``t``: the frame itself, or for a BIP of
        non-convex controls its AGREL surface (paper section 4), which is
        cheaper and not a solid.
    """

    @property
    def controls(self) -> list:
        """The control solids, in order."""

    @property
    def domain(self) -> tuple[float, float]:
        """(start, stop): the interval of ``t``."""

    def weights(self, t) -> np.ndarray:
        """(k,) float: the weights at ``t`` of the controls active there."""

    def frame_arrays(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3) float, triangles (T, 3) int) of the frame at ``t``."""

    def frame(self, t: float):
        """The frame at ``t`` as a ``trimesh.Trimesh``."""

    def surface_arrays(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3) float, triangles (T, 3) int) of what a viewer draws at ``t``."""
