"""The controls a command names (mesh files, OpenSCAD files, one model file or one
saved ``.bip``), read and built into one BIP, as ``morph`` and ``verify`` take them."""
from __future__ import annotations

from bipcad.core.errors import InvalidParameter
from bipcad.cli.modelfile import is_model, load_model

__all__ = ["load_controls", "at_least_two", "build_bip"]


def load_controls(paths: list[str], union_bodies: bool = False, precision=None) -> list:
    """The controls of ``paths``: one model file's, or one Polyhedron per file.

    Parameters
    ----------
    paths : list of str
        Control files, or one model file (never a model file among others).
    union_bodies : bool
        A file of overlapping bodies is their union (``--union-bodies``).
    precision : float, optional
        The files' coordinates are accurate to this length (``--precision``).

    Returns
    -------
    list of Polyhedron (or a model's controls: Polyhedra, or lists of convex pieces)
    """
    from bipcad.polyhedron.base import Polyhedron

    if len(paths) == 1 and is_model(paths[0]):
        return load_model(paths[0])
    models = [p for p in paths if is_model(p)]
    if models:
        raise InvalidParameter(f"{models[0]}: a model file gives all the controls; give it alone, without "
                               f"other files")
    return [Polyhedron.load(p, union_bodies=union_bodies, precision=precision) for p in paths]


def at_least_two(controls: list, where: str) -> list:
    """``controls`` itself, once it is checked to hold two or more.

    Parameters
    ----------
    controls : list of (n_controls,) controls
    where : str
        What gave them, for the message (the paths or the model's spec).

    Returns
    -------
    list : ``controls``
    """
    if len(controls) < 2:
        raise InvalidParameter(f"{where}: a morph needs at least two controls, got {len(controls)}")
    return controls


def build_bip(args):
    """The BIP of ``args.controls`` (a saved ``.bip`` loaded as it is), moved first by
    ``--offsets`` when given, with ``--basis`` / ``--degree`` / ``--knots``.

    Parameters
    ----------
    args : argparse.Namespace
        ``controls`` (list of str), ``basis``, ``degree``, ``knots``; optionally
        ``offsets``, ``union_bodies``, ``precision``.

    Returns
    -------
    BIP or PiecewiseBIP
    """
    from bipcad.minkowski.bip import BIP

    offsets = getattr(args, "offsets", None)
    if len(args.controls) == 1 and args.controls[0].endswith((".bip", ".npz")):
        if offsets:
            raise InvalidParameter(f"--offsets moves controls before the BIP is built; {args.controls[0]} is a "
                                   f"BIP already built: give its control files instead")
        return BIP.load(args.controls[0])
    controls = at_least_two(load_controls(args.controls, getattr(args, "union_bodies", False),
                                          getattr(args, "precision", None)), " ".join(args.controls))
    if offsets:
        from bipcad.io.offsets import apply_offsets, apply_turns, read_offsets, read_turns

        moves = read_offsets(offsets, len(controls))
        controls = apply_offsets(apply_turns(controls, read_turns(offsets, len(controls))), moves)
    return BIP.build(controls, basis=args.basis, degree=args.degree, knots=args.knots)
