"""Stage 0, the ground every other stage stands on: errors, the one
:class:`~bipcad.core.tolerance.Tolerance`, triangle and vertex helpers over
numpy arrays, the time bases (Bernstein, B-spline) and rigid motions.
Imports nothing from the rest of bipcad."""
