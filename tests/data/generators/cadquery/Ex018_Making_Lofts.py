# Generator for bipcad's test corpus (tests/data/meshes/cadquery/Ex018_Making_Lofts.stl).
# Source: github.com/CadQuery/cadquery, examples/Ex018_Making_Lofts.py, commit d6729f51bf1ed183f110aacdbc6238e4a5110c96 (Apache-2.0).
# Between the BEGIN/END markers is that source's code, unchanged; above it the display calls it
# makes (ocp_vscode / CQ-editor's show_object, not installed here) are stubbed out, and below it
# is our STL export.  Run with cadquery 2.7.0:  python Ex018_Making_Lofts.py [output.stl]
import builtins, sys, types
_viewer = types.ModuleType("ocp_vscode")
_viewer.__all__ = ["show", "show_object", "show_all", "set_port", "set_defaults", "reset_show", "Camera"]
for _n in _viewer.__all__:
    setattr(_viewer, _n, lambda *a, **k: None)
sys.modules["ocp_vscode"] = _viewer
builtins.show_object = lambda *a, **k: None
_OUT = sys.argv[1] if len(sys.argv) > 1 else "Ex018_Making_Lofts.stl"
# ----- BEGIN examples/Ex018_Making_Lofts.py -----
import cadquery as cq

# Create a lofted section between a rectangle and a circular section.
# 1.  Establishes a workplane that an object can be built on.
# 1a. Uses the named plane orientation "front" to define the workplane, meaning
#     that the positive Z direction is "up", and the negative Z direction
#     is "down".
# 2.  Creates a plain box to base future geometry on with the box() function.
# 3.  Selects the top-most Z face of the box.
# 4.  Draws a 2D circle at the center of the the top-most face of the box.
# 5.  Creates a workplane 3 mm above the face the circle was drawn on.
# 6.  Draws a 2D circle on the new, offset workplane.
# 7.  Creates a loft between the circle and the rectangle.
result = (
    cq.Workplane("front")
    .box(4.0, 4.0, 0.25)
    .faces(">Z")
    .circle(1.5)
    .workplane(offset=3.0)
    .rect(0.75, 0.5)
    .loft(combine=True)
)

# Displays the result of this script
show_object(result)
# ----- END examples/Ex018_Making_Lofts.py -----
import cadquery as cq
cq.exporters.export(result, _OUT, exportType="STL", tolerance=0.01, angularTolerance=0.3)
