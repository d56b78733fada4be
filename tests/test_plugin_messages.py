"""The CAD plugins' mistakes are named with their fix (issue 14, item 4): build123d's ``Morph``
and CadQuery's ``Workplane.morph`` say what was given, and how to write it. This file is build123d's;
CadQuery's messages are in tests/test_cad_cadquery.py (the two hosts' newest releases cannot share an
environment: .ci/hosts runs each file where its host is)."""
from __future__ import annotations

import re

import numpy as np
import pytest

from build123d import Box, BuildPart, BuildSketch, Compound, Part, Pos, Rectangle, Sphere

from bipcad import InvalidParameter, InvalidPolyhedron
from bipcad.plugins.build123d import Morph

pytestmark = pytest.mark.build123d


@pytest.fixture(scope="module")
def ab():
    return Box(2, 1, 1), Pos(3, 0, 0) * Box(1, 1, 2)


def _says(kind, text, call):
    """``call()`` raises ``kind`` with exactly ``text``."""
    with pytest.raises(kind) as caught:
        call()
    assert str(caught.value) == text
    return caught.value


def test_t_without_its_keyword_suggests_t(ab):
    a, b = ab
    _says(InvalidParameter, "control 2 is the number 0.4, not a CAD shape; give t (and the deflections) as "
                            "keywords: Morph(a, b, t=0.4)", lambda: Morph(a, b, 0.4))
    _says(InvalidParameter, "control 2 is the number 0.4, not a CAD shape; give t (and the deflections) as "
                            "keywords: Morph(a, b, t=0.4)", lambda: Morph(a, b, np.float64(0.4)))
    _says(InvalidParameter, "control 3 is the number 0.25, not a CAD shape; give t (and the deflections) as "
                            "keywords: Morph(a, b, c, t=0.25)", lambda: Morph(a, b, a, 0.25))


def test_a_list_of_controls_is_the_controls(ab):
    a, b = ab
    alone = Morph(a, b, t=0.4).volume
    assert alone == pytest.approx(1.6 * 1 * 1.4, rel=1e-9)  # S(0.4) of the two boxes: a 1.6 x 1 x 1.4 box
    for given in ([a, b], (a, b), (s for s in (a, b)), Box(1, 1, 1).solids()[:0] + [a, b]):
        assert Morph(given, t=0.4).volume == pytest.approx(alone, rel=1e-12)
    with BuildPart() as p:  # inside a builder as well
        Morph([a, b], t=0.4)
    assert p.part.volume == pytest.approx(alone, rel=1e-12)


def test_a_list_among_controls_says_both_ways(ab):
    a, b = ab
    _says(InvalidParameter, "control 1 is a list; pass the controls either as separate arguments, Morph(a, b, "
                            "t=0.4), or as one list, Morph([a, b], t=0.4); a control in several pieces is one "
                            "compound of its solids (build123d Compound([...]), or a Workplane holding them)",
          lambda: Morph(a, [b, b], t=0.4))


def test_too_few_controls_shows_the_call(ab):
    a, _ = ab
    for call in (lambda: Morph(a, t=0.4), lambda: Morph([a], t=0.4)):
        _says(InvalidParameter, "a morph needs at least two controls, got 1; give two or more: Morph(a, b, t=0.4)",
              call)
    _says(InvalidParameter, "a morph needs at least two controls, got 0; give two or more: Morph(a, b, t=0.4)",
          lambda: Morph(t=0.4))


def test_empty_shapes_are_named_empty(ab):
    a, _ = ab
    _says(InvalidPolyhedron, "control 1 is an empty Part (no solid in it)", lambda: Morph(a, Part(), t=0.4))
    _says(InvalidPolyhedron, "control 0 is an empty Part (no solid in it)", lambda: Morph(Part(), a, t=0.4))
    assert "nothing in it" in str(_says(InvalidPolyhedron, "control 1: the shape is a compound with nothing in it "
                                                           "to tessellate", lambda: Morph(a, Compound([]), t=0.4)))


def test_builders_and_2d_objects_say_what_to_pass(ab):
    a, _ = ab
    with BuildPart() as p:
        Box(1, 1, 1)
    _says(InvalidPolyhedron, "control 1 is a BuildPart builder, not a shape; pass the part it built, its .part: "
                             "with BuildPart() as p: ... then Morph(a, p.part, t=0.4)", lambda: Morph(a, p, t=0.4))
    assert Morph(a, p.part, t=0.4).volume > 0  # and the fix works
    with BuildSketch() as s:
        Rectangle(1, 1)
    _says(InvalidPolyhedron, "control 0 is a BuildSketch builder (2-D); a control is a solid: extrude it first "
                             "(extrude(...) inside a BuildPart)", lambda: Morph(s, a, t=0.4))


@pytest.mark.parametrize("kwargs, text", [
    ({"tolerance": 0}, "tolerance must be a positive finite number, got 0 (the old name of linear_deflection: the "
                       "largest distance between a curved face and its facets, in model units; e.g. "
                       "Morph(a, b, t=0.4, tolerance=0.01))"),
    ({"linear_deflection": -1e-3}, "linear_deflection must be a positive finite number, got -0.001 (the largest "
                                   "distance between a curved face and its facets, in model units; e.g. "
                                   "Morph(a, b, t=0.4, linear_deflection=0.01))"),
    ({"angular_deflection": float("nan")}, "angular_deflection must be a positive finite number, got nan (the "
                                           "largest angle between a curved face and its facets, in radians; e.g. "
                                           "Morph(a, b, t=0.4, angular_deflection=0.3))"),
    ({"angular_tolerance": "fine"}, "angular_tolerance must be a positive number, got 'fine' (the old name of "
                                    "angular_deflection: the largest angle between a curved face and its facets, in "
                                    "radians; e.g. Morph(a, b, t=0.4, angular_tolerance=0.3))"),
    ({"tolerance": 0.1, "linear_deflection": 0.1}, "linear_deflection and tolerance are the same parameter "
                                                   "(tolerance is its old name); give only linear_deflection"),
])
def test_parameters_are_named_not_a_control(ab, kwargs, text):
    a, _ = ab
    ball = Pos(3, 0, 0) * Sphere(1)
    err = _says(InvalidParameter, text, lambda: Morph(a, ball, t=0.4, **kwargs))
    assert not re.search(r"control \d", str(err))


@pytest.mark.parametrize("t", [None, [0.4], "half", True])
def test_t_that_is_not_a_number(ab, t):
    a, b = ab
    _says(InvalidParameter, f"Morph(t={t!r}): t must be a number in the basis's domain, [0, 1] for the Bezier "
                            f"basis (e.g. t=0.4)", lambda: Morph(a, b, t=t))
    with pytest.raises(InvalidParameter, match=r"t = 1.5 is outside the Bezier domain \[0, 1\]"):
        Morph(a, b, t=1.5)


@pytest.mark.cadquery
def test_cadquery_names_a_build123d_builder():
    import cadquery as cq

    import bipcad.plugins.cadquery  # noqa: F401  (registers Workplane.morph)

    with BuildPart() as p:
        Box(1, 1, 1)
    w = cq.Workplane().box(2, 1, 1)
    _says(InvalidPolyhedron, "control 1 is a BuildPart builder, not a shape; pass the part it built, its .part: "
                             "with BuildPart() as p: ... then a.morph(p.part, t=0.4)", lambda: w.morph(p, t=0.4))
