"""Which convex solids an OpenSCAD library unions: every combination of the controls'
convex pieces, or only those that reach the boundary of ``S(t)`` and the plateaus'
slabs, where bipcad's own exact frames certify that this union is ``S(t)``.

A pruned :class:`~bipcad.exact.exact_bip.ExactBIP` builds only the combinations
that can carry the boundary of ``S(t)`` and, per frame, adds each plateau's slab
(:meth:`bipcad.exact.select.combinations.Plateau.slab`) and fills the cavities of that union
that lie in ``S(t)`` (an exact membership test per cell,
:mod:`bipcad.exact.union.frame`). OpenSCAD can only union what the library lists,
so the pruned form is written only where no sampled frame filled a cell
(:func:`certify`); otherwise the library lists every combination.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from bipcad.core.errors import InvalidParameter

__all__ = ["COMBINATIONS", "CERTIFY_SAMPLES", "Certificate", "LibraryPlan", "certify", "plan_library"]

#: The values of ``write_library(..., combinations=...)``.
COMBINATIONS = ("auto", "boundary", "all")
#: Evenly spaced t in the domain's interior that :func:`certify` evaluates (the two ends besides).
CERTIFY_SAMPLES = 65


@dataclass(frozen=True)
class Certificate:
    """What :func:`certify` found: bipcad's exact frame at each sampled ``t``.

    Attributes
    ----------
    samples : tuple of float
        The ``t`` evaluated, in order (it stops at the first that filled a cell).
    failure : (t, cells) or None
        The first sampled ``t`` whose frame filled cells of the union of the kept
        combinations and slabs, and how many.
    seconds : float
        The time the frames took.
    """

    samples: tuple
    failure: tuple | None
    seconds: float

    @property
    def certified(self) -> bool:
        """True when no sampled frame filled a cell."""
        return self.failure is None

    def describe(self) -> str:
        """One sentence for the library's header."""
        if self.certified:
            return (f"bipcad's exact frame filled no cavity of this union at {len(self.samples)} sampled t "
                    f"(the ends and {len(self.samples) - 2} evenly spaced between): a check at those samples, "
                    "not a proof for every t")
        t, cells = self.failure
        return f"at t = {t:.6g} bipcad's exact frame filled {cells} cavit{'y' if cells == 1 else 'ies'} of it"


def certify(exact, samples: int = CERTIFY_SAMPLES) -> Certificate:
    """Evaluate a pruned ExactBIP's exact frames at ``samples`` evenly spaced ``t`` inside
    its domain and at both ends, stopping at the first frame that fills a cell.

    Parameters
    ----------
    exact : ExactBIP
    samples : int, at least 1

    Returns
    -------
    Certificate
    """
    if not isinstance(samples, (int, np.integer)) or isinstance(samples, bool) or samples < 1:
        raise InvalidParameter(f"samples must be a positive integer, got {samples!r}")
    lo, hi = (float(x) for x in exact.domain)
    ts = [lo, *(lo + (hi - lo) * j / (samples + 1) for j in range(1, samples + 1)), hi]
    start, done, failure = time.perf_counter(), [], None
    kept = exact.last_frame_cells, exact.last_frame_unsure, exact.last_frame_seconds  # restored after
    toggles = hasattr(exact, "face_union")
    method, faces = getattr(exact, "last_frame_method", ""), getattr(exact, "face_union", False)
    # OpenSCAD unions what the library lists: the frames tried are that union's (a frame
    # built from the carrying faces fills only the cells its own faces enclose: on the 27
    # cubes the outer faces close by themselves, though the union leaves the middle out)
    if toggles:
        exact.face_union = False
    try:
        for t in ts:
            exact.solid_arrays(t)
            done.append(t)
            # a cell too thin for a test point is left out by bipcad and OpenSCAD alike, but
            # whether it is in S(t) is not known: it fails the check as a filled cell does
            cells = int(exact.last_frame_cells) + int(exact.last_frame_unsure)
            if cells:
                failure = (t, cells)
                break
    finally:
        exact.last_frame_cells, exact.last_frame_unsure, exact.last_frame_seconds = kept
        if toggles:
            exact.face_union, exact.last_frame_method = faces, method
    return Certificate(tuple(done), failure, time.perf_counter() - start)


