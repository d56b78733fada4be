"""Every difference between the CAD releases bipcad supports, in one place.

bipcad supports ranges of its CAD hosts, not single releases (:data:`SUPPORTED`,
the same ranges as pyproject's extras; the pinned environment tests the lowest
releases, ``.ci/hosts`` the newest): build123d 0.10 to 0.14, CadQuery 2.7 to
2.8, and the OCP kernel under them, cadquery-ocp 7.8 to 8.0
(``cadquery-ocp-novtk`` for build123d 0.11 on). The
rest of bipcad (``bipcad/cad``, the build123d and CadQuery plugins) calls the
functions here wherever a release differs, and checks no version itself. Each
function tests for what a release has, never its version number, so a release
between the tested ones takes whichever path it supports.

The differences:

* OCP 8.0: ``Bnd_Box.Get()`` returns a ``Bnd_Box::Limits`` that pybind cannot
  convert ("Unable to convert function return value to a Python type"); every
  release has ``CornerMin()`` / ``CornerMax()`` (:func:`box_corners`).
* OCP 8.0: ``TopoDS`` is a namespace of functions, so the downcasts are
  ``TopoDS.Solid(shape)``, no longer the static methods ``TopoDS.Solid_s``
  (:func:`downcast`).
* OCP 8.0: the maps of shapes are no longer bound under OCCT's typedefs
  (``TopTools_IndexedMapOfShape``) but as the templates they are
  (``OCP.collections.IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher``)
  (:func:`indexed_shape_map`).
* build123d 0.13: ``build123d.objects_part`` no longer imports
  ``validate_inputs`` (a part object's check that its builder takes parts;
  ``build123d.build_common`` keeps it): from 0.13 on the objects' metaclass
  (``BaseObjectMeta``) makes that check itself, before ``__init__``
  (:func:`validate_part_object`).
* build123d's empty ``Part()``: 0.10 to 0.12 wrap nothing (``wrapped`` is None),
  0.13 raises ``AssertionError`` when asked for ``wrapped``, 0.14 wraps an empty
  ``TopoDS_Compound`` (:func:`is_host_shape`, :func:`wrapped_shape`,
  :func:`holds_nothing`).

CadQuery 2.8 (on cadquery-ocp 7.9.3) needs nothing here, nor do the newest
numpy (2.4) and trimesh (5.2) that both environments have.
"""
from __future__ import annotations

import importlib.metadata

import numpy as np

__all__ = ["SUPPORTED", "OCP_DISTRIBUTIONS", "box_corners", "downcast", "indexed_shape_map", "is_host_shape",
           "wrapped_shape", "holds_nothing",
           "validate_part_object", "host_versions", "support_note"]

#: The releases of each CAD dependency that bipcad supports, as pip requirements; pyproject's
#: extras say the same (a test checks), and ``.ci/hosts`` tests the lowest and the newest of each.
SUPPORTED = {"build123d": ">=0.10,<0.15", "cadquery": ">=2.7,<2.9", "cadquery-ocp": ">=7.8.1,<8.1"}

#: The OCP kernel's distributions: cadquery-ocp (with VTK, CadQuery's) or cadquery-ocp-novtk
#: (build123d 0.13 on); both install the one top-level package ``OCP``.
OCP_DISTRIBUTIONS = ("cadquery-ocp", "cadquery-ocp-novtk")


def box_corners(box) -> np.ndarray:
    """The corners of an OCCT bounding box, as OCCT keeps them (its gap included).

    Parameters
    ----------
    box : OCP.Bnd.Bnd_Box
        A box that is not void.

    Returns
    -------
    (6,) float
        ``xmin, ymin, zmin, xmax, ymax, zmax``.
    """
    return np.array(box.CornerMin().Coord() + box.CornerMax().Coord(), dtype=float)


def downcast(shape, kind: str):
    """A ``TopoDS_Shape`` as the sub-type it is: OCCT's ``TopoDS::Solid(shape)`` and the like.

    Parameters
    ----------
    shape : OCP.TopoDS.TopoDS_Shape
    kind : str
        ``"Solid"``, ``"Face"``, ``"Edge"``, ``"Shell"``, ``"Wire"``, ``"Vertex"``,
        ``"Compound"`` or ``"CompSolid"``.

    Returns
    -------
    OCP.TopoDS.TopoDS_Solid, TopoDS_Face, ...
        The same shape, typed (OCP 7: ``TopoDS.Solid_s``, OCP 8: ``TopoDS.Solid``).
    """
    from OCP.TopoDS import TopoDS

    cast = getattr(TopoDS, kind + "_s", None) or getattr(TopoDS, kind)
    return cast(shape)


