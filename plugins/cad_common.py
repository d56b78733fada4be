"""What the build123d and CadQuery plugins share: CAD controls in, S(t) as a planar-faced B-rep out."""
from __future__ import annotations

import numpy as np

from bipcad.errors import InvalidParameter, InvalidPolyhedron
from bipcad.polyhedron import Polyhedron

__all__ = ["controls_of", "morph_topods"]


def controls_of(shapes, tolerance: float, angular_tolerance: float) -> list:
    """Each CAD control as a Polyhedron (a compound of several solids: its pieces)."""
    if len(shapes) < 2:
        raise InvalidParameter(f"a morph needs at least two controls, got {len(shapes)}")
    out = []
    for i, s in enumerate(shapes):
        if isinstance(s, Polyhedron):
            out.append(s)
            continue
        try:
            pieces = Polyhedron.from_shape(s, tolerance, angular_tolerance, pieces=True, name=f"control {i}")
        except InvalidPolyhedron as exc:  # say which control, counting from 0 as Python does
            text = str(exc)
            raise InvalidPolyhedron(text if text.startswith(f"control {i}") else f"control {i}: {text}") from None
        out.append(pieces[0] if len(pieces) == 1 else pieces)
    return out


def morph_topods(shapes, t: float, tolerance: float = 1e-3, angular_tolerance: float = 0.1, basis=None):
    """``S(t)`` of CAD controls as an OCP solid with coplanar facets merged into planar faces."""
    from bipcad.solid import ExactBIP

    t = float(t)
    exact = ExactBIP.build(controls_of(shapes, tolerance, angular_tolerance), basis)
    v, tri = exact.solid_arrays(t)
    poly = Polyhedron.from_mesh(np.asarray(v), np.asarray(tri), name="S(t)")
    return poly.to_shape()
