"""Exact convex decomposition: cuts through reflex edges, star cones, merging.

Minkowski sums distribute over unions (docs/design.md, section 1), so the exact
``S(t)`` of non-convex controls is the union of the convex BIPs of every
combination of their convex pieces. The pieces come from cutting
(:mod:`bipcad.decompose.cuts`): while a piece has a reflex edge, split it by the
plane through that edge that bisects its dihedral angle, and where that fails by
the plane of one of its own faces.

Of the reflex edges, the one cut first is the one whose plane holds the most
reflex edges less those it crosses (a crossed reflex edge becomes two). The cuts
are made by bisectors first, and also with rings where that fails or needs
face-plane cuts (a face plane that holds a whole ring of reflex edges is taken
over the bisectors), the fewer pieces kept; either way stops past a cap of cuts,
or on a part that piles up corners, instead of running on. Cuts
run through the whole piece they split, so they also split regions that were
convex already: afterwards neighbouring pieces whose union is convex are merged
again (:mod:`bipcad.decompose.merge`). A star-shaped polyhedron can instead be
split into cones from a point of its kernel, merged the same way
(:mod:`bipcad.decompose.star`); by default both are made and the fewer pieces kept.

Measured with both (the defaults) against neither, in one run on a loaded
2-core machine (CPU seconds; frames the best of 3 at each of t = 0.3, 0.5,
0.7): the 80-triangle star pair 61 x 50 -> 42 x 39 pieces, 3,050 -> 1,638
combinations, 500 -> 566 kept, ~18,200 -> ~15,600 faces, frames 0.81 -> 0.66
s; another star pair (test_solid_real's "spiky stars") 56 x 47 -> 43 x 36,
515 -> 467 kept, frames 0.85 -> 0.79 s; the calibration cube with a sphere
105 -> 89 kept, frames 0.31 -> 0.27 s; Havocglass with an octahedron 142 ->
128 kept, builds 1.66 -> 1.57 s.

The cuts are done by manifold3d (an exact-predicate Boolean kernel); nothing
here approximates: the union of the pieces is the input solid.
"""
from __future__ import annotations

import time

import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.decompose.bumps import rounding_bumps
from bipcad.decompose.cuts import PART_FLOOR, CutsRanAway, NoCut, TooManyPieces, cut_convex
from bipcad.decompose.merge import merge_convex
from bipcad.decompose.star import star_pieces
from bipcad.polyhedron.base import Polyhedron

__all__ = ["convex_pieces"]


def convex_pieces(poly: Polyhedron, max_pieces: int = 10000, stats: dict | None = None,
                  merge: bool = True, star: bool = True, crossings: bool = True) -> list[Polyhedron]:
    """Split a polyhedron into convex polyhedra whose union is exactly it.

    Parameters
    ----------
    poly : Polyhedron
    max_pieces : int
        Give up (with an error) past this many pieces.
    stats : dict, optional
        Filled with the number of cuts of each kind (``reflex_cuts``, ``face_cuts``),
        the number of pieces the cuts made (``cut_pieces``), the merges of
        neighbouring pieces whose union is convex (``merges``), ``method``
        ("cuts" or "star"), ``cuts`` ("bisectors" or "rings", and why one failed:
        :func:`_cuts`), ``pieces`` and ``seconds``.
    merge : bool
        Merge neighbouring pieces whose union is convex
        (:func:`~bipcad.decompose.merge.merge_convex`); False: the pieces as the cuts
        leave them.
    star : bool
        Also try the cones of a star-shaped polyhedron from one point of its
        kernel, merged (:func:`~bipcad.decompose.star.star_pieces`), and keep them when
        they are fewer than the merged cuts (with ``merge`` only). Two stars with
        random radii (80 triangles) give 42 x 40 pieces instead of 61 x 50 and
        ~13,900 faces of convex BIPs instead of ~18,200; every cone carries a face
        of the control, so ``bipcad.exact.select.combinations`` keeps a larger share of the
        combinations (648 of 1,680 against 500 of 3,050). Two 320-triangle stars:
        168 x 166 pieces, 18,584 of 27,888 combinations kept (by cuts with
        ``crossings`` 263 x 265, 29,768 of 69,695), but the per-normal products
        add up to 1.30M, past ``ExactBIP.build``'s limit (1.01M by cuts alone).
    crossings : bool
        Choose each reflex cut by the reflex edges in its plane less the reflex
        edges it crosses (:func:`~bipcad.decompose.cuts.reflex_cut`), instead of by those
        in its plane alone: fewer pieces (stars of 80 triangles 61 -> 47 merged,
        320 triangles 334 -> 263, the calibration cube 105 -> 89, Havocglass
        142 -> 128).

    Returns
    -------
    pieces : list of Polyhedron, each convex
    """
    if poly.is_convex:
        return [poly]
    start = time.perf_counter()
    # cut in coordinates about the part itself: far from the origin (CAD coordinates in
    # the thousands) the cuts' rounding and manifold3d's tolerance grow with the distance
    origin = 0.5 * (poly.vertices.min(axis=0) + poly.vertices.max(axis=0))
    stats = stats if stats is not None else {}
    local = poly.translated(-origin)
    cones = _merged_cones(local, stats) if merge and star else None
    pieces = _merged_cuts(local, poly, max_pieces, cones, stats, merge, crossings)
    if pieces is None or (cones is not None and len(cones) < len(pieces)):
        pieces = cones
        stats["method"] = "star"
    else:
        stats["method"] = "cuts"
    stats["seconds"] = time.perf_counter() - start
    stats["pieces"] = len(pieces)
    return [p.translated(origin) for p in pieces]


