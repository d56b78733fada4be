"""bipcad: smooth metamorphoses of CAD solids as Bezier curves of polyhedra.

Rossignac & Kaul, "AGRELs and BIPs: Metamorphosis as a Bezier curve in the
space of polyhedra", Eurographics 1994.
"""
from .bases import Bernstein, BSpline, bernstein, bspline_basis, resolve_basis
from .bip import BIP, PiecewiseBIP, build
from .errors import BipcadError, InvalidParameter, InvalidPolyhedron
from .polyhedron import Face, Polyhedron
from .tolerance import TOL, Tolerance

__version__ = "0.1.0"

__all__ = ["BIP", "PiecewiseBIP", "build", "Polyhedron", "Face", "Bernstein", "BSpline", "bernstein",
           "bspline_basis", "resolve_basis", "BipcadError", "InvalidParameter", "InvalidPolyhedron", "Tolerance",
           "TOL", "__version__"]
