"""Stage 5, independent references: manifold3d's and OpenSCAD's Minkowski
sums (made origin-safe) and the checks that compare a frame with them
(volume, Hausdorff distance, support functions)."""
