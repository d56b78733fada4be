# Generator for bipcad's test corpus (tests/data/meshes/cadquery/Ex025_Swept_Helix.stl).
# Source: github.com/CadQuery/cadquery, examples/Ex025_Swept_Helix.py, commit d6729f51bf1ed183f110aacdbc6238e4a5110c96 (Apache-2.0).
# Between the BEGIN/END markers is that source's code, unchanged; above it the display calls it
# makes (ocp_vscode / CQ-editor's show_object, not installed here) are stubbed out, and below it
# is our STL export.  Run with cadquery 2.7.0:  python Ex025_Swept_Helix.py [output.stl]
import builtins, sys, types
_viewer = types.ModuleType("ocp_vscode")
_viewer.__all__ = ["show", "show_object", "show_all", "set_port", "set_defaults", "reset_show", "Camera"]
for _n in _viewer.__all__:
    setattr(_viewer, _n, lambda *a, **k: None)
sys.modules["ocp_vscode"] = _viewer
builtins.show_object = lambda *a, **k: None
_OUT = sys.argv[1] if len(sys.argv) > 1 else "Ex025_Swept_Helix.stl"
# ----- BEGIN examples/Ex025_Swept_Helix.py -----
import cadquery as cq

r = 0.5  # Radius of the helix
p = 0.4  # Pitch of the helix - vertical distance between loops
h = 2.4  # Height of the helix - total height

# Helix
wire = cq.Wire.makeHelix(pitch=p, height=h, radius=r)
helix = cq.Workplane(obj=wire)

# Final result: A 2D shape swept along a helix.
result = (
    cq.Workplane("XZ")  # helix is moving up the Z axis
    .center(r, 0)  # offset isosceles trapezoid
    .polyline(((-0.15, 0.1), (0.0, 0.05), (0, 0.35), (-0.15, 0.3)))
    .close()  # make edges a wire
    .sweep(helix, isFrenet=True)  # Frenet keeps orientation as expected
)

show_object(result)
# ----- END examples/Ex025_Swept_Helix.py -----
import cadquery as cq
cq.exporters.export(result, _OUT, exportType="STL", tolerance=0.01, angularTolerance=0.3)
