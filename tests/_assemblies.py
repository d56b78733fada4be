"""An assembly for the exporter tests: three parts away from the origin on one clock."""
from __future__ import annotations

from bipcad import BSpline, shapes
from bipcad.exact.assembly import Assembly, Component


def three_part_assembly() -> Assembly:
    """A quadratic Bezier over [0, 0.6], a cubic Bezier over [0.2, 0.7] and a quadratic
    B-spline (two spans) over [0.4, 1]."""
    left = [shapes.box((1, 1, 1), center=(10, 0, 0)), shapes.octahedron(1.2, center=(10, 0, 1)),
            shapes.box((1, 1, 2), center=(10, 0, 0.5))]
    middle = [shapes.box((1, 2, 1), center=(12, 0, 0)), shapes.uv_sphere(0.8, 10, 5, center=(12, 0, 1)),
              shapes.cone(0.8, 1.5, 10, center=(12, 0, 0)), shapes.box((1, 1, 1), center=(12, 0, 2))]
    right = [shapes.box((1, 1, 1), center=(14, 0, 0)), shapes.octahedron(0.9, center=(14, 0, 1)),
             shapes.cone(0.7, 1.5, 8, center=(14, 0, 0)), shapes.box((1.5, 1, 1), center=(14, 0, 0))]
    return Assembly.build([Component(left, 0.0, 0.6, "left"), Component(middle, 0.2, 0.7, "middle"),
                           Component(right, 0.4, 1.0, "right", basis=BSpline(2))])
