"""The CadQuery front-end on its own: ``Polyhedron.from_shape`` of Workplanes and the plugin's
``Workplane.morph`` (real B-rep solids out, mistakes named with their fix). Nothing here imports
build123d, so it runs in an environment of CadQuery alone (.ci/hosts: the newest CadQuery, whose
OCP kernel build123d 0.13 on cannot share) as well as in the pinned one beside build123d."""
from __future__ import annotations

import math

import numpy as np
import pytest

import cadquery as cq

import bipcad.plugins.cadquery  # noqa: F401  (registers Workplane.morph)
from bipcad import InvalidParameter, InvalidPolyhedron, Polyhedron
from bipcad.exact.exact_bip import ExactBIP
from bipcad.plugins.cad_common import controls_of

pytestmark = pytest.mark.cadquery


@pytest.fixture(scope="module")
def wp():
    return cq.Workplane().box(2, 1, 1), cq.Workplane().box(1, 1, 2).translate((3, 0, 0))


def _says(kind, text, call):
    """``call()`` raises ``kind`` with exactly ``text``."""
    with pytest.raises(kind) as caught:
        call()
    assert str(caught.value) == text
    return caught.value


def test_planar_workplanes_keep_their_faces():
    box = Polyhedron.from_shape(cq.Workplane().box(1, 1, 1).translate((3, 3, 3)))
    assert (len(box.faces), len(box.vertices), len(box.edges)) == (6, 8, 12)
    assert box.volume == pytest.approx(1.0, rel=1e-12) and box.is_convex
    plate = Polyhedron.from_shape(cq.Workplane().box(3, 3, 0.5).faces(">Z").workplane().hole(1.0))
    assert len([f for f in plate.faces if f.holes]) == 2  # top and bottom keep their hole loop
    ball = Polyhedron.from_shape(cq.Workplane().sphere(1.5), tolerance=1e-3)
    assert abs(ball.volume - 4 / 3 * math.pi * 1.5 ** 3) <= 1e-3 * ball.area and ball.is_convex


def test_cadquery_morph_chains():
    w = cq.Workplane().box(2, 1, 1).morph(cq.Workplane().box(1, 1, 2).translate((3, 0, 0)), t=0.5)
    assert w.val().isValid() and len(w.faces().vals()) == 6
    assert w.val().Volume() == pytest.approx(1.5 * 1.0 * 1.5, rel=1e-9)
    drilled = w.faces(">Z").workplane(centerOption="CenterOfBoundBox").hole(0.2)
    assert drilled.val().Volume() == pytest.approx(2.25 - math.pi * 0.01 * 1.5, rel=1e-6)
    assert np.allclose(w.val().Center().toTuple(), (1.5, 0, 0), atol=1e-9)


def test_cadquery_morph_in_separate_pieces_holds_each_solid():
    frame = cq.Workplane().box(1, 1, 1).add(cq.Workplane().box(1, 1, 1).translate((3, 0, 0)))
    assert len(frame.vals()) == 2  # a Workplane of two solids: one control in two pieces
    ball = cq.Workplane().sphere(0.5).translate((0, 0, 5))
    w = frame.morph(ball, t=0.5, tolerance=0.01, angular_tolerance=0.3)
    assert len(w.vals()) == 2 and len(w.solids().vals()) == 2
    assert all(isinstance(s, cq.Solid) and s.isValid() for s in w.vals())
    ref = ExactBIP.build(controls_of([frame, ball], 0.01, 0.3)).solid(0.5).volume
    assert sum(s.Volume() for s in w.vals()) == pytest.approx(ref, rel=1e-9)


def test_a_string_is_not_a_control():
    with pytest.raises(InvalidPolyhedron, match="control 1: 'lid.step' is a string, not a CAD shape; to use a file, "
                                                "read it"):
        cq.Workplane().box(1, 1, 1).morph("lid.step", t=0.5)


def test_t_without_its_keyword_suggests_t(wp):
    w, v = wp
    _says(InvalidParameter, "control 2 is the number 0.4, not a CAD shape; give t (and the deflections) as "
                            "keywords: a.morph(b, t=0.4)", lambda: w.morph(v, 0.4))


def test_a_list_of_controls_is_the_controls(wp):
    w, v = wp
    assert w.morph([v], t=0.4).val().Volume() == pytest.approx(w.morph(v, t=0.4).val().Volume(), rel=1e-12)
    assert w.morph([v], t=0.4).val().Volume() == pytest.approx(1.6 * 1 * 1.4, rel=1e-9)


def test_a_list_among_controls_says_both_ways(wp):
    w, v = wp
    _says(InvalidParameter, "control 2 is a tuple; pass the controls either as separate arguments, a.morph(b, c, "
                            "t=0.4), or as one list, a.morph([b, c], t=0.4); a control in several pieces is one "
                            "compound of its solids (build123d Compound([...]), or a Workplane holding them)",
          lambda: w.morph(v, (v,), t=0.4))


def test_too_few_controls_shows_the_call(wp):
    w, _ = wp
    _says(InvalidParameter, "a morph needs at least two controls, got 1; give two or more: a.morph(b, t=0.4)",
          lambda: w.morph(t=0.4))


def test_empty_shapes_are_named_empty(wp):
    w, v = wp
    _says(InvalidPolyhedron, "control 1 is an empty Workplane (no solid in it)", lambda: w.morph(cq.Workplane(),
                                                                                               t=0.4))
    _says(InvalidPolyhedron, "control 0, the Workplane .morph is called on, is empty (no solid in it); call it on a "
                             "Workplane holding a solid, e.g. cq.Workplane().box(2, 1, 1).morph(b, t=0.4)",
          lambda: cq.Workplane().morph(v, t=0.4))


def test_2d_objects_and_assemblies_say_what_to_pass(wp):
    w, v = wp
    _says(InvalidPolyhedron, "control 1 is a CadQuery Sketch (2-D); a control is a solid: extrude it first, e.g. "
                             "cq.Workplane().placeSketch(sketch).extrude(1)",
          lambda: w.morph(cq.Sketch().rect(1, 1), t=0.4))
    _says(InvalidPolyhedron, "control 1 is a CadQuery Assembly; pass its shape, assembly.toCompound()",
          lambda: w.morph(cq.Assembly(v), t=0.4))
    _says(InvalidPolyhedron, "control 1 is None, not a CAD shape (a function that returned nothing?); give solids: "
                             "a.morph(b, t=0.4)", lambda: w.morph(None, t=0.4))


def test_cadquery_parameters_are_named(wp):
    w, v = wp
    _says(InvalidParameter, "tolerance must be a positive finite number, got 0 (the old name of linear_deflection: "
                            "the largest distance between a curved face and its facets, in model units; e.g. "
                            "a.morph(b, t=0.4, tolerance=0.01))", lambda: w.morph(v, t=0.4, tolerance=0))
