"""Control offsets: where the user dragged each control in the viewer.

Translating control ``i`` by ``d`` changes no face normal and no extreme
feature, so a BIP's structure stays and every point of ``S(t)`` moves by
``w_i(t) d``. The viewer saves a placement as JSON::

    {"bipcad": "offsets", "version": 1, "controls": ["block", "sphere"],
     "offsets": [[0, 0, 0], [0.5, -1.25, 0]]}

(a bare list of ``[x, y, z]`` rows is taken too); ``bipcad morph --offsets
FILE`` and :func:`apply_offsets` move the controls by it before building.

Rotations and scaling change the BIP's structure (its normals), so the page
asks ``bipcad edit`` to rebuild for them; the file then also holds ``"turns"``,
per control ``{"rotation": [rx, ry, rz], "scale": s}`` (degrees about the x, y
and z axes, in that order, then a uniform scale, both about the control's
bounding-box centre), applied before the offsets (:func:`apply_turns`).
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from bipcad.core.errors import InvalidParameter
from bipcad.io import limits

__all__ = ["read_offsets", "parse_offsets", "apply_offsets", "offsets_json", "Turn", "parse_turns",
           "read_turns", "apply_turns", "turn_matrix"]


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
    _check_header(data, where)
    if not isinstance(rows, list):
        raise InvalidParameter(f"{where}: expected a list of [x, y, z] offsets, one per control (the viewer's "
                               f"\"Save offsets\" writes one)")
    out = np.zeros((len(rows), 3))
    for i, row in enumerate(rows):
        ok = isinstance(row, (list, tuple)) and len(row) == 3 and all(_finite(x) for x in row)
        if not ok:
            raise InvalidParameter(f"{where}: offset {i} is {_short(row)}, not three numbers [x, y, z] within "
                                   f"+-{limits.MAX_COORDINATE:g}")
        out[i] = row
    if n_controls is not None and len(out) != n_controls:
        raise InvalidParameter(f"{where}: {len(out)} offsets for {n_controls} controls; save the offsets again "
                               f"from a viewer of this morph")
    return out


#: The offsets file versions read (the viewer writes :func:`offsets_json`'s).
VERSIONS = (1,)


def _check_header(data, where: str) -> None:
    """A dict's ``"bipcad"`` field names an offsets file and its ``"version"`` (when given) is one
    of :data:`VERSIONS`: a later bipcad's file is refused, not half read."""
    if not isinstance(data, dict):
        return
    if data.get("bipcad", "offsets") != "offsets":
        raise InvalidParameter(f"{where}: not a bipcad offsets file (its \"bipcad\" field is {data['bipcad']!r})")
    version = data.get("version", 1)
    if isinstance(version, bool) or version not in VERSIONS:
        raise InvalidParameter(f"{where}: offsets file version {_short(version)}; this bipcad reads version "
                               f"{', '.join(map(str, VERSIONS))} (save the offsets again from its viewer)")


def read_offsets(path, n_controls: int | None = None) -> np.ndarray:
    """(K, 3) float offsets from a JSON file the viewer saved (see :func:`parse_offsets`)."""
    path = os.fspath(path)
    return parse_offsets(_json(path), n_controls, path)


def _json(path: str):
    """The JSON of an offsets file: a regular file of at most
    :data:`bipcad.io.limits.MAX_OFFSETS_BYTES` (a FIFO, ``/dev/zero`` or a huge file
    is refused, in one line, before it is read)."""
    if not os.path.exists(path):
        raise InvalidParameter(f"{path}: no such offsets file")
    data = limits.read_bounded(path, limits.MAX_OFFSETS_BYTES, "an offsets file", InvalidParameter)
    try:
        return json.loads(data.decode("utf-8"))
    except RecursionError:
        raise InvalidParameter(f"{path}: its JSON is nested too deeply to read; give the file the viewer's "
                               f"\"Save offsets\" wrote") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidParameter(f"{path}: not JSON ({exc}); give the file the viewer's \"Save offsets\" wrote") \
            from None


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
    for i, (c, o) in enumerate(zip(controls, offsets)):
        size = float(np.ptp(c.vertices, axis=0).max())
        far = float(np.abs(c.vertices).max() + np.abs(o).max())
        if np.any(o) and far > _PRECISION * size:
            raise InvalidParameter(f"offset {i} {o.tolist()} takes a control of size {size:g} to {far:g}, where "
                                   f"floats no longer hold its shape; keep offsets within {_PRECISION:g} times "
                                   f"the control's size")
    return [c if not np.any(o) else c.translated(o) for c, o in zip(controls, offsets)]


