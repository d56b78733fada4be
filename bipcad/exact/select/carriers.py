"""Which faces of each kept combination can carry the boundary of ``S(t)``.

:mod:`bipcad.exact.select.combinations` keeps a combination when, at some candidate normal
``n``, it is in ``prod_k Q_k(n)``: each of its pieces touches a feature of its
control that is locally extreme at ``n``. Such a combination's convex BIP ``C``
lies in ``S(t)``, so a point ``x`` of the boundary of ``S(t)`` (normal ``n``) that
``C`` holds is on the boundary of ``C`` with ``n`` in its normal cone: on ``C``'s
face of normal ``n``, save for a set of no area (its edges and vertices). So the
boundary of ``S(t)`` lies in the closure of the union of the *carrying faces*: the
faces of each combination whose normal is one of the normals that kept it (the
plateaus' slabs cover the normals left to them).

A frame may therefore leave out of its union every combination with no carrying
face, and every combination whose carrying faces each lie strictly inside one other
operand (they are then inside ``S(t)``): the union still lies in ``S(t)`` and its
boundary still holds that of ``S(t)``, which is all the cells of
:mod:`bipcad.exact.union.cells` need to stay exact. The faces are found once per build,
per knot span (the product is then over the span's controls, whose weights are the
nonzero ones inside it): the faces of a convex BIP and their normals are the same at
every interior weight (docs/design.md, section 1).
"""
from __future__ import annotations

import numpy as np

from bipcad.core.polygons import diag_of
from bipcad.core.tolerance import Tolerance
from bipcad.exact.select.combinations import _codes, face_room
from bipcad.minkowski.bip import _GENERIC_FRACTIONS, PiecewiseBIP

__all__ = ["carrying_normals", "carrying_triangles", "carrying", "piece_slack", "covered", "planes_of"]

_MAX_PAIRS = 20_000_000  # (combination, normal) pairs held at once; past this, no faces are told apart
_NEAREST = 8  # operands a carrying triangle is first tested against: those with the nearest centres