@dataclass
class LibraryPlan:
    """What a library is written from.

    Attributes
    ----------
    pieces : list of list of Polyhedron
        The convex pieces of each control.
    combos : list of (tuple of int, BIP)
        The convex BIPs written, with their piece index per control.
    controls : list of Polyhedron
        Each control whole (drawn at the ends and by ``show_controls``).
    basis : Bernstein
    form : str
        ``"all"`` (every combination) or ``"boundary"`` (the kept ones and the slabs).
    full : int
        How many combinations there are.
    plateaus : list of bipcad.exact.select.combinations.Plateau
        The slabs' plateaus (``"boundary"`` only).
    certificate : Certificate or None
        The check that chose ``"boundary"`` or refused it (None: nothing was pruned).
    """

    pieces: list
    combos: list
    controls: list
    basis: object
    form: str
    full: int
    plateaus: list = field(default_factory=list)
    certificate: Certificate | None = None


def plan_library(source, combinations: str = "auto", samples: int = CERTIFY_SAMPLES) -> LibraryPlan:
    """The convex solids a library of ``source`` unions.

    Parameters
    ----------
    source : BIP, PiecewiseBIP, ExactBIP, or a sequence of controls (Bezier basis)
    combinations : ``"auto"``, ``"boundary"`` or ``"all"``
        ``"auto"``: the combinations that reach the boundary and the plateaus' slabs
        where :func:`certify` finds no cell at its samples, else every combination.
        ``"boundary"``: the same, refused (:class:`~bipcad.core.errors.InvalidParameter`)
        where a sampled frame fills a cell. ``"all"``: every combination (no check).
    samples : int
        The interior ``t`` :func:`certify` evaluates.
    """
    from bipcad.minkowski.bip import BIP, PiecewiseBIP
    from bipcad.exact.exact_bip import ExactBIP

    if combinations not in COMBINATIONS:
        raise InvalidParameter(f"combinations must be one of {', '.join(map(repr, COMBINATIONS))}, "
                               f"got {combinations!r}")
    prune = combinations != "all"
    if isinstance(source, (BIP, PiecewiseBIP)):
        _bezier(source.basis)
        if source.exact:
            return LibraryPlan([[c] for c in source.controls], [((0,) * len(source.controls), source)],
                               list(source.controls), source.basis, "all", 1)
        source = ExactBIP.build(source.controls, source.basis, prune=prune)
    elif not isinstance(source, ExactBIP):
        source = ExactBIP.build(source, prune=prune)
    _bezier(source.basis)
    certificate = None
    if not source.complete and combinations != "all":
        certificate = certify(source, samples)
        if certificate.certified:
            return _plan(source, "boundary", certificate)
        if combinations == "boundary":
            raise InvalidParameter(f"combinations='boundary' is not certified for these controls: "
                                   f"{certificate.describe()}, which OpenSCAD cannot fill; pass "
                                   "combinations='auto' or 'all' (every combination)")
    if not source.complete:
        source = ExactBIP.build(source.pieces, source.basis, prune=False)
    return _plan(source, "all", certificate)


def _plan(exact, form: str, certificate) -> LibraryPlan:
    from bipcad.polyhedron.base import Polyhedron

    if exact.wholes is not None:
        wholes = [Polyhedron.from_internal(v, tri, ps[0].tolerance, name=ps[0].name)
                  for (v, tri), ps in zip(exact.wholes, exact.pieces)]
    else:
        wholes = [ps[0] if len(ps) == 1 else None for ps in exact.pieces]
        if any(w is None for w in wholes):
            raise InvalidParameter("this ExactBIP has no whole controls (wholes=None); build it with "
                                   "ExactBIP.build(controls)")
    full = int(np.prod([float(len(p)) for p in exact.pieces]))
    plateaus = list(exact.selection.plateaus) if form == "boundary" and exact.selection is not None else []
    return LibraryPlan(exact.pieces, list(zip(exact.combinations, exact.bips)), wholes, exact.basis, form, full,
                       plateaus, certificate)


def _bezier(basis) -> None:
    from bipcad.core.bases import Bernstein

    if not isinstance(basis, Bernstein):
        raise InvalidParameter("the OpenSCAD library supports the Bezier basis; build the BIP with basis='bezier'")


def slab_tuples(plateau) -> list[tuple[int, ...]]:
    """The convex polygons of a plateau's region that have area: per polygon of
    ``R(t) = sum_i w_i G_i`` (one touching piece's polygon per control) its index per
    control. Whether a sum of polygons has area does not depend on the (positive)
    weights; the sums of parallel segments, which have none, are left out."""
    import itertools

    out = []
    for idx in itertools.product(*(range(len(p)) for p in plateau.polygons)):
        pts = np.zeros((1, 2))
        for k, j in enumerate(idx):
            pts = (pts[:, None, :] + np.asarray(plateau.polygons[k][j], dtype=float)[None, :, :]).reshape(-1, 2)
        s = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
        if len(s) > 1 and s[0] > 0 and s[1] > 1e-9 * s[0]:
            out.append(idx)
    return out