_PRECISION = 1e12  # coordinates this many times a control's size keep it to 2e-4 of its size


def offsets_json(offsets, names) -> str:
    """The JSON the viewer saves, for these offsets and control names."""
    return json.dumps({"bipcad": "offsets", "version": 1, "controls": list(names),
                       "offsets": np.asarray(offsets, dtype=float).tolist()}, indent=1)


class Turn(tuple):
    """One control's rotation (degrees about x, then y, then z) and uniform scale, about
    its bounding-box centre: ``Turn(((rx, ry, rz), s))``."""

    @property
    def rotation(self):
        """(3,) float: degrees about x, then y, then z."""
        return self[0]

    @property
    def scale(self) -> float:
        """The uniform scale factor."""
        return self[1]

    @property
    def identity(self) -> bool:
        """True when the turn neither rotates nor scales."""
        return not any(self[0]) and self[1] == 1.0


def turn_matrix(turn, centre) -> np.ndarray:
    """(4, 4) float: rotate by ``turn.rotation`` (x, then y, then z) and scale by ``turn.scale``
    about ``centre``."""
    rx, ry, rz = (math.radians(float(a)) for a in turn[0])
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    r = (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
         @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))
    m = np.eye(4)
    m[:3, :3] = float(turn[1]) * r
    m[:3, 3] = np.asarray(centre, dtype=float) - m[:3, :3] @ np.asarray(centre, dtype=float)
    return m


def parse_turns(data, n_controls: int | None = None, where: str = "offsets") -> list | None:
    """The ``"turns"`` of the viewer's JSON (None where it has none), one :class:`Turn` per control."""
    rows = data.get("turns") if isinstance(data, dict) else None
    _check_header(data, where)
    if rows is None:
        return None
    if not isinstance(rows, list):
        raise InvalidParameter(f"{where}: \"turns\" must be a list, one {{\"rotation\", \"scale\"}} per control")
    out = []
    for i, row in enumerate(rows):
        rot = row.get("rotation", [0, 0, 0]) if isinstance(row, dict) else None
        scale = row.get("scale", 1.0) if isinstance(row, dict) else None
        low, high = limits.SCALE_RANGE
        ok = (isinstance(rot, list) and len(rot) == 3 and all(_finite(x) for x in rot)
              and _finite(scale) and low <= scale <= high)
        if not ok:
            raise InvalidParameter(f"{where}: turn {i} is {_short(row)}; give {{\"rotation\": [rx, ry, rz] "
                                   f"(degrees), \"scale\": a number in [{low:g}, {high:g}]}}")
        out.append(Turn(((float(rot[0]), float(rot[1]), float(rot[2])), float(scale))))
    if n_controls is not None and len(out) != n_controls:
        raise InvalidParameter(f"{where}: {len(out)} turns for {n_controls} controls")
    return out


def _finite(x) -> bool:
    """A number (not a bool) within +-:data:`bipcad.io.limits.MAX_COORDINATE` (a huge int is
    compared, never turned into a float that overflows)."""
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        return False
    return (math.isfinite(x) if isinstance(x, float) else True) and abs(x) <= limits.MAX_COORDINATE


def _short(value) -> str:
    """``repr(value)``, cut to 80 characters (a 4,000-digit integer is no message)."""
    try:
        text = repr(value)
    except ValueError:  # an int too long for repr
        return "a number too long to print"
    return text if len(text) <= 80 else text[:77] + "..."


def read_turns(path, n_controls: int | None = None) -> list | None:
    """The turns of an offsets file (None where it has none)."""
    return parse_turns(_json(os.fspath(path)), n_controls, os.fspath(path))


def apply_turns(controls, turns) -> list:
    """The controls rotated and scaled about their bounding-box centres (an identity turn
    keeps the control as it is)."""
    if turns is None:
        return list(controls)
    if len(turns) != len(controls):
        raise InvalidParameter(f"{len(turns)} turns for {len(controls)} controls")
    out = []
    for c, turn in zip(controls, turns):
        turn = Turn(turn)
        if turn.identity:
            out.append(c)
            continue
        centre = 0.5 * (c.vertices.min(axis=0) + c.vertices.max(axis=0))
        out.append(c.transformed(turn_matrix(turn, centre)))
    return out
