"""Rich display in notebooks (Jupyter, VS Code): the hook every stage's classes call.

``BIP``, ``PiecewiseBIP``, ``ExactBIP``, ``Assembly`` and ``Polyhedron`` define
``_repr_html_`` as ``return display.html(self)``. What draws them is the viewer
of the export stage (:mod:`bipcad.export.notebook`), which no stage below it may
import: the package's front (``bipcad/__init__.py``, above every stage) names it
here with :func:`register`, and :func:`html` imports it on first use. Before
that (or with nothing registered) ``html`` returns None, and a notebook shows
the plain ``repr``.

An exact frame is a ``trimesh.Trimesh`` (``ExactBIP.solid(t)``), a class of
trimesh's: :func:`install_ipython_formatter` gives a running IPython (a
notebook's kernel) an HTML formatter for it, so it displays as a solid.
"""
from __future__ import annotations

import importlib
import sys

__all__ = ["register", "html", "install_ipython_formatter"]

_RENDERER: str | None = None


def register(module: str) -> None:
    """Name the module whose ``inline_html(obj)`` draws objects in notebooks.

    Parameters
    ----------
    module : str
        An importable module name (the front registers ``"bipcad.export.notebook"``).
    """
    global _RENDERER
    _RENDERER = module


def html(obj) -> str | None:
    """The HTML a notebook shows for ``obj``: the registered renderer's, or None
    (the notebook then shows the plain ``repr``).

    Parameters
    ----------
    obj : BIP, PiecewiseBIP, ExactBIP, Assembly, Polyhedron, trimesh.Trimesh, ...
    """
    if _RENDERER is None:
        return None
    return importlib.import_module(_RENDERER).inline_html(obj)


def _trimesh_html(mesh) -> str | None:
    return html(mesh)


def install_ipython_formatter() -> bool:
    """Give a running IPython (a notebook's kernel) an HTML formatter for
    ``trimesh.Trimesh``, the type of exact frames: they then display as solids.
    Nothing is imported: without a running IPython this does nothing.

    Returns
    -------
    bool
        Whether a formatter was installed.
    """
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    try:
        shell = ipython.get_ipython()
        formatter = shell.display_formatter.formatters["text/html"]
    except (AttributeError, KeyError, TypeError):  # no shell (a plain script that imported IPython)
        return False
    formatter.for_type_by_name("trimesh.base", "Trimesh", _trimesh_html)
    return True