def _merged_cones(local: Polyhedron, stats: dict) -> list[Polyhedron] | None:
    """The star cones of the polyhedron, merged; None when it is not clearly star-shaped."""
    cones = star_pieces(local, stats)
    if cones is None:
        return None
    cones = merge_convex(cones, local, stats)
    stats["star_pieces"] = len(cones)
    return cones


def _merged_cuts(local: Polyhedron, poly: Polyhedron, max_pieces: int, cones, stats: dict, merge: bool,
                 crossings: bool) -> list[Polyhedron] | None:
    """The cuts' pieces (merged with ``merge``), or None where they pass the count of the
    merged ``cones``; past ``max_pieces`` without cones, an error."""
    # cuts may still give fewer pieces (an L-prism: 2 by one cut, its cones need more);
    # they are given up once past the merged cones' count: the cuts' own count (what
    # they gave before merging) is then no better, so neither choice gives more pieces
    cap = max_pieces if cones is None else min(max_pieces, len(cones))
    try:
        pieces = _cuts(local, cap, stats, crossings)
    except TooManyPieces:
        if cones is None:
            raise BipcadError(f"{poly.name or 'polyhedron'}: more than {max_pieces} convex pieces; "
                              f"give a decomposition of your own") from None
        return None
    stats["cut_pieces"] = len(pieces)
    return merge_convex(pieces, local, stats) if merge else pieces


def _cuts(local: Polyhedron, cap: int, stats: dict, crossings: bool) -> list[Polyhedron]:
    """The cuts' pieces (:func:`~bipcad.decompose.cuts.cut_convex`): by bisectors first, capped
    at ``_FIRST_CUTS`` cuts per reflex edge; where that fails, runs away, or needed
    face-plane cuts (a sign of slivers: example005.scad took 183 of them and gave 421
    pieces), also with ``rings``, capped at ``_LAST_CUTS`` per edge, and the fewer pieces
    kept (example005.scad: 36). Where both fail, an internal error says why each did;
    past ``cap`` by bisectors, :class:`~bipcad.decompose.cuts.TooManyPieces`.

    ``stats`` gets the counts of the way that gave the pieces, ``cuts`` ("bisectors" or
    "rings"), and ``bisectors_failed`` or ``rings_failed`` saying why one failed.
    """
    n = int(np.count_nonzero(local.edge_convexity < -local.tolerance.angle))
    results, failed = {}, {}
    for way, rings, max_cuts, floor in (("bisectors", False, _FIRST_CUTS * n + 50, PART_FLOOR),
                                        ("rings", True, _LAST_CUTS * n + 500, 0)):
        tried: dict = {}
        try:
            results[way] = (cut_convex(local, cap, tried, crossings, rings=rings, max_cuts=max_cuts,
                                       part_floor=floor), tried)
        except TooManyPieces:
            if not results:
                stats.update(tried, cuts=way)
                raise
            failed[way] = f"more than {cap} pieces"
        except (CutsRanAway, BipcadError) as exc:  # NoCut says why in its reason, without the part's name
            why = exc.reason if isinstance(exc, NoCut) else str(exc)
            failed[way] = f"{why} (after {tried['reflex_cuts']} reflex and {tried['face_cuts']} face-plane cuts)"
        if way in results and way == "bisectors" and not tried["face_cuts"]:
            break
    stats.update({f"{way}_failed": why for way, why in failed.items()})
    if not results:
        raise BipcadError(_failure(local, n, failed))
    way = min(results, key=lambda k: len(results[k][0]))
    stats.update(results[way][1], cuts=way)
    return results[way][0]


def _failure(local: Polyhedron, n: int, failed: dict) -> str:
    """Why no way cut the part: where its reflex edges include bumps of rounding
    (:func:`~bipcad.decompose.bumps.rounding_bumps`), what they are and how to say the
    file's precision; else an internal error to report."""
    name = local.name or "polyhedron"
    ways = f"by bisectors, {failed['bisectors']}; with rings, {failed['rings']}"
    bumps = rounding_bumps(local)
    if bumps is None:
        return (f"{name}: internal: no cuts into convex pieces for a part with {n} reflex edges: {ways}; "
                f"please report this with the mesh")
    lin = local.tolerance.linear(local.vertices)
    return (f"{name}: {bumps.count:,} of its {bumps.reflex:,} reflex edges are bumps {bumps.shallowest:.2g} to "
            f"{bumps.deepest:.2g} deep, {bumps.next_feature / bumps.deepest:,.0f} times shallower than the next "
            f"({bumps.next_feature:.2g}): rounded numbers, read as accurate to {lin:.2g}; the exact convex pieces of "
            f"so many bumps ran away ({ways}). If the numbers are accurate to about {bumps.precision:g}, say so: "
            f"Polyhedron.load(path, precision={bumps.precision:g}), on the command line --precision "
            f"{bumps.precision:g}")


# cuts per reflex edge before a way is given up: the bisectors took 0.9 to 2.1 per edge
# on the corpus (870 for text_on_cube's 770 edges, 124 for Havocglass8's 59, 2,216 for
# far-out-ring.off's 1,536); both ran past 870 on one part (offset.scad, example002.scad)
_FIRST_CUTS = 4
_LAST_CUTS = 20
