# Generator for bipcad's test corpus (tests/data/meshes/cadquery/Ex019_Counter_Sunk_Holes.stl).
# Source: github.com/CadQuery/cadquery, examples/Ex019_Counter_Sunk_Holes.py, commit d6729f51bf1ed183f110aacdbc6238e4a5110c96 (Apache-2.0).
# Between the BEGIN/END markers is that source's code, unchanged; above it the display calls it
# makes (ocp_vscode / CQ-editor's show_object, not installed here) are stubbed out, and below it
# is our STL export.  Run with cadquery 2.7.0:  python Ex019_Counter_Sunk_Holes.py [output.stl]
import builtins, sys, types
_viewer = types.ModuleType("ocp_vscode")
_viewer.__all__ = ["show", "show_object", "show_all", "set_port", "set_defaults", "reset_show", "Camera"]
for _n in _viewer.__all__:
    setattr(_viewer, _n, lambda *a, **k: None)
sys.modules["ocp_vscode"] = _viewer
builtins.show_object = lambda *a, **k: None
_OUT = sys.argv[1] if len(sys.argv) > 1 else "Ex019_Counter_Sunk_Holes.stl"
# ----- BEGIN examples/Ex019_Counter_Sunk_Holes.py -----
import cadquery as cq

# Create a plate with 4 counter-sunk holes in it.
# 1.  Establishes a workplane using an XY object instead of a named plane.
# 2.  Creates a plain box to base future geometry on with the box() function.
# 3.  Selects the top-most face of the box and established a workplane on that.
# 4.  Draws a for-construction rectangle on the workplane which only exists for
#     placing other geometry.
# 5.  Selects the corner vertices of the rectangle and places a counter-sink
#     hole, using each vertex as the center of a hole using the cskHole()
#     function.
# 5a. When the depth of the counter-sink hole is set to None, the hole will be
#     cut through.
result = (
    cq.Workplane(cq.Plane.XY())
    .box(4, 2, 0.5)
    .faces(">Z")
    .workplane()
    .rect(3.5, 1.5, forConstruction=True)
    .vertices()
    .cskHole(0.125, 0.25, 82.0, depth=None)
)

# Displays the result of this script
show_object(result)
# ----- END examples/Ex019_Counter_Sunk_Holes.py -----
import cadquery as cq
cq.exporters.export(result, _OUT, exportType="STL", tolerance=0.01, angularTolerance=0.3)
