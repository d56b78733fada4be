"""The steps of :meth:`bipcad.exact.exact_bip.ExactBIP.build`: each control as one mesh and
as convex pieces, the combinations of pieces to build, their convex BIPs (a progress
bar on long builds), and the faces of each that can carry the boundary."""
from __future__ import annotations

import itertools
import sys

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.core.manifold import from_manifold, to_manifold
from bipcad.core.tolerance import Tolerance
from bipcad.exact.select.combinations import TooManyCombinations, boundary_combinations
from bipcad.exact.select.carriers import carrying, piece_slack
from bipcad.decompose.convex import convex_pieces
from bipcad.exact.select.estimate import describe, faces_estimate, too_many
from bipcad.minkowski.bip import BIP, as_controls
from bipcad.polyhedron.base import Polyhedron

__all__ = ["check_limit", "loaded", "whole_of", "pieces_of", "control_poly", "selected_combinations", "convex_bips", "carriers_of"]

BUILD_CHUNK = 1000  # convex BIPs whose structures are found in one pass


def check_limit(max_combinations) -> None:
    """Refuse a ``max_combinations`` that is not a positive integer or None."""
    if max_combinations is not None and (not isinstance(max_combinations, (int, np.integer))
                                         or isinstance(max_combinations, bool) or max_combinations < 1):
        raise InvalidParameter(f"max_combinations must be a positive integer or None, got {max_combinations!r}")


def loaded(controls) -> list:
    """The controls with each mesh file or ``trimesh.Trimesh`` read into a Polyhedron
    once (every step after takes it as it is); a caller's list of pieces as it is."""
    singles = [i for i, c in enumerate(controls) if not isinstance(c, (list, tuple))]
    polys = dict(zip(singles, as_controls([controls[i] for i in singles]))) if singles else {}
    return [polys.get(i, c) for i, c in enumerate(controls)]


def whole_of(control) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a control as given: a Polyhedron's own mesh, or the
    union of a caller's decomposition."""
    if isinstance(control, (list, tuple)):
        import manifold3d as m3d

        parts = [to_manifold(p.vertices, p.triangles) for p in as_controls(control)]
        return from_manifold(m3d.Manifold.batch_boolean(parts, m3d.OpType.Add))
    (poly,) = as_controls([control])
    return poly.vertices, poly.triangles


def pieces_of(control, index: int) -> list[Polyhedron]:
    """Convex pieces of one control: a Polyhedron is decomposed; a list or tuple
    is a decomposition given by the caller, used as is (a non-convex piece in it
    is decomposed further)."""
    if isinstance(control, (list, tuple)):
        if not control:
            raise InvalidParameter(f"control {index} is an empty list of pieces")
        given = as_controls(control)
        return [q for p in given for q in convex_pieces(p)]
    (poly,) = as_controls([control])
    return convex_pieces(poly)


def selected_combinations(polys, pieces, tolerance, prune: bool, plateaus: bool, max_combinations):
    """(selection or None, combinations to build): those that can carry the boundary
    (``prune``; ``polys``: each control as one Polyhedron), else all of them (refused
    past ``max_combinations``)."""
    counts = [len(p) for p in pieces]
    full = int(np.prod([float(c) for c in counts]))
    if prune and full > 1:
        try:
            selection = boundary_combinations(polys, pieces, tolerance, max_kept=max_combinations,
                                              plateau_product=None if plateaus else np.inf)
        except TooManyCombinations as exc:  # the estimate of what the count found so far
            faces = faces_estimate(pieces, None, exc.at_least)
            raise InvalidParameter(too_many(counts, full, exc.at_least, faces, max_combinations, "at least ")) \
                from None
        return selection, [tuple(int(x) for x in row) for row in selection.combinations]
    if max_combinations is not None and full > max_combinations:
        raise InvalidParameter(too_many(counts, full, full, faces_estimate(pieces, None, full), max_combinations))
    return None, list(itertools.product(*(range(c) for c in counts)))


def convex_bips(combos, pieces, estimate, progress, basis, tolerance, degree, knots) -> list:
    """The convex BIP of each combination, with a progress bar on stderr where asked
    (None: when stderr is a terminal and the build is long)."""
    long = len(combos) > 2000 or estimate["faces"] > 2_000_000
    show = progress if progress is not None else (long and sys.stderr.isatty())
    if show:
        print(f"bipcad: {describe(estimate)}", file=sys.stderr, flush=True)
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=len(combos), desc="convex BIPs", unit="BIP", file=sys.stderr, mininterval=0.5)
    bips = []
    for s in range(0, len(combos), BUILD_CHUNK):  # built together, chunk by chunk (memory, the bar)
        chunk = combos[s:s + BUILD_CHUNK]
        bips += BIP.build_many([[pieces[k][j] for k, j in enumerate(combo)] for combo in chunk], basis, tolerance,
                               degree, knots)
        if bar is not None:
            bar.update(len(chunk))
    if bar is not None:
        bar.close()
    for combo, bip in zip(combos, bips):
        if not bip.exact:  # a piece taken for non-convex would give an open AGREL surface, not a solid
            raise BipcadError(f"internal: piece {combo} of the decomposition is not convex; please report this "
                              f"with the mesh")
    return bips


def carriers_of(selection, polys, counts, combos, bips, tolerance) -> tuple:
    """(carriers, the pieces' slack) of a pruned build (:mod:`bipcad.exact.select.carriers`;
    ``counts``: pieces per control), or (None, None)."""
    if selection is None:
        return None, None
    tol = Tolerance.loosest(tolerance, *(p.tolerance for p in polys))
    carry = carrying(selection, polys, counts, combos, bips, tol)
    return carry, (piece_slack(polys, tol) if carry is not None else None)


def control_poly(control, pieces) -> Polyhedron:
    """The control as one Polyhedron (a caller's decomposition: the union of its pieces)."""
    if isinstance(control, (list, tuple)):
        v, t = whole_of(control)
        return Polyhedron.from_internal(v, t, pieces[0].tolerance, name=pieces[0].name)
    (poly,) = as_controls([control])
    return poly
