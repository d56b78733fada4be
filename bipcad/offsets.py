"""Control offsets: where the user dragged each control in the viewer.

Translating control ``i`` by ``d`` changes no face normal and no extreme
feature, so a BIP's structure stays and every point of ``S(t)`` moves by
``w_i(t) d``. The viewer saves a placement as JSON::

    {"bipcad": "offsets", "version": 1, "controls": ["block", "sphere"],
     "offsets": [[0, 0, 0], [0.5, -1.25, 0]]}

(a bare list of ``[x, y, z]`` rows is taken too); ``bipcad morph --offsets
FILE`` and :func:`apply_offsets` move the controls by it before building.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from .errors import InvalidParameter

__all__ = ["read_offsets", "parse_offsets", "apply_offsets", "offsets_json"]


def parse_offsets(data, n_controls: int | None = None, where: str = "offsets") -> np.ndarray:
    """(K, 3) float offsets from the viewer's JSON (a dict with ``offsets``, or a list of rows).

    Parameters
    ----------
    data : dict or list
    n_controls : int, optional
        The number of controls the offsets must match.
    where : str
        What to name in messages (the file).
    """
    rows = data.get("offsets") if isinstance(data, dict) else data
    if isinstance(data, dict) and data.get("bipcad", "offsets") != "offsets":
        raise InvalidParameter(f"{where}: not a bipcad offsets file (its \"bipcad\" field is {data['bipcad']!r})")
    if not isinstance(rows, list):
        raise InvalidParameter(f"{where}: expected a list of [x, y, z] offsets, one per control (the viewer's "
                               f"\"Save offsets\" writes one)")
    out = np.zeros((len(rows), 3))
    for i, row in enumerate(rows):
        ok = (isinstance(row, (list, tuple)) and len(row) == 3
              and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in row))
        if not ok:
            raise InvalidParameter(f"{where}: offset {i} is {row!r}, not three finite numbers [x, y, z]")
        out[i] = row
    if n_controls is not None and len(out) != n_controls:
        raise InvalidParameter(f"{where}: {len(out)} offsets for {n_controls} controls; save the offsets again "
                               f"from a viewer of this morph")
    return out


def read_offsets(path, n_controls: int | None = None) -> np.ndarray:
    """(K, 3) float offsets from a JSON file the viewer saved (see :func:`parse_offsets`)."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except FileNotFoundError:
        raise InvalidParameter(f"{path}: no such offsets file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidParameter(f"{path}: not JSON ({exc}); give the file the viewer's \"Save offsets\" wrote") \
            from None
    return parse_offsets(data, n_controls, path)


def apply_offsets(controls, offsets) -> list:
    """The controls moved by their offsets (:meth:`Polyhedron.translated`; a zero offset keeps the control).

    Parameters
    ----------
    controls : sequence of Polyhedron
    offsets : (K, 3) float
    """
    offsets = np.asarray(offsets, dtype=float)
    if offsets.shape != (len(controls), 3):
        raise InvalidParameter(f"{len(offsets)} offsets for {len(controls)} controls")
    return [c if not np.any(o) else c.translated(o) for c, o in zip(controls, offsets)]


def offsets_json(offsets, names) -> str:
    """The JSON the viewer saves, for these offsets and control names."""
    return json.dumps({"bipcad": "offsets", "version": 1, "controls": list(names),
                       "offsets": np.asarray(offsets, dtype=float).tolist()}, indent=1)
