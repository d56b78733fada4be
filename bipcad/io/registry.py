"""The plugins and models that register into bipcad, found by name.

bipcad never imports ``plugins/`` or ``models/``: they import bipcad. What
they add is declared as entry points in ``pyproject.toml``:

* group ``bipcad.readers``: a file ending (without the dot) and the function
  that reads such a file as a control, ``reader(spec, tolerance) ->
  Polyhedron`` (``scad``: the OpenSCAD plugin's ``load_scad``).
* group ``bipcad.plugins``: the plugin modules by name; ``bipcad morph
  --scad`` finds the OpenSCAD plugin's ``write_library`` here.
* group ``bipcad.models``: model modules; ``demo`` is the one ``bipcad demo``
  runs.

A package installed from a wheel (or editable) carries those entry points in
its metadata; a source tree used through ``PYTHONPATH`` has no metadata, so
the same table is read from the ``pyproject.toml`` beside the package.
"""
from __future__ import annotations

import functools
import importlib
import importlib.metadata
import os
import pathlib
import types

from bipcad.core.errors import BipcadError

__all__ = ["entry_points", "plugin", "model", "control_reader"]

_GROUPS = ("bipcad.readers", "bipcad.plugins", "bipcad.models")


@functools.lru_cache(maxsize=None)
def entry_points(group: str) -> dict[str, str]:
    """``{name: "module[:attribute]"}`` of one entry-point group."""
    if group not in _GROUPS:
        raise BipcadError(f"unknown entry-point group {group!r} (bipcad has {', '.join(_GROUPS)})")
    found = {ep.name: ep.value for ep in importlib.metadata.entry_points(group=group)}
    return found or _from_source_tree(group)


def _from_source_tree(group: str) -> dict[str, str]:
    """The group as the source tree's ``pyproject.toml`` declares it (no metadata: PYTHONPATH)."""
    import tomllib

    path = pathlib.Path(__file__).resolve().parents[2] / "pyproject.toml"
    if not path.is_file():
        return {}
    with open(path, "rb") as fh:
        table = tomllib.load(fh)
    return dict(table.get("project", {}).get("entry-points", {}).get(group, {}))


def _load(value: str):
    module, _, attr = value.partition(":")
    obj = importlib.import_module(module)
    return getattr(obj, attr) if attr else obj


def plugin(name: str) -> types.ModuleType:
    """The plugin registered as ``name`` (``"openscad"``, ``"build123d"``, ``"cadquery"``), imported."""
    points = entry_points("bipcad.plugins")
    if name not in points:
        raise BipcadError(f"no bipcad plugin named {name!r} is installed (found: {', '.join(sorted(points)) or 'none'})")
    return _load(points[name])


def model(name: str) -> types.ModuleType:
    """The model module registered as ``name`` (``"demo"``: the paper's Fig. 4), imported."""
    points = entry_points("bipcad.models")
    if name not in points:
        raise BipcadError(f"no bipcad model named {name!r} is installed (found: {', '.join(sorted(points)) or 'none'})")
    return _load(points[name])


def control_reader(path: str):
    """The registered function that reads ``path`` as a control (``reader(spec, tolerance)
    -> Polyhedron``), or None when no plugin reads its ending (then it is a mesh file).
    ``lib.scad:module(args)`` counts as ``.scad``."""
    spec = os.fspath(path)
    for ending, value in entry_points("bipcad.readers").items():
        if spec.endswith(f".{ending}") or f".{ending}:" in spec:
            return _load(value)
    return None
