"""Regression checks for a design's CI: a frame against an exact Minkowski reference.

A main use of bipcad is a test suite that keeps a design's metamorphosis honest:
each frame ``S(t)`` is the Minkowski combination ``sum_i w_i(t) P_i`` of the
controls, and two engines that share no code with bipcad's construction can
compute that sum (:mod:`bipcad.verify.reference`: manifold3d's ``minkowski_sum`` and
OpenSCAD's ``minkowski()``). :func:`assert_matches_minkowski` compares a frame
with one of them, from pytest or any test runner::

    import pytest
    from bipcad import BIP, shapes
    from bipcad.testing import assert_matches_minkowski

    @pytest.fixture(scope="module")
    def morph():
        return BIP.build([shapes.l_prism(), shapes.octahedron(center=(4, 0, 0))])

    @pytest.mark.parametrize("t", [0.25, 0.5, 0.75])
    def test_frame_is_the_minkowski_sum(morph, t):
        assert_matches_minkowski(morph, t)

A mismatch raises ``AssertionError`` whose message is the diff: our volume and the
reference's, their relative difference, the sampled Hausdorff distance over the
bounding-box diagonal, and the support-function error with the direction where it is
worst (:meth:`bipcad.verify.checks.FrameCheck.report`). A mistake in the call (no ``t`` for a
morph, a frame without its controls, an unknown engine) raises
:class:`bipcad.InvalidParameter` naming it.

The measures are those of ``bipcad verify`` (:mod:`bipcad.verify.checks`); from the command
line, ``bipcad verify --json`` and ``--junit FILE`` give the same for CI systems.
"""
from __future__ import annotations

import math
import numbers
import os
import time
from typing import NamedTuple

import numpy as np

from bipcad.cad.compat import is_host_shape
from bipcad.core.errors import InvalidParameter
from bipcad.verify.checks import ENGINE_NAMES, FrameCheck, check_frame_sums

__all__ = ["assert_matches_minkowski", "check_against_minkowski", "ENGINES"]

#: the reference engines :func:`assert_matches_minkowski` takes
ENGINES = tuple(ENGINE_NAMES)


class _Mesh(NamedTuple):
    """A control as the reference engines read it: ``vertices`` and ``triangles``."""

    vertices: np.ndarray
    triangles: np.ndarray


def assert_matches_minkowski(frame_or_morph, t=None, engine: str = "manifold", rel_tol: float = 1e-6, *,
                             controls=None, weights=None, samples: int = 4000, timeout: float = 600.0):
    """Assert that a frame is the Minkowski combination of its controls, within ``rel_tol``.

    Each measure must be within ``rel_tol``: our volume's relative difference from the
    reference engine's; over the reference's bounding-box diagonal, the sampled Hausdorff
    distance and the support error ``max_u |h_frame(u) - sum_i w_i h_{P_i}(u)|`` (no engine).

    Parameters
    ----------
    frame_or_morph : BIP, PiecewiseBIP, ExactBIP, Assembly, or a frame
        A morph (give ``t``): its exact ``S(t)`` is computed (an ``Assembly``'s: the union
        of its parts, against the union of their references). Or a frame you made (give
        ``controls``, and ``weights`` or ``t``): a ``trimesh.Trimesh``, a ``(vertices (V, 3),
        triangles (T, 3))`` pair, a :class:`~bipcad.Polyhedron`, a mesh file (``bipcad
        morph``'s) or a build123d / CadQuery solid (planar faces tessellated exactly).
    t : float or sequence of float, optional
        The frame's parameter; a sequence checks each value, every failing one reported in
        one ``AssertionError``. For a frame a label, or without ``weights`` the Bezier weights.
    engine : {"manifold", "openscad"}
        manifold3d's ``minkowski_sum`` (fast; can miss thin slivers of large non-convex
        sums) or OpenSCAD's ``minkowski()`` (CGAL, the ``openscad`` binary; slow).
    rel_tol : float
        The largest relative error of each measure that passes (0 or more).
    controls : sequence, optional
        With a frame: its controls, each a :class:`~bipcad.Polyhedron`, a mesh file path, a
        ``trimesh.Trimesh``, a ``(vertices, triangles)`` pair or a CAD solid (tessellated at
        bipcad's default deflections; else pass ``Polyhedron.from_shape(solid, ...)``).
    weights : sequence of float, optional
        With a frame: one weight per control (0 or more, not all 0), e.g. a manifest's.
    samples, timeout : int, float
        Surface points per side for the Hausdorff distance; seconds allowed to OpenSCAD a frame.

    Returns
    -------
    FrameCheck or list of FrameCheck
        The measures (:class:`bipcad.verify.checks.FrameCheck`), one per ``t`` for a sequence.

    Raises
    ------
    AssertionError
        A frame differs beyond ``rel_tol``; the message is the diff (``FrameCheck.report``).
    bipcad.InvalidParameter
        A mistake in the call, named with its fix.
    bipcad.BipcadError
        The reference engine failed (OpenSCAD not installed, or its error).

    Examples
    --------
    >>> from bipcad import BIP, shapes
    >>> bip = BIP.build([shapes.box(), shapes.octahedron(center=(3, 0, 0))])
    >>> assert_matches_minkowski(bip, 0.5).passed(1e-6)
    True
    """
    rows = check_against_minkowski(frame_or_morph, t, engine, rel_tol, controls=controls, weights=weights,
                                   samples=samples, timeout=timeout)
    bad = [r for r in rows if not r.passed(rel_tol)]
    if bad:
        raise AssertionError(_mismatch_message(rows, bad, engine, rel_tol))
    return rows if _is_many(t) else rows[0]


