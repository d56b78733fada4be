"""The CAD hosts as the tests use them: imported when a test first uses one.

build123d 0.13 on and CadQuery 2.8 cannot share an environment (DESIGN section 5),
so ``.ci/hosts`` runs the CAD tests in one environment per host as well as in the
shared pinned one. A test that needs a host is marked with it (``build123d``,
``cadquery``: tests/conftest.py registers them), and a test file that serves both
hosts imports them through this module, so that it loads where only one is
installed; ``.ci/hosts`` deselects the other host's tests (``-m "not cadquery"``),
it skips none.

    from _hosts import bd, cq, b3d   # build123d, cadquery, bipcad.plugins.build123d

``cq`` also registers ``Workplane.morph`` (imports ``bipcad.plugins.cadquery``).
"""
from __future__ import annotations

import importlib
import types


class _Lazy(types.ModuleType):
    """A module imported on first attribute access (with the modules in ``also`` after it)."""

    def __init__(self, name: str, *also: str):
        super().__init__(name)
        self.__dict__["_names"] = (name, *also)

    def __getattr__(self, attr: str):
        modules = [importlib.import_module(n) for n in self.__dict__["_names"]]
        return getattr(modules[0], attr)


bd = _Lazy("build123d")
cq = _Lazy("cadquery", "bipcad.plugins.cadquery")
b3d = _Lazy("bipcad.plugins.build123d")
