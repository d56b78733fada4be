# Generator for bipcad's test corpus (tests/data/meshes/cadquery/cq_cycloidal_gear.stl).
# Source: github.com/CadQuery/cadquery, doc/examples.rst, section "Cycloidal gear" (its cadquery:: code block, de-indented), commit d6729f51bf1ed183f110aacdbc6238e4a5110c96 (Apache-2.0).
# Between the BEGIN/END markers is that source's code, unchanged; above it the display calls it
# makes (ocp_vscode / CQ-editor's show_object, not installed here) are stubbed out, and below it
# is our STL export.  Run with cadquery 2.7.0:  python cq_cycloidal_gear.py [output.stl]
import builtins, sys, types
_viewer = types.ModuleType("ocp_vscode")
_viewer.__all__ = ["show", "show_object", "show_all", "set_port", "set_defaults", "reset_show", "Camera"]
for _n in _viewer.__all__:
    setattr(_viewer, _n, lambda *a, **k: None)
sys.modules["ocp_vscode"] = _viewer
builtins.show_object = lambda *a, **k: None
import cadquery as cq  # (the docs' cadquery:: directive provides cq)
_OUT = sys.argv[1] if len(sys.argv) > 1 else "cq_cycloidal_gear.stl"
# ----- BEGIN doc/examples.rst, section "Cycloidal gear" (its cadquery:: code block, de-indented) -----
import cadquery as cq
from math import sin, cos, pi, floor


# define the generating function
def hypocycloid(t, r1, r2):
    return (
        (r1 - r2) * cos(t) + r2 * cos(r1 / r2 * t - t),
        (r1 - r2) * sin(t) + r2 * sin(-(r1 / r2 * t - t)),
    )


def epicycloid(t, r1, r2):
    return (
        (r1 + r2) * cos(t) - r2 * cos(r1 / r2 * t + t),
        (r1 + r2) * sin(t) - r2 * sin(r1 / r2 * t + t),
    )


def gear(t, r1=4, r2=1):
    if (-1) ** (1 + floor(t / 2 / pi * (r1 / r2))) < 0:
        return epicycloid(t, r1, r2)
    else:
        return hypocycloid(t, r1, r2)


# create the gear profile and extrude it
result = (
    cq.Workplane("XY")
    .parametricCurve(lambda t: gear(t * 2 * pi, 6, 1))
    .twistExtrude(15, 90)
    .faces(">Z")
    .workplane()
    .circle(2)
    .cutThruAll()
)
# ----- END doc/examples.rst, section "Cycloidal gear" (its cadquery:: code block, de-indented) -----
import cadquery as cq
cq.exporters.export(result, _OUT, exportType="STL", tolerance=0.01, angularTolerance=0.3)
