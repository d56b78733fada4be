"""Which operands a frame that did not close from faces still needs.

A faces attempt (:func:`bipcad.exact.faces.boundary.boundary_of`) leaves, in each plane,
the regions of the carrying faces that no other operand covers: in exact arithmetic
the boundary of ``S(t)``. An operand none of whose carrying faces kept a region lies
inside the others as far as that boundary goes, so the union of the rest still holds
it; its cells are filled as any union's are (:mod:`bipcad.exact.union.frame`). Where the
regions do not close, rounding cut a hole or left a seam: the operands round it are
taken too. The union of these is checked at sample points by the caller
(:func:`bipcad.exact.union.frame.agrees`) before it is used.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Survivors", "holding", "round_defects"]


class Survivors:
    """``keep(planes, region)`` for :func:`~bipcad.exact.faces.boundary.boundary_of` that
    keeps every region and notes the operands holding them (:func:`holding`).

    Attributes
    ----------
    planes : bipcad.exact.faces.boundary.Planes or None
    held : (k,) int or None
        None where the attempt left no region to note (no plane, or every region cut).
    """

    def __init__(self):
        self.planes = self.held = None

    def __call__(self, planes, region):
        self.note(planes, [np.asarray(p) for p in region.to_polygons()])
        return region

    def note(self, planes, loops: list) -> None:
        """Note the operands holding ``loops`` ((n, 2) float canvas polygons)."""
        self.planes, self.held = planes, holding(planes, loops)

    def needed(self, defects: list) -> np.ndarray | None:
        """(k,) int: the operands a union needs after a faces attempt that did not close,
        ``defects`` what :func:`~bipcad.exact.faces.regions.closed_mesh` appended; None
        where nothing says where the regions failed (then every operand is needed)."""
        if self.held is None or not defects or not len(defects[0]):
            return None
        return np.union1d(self.held, round_defects(self.planes, defects[0]))


def holding(planes, loops: list) -> np.ndarray:
    """(k,) int: the operands with a carrying triangle whose box on the canvas meets the
    box of one of ``loops``: every operand that may hold a piece of the regions, and
    some more (a plane's band on the canvas holds only its own triangles)."""
    if not loops:
        return np.zeros(0, dtype=np.int64)
    boxes = np.array([np.r_[p.min(axis=0), p.max(axis=0)] for p in loops])
    tb = planes.triangle_boxes
    order = np.argsort(tb[:, 1], kind="stable")
    low = tb[order, 1]
    reach = float((tb[:, 3] - tb[:, 1]).max()) if len(tb) else 0.0
    hit = np.zeros(len(tb), dtype=bool)
    for b in boxes:  # the triangles whose lower edge lies in [b.y0 - reach, b.y1]
        rows = order[np.searchsorted(low, b[1] - reach):np.searchsorted(low, b[3], side="right")]
        t = tb[rows]
        hit[rows[(t[:, 0] <= b[2]) & (t[:, 2] >= b[0]) & (t[:, 3] >= b[1])]] = True
    return np.unique(planes.owner[hit])


def round_defects(planes, edges: np.ndarray) -> np.ndarray:
    """(k,) int: the operands with a carrying triangle whose box meets the box of a chain
    of ``edges`` ((m, 2, 3) float, the ends of the edges that did not pair up, about the
    operands' centre): a hole in the regions lies inside the box of the edges round it."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    ends, label = np.unique(edges.reshape(-1, 3), axis=0, return_inverse=True)
    label = label.reshape(-1, 2)
    m = len(ends)
    _, chain = connected_components(coo_matrix((np.ones(len(label)), (label[:, 0], label[:, 1])), shape=(m, m)),
                                    directed=False)
    count = int(chain.max()) + 1
    lo, hi = np.full((count, 3), np.inf), np.full((count, 3), -np.inf)
    np.minimum.at(lo, chain, ends)
    np.maximum.at(hi, chain, ends)
    pad = 1e-6 * float(np.linalg.norm(np.ptp(planes.points.reshape(-1, 3), axis=0)))
    tlo, thi = planes.points.min(axis=1), planes.points.max(axis=1)
    hit = np.zeros(len(tlo), dtype=bool)
    for a, b in zip(lo - pad, hi + pad):
        hit |= np.all((tlo <= b) & (thi >= a), axis=1)
    return np.unique(planes.owner[hit])
