"""Several BIPs animated together on one clock: an assembly of morphing parts.

The paper's Fig. 6 is a table whose top and legs are each a BIP (block ->
cone -> inverted cone -> block), "offset in phase" so that a wave runs
through the table. Each :class:`Component` is one BIP with its own controls
and a window ``[start, end]`` of the shared time ``tau`` in [0, 1]; while
``tau`` crosses the window the component's own parameter runs from 0 to 1,
before it the component is its first control and after it its last:

    t_i(tau) = clip((tau - start_i) / (end_i - start_i), 0, 1)

A frame of the assembly is the union of every component's exact solid
``S_i(t_i(tau))`` (one manifold3d batch union), so touching or overlapping
parts print as one solid.

    from bipcad.exact.assembly import Assembly, Component
    table = Assembly.build([Component(top, 0.25, 0.75, "top"), Component(leg, 0.0, 0.5, "leg")])
    table.solid(0.4).export("table.stl")
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from collections.abc import Sequence

import numpy as np

from bipcad.cad.compat import is_host_shape
from bipcad.core import display
from bipcad.core.errors import InvalidParameter

__all__ = ["Component", "Assembly"]


@dataclass(frozen=True)
class Component:
    """One part of an assembly: the BIP of ``controls``, run while the shared time
    crosses ``[start, end]``.

    Parameters
    ----------
    controls : sequence of Polyhedron, mesh path, build123d / CadQuery solid
        Its control solids, in order (at least two).
    start, end : float
        The window of the shared time ``tau`` in [0, 1] over which the
        component's own ``t`` runs from 0 to 1 (``0 <= start < end <= 1``).
    name : str
        Used in messages, the frame manifest and the viewers.
    basis : None, "bezier", "bspline", "linear" or a basis object
        This part's basis (default: the assembly's, Bezier unless
        :meth:`Assembly.build` is given another), e.g.
        ``bipcad.BSpline(2)`` for a quadratic B-spline.
    motion : bipcad.Motion, optional
        A rigid motion over the shared time ``tau`` (keys in [0, 1]), applied to
        the part's exact frames and STEP frames, and in the ``.glb`` and the
        viewer as node animation beside the morph.
    """

    controls: Sequence
    start: float = 0.0
    end: float = 1.0
    name: str = ""
    basis: object = None
    motion: object = None

    def __post_init__(self):
        label = f"component {self.name!r}" if self.name else "a component"
        for what in ("start", "end"):
            value = getattr(self, what)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidParameter(f"{label}: {what} must be a number in [0, 1], got {value!r}")
        if not 0.0 <= self.start < self.end <= 1.0:
            raise InvalidParameter(f"{label}: its window [{self.start:g}, {self.end:g}] must satisfy "
                                   f"0 <= start < end <= 1")
        if isinstance(self.controls, (str, bytes)) or not isinstance(self.controls, Sequence) or \
                is_host_shape(self.controls):
            raise InvalidParameter(f"{label}: give the controls as a list of solids, not "
                                   f"{type(self.controls).__name__}")
        if len(self.controls) < 2:
            raise InvalidParameter(f"{label}: give at least two controls (a list of solids)")
        if self.motion is not None:
            from bipcad.core.motion import Motion

            if not isinstance(self.motion, Motion):
                raise InvalidParameter(f"{label}: motion must be a bipcad.Motion "
                                       f"(Motion.keyframes([(tau, (x, y, z), angle), ...])), got "
                                       f"{type(self.motion).__name__}")
            if self.motion.times[0] < 0 or self.motion.times[-1] > 1:
                raise InvalidParameter(f"{label}: its motion's keys must lie in the shared time [0, 1], got "
                                       f"{self.motion.times[0]:g} .. {self.motion.times[-1]:g}")

    def local_time(self, tau):
        """The component's own ``t`` at shared time ``tau`` (scalar or array)."""
        return np.clip((np.asarray(tau, dtype=float) - self.start) / (self.end - self.start), 0.0, 1.0)