def _mismatch_message(rows: list[FrameCheck], bad: list[FrameCheck], engine: str, rel_tol: float) -> str:
    """The diff of the failing frames, headed by how many failed when several were checked."""
    head = (f"{len(bad)} of {len(rows)} frames differ from {ENGINE_NAMES[engine]} beyond rel_tol={rel_tol:g}\n"
            if len(rows) > 1 else "")
    return head + "\n".join(r.report(rel_tol) for r in bad)


def check_against_minkowski(frame_or_morph, t=None, engine: str = "manifold", rel_tol: float = 1e-6, *,
                            controls=None, weights=None, samples: int = 4000,
                            timeout: float = 600.0) -> list[FrameCheck]:
    """The measures of :func:`assert_matches_minkowski`, without asserting.

    Parameters
    ----------
    As for :func:`assert_matches_minkowski` (``rel_tol`` is only validated here).

    Returns
    -------
    list of FrameCheck
        One per ``t`` (one for a frame); ``row.passed(rel_tol)`` says which pass.
    """
    _check_engine(engine)
    _check_rel_tol(rel_tol)
    if not isinstance(samples, numbers.Integral) or isinstance(samples, bool) or samples < 1:
        raise InvalidParameter(f"samples must be a whole number of at least 1 (surface points per side), "
                               f"got {samples!r}")
    if _is_morph(frame_or_morph):
        if controls is not None or weights is not None:
            raise InvalidParameter(f"controls= and weights= are for a frame you made; a "
                                   f"{type(frame_or_morph).__name__} has its own controls and weights (give t)")
        if t is None:
            raise InvalidParameter(f"give t: the frame of the {type(frame_or_morph).__name__} to check, e.g. "
                                   f"assert_matches_minkowski(morph, t=0.5)")
        return [_check_morph(frame_or_morph, tt, engine, samples, timeout) for tt in _times(t)]
    return [_check_mesh(frame_or_morph, t, engine, controls, weights, samples, timeout)]


# ------------------------------------------------------------------ inputs
def _is_many(t) -> bool:
    return t is not None and not isinstance(t, (numbers.Real, str)) and np.ndim(t) > 0


