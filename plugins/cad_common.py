"""What the build123d and CadQuery plugins share: CAD controls in, S(t) as a planar-faced B-rep out
(one solid, or a compound of solids when S(t) is in several pieces)."""
from __future__ import annotations

import numpy as np

from bipcad.cad.compat import holds_nothing, is_host_shape
from bipcad.core.errors import InvalidParameter, InvalidPolyhedron
from bipcad.polyhedron.base import Polyhedron

__all__ = ["controls_of", "flatten_controls", "morph_topods", "solids_of"]

#: the two hosts' calls, as the messages write them (``Morph(a, b, t=0.4)``, ``a.morph(b, t=0.4)``)
BUILD123D, CADQUERY = "Morph", "Workplane.morph"

_MEANING = {"linear_deflection": "the largest distance between a curved face and its facets, in model units",
            "tolerance": "the old name of linear_deflection: the largest distance between a curved face and its "
                         "facets, in model units",
            "angular_deflection": "the largest angle between a curved face and its facets, in radians",
            "angular_tolerance": "the old name of angular_deflection: the largest angle between a curved face "
                                 "and its facets, in radians"}
_GOOD = {"linear_deflection": "0.01", "tolerance": "0.01", "angular_deflection": "0.3", "angular_tolerance": "0.3"}


def _call(call: str, n: int, extra: str = "t=0.4", at: dict | None = None) -> str:
    """How the host writes a morph of ``n`` controls: ``Morph(a, b, t=0.4)``, ``a.morph(b, t=0.4)``
    (``at``: names to show in place of some, ``{1: "p.part"}``)."""
    names = [chr(ord("a") + i) for i in range(min(max(n, 2), 6))]
    for i, name in (at or {}).items():
        if i < len(names):
            names[i] = name
    if call == CADQUERY:
        return f"{names[0]}.morph({', '.join(names[1:] + [extra])})"
    return f"Morph({', '.join(names + [extra])})"


def _is_sequence(obj) -> bool:
    """A list, tuple or other iterable of controls (a build123d ``ShapeList`` too), not a shape."""
    if isinstance(obj, (str, bytes, Polyhedron)) or is_host_shape(obj) or hasattr(obj, "vals"):
        return False
    if isinstance(obj, (list, tuple)):
        return True
    import types

    return isinstance(obj, (types.GeneratorType, map, filter, zip, range))


def flatten_controls(controls, call: str = BUILD123D, first=None) -> list:
    """The controls as the host's user gives them: separate arguments (``Morph(a, b, c)``) or
    one list or tuple of them (``Morph([a, b, c])``, as build123d objects take an iterable).

    Parameters
    ----------
    controls : tuple
        The positional arguments.
    call : ``BUILD123D`` or ``CADQUERY``
        Which host's call the messages suggest.
    first : optional
        CadQuery: the Workplane ``morph`` is called on (control 0).

    Returns
    -------
    list
        The controls, ``first`` first when given.

    Raises
    ------
    bipcad.InvalidParameter
        A list among several arguments (are they more controls, or one control in
        pieces?), with both ways to write it.
    """
    head = [] if first is None else [first]
    controls = list(controls)
    if len(controls) == 1 and _is_sequence(controls[0]):
        return head + list(controls[0])
    for i, c in enumerate(controls):
        if _is_sequence(c):
            n = len(head) + len(controls)
            apart = _call(call, n)
            listed = apart.replace("(", "([", 1).replace(", t=", "], t=")
            raise InvalidParameter(f"control {len(head) + i} is a {type(c).__name__}; pass the controls either as "
                                   f"separate arguments, {apart}, or as one list, {listed}; a control in several "
                                   f"pieces is one compound of its solids (build123d Compound([...]), or a "
                                   f"Workplane holding them)")
    return head + controls


def _not_a_control(i: int, s, n: int, call: str):
    """``(error class, message)`` for a control that is a mistake of a known kind, with its fix;
    None otherwise."""
    import numbers

    if s is None or isinstance(s, bool):
        return InvalidPolyhedron, (f"control {i} is {s!r}, not a CAD shape (a function that returned nothing?); "
                                   f"give solids: {_call(call, n)}")
    if isinstance(s, numbers.Real):
        return InvalidParameter, (f"control {i} is the number {float(s):g}, not a CAD shape; give t (and the "
                                  f"deflections) as keywords: {_call(call, max(n - 1, 2), f't={float(s):g}')}")
    kind = type(s).__name__
    if kind in ("BuildPart", "BuildSketch", "BuildLine") and hasattr(s, "_obj"):
        if kind == "BuildPart":
            return InvalidPolyhedron, (f"control {i} is a BuildPart builder, not a shape; pass the part it built, "
                                       f"its .part: with BuildPart() as p: ... then "
                                       f"{_call(call, n, at={i: 'p.part'})}")
        return InvalidPolyhedron, (f"control {i} is a {kind} builder (2-D); a control is a solid: extrude it "
                                   f"first (extrude(...) inside a BuildPart)")
    if kind == "Assembly" and hasattr(s, "toCompound"):
        return InvalidPolyhedron, f"control {i} is a CadQuery Assembly; pass its shape, assembly.toCompound()"
    if kind == "Sketch" and hasattr(s, "_faces"):
        return InvalidPolyhedron, (f"control {i} is a CadQuery Sketch (2-D); a control is a solid: extrude it "
                                   f"first, e.g. cq.Workplane().placeSketch(sketch).extrude(1)")
    if is_host_shape(s) and holds_nothing(s):
        return InvalidPolyhedron, f"control {i} is an empty {kind} (no solid in it)"
    if hasattr(s, "vals") and callable(s.vals) and not any(is_host_shape(v) for v in s.vals()):
        if i == 0 and call == CADQUERY:
            return InvalidPolyhedron, ("control 0, the Workplane .morph is called on, is empty (no solid in it); "
                                       "call it on a Workplane holding a solid, e.g. "
                                       "cq.Workplane().box(2, 1, 1).morph(b, t=0.4)")
        return InvalidPolyhedron, f"control {i} is an empty Workplane (no solid in it)"
    return None