class Assembly:
    """Built components: per component its BIP (the display surface) and its exact
    solid (the BIP itself for convex controls, an :class:`~bipcad.exact.exact_bip.ExactBIP`
    otherwise).

    Attributes
    ----------
    components : list of Component
    bips : list of BIP or PiecewiseBIP
    exacts : list of BIP, PiecewiseBIP or ExactBIP
        What gives each component's closed solid.
    build_seconds : float
    """

    def __init__(self, components, bips, exacts, build_seconds: float = 0.0):
        self.components = list(components)
        self.bips = list(bips)
        self.exacts = list(exacts)
        self.build_seconds = build_seconds

    @classmethod
    def build(cls, components, basis=None, linear_deflection: float | None = None,
              angular_deflection: float | None = None, *, tolerance: float | None = None,
              angular_tolerance: float | None = None) -> "Assembly":
        """Tessellate CAD controls (to ``linear_deflection`` / ``angular_deflection``,
        as :meth:`Polyhedron.from_shape <bipcad.polyhedron.base.Polyhedron.from_shape>`:
        by default relative to each control's size; ``tolerance`` /
        ``angular_tolerance`` are their old names) and build every component's
        BIP (and ExactBIP for non-convex controls). ``basis`` is for the
        components that do not name their own."""
        from bipcad.minkowski.bip import BIP
        from bipcad.cad.brep import deflection_parameters
        from bipcad.polyhedron.base import Polyhedron
        from bipcad.exact.exact_bip import ExactBIP

        start = time.perf_counter()
        lin, ang = deflection_parameters(linear_deflection, angular_deflection, tolerance, angular_tolerance)
        components = list(components)
        if not components:
            raise InvalidParameter("an assembly needs at least one component")
        names = set()
        bips, exacts = [], []
        for i, comp in enumerate(components):
            if not isinstance(comp, Component):
                raise InvalidParameter(f"assembly item {i} is a {type(comp).__name__}, not a "
                                       f"bipcad.Component")
            name = comp.name or f"part{i}"
            if name in names:
                raise InvalidParameter(f"two components are named {name!r}; give each its own name")
            names.add(name)
            controls = []
            for k, c in enumerate(comp.controls):
                if is_host_shape(c) or hasattr(c, "vals"):  # a build123d / CadQuery solid
                    label = getattr(c, "label", "") or f"control {k}"  # build123d's own name for a part
                    c = Polyhedron.from_shape(c, lin, ang, name=f"{name} {label}")
                controls.append(c)
            bip = BIP.build(controls, comp.basis if comp.basis is not None else basis)
            bips.append(bip)
            exacts.append(bip if bip.exact else ExactBIP.build(bip.controls, bip.basis))
        return cls(components, bips, exacts, time.perf_counter() - start)

    # ------------------------------------------------------------ queries
    @property
    def n_components(self) -> int:
        """How many components the assembly has."""
        return len(self.components)

    @property
    def names(self) -> list[str]:
        """Each component's name (``part<i>`` where it has none)."""
        return [c.name or f"part{i}" for i, c in enumerate(self.components)]

    @property
    def exact(self) -> bool:
        """True when every component's BIP is itself its exact solid (convex controls)."""
        return all(b.exact for b in self.bips)

    def local_times(self, tau: float) -> np.ndarray:
        """(C,) float: each component's own ``t`` at shared time ``tau``."""
        tau = _check_tau(tau)
        return np.array([float(c.local_time(tau)) for c in self.components])

    def weights(self, tau: float) -> list[np.ndarray]:
        """Each component's control weights at shared time ``tau``."""
        return [np.asarray(b.weights(t), dtype=float).ravel() for b, t in zip(self.bips, self.local_times(tau))]

    def part_arrays(self, tau: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each component's closed solid at ``tau``, moved by its motion: (vertices (V, 3), triangles (T, 3))."""
        from bipcad.exact.exact_bip import ExactBIP

        out = []
        for comp, e, t in zip(self.components, self.exacts, self.local_times(tau)):
            if isinstance(e, ExactBIP):
                v, tri = e.solid_arrays(float(t))
            else:
                v, tri = e.frame_arrays(float(t))
            if comp.motion is not None:  # a rigid motion: orientation kept, triangles as they are
                v = comp.motion.apply(v, tau)
            out.append((v, tri))
        return out

    def solid_arrays(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (V, 3), triangles (T, 3)) of the union of the parts at ``tau``."""
        from bipcad.core.manifold import union_arrays

        parts = self.part_arrays(tau)
        return parts[0] if len(parts) == 1 else union_arrays(parts)

    def solid(self, tau: float):
        """The union of the parts at ``tau`` as a ``trimesh.Trimesh``."""
        import trimesh

        v, tri = self.solid_arrays(tau)
        return trimesh.Trimesh(v, tri, process=False)

    # ------------------------------------------------- the Morph interface
    @property
    def controls(self) -> list:
        """Every component's controls, in order."""
        return [c for b in self.bips for c in b.controls]

    @property
    def domain(self) -> tuple[float, float]:
        """The shared time's interval, (0, 1)."""
        return 0.0, 1.0

    def frame(self, tau: float):
        """:meth:`solid` (the :class:`~bipcad.core.morph.Morph` name)."""
        return self.solid(tau)

    def frame_arrays(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`solid_arrays` (the :class:`~bipcad.core.morph.Morph` name)."""
        return self.solid_arrays(tau)

    def surface_arrays(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """What a viewer draws at ``tau``: each component's BIP surface, moved by its
        motion, side by side (not unioned)."""
        vs, ts, base = [], [], 0
        for comp, b, t in zip(self.components, self.bips, self.local_times(tau)):
            v, tri = b.surface_arrays(float(t))
            if comp.motion is not None:
                v = comp.motion.apply(v, tau)
            vs.append(v)
            ts.append(tri + base)
            base += len(v)
        return np.concatenate(vs), np.concatenate(ts)

    def __repr__(self) -> str:
        parts = ", ".join(f"{n} [{c.start:g}, {c.end:g}]" for n, c in zip(self.names, self.components))
        return f"<Assembly of {self.n_components} components: {parts}>"

    def _repr_html_(self):
        """The morph inline in a notebook: the viewer with its ``t`` slider (:mod:`bipcad.core.display`)."""
        return display.html(self)


def _check_tau(tau) -> float:
    try:
        value = float(tau)
    except (TypeError, ValueError):
        raise InvalidParameter(f"t must be a number in [0, 1], got {tau!r}") from None
    if not 0.0 <= value <= 1.0:
        raise InvalidParameter(f"t = {value:g} is outside the assembly's time [0, 1]")
    return value