def _times(t) -> list[float]:
    values = list(np.ravel(np.asarray(t, dtype=object))) if _is_many(t) else [t]
    if not values:
        raise InvalidParameter("t is an empty sequence; give a number or a list of numbers, e.g. t=[0.25, 0.5]")
    return [_number(v, "t") for v in values]


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise InvalidParameter(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InvalidParameter(f"{name} must be a finite number, got {value:g}")
    return value


def _check_engine(engine) -> None:
    if engine not in ENGINE_NAMES:
        raise InvalidParameter(f"engine must be one of {', '.join(repr(e) for e in ENGINE_NAMES)}, got {engine!r}")


def _check_rel_tol(rel_tol) -> None:
    value = _number(rel_tol, "rel_tol")
    if value < 0:
        raise InvalidParameter(f"rel_tol must be 0 or more, got {value:g} (e.g. rel_tol=1e-6)")


def _is_morph(obj) -> bool:
    """Any :class:`~bipcad.core.morph.Morph`: bipcad's four, or a user's own."""
    from bipcad.core.morph import Morph

    return isinstance(obj, Morph)


def _frame_mesh(frame):
    """A frame you made, as a ``trimesh.Trimesh``."""
    import trimesh

    from bipcad.polyhedron.base import Polyhedron

    if isinstance(frame, trimesh.Trimesh):
        return frame
    if isinstance(frame, Polyhedron):
        return frame.to_trimesh()
    if isinstance(frame, (str, os.PathLike)):
        path = os.fspath(frame)
        if not os.path.exists(path):
            raise InvalidParameter(f"{path}: no such file (the frame to check)")
        from bipcad.core.polygons import triangles_from_faces
        from bipcad.io.readers import read_mesh

        data = read_mesh(path)  # as bipcad reads controls: a 3MF's transforms and unit as written
        tri = data.faces if data.is_triangles else triangles_from_faces(data.vertices, data.faces, f"{path}: ")[0]
        return trimesh.Trimesh(data.vertices, tri, process=False)
    if is_host_shape(frame) or (hasattr(frame, "vals") and callable(frame.vals)):  # build123d, CadQuery
        return Polyhedron.from_shape(frame, name="the frame").to_trimesh()
    if isinstance(frame, (tuple, list)) and len(frame) == 2:
        v, tri = (np.asarray(x) for x in frame)
        if v.ndim != 2 or v.shape[1] != 3 or tri.ndim != 2 or tri.shape[1] != 3:
            raise InvalidParameter(f"a frame given as arrays is (vertices (V, 3), triangles (T, 3)), got shapes "
                                   f"{v.shape} and {tri.shape}")
        return trimesh.Trimesh(v.astype(float), tri.astype(np.int64), process=False)
    raise InvalidParameter(f"frame_or_morph is a {type(frame).__name__}; give a BIP, PiecewiseBIP, ExactBIP or "
                           f"Assembly (with t), or a frame (trimesh.Trimesh, (vertices, triangles), Polyhedron or "
                           f"a mesh file) with controls= and weights=")


def _control_meshes(controls) -> list[_Mesh]:
    """The controls of a frame you made, as the reference engines read them."""
    from bipcad.polyhedron.base import Polyhedron

    if controls is None or isinstance(controls, (str, os.PathLike)) or len(controls) == 0:
        raise InvalidParameter("a frame needs its controls: assert_matches_minkowski(frame, controls=[a, b], "
                               "weights=[0.5, 0.5])")
    out = []
    for i, c in enumerate(controls):
        if isinstance(c, (tuple, list)) and len(c) == 2 and not isinstance(c[0], Polyhedron):
            c = Polyhedron.from_mesh(np.asarray(c[0], dtype=float), np.asarray(c[1]), name=f"control {i}")
        elif is_host_shape(c) or (hasattr(c, "vals") and callable(c.vals)):  # build123d / CadQuery
            c = Polyhedron.from_shape(c, name=f"control {i}")
        elif isinstance(c, (str, os.PathLike)):
            c = Polyhedron.load(c)
        elif hasattr(c, "vertices") and hasattr(c, "faces") and not isinstance(c, Polyhedron):  # a trimesh.Trimesh
            c = Polyhedron.from_mesh(np.asarray(c.vertices), np.asarray(c.faces), name=f"control {i}")
        elif not isinstance(c, Polyhedron):
            raise InvalidParameter(f"control {i} is a {type(c).__name__}; give a Polyhedron, a mesh file path, "
                                   f"a trimesh.Trimesh, (vertices, triangles) or a CAD solid")
        out.append(_Mesh(np.asarray(c.vertices, dtype=float), np.asarray(c.triangles)))
    return out


def _frame_weights(weights, t, n: int) -> np.ndarray:
    if weights is None:
        if t is None or _is_many(t):
            raise InvalidParameter("a frame needs its weights (one per control, e.g. weights=[0.5, 0.5] or a "
                                   "manifest's), or one t for the Bezier weights of the controls")
        from bipcad.core.bases import Bernstein

        return np.asarray(Bernstein().weights(_number(t, "t"), n), dtype=float)
    w = np.asarray(weights, dtype=float).ravel() if not isinstance(weights, (str, bytes)) else None
    if w is None or len(w) != n:
        raise InvalidParameter(f"weights: give one per control ({n}), got {weights!r}")
    if not np.isfinite(w).all() or (w < 0).any() or not (w > 0).any():
        raise InvalidParameter(f"weights must be finite, 0 or more and not all 0, got {w.tolist()}")
    return w


# ------------------------------------------------------------------ checks
def _reference(engine: str, controls, weights, timeout: float):
    from bipcad.verify import reference

    if engine == "openscad":
        return reference.minkowski_openscad(controls, weights, timeout=timeout)
    return reference.minkowski_manifold(controls, weights)


def _union(meshes):
    import trimesh

    from bipcad.core.manifold import union_arrays

    if len(meshes) == 1:
        return meshes[0]
    v, tri = union_arrays([(np.asarray(m.vertices), np.asarray(m.faces)) for m in meshes])
    return trimesh.Trimesh(v, tri, process=False)


def _wholes(morph) -> list:
    """The whole controls of a BIP or ExactBIP (the reference sums the controls, not their pieces)."""
    from bipcad.exact.exact_bip import ExactBIP

    if isinstance(morph, ExactBIP):
        if morph.wholes is not None:
            return [_Mesh(np.asarray(v, dtype=float), np.asarray(tri)) for v, tri in morph.wholes]
        from bipcad.core.manifold import union_arrays

        return [_Mesh(*union_arrays([(p.vertices, p.triangles) for p in ps])) for ps in morph.pieces]
    return list(morph.controls)


def _parts(morph, t: float):
    """(frame maker, [(controls, weights)]) of a morph at ``t``: one sum, or one per assembly part."""
    from bipcad.exact.assembly import Assembly
    from bipcad.exact.exact_bip import ExactBIP, solid
    from bipcad.minkowski.bip import BIP, PiecewiseBIP

    if isinstance(morph, Assembly):
        sums = [(_wholes(e), np.asarray(w, dtype=float)) for e, w in zip(morph.exacts, morph.weights(t))]
        return (lambda: morph.solid(t)), sums
    weights = np.asarray(morph.weights(t), dtype=float).ravel()
    if isinstance(morph, (BIP, PiecewiseBIP, ExactBIP)):  # a BIP of non-convex controls: its exact solid
        return (lambda: solid(morph, t)), [(_wholes(morph), weights)]
    return (lambda: morph.frame(t)), [(list(morph.controls), weights)]  # a user's own Morph: its frame


def _check_morph(morph, t: float, engine: str, samples: int, timeout: float) -> FrameCheck:
    make, sums = _parts(morph, t)  # the weights first: a t outside the domain is named before any work
    start = time.perf_counter()
    ours = make()
    mid = time.perf_counter()
    refs = [_reference(engine, c, w, timeout) for c, w in sums]
    ref = _union(refs)
    end = time.perf_counter()
    return check_frame_sums(t, ours, ref, sums, mid - start, end - mid, samples, engine)


def _check_mesh(frame, t, engine: str, controls, weights, samples: int, timeout: float) -> FrameCheck:
    mesh = _frame_mesh(frame)
    meshes = _control_meshes(controls)
    w = _frame_weights(weights, t, len(meshes))
    label = float("nan") if t is None or _is_many(t) else _number(t, "t")
    start = time.perf_counter()
    ref = _reference(engine, meshes, w, timeout)
    end = time.perf_counter()
    return check_frame_sums(label, mesh, ref, [(meshes, w)], 0.0, end - start, samples, engine)
