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
    weights(t) -> (n_controls,) float
        The basis weights at ``t`` (an assembly: one array per component).
    frame_arrays(t) -> ((V, 3) float, (T, 3) int)
        The frame ``S(t)`` as vertices and outward triangles: a closed solid
        for convex controls and for the exact morphs.
    frame(t) -> trimesh.Trimesh
        The same frame as a mesh.
    surface_arrays(t) -> ((V, 3) float, (T, 3) int)
        What a viewer draws at ``t``: the frame itself, or for a BIP of
        non-convex controls its AGREL surface (paper section 4), which is
        cheaper and not a solid.
    """

    @property
    def controls(self) -> list: ...

    @property
    def domain(self) -> tuple[float, float]: ...

    def weights(self, t) -> np.ndarray: ...

    def frame_arrays(self, t: float) -> tuple[np.ndarray, np.ndarray]: ...

    def frame(self, t: float): ...

    def surface_arrays(self, t: float) -> tuple[np.ndarray, np.ndarray]: ...