def indexed_shape_map():
    """A new, empty OCCT ``TopTools_IndexedMapOfShape``: shapes numbered from 1 as added.

    Returns
    -------
    TopTools_IndexedMapOfShape (OCP 7) or IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher (OCP 8)
        ``Add(shape)`` gives a shape's number (the same for the same shape),
        ``Extent()`` the count; ``TopExp.MapShapes_s`` fills it.
    """
    try:
        from OCP.TopTools import TopTools_IndexedMapOfShape
    except ImportError:  # OCP 8
        from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as TopTools_IndexedMapOfShape
    return TopTools_IndexedMapOfShape()


def is_host_shape(obj) -> bool:
    """A build123d or CadQuery shape (it wraps an OCP shape in ``wrapped``), empty or not.

    Asks the class, not the object: build123d 0.13's empty ``Part()`` raises
    ``AssertionError`` when asked for ``wrapped`` (``hasattr`` would raise too).

    Parameters
    ----------
    obj : anything

    Returns
    -------
    bool
    """
    return hasattr(type(obj), "wrapped") or "wrapped" in getattr(obj, "__dict__", ())


def wrapped_shape(obj):
    """The OCP shape a build123d or CadQuery shape wraps, or None where it wraps nothing.

    Parameters
    ----------
    obj : anything

    Returns
    -------
    OCP.TopoDS.TopoDS_Shape or None
        None also for build123d 0.13's empty ``Part()`` (its ``wrapped`` asserts).
    """
    try:
        return getattr(obj, "wrapped", None)
    except AssertionError:  # build123d 0.13: Part().wrapped is `assert self._wrapped`
        return None


def holds_nothing(obj) -> bool:
    """The host object is an empty one, such as build123d's ``Part()``: it holds no shape.

    build123d 0.10 to 0.13 leave an empty part's ``wrapped`` None (0.13 asserts when
    asked); 0.14 gives it an empty ``TopoDS_Compound``. A ``Compound([])`` the user
    made is not counted: it is a compound, empty (and named so where it is refused).

    Parameters
    ----------
    obj : a build123d or CadQuery object (:func:`is_host_shape`)

    Returns
    -------
    bool
    """
    wrapped = wrapped_shape(obj)
    if wrapped is None:
        return True
    if type(obj).__name__ == "Compound" or not hasattr(wrapped, "ShapeType"):
        return False
    from OCP.TopAbs import TopAbs_COMPOUND
    from OCP.TopoDS import TopoDS_Iterator

    return wrapped.ShapeType() == TopAbs_COMPOUND and not TopoDS_Iterator(wrapped).More()


def validate_part_object(obj) -> None:
    """The check every build123d part object makes of the builder it is made in.

    Inside a builder that takes no parts (``BuildSketch``, ``BuildLine``) a part
    object is an error (build123d's ``RuntimeError``); outside any builder, or
    in a ``BuildPart``, nothing happens. build123d 0.10 to 0.12 leave the check
    to the object's ``__init__`` (``validate_inputs``); from 0.13 on the
    objects' metaclass makes it before ``__init__`` runs, so there is nothing
    left to do.

    Parameters
    ----------
    obj : build123d.BasePartObject
        The object being made (``self`` in its ``__init__``).
    """
    from build123d import BuildPart
    from build123d import build_common

    if hasattr(build_common, "BaseObjectMeta"):  # 0.13 on: checked by the metaclass, before __init__
        return
    context = BuildPart._get_context(obj)
    build_common.validate_inputs(context, obj)


def host_versions() -> dict:
    """The installed releases of the CAD dependencies (the missing ones left out).

    Returns
    -------
    dict of str to str
        ``{"build123d": "0.14.0", "cadquery-ocp": "8.0.1.1.0", ...}``; the
        OCP kernel is named ``cadquery-ocp`` whichever of its distributions
        (:data:`OCP_DISTRIBUTIONS`) brought it.
    """
    out = {}
    for name in ("build123d", "cadquery", *OCP_DISTRIBUTIONS):
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
        out.setdefault("cadquery-ocp" if name in OCP_DISTRIBUTIONS else name, version)
    return out


def support_note() -> str:
    """The supported ranges in words, for messages: ``build123d >=0.10,<0.15, ...``."""
    return ", ".join(f"{name} {spec}" for name, spec in SUPPORTED.items())