def _deflections(linear_deflection, angular_deflection, tolerance, angular_tolerance, call: str):
    """:func:`bipcad.cad.brep.deflection_parameters`, its messages naming the call's parameter and
    what it means."""
    from bipcad.cad.brep import deflection_parameters

    given = {"linear_deflection": linear_deflection, "angular_deflection": angular_deflection,
             "tolerance": tolerance, "angular_tolerance": angular_tolerance}
    try:
        return deflection_parameters(linear_deflection, angular_deflection, tolerance, angular_tolerance)
    except InvalidParameter as exc:
        text = str(exc)
        name = next((k for k in given if text.startswith(k + " must")), None)
        if name is None:  # a parameter under both names: the message says which to keep
            raise
        raise InvalidParameter(f"{text} ({_MEANING[name]}; e.g. {_call(call, 2, f't=0.4, {name}={_GOOD[name]}')})"
                               ) from None


def check_t(t, call: str = BUILD123D) -> float:
    """``t`` as a float, or a message that says what ``t`` is."""
    import numbers

    if isinstance(t, bool) or not isinstance(t, (numbers.Real, str)) and not hasattr(t, "__float__"):
        raise InvalidParameter(f"{call}(t={t!r}): t must be a number in the basis's domain, [0, 1] for the "
                               f"Bezier basis (e.g. t=0.4)")
    try:
        return float(t)
    except (TypeError, ValueError):
        raise InvalidParameter(f"{call}(t={t!r}): t must be a number in the basis's domain, [0, 1] for the "
                               f"Bezier basis (e.g. t=0.4)") from None


def controls_of(shapes, linear_deflection: float | None = None, angular_deflection: float | None = None, *,
                tolerance: float | None = None, angular_tolerance: float | None = None,
                call: str = BUILD123D) -> list:
    """Each CAD control as a Polyhedron (a compound of several solids: its pieces), tessellated
    to ``linear_deflection`` / ``angular_deflection`` (see :func:`bipcad.cad.brep.shape_to_meshes`:
    by default relative to each control's size; ``tolerance`` / ``angular_tolerance`` are the
    old names).

    Parameters
    ----------
    shapes : sequence
        The controls: build123d or CadQuery solids, OCP shapes or Polyhedra.
    linear_deflection, angular_deflection, tolerance, angular_tolerance : float, optional
        As for :func:`bipcad.cad.brep.deflection_parameters`.
    call : ``BUILD123D`` or ``CADQUERY``
        Whose call the messages write (``Morph(a, b, t=0.4)`` or ``a.morph(b, t=0.4)``).

    Returns
    -------
    list of Polyhedron (or of lists of Polyhedra: a control in pieces)

    Raises
    ------
    bipcad.InvalidParameter, bipcad.InvalidPolyhedron
        Naming the control (counting from 0, as Python does) or the parameter, and the fix.
    """
    lin, ang = _deflections(linear_deflection, angular_deflection, tolerance, angular_tolerance, call)
    shapes = list(shapes)
    for i, s in enumerate(shapes):  # the mistakes with a known fix first, whatever the count
        known = _not_a_control(i, s, len(shapes), call)
        if known is not None:
            raise known[0](known[1])
    if len(shapes) < 2:
        raise InvalidParameter(f"a morph needs at least two controls, got {len(shapes)}; give two or more: "
                               f"{_call(call, 2)}")
    out = []
    for i, s in enumerate(shapes):
        if isinstance(s, Polyhedron):
            out.append(s)
            continue
        try:
            pieces = Polyhedron.from_shape(s, lin, ang, pieces=True, name=f"control {i}")
        except InvalidPolyhedron as exc:  # say which control, counting from 0 as Python does
            text = str(exc)
            raise InvalidPolyhedron(text if text.startswith(f"control {i}") else f"control {i}: {text}") from None
        out.append(pieces[0] if len(pieces) == 1 else pieces)
    return out


def morph_topods(shapes, t: float, linear_deflection: float | None = None, angular_deflection: float | None = None,
                 basis=None, *, tolerance: float | None = None, angular_tolerance: float | None = None,
                 call: str = BUILD123D):
    """``S(t)`` of CAD controls as an OCP B-rep with coplanar facets merged into planar faces: a
    ``TopoDS_Solid``, or a ``TopoDS_Compound`` of solids when ``S(t)`` is in several pieces (a
    decomposed control whose pieces stay apart). See :func:`bipcad.cad.solid.mesh_to_solid`; the
    controls are tessellated as by :func:`controls_of`."""
    from bipcad.export.step import frame_shape
    from bipcad.exact.exact_bip import ExactBIP

    t = check_t(t, call)
    exact = ExactBIP.build(controls_of(shapes, linear_deflection, angular_deflection, tolerance=tolerance,
                                       angular_tolerance=angular_tolerance, call=call), basis)
    v, tri = exact.solid_arrays(t)
    return frame_shape(np.asarray(v), np.asarray(tri), name="S(t)")


def solids_of(shape) -> list:
    """The ``TopoDS_Solid`` of :func:`morph_topods`, or those of its compound, in order."""
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopoDS import TopoDS_Iterator

    from bipcad.cad.compat import downcast

    if shape.ShapeType() == TopAbs_SOLID:
        return [shape]
    out, it = [], TopoDS_Iterator(shape)
    while it.More():
        out.append(downcast(it.Value(), "Solid"))
        it.Next()
    return out
