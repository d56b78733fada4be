"""What ``bipcad edit`` computes from a model file: its ``controls(**params)``
parameters, its morph at given values (in the server's background process), and the
exact frame ``S(t)`` of its controls moved by the page's offsets."""
from __future__ import annotations

import inspect
import os
import time

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter

__all__ = ["model_parameters", "checked_values", "build_morph", "exact_frame"]

_KINDS = {bool: "bool", int: "int", float: "float", str: "str"}
_MAX_INT = 2**53  # the largest int parameter the page may set (a JavaScript number's exact integers)


def model_parameters(path: str) -> list[dict]:
    """The inputs of a model file's ``controls(**params)``: one dict per parameter,
    ``{"name", "kind" ("bool", "int", "float" or "str"), "value" (the default)}``.

    Every parameter needs a default of one of those types (the page shows it).

    Parameters
    ----------
    path : str
        The model file (it defines ``controls(**params)``).

    Returns
    -------
    list of dict : one per parameter, in the signature's order
    """
    import runpy

    from bipcad.cli.modelfile import model_errors

    with model_errors(path):
        space = runpy.run_path(path)
    fn = space.get("controls")
    if not callable(fn):
        raise BipcadError(f"{path}: bipcad edit takes a model file that defines controls() (the control solids)")
    out = []
    for p in inspect.signature(fn).parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if p.default is p.empty:
            raise BipcadError(f"{path}: controls() parameter {p.name!r} has no default; give it one "
                              f"(def controls({p.name}=1.0, ...)) so the page can show it")
        kind = _KINDS.get(type(p.default))
        if kind is None:
            raise BipcadError(f"{path}: controls() parameter {p.name!r} defaults to {type(p.default).__name__}; "
                              f"the page takes bool, int, float and str parameters")
        out.append({"name": p.name, "kind": kind, "value": p.default})
    return out


def checked_values(params: list[dict], values: dict) -> dict:
    """The parameter values, each of its parameter's kind (a wrong one: InvalidParameter).

    Parameters
    ----------
    params : list of dict
        As :func:`model_parameters` gives them.
    values : dict
        Some of them set, by name.

    Returns
    -------
    dict : every parameter's value by name (the defaults where not set; floats as float)
    """
    known = {p["name"]: p for p in params}
    out = {p["name"]: p["value"] for p in params}
    for name, v in values.items():
        if name not in known:
            raise InvalidParameter(f"controls() has no parameter {name!r}")
        kind = known[name]["kind"]
        if not _fits(kind, v):
            shown = repr(v) if not isinstance(v, int) or abs(v) < 10**30 else f"an integer of {len(str(abs(v)))} digits"
            limit = f" within +-{_MAX_INT:,}" if kind == "int" else " (a finite number)" if kind == "float" else ""
            raise InvalidParameter(f"parameter {name!r} takes a {kind}{limit}, got {shown[:80]}")
        out[name] = float(v) if kind == "float" else v
    return out


def _fits(kind: str, v) -> bool:
    """``v`` is a value of a parameter of ``kind`` (an int within +-2**53, a finite float)."""
    number = isinstance(v, (int, float)) and not isinstance(v, bool)
    if kind == "float":
        try:
            return number and bool(np.isfinite(float(v)))
        except OverflowError:  # an int past the floats
            return False
    if kind == "int":
        return number and isinstance(v, int) and abs(v) <= _MAX_INT
    return isinstance(v, bool) if kind == "bool" else isinstance(v, str)


def build_morph(path: str, values: dict, turns=None) -> dict:
    """Build the morph of a model file at parameter values (the background process's job).

    Parameters
    ----------
    path : str
        The model file.
    values : dict
        ``controls()``'s keyword arguments.
    turns : list of bipcad.io.offsets.Turn, optional
        Per control, the rotation and scale set in the page.

    Returns
    -------
    dict
        ``data`` (the viewer's JSON), ``controls`` (the control Polyhedra),
        ``seconds`` (the build), ``summary`` (in words).
    """
    from bipcad.minkowski.bip import BIP
    from bipcad.export.viewer import viewer_data
    from bipcad.cli.modelfile import load_model, read_model

    start = time.perf_counter()
    model = read_model(path, values)
    if model.kind != "controls":
        raise BipcadError(f"{path}: bipcad edit takes a model of controls (an assembly's parts are not edited)")
    controls = load_model(model)
    if len(controls) < 2:
        raise BipcadError(f"{path}: a morph needs at least two controls, the model gave {len(controls)}")
    if turns is not None:  # rotations and scaling set in the page (they change the structure: a rebuild)
        from bipcad.io.offsets import apply_turns

        if len(turns) != len(controls):
            turns = None  # the model now has other controls: its own placement
        else:
            controls = apply_turns(controls, turns)
    bip = BIP.build(controls)
    data = viewer_data(bip, os.path.splitext(os.path.basename(path))[0])
    triangles = sum(p["indices"] // 3 for p in data["pieces"])
    kind = "exact convex" if bip.exact else "AGREL surface"
    return {"data": data, "controls": controls, "seconds": time.perf_counter() - start,
            "summary": f"{len(controls)} controls, {kind}, {triangles:,} triangles"}


def exact_frame(controls, offsets, t: float, cache: dict | None = None):
    """The exact ``S(t)`` of the controls moved by their offsets, as a trimesh: the
    convex BIP's frame for convex controls, else :class:`~bipcad.exact.exact_bip.ExactBIP`'s
    solid (kept in ``cache`` by offsets: later frames at other ``t`` reuse it).

    Parameters
    ----------
    controls : list of (K,) Polyhedron
    offsets : (K, 3) float
        Each control's move.
    t : float
    cache : dict, optional
        The morphs built so far, by offsets (at most 4 kept).

    Returns
    -------
    trimesh.Trimesh : the closed solid S(t)
    """
    from bipcad.minkowski.bip import BIP
    from bipcad.io.offsets import apply_offsets
    from bipcad.exact.exact_bip import ExactBIP

    moved = apply_offsets(controls, offsets)
    key = tuple(np.round(np.asarray(offsets, dtype=float), 12).reshape(-1))
    maker = cache.get(key) if cache is not None else None
    if maker is None:
        maker = BIP.build(moved) if all(c.is_convex for c in moved) else ExactBIP.build(moved)
        if cache is not None:
            if len(cache) >= 4:
                cache.pop(next(iter(cache)))
            cache[key] = maker
    return maker.frame(t)  # a convex BIP's frame is S(t) itself
