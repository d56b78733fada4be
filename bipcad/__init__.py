"""bipcad: smooth metamorphoses of CAD solids as Bezier curves of polyhedra.

Rossignac & Kaul, "AGRELs and BIPs: Metamorphosis as a Bezier curve in the
space of polyhedra", Eurographics 1994.

The public API is the names in ``__all__``::

    import bipcad
    bip = bipcad.BIP.build([bipcad.shapes.box(), bipcad.shapes.uv_sphere()])
    exact = bipcad.ExactBIP.build([bipcad.shapes.l_prism(), bipcad.shapes.torus()])
    bipcad.solid(exact, 0.5)        # the exact frame S(0.5), a trimesh.Trimesh

The stage packages (``bipcad.core``, ``bipcad.io``, ``bipcad.cad``,
``bipcad.polyhedron``, ``bipcad.minkowski``, ``bipcad.decompose``, ``bipcad.exact``,
``bipcad.export``, ``bipcad.verify``, ``bipcad.cli``), ``bipcad.testing``,
``bipcad.plugins`` and ``bipcad.models`` are reachable after ``import bipcad``;
they are imported when first used (PEP 562), so ``import bipcad`` does not
load manifold3d, OCP or the exporters.
"""
from __future__ import annotations

import importlib

from bipcad.core.bases import Basis, Bernstein, BSpline, bernstein, bspline_basis, resolve_basis
from bipcad.core.errors import BipcadError, InvalidParameter, InvalidPolyhedron
from bipcad.core.morph import Morph
from bipcad.core.tolerance import TOL, Tolerance
from bipcad.minkowski.bip import BIP, PiecewiseBIP, build
from bipcad.polyhedron.base import Face, Polyhedron

from bipcad.core.version import __version__
from bipcad.core import display as _display

# inline in notebooks: the classes' _repr_html_ draw through the export stage's viewer
_display.register("bipcad.export.notebook")
_display.install_ipython_formatter()

# name -> the module that defines it, imported on first use
_LAZY = {
    "ExactBIP": "bipcad.exact.exact_bip",
    "solid": "bipcad.exact.exact_bip",
    "Assembly": "bipcad.exact.assembly",
    "Component": "bipcad.exact.assembly",
    "Motion": "bipcad.core.motion",
}
_SUBPACKAGES = ("core", "io", "cad", "polyhedron", "minkowski", "decompose", "exact", "export", "verify", "cli",
                "testing", "plugins", "models")
_MODULES = {"shapes": "bipcad.polyhedron.shapes"}

__all__ = ["BIP", "PiecewiseBIP", "build", "ExactBIP", "solid", "Assembly", "Component", "Motion", "Morph",
           "Polyhedron", "Face", "shapes", "Basis", "Bernstein", "BSpline", "bernstein", "bspline_basis",
           "resolve_basis", "BipcadError", "InvalidParameter", "InvalidPolyhedron", "Tolerance", "TOL",
           "__version__"]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    elif name in _SUBPACKAGES:
        value = importlib.import_module(f"bipcad.{name}")
    else:
        raise AttributeError(f"module 'bipcad' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__) | set(_SUBPACKAGES))