def carrying_normals(selection, counts, live=None, keys=None) -> tuple[np.ndarray, np.ndarray] | None:
    """For each combination, the candidate normals at which it is in ``prod_k Q_k(n)``
    over the live controls ``k``: the normals that kept it (or its live pieces).

    Parameters
    ----------
    selection : bipcad.exact.select.combinations.Selection
    counts : sequence of int
        The piece count of each control.
    live : sequence of int, optional
        The controls of nonzero weight (a knot span's); default: all.
    keys : (C, K) int, optional
        Combinations, distinct over the live controls; default: ``selection.combinations``.

    Returns
    -------
    starts : (C + 1,) int
    index : (M,) int
        Combination ``c`` is in the product at the normals
        ``selection.directions[index[starts[c]:starts[c + 1]]]``. None where the
        selection holds no normals, or more pairs than memory should hold.
    """
    touched = selection.touched
    live = list(range(len(counts))) if live is None else [int(k) for k in live]
    keys = np.asarray(selection.combinations if keys is None else keys, dtype=np.int64).reshape(-1, len(counts))
    sizes = [int(np.prod([len(e.pieces[k]) for k in live])) for e in touched]
    if selection.directions is None or sum(sizes) > _MAX_PAIRS:
        return None
    radix = np.cumprod([1] + [int(counts[k]) for k in live[:-1]]).astype(np.int64)
    want = keys[:, live] @ radix
    if not touched or len(want) == 0:
        return np.zeros(len(want) + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.argsort(want, kind="stable")
    code = np.concatenate([_codes(e, radix, live) for e in touched])
    normal = np.repeat([e.normal for e in touched], sizes).astype(np.int64)
    pos = np.minimum(np.searchsorted(want[order], code), len(want) - 1)
    hit = want[order][pos] == code
    row, normal = order[pos[hit]], normal[hit]
    srt = np.argsort(row, kind="stable")
    return np.searchsorted(row[srt], np.arange(len(want) + 1)), normal[srt]


def carrying_triangles(bip, directions: np.ndarray, slack: np.ndarray, tol: Tolerance) -> np.ndarray:
    """The triangles of a convex BIP (as its frames cut them at interior weights) that
    lie in its supporting plane of normal ``directions[j]`` for some ``j``.

    A face is tested by where its corners are, not by its normal: a sliver's normal is
    rounding, its corners are not. The test is generous: a face counts within
    ``4 sum_k w_k slack[k]`` of the plane (``slack[k]``: how far a piece of control ``k``
    may stand off its control's face, as :func:`bipcad.exact.select.combinations.touching` allows
    it), and within ``4 diagonal tol.angle`` (candidate normals are one per direction
    within ``tol.angle``). So it can only keep more faces than carry the boundary.

    Parameters
    ----------
    bip : BIP
        A convex BIP over one span.
    directions : (m, 3) float
        Unit normals.
    slack : (K,) float
        Per control.
    tol : Tolerance

    Returns
    -------
    (k,) int
        Indices into the BIP's frame triangles.
    """
    start, stop = bip.domain  # faces measured at an interior weight: the same at every other
    t = start + _GENERIC_FRACTIONS[0] * (stop - start)
    v, tri = bip.frame_arrays(t)
    if len(directions) == 0 or len(tri) == 0:
        return np.zeros(0, dtype=np.int64)
    w = np.abs(bip.weights(t))
    lin = 4.0 * float(w @ slack[list(bip.span.controls)]) + 4.0 * diag_of(v) * tol.angle
    height = v @ np.asarray(directions, dtype=float).T  # (V, m)
    low = height[tri].min(axis=1)  # (T, m): each triangle's lowest corner
    return np.flatnonzero((low >= height.max(axis=0)[None, :] - lin).any(axis=1))


def carrying(selection, controls, counts, combinations, bips, tol: Tolerance) -> dict | None:
    """Per knot span (a Bezier BIP: one), what a frame inside it unions: one combination
    per combination of the live controls' pieces (the first, as a frame takes it), and
    their :func:`carrying_triangles`.

    Parameters
    ----------
    selection : bipcad.exact.select.combinations.Selection
    controls : list of Polyhedron
    counts : list of int
        Pieces per control.
    combinations : (C, K) int
        The kept combinations.
    bips : list of BIP or PiecewiseBIP
        One per kept combination, all over the same spans.
    tol : Tolerance
        The loosest of the build's and the controls'.

    Returns
    -------
    dict or None
        ``{live controls (tuple of int): (combinations (n,) int, carrying triangles (list
        of n (k,) int))}``; a span whose live controls another span shares is left out
        (its frames union every combination), and None where no span is told apart.
    """
    piecewise = isinstance(bips[0], PiecewiseBIP)
    spans = [p.span for p in bips[0].pieces] if piecewise else [bips[0].span]
    lives = [tuple(int(k) for k in sp.controls) for sp in spans]
    dirs, slack = selection.directions, piece_slack(controls, tol)
    combos = np.asarray(combinations, dtype=np.int64).reshape(len(bips), len(counts))
    out = {}
    for s, live in enumerate(lives):
        if lives.count(live) > 1:
            continue
        _, first = np.unique(combos[:, list(live)], axis=0, return_index=True)
        first = np.sort(first)
        found = carrying_normals(selection, counts, live, combos[first])
        if found is None:
            continue
        starts, index = found
        out[live] = (first, [carrying_triangles(bips[c].pieces[s] if piecewise else bips[c],
                                                dirs[index[starts[i]:starts[i + 1]]], slack, tol)
                             for i, c in enumerate(first)])
    return out or None


def piece_slack(controls, tol: Tolerance) -> np.ndarray:
    """(K,) float: per control, how far its pieces may stand off its surface: the room
    :func:`bipcad.exact.select.combinations.touching` gives a piece's face in a control's face."""
    return np.array([face_room(c, tol) for c in controls])


def covered(meshes, planes, carrying_tris, margin: float, enough: int | None = None) -> np.ndarray:
    """Which operands have every carrying triangle strictly inside one other operand
    (by ``margin``): those triangles are then inside ``S(t)``, off its boundary, and the
    operand can be left out of the frame's union (module docstring). (Cutting the
    triangles that no one operand holds in four, and four again, left 84 and 85 of the
    bench's 450 star operands out instead of 72, for three and eight times the time.)

    Parameters
    ----------
    meshes : list of ((V, 3) float, (T, 3) int)
        The operands' frames.
    planes : list of ((F, 3) float, (F,) float)
        Each operand as half-spaces ``N x <= d``.
    carrying_tris : list of (k,) int
        Each operand's carrying triangles (indices into its frame's triangles).
    margin : float
    enough : int, optional
        Stop as soon as this many operands are known to be covered (after the nearest
        operands are tried), with only those marked: enough for a yes-or-no decision.

    Returns
    -------
    (n,) bool
    """
    from scipy.spatial import cKDTree

    n = len(meshes)
    lo = np.array([v.min(axis=0) for v, _ in meshes])
    hi = np.array([v.max(axis=0) for v, _ in meshes])
    corners = np.concatenate([v[t[c]] for (v, t), c in zip(meshes, carrying_tris)])  # (M, 3, 3)
    owner = np.repeat(np.arange(n), [len(c) for c in carrying_tris])
    # first against the operands whose centres are nearest (most held triangles are found
    # there), then, one open triangle per undecided operand at a time, against every
    # operand whose box holds its box: an operand with a triangle nothing holds is kept,
    # and its other triangles are not tested
    held = np.zeros(len(corners), dtype=bool)
    near = min(_NEAREST, n)
    if near > 1 and len(corners):
        _, holder = cKDTree(0.5 * (lo + hi)).query(corners.mean(axis=1), k=near)
        m, holder = np.repeat(np.arange(len(corners)), near), holder.ravel()
        mine = holder != owner[m]
        _mark(held, planes, corners, m[mine], holder[mine], margin)
    if enough is not None:
        known = np.bincount(owner, weights=~held, minlength=n) == 0
        if known.sum() >= enough:
            return known
    kept = np.zeros(n, dtype=bool)
    while True:
        todo = np.flatnonzero(~held & ~kept[owner])
        todo = todo[np.r_[True, owner[todo][1:] != owner[todo][:-1]]] if len(todo) else todo  # first open per operand
        if len(todo) == 0:
            return ~kept
        m, holder = _box_pairs(lo, hi, corners[todo].min(axis=1), corners[todo].max(axis=1), owner[todo])
        _mark(held, planes, corners, todo[m], holder, margin)
        kept[owner[todo[~held[todo]]]] = True


def _mark(inside: np.ndarray, planes, corners: np.ndarray, m: np.ndarray, holder: np.ndarray, margin: float):
    """Set ``inside[m[p]]`` where operand ``holder[p]`` holds triangle ``m[p]``: centroid,
    then corners."""
    ok = _inside(planes, holder, corners[m].mean(axis=1)[:, None, :], margin)
    m, holder = m[ok], holder[ok]
    ok = _inside(planes, holder, corners[m], margin)
    inside[m[ok]] = True


def _box_pairs(lo, hi, tlo, thi, owner) -> tuple[np.ndarray, np.ndarray]:
    """(triangle, operand) pairs where the operand's box holds the triangle's box,
    the triangle's own operand left out."""
    ms, ls = [], []
    step = max(1, 4_000_000 // max(len(lo), 1))
    for s in range(0, len(tlo), step):
        a, b = tlo[s:s + step], thi[s:s + step]
        box = lo[None, :, 0] <= a[:, None, 0]
        for k in range(3):
            if k:
                box &= lo[None, :, k] <= a[:, None, k]
            box &= hi[None, :, k] >= b[:, None, k]
        box[np.arange(box.shape[0]), owner[s:s + step]] = False
        m, ll = np.nonzero(box)
        ms.append(m + s)
        ls.append(ll)
    return np.concatenate(ms), np.concatenate(ls)


def _inside(planes, holder: np.ndarray, points: np.ndarray, margin: float) -> np.ndarray:
    """(P,) bool: whether the points of each pair, ``points[p]`` ((P, c, 3)), all lie in
    operand ``holder[p]`` by ``margin``; pairs taken operand by operand."""
    ok = np.zeros(len(holder), dtype=bool)
    order = np.argsort(holder, kind="stable")
    cuts = np.flatnonzero(np.diff(holder[order])) + 1
    for grp in np.split(order, cuts) if len(order) else []:
        nk, dk = planes[holder[grp[0]]]
        h = points[grp] @ nk.T - dk  # (g, c, F)
        ok[grp] = h.max(axis=(1, 2)) < -margin
    return ok


def planes_of(bip, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(normals (F, 3), offsets (F,)): a convex BIP's frame ``vertices`` (at an interior
    weight, indexed as its structure's tuples) as half-spaces ``N x <= d``."""
    s = bip.structure
    return s.normals, np.einsum("ij,ij->i", s.normals, vertices[s.loops[s.offsets[:-1]]])
