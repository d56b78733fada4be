"""A frame of a pruned :class:`~bipcad.exact.exact_bip.ExactBIP`: the union of its kept
combinations and plateau slabs, the cells that union leaves out of ``S(t)`` filled
(:mod:`bipcad.exact.union.cells`), and what rounding leaves of no volume taken away.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.manifold import from_manifold, to_manifold
from bipcad.exact.union.cells import complement_cells, fill_cells, shells
from bipcad.exact.union.membership import Membership
from bipcad.exact.union.sheets import drop_sheets, drop_walls

__all__ = ["union_and_cells", "with_cells", "agrees"]


def union_and_cells(meshes, plateaus, pieces, wholes, w, passes: int = 1):
    """The union of the kept combinations and of each plateau's slab, with the cells it
    leaves out that lie in ``S(t)`` added (:mod:`bipcad.exact.union.cells`).

    Parameters
    ----------
    meshes : list of ((V, 3) float, (T, 3) int)
        The frames of the kept combinations' convex BIPs.
    plateaus : list of bipcad.exact.select.combinations.Plateau
    pieces : list of list of convex Polyhedron
    wholes : list of ((V, 3) float, (T, 3) int) or None
        Each control as one mesh.
    w : (K,) float
        The weights of the frame.
    passes : int
        How many times the cells are looked for: operands that meet along an edge only
        (:mod:`bipcad.exact.convolution.two_parts`'s) leave cells that manifold3d joins
        across that edge, and a cell inside a cell shows only once the outer one is
        filled; a pass that fills nothing ends the search.

    Returns
    -------
    vertices : (V, 3) float
    triangles : (T, 3) int
    filled : int
        The cells added.
    unsure : int
        The cells left out because no test point fits in them (thinner than the test
        depth, about 1e-6 of the frame's diagonal, everywhere near their largest faces).
    """
    import manifold3d as m3d

    lo = np.min([np.asarray(v).min(axis=0) for v, _ in meshes], axis=0)
    hi = np.max([np.asarray(v).max(axis=0) for v, _ in meshes], axis=0)
    # S(t)'s own box, from the supports (a plateau's far side may be missing from the union)
    slo = sum(wk * np.min([p.vertices.min(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    shi = sum(wk * np.max([p.vertices.max(axis=0) for p in ps], axis=0) for wk, ps in zip(w, pieces) if wk != 0)
    lo, hi = np.minimum(lo, slo), np.maximum(hi, shi)
    centre = 0.5 * (lo + hi)
    diag = float(np.linalg.norm(hi - lo))
    solids = [to_manifold(np.asarray(v) - centre, t) for v, t in meshes]
    solids += _slabs(plateaus, w, centre)
    union = m3d.Manifold.batch_boolean(solids, m3d.OpType.Add)
    tiny = 1e-12 * diag ** 3
    uv, ut = from_manifold(union)
    labels = shells(uv, ut)
    filled = unsure = 0
    for _ in range(passes):
        if not np.any(labels[1] < -tiny):  # cavities: each is in S(t) or not, one test each
            break
        uv, ut, labels, more, unsure = _cells_filled(union, uv, ut, labels, lo - centre, hi - centre, tiny,
                                                     (pieces, wholes, w, centre))
        filled += more
        if not more:
            break
        union = to_manifold(uv, ut)
    v, tri = _without_slivers(uv, ut, tiny, diag, labels)
    return v + centre, tri, filled, unsure


def with_cells(v: np.ndarray, tri: np.ndarray, pieces, wholes, w):
    """A frame built from faces (:mod:`bipcad.exact.faces.boundary`), the boundary of a
    union of operands of several shells, with the cells it leaves out that lie in
    ``S(t)`` added, as :func:`union_and_cells` adds them to its union: each cavity is
    in ``S(t)`` or not as a whole (its walls lie on the union's boundary, which holds
    that of ``S(t)``), one test each. A single shell is returned as it is.

    Returns
    -------
    (vertices (V, 3) float, triangles (T, 3) int, filled int, unsure int) or None
        None where manifold3d refuses the shells as one solid (shells that touch at
        a vertex): the caller then takes the union of the operands.
    """
    from bipcad.core.errors import BipcadError
    from bipcad.core.manifold import to_manifold

    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    tiny = 1e-12 * float(np.linalg.norm(hi - lo)) ** 3
    labels = shells(v - centre, tri)
    if not np.any(labels[1] < -tiny):
        return v, tri, 0, 0
    try:
        union = to_manifold(v - centre, tri)
    except BipcadError:  # an internal mesh, not the user's: the union route builds this frame instead
        return None
    uv, ut, labels, filled, unsure = _cells_filled(union, v - centre, tri, labels, lo - centre, hi - centre, tiny,
                                                   (pieces, wholes, w, centre))
    uv, ut = _without_slivers(uv, ut, tiny, float(np.linalg.norm(hi - lo)), labels)
    return uv + centre, ut, filled, unsure


def agrees(v: np.ndarray, tri: np.ndarray, wholes, w) -> bool:
    """Whether the solid ``(v, tri)`` holds exactly those of ``_SAMPLES`` points spread over
    the box of ``S(t) = w_0 P_0 + w_1 P_1`` (the same at every call: a fixed seed) that lie
    in ``S(t)`` by the exact membership test: the check on a union of some operands only
    (:mod:`bipcad.exact.faces.survivors`), whose failure, a cell open to the outside
    through a seam the faces missed, would leave out most of the solid's inside.

    Parameters
    ----------
    v, tri : (V, 3) float, (T, 3) int
    wholes : list of two ((n, 3) float, (m, 3) int)
        ``P_0`` and ``P_1``, each as one mesh.
    w : (2,) float
    """
    from bipcad.core.triangles import winding_numbers

    lo = sum(wk * np.asarray(p).min(axis=0) for wk, (p, _) in zip(w, wholes))
    hi = sum(wk * np.asarray(p).max(axis=0) for wk, (p, _) in zip(w, wholes))
    member = Membership(None, wholes, w, np.zeros(3), 1e-9 * float(np.linalg.norm(hi - lo)))
    points = lo + np.random.default_rng(0).random((_SAMPLES, 3)) * (hi - lo)
    return bool(np.array_equal(winding_numbers(v, tri, points) > 0.5, member(points)))


def _cells_filled(union, uv, ut, labels, lo, hi, tiny, member_of):
    """(vertices, triangles, shell labels, filled, unsure): the solid ``union`` (whose
    mesh is ``uv``, ``ut``, labelled ``labels``, in the box ``lo``, ``hi``) with the
    cells of its complement that lie in ``S(t)`` added; ``member_of``: the arguments of
    :class:`~bipcad.exact.union.membership.Membership` but its overlap."""
    diag = float(np.linalg.norm(hi - lo))
    margin = 0.02 * diag
    cells, _ = complement_cells(union, lo - margin, hi + margin, tiny)
    if not cells:
        return uv, ut, labels, 0, 0
    depth = _DEPTH * diag
    union, filled, unsure = fill_cells(union, cells, Membership(*member_of, 1e-3 * depth), depth)
    if filled:
        uv, ut = from_manifold(union)
        labels = shells(uv, ut)
    return uv, ut, labels, filled, unsure


def _without_slivers(v: np.ndarray, tri: np.ndarray, tiny: float, diag: float,
                     labels: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The union less what rounding leaves of no volume: shells of less than ``tiny``
    (flat tetrahedra where bodies meet along a face or an edge), cavities thinner on
    average than a cell's test point needs (cracks between operands whose faces touch:
    their two sides, triangulated apart, enclose a rounding's volume; no test point fits
    in them, and filled or not they are the same solid within that depth, while their
    walls would lie far inside it) and pairs of a triangle and its reverse (walls of no
    thickness). ``labels``: :func:`~bipcad.exact.union.cells.shells` of the mesh, as the caller
    has them."""
    shell, vol = labels
    p = v[tri]
    area = np.bincount(shell, weights=0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1),
                       minlength=len(vol))
    crack = (vol < 0) & (2.0 * np.abs(vol) <= _DEPTH * diag * area)  # mean thickness: volume over half the area
    keep = np.isin(shell, np.flatnonzero((np.abs(vol) > tiny) & ~crack)) & ~_nested(v, tri, shell, vol, tiny)
    n = len(tri)
    tri = drop_walls(v, tri[keep])
    sheetless = drop_sheets(v, tri, diag)
    # where the walls' two sides are cut into triangles that do not match (a crack between
    # operands whose faces round apart), taking them out would open the solid: they stay
    tri = sheetless if _closed(sheetless) else tri
    if len(tri) == n:
        return v, tri
    used = np.unique(tri)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[tri]


def _nested(v: np.ndarray, tri: np.ndarray, shell: np.ndarray, vol: np.ndarray, tiny: float) -> np.ndarray:
    """(T,) bool: the triangles of bodies that lie inside the others' solid (a point of
    theirs has winding number one or more against the rest): a cell filled round an
    island of the union, whose own surface the Boolean kept, covers it twice."""
    from bipcad.core.triangles import winding_numbers

    out = np.zeros(len(tri), dtype=bool)
    bodies = np.flatnonzero(vol > tiny)
    if len(bodies) < 2:
        return out
    for s in bodies:
        mine = shell == s
        x = v[tri[np.flatnonzero(mine)[0]]].mean(axis=0)
        if winding_numbers(v, tri[~mine], x[None])[0] > 0.5:
            out |= mine
    return out


def _closed(tri: np.ndarray) -> bool:
    """Whether every directed edge of ``tri`` has its reverse, once."""
    he = np.stack([tri, np.roll(tri, -1, axis=1)], axis=-1).reshape(-1, 2)
    n = int(tri.max()) + 1 if len(tri) else 0
    code = np.sort(he[:, 0] * n + he[:, 1])
    back = np.sort(he[:, 1] * n + he[:, 0])
    return bool(np.array_equal(code, back)) and len(np.unique(code)) == len(code)


def _slabs(plateaus, w, centre) -> list:
    """Each plateau's slab ``R(t) x [c - depth, c]`` about ``centre``: the region (a 2D
    union of convex polygons) extruded down by the depth its curtains keep inside
    ``S(t)`` (:meth:`bipcad.exact.select.combinations.Plateau.slab_depth`), so the slab lies in ``S(t)``
    and covers the region with volume (a union that met the plane along edges only
    would leave cells touching there)."""
    slabs = [p.slab(w, centre) for p in plateaus]
    return [s for s in slabs if s is not None]


_SAMPLES = 128  # points a union of some operands is checked at
_DEPTH = 1e-6  # membership test points lie at least this far (times the frame's diagonal) inside a cell
