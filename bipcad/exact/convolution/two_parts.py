"""Frames of a morph between two non-convex parts, from their reduced convolution.

``S(t) = w_a A + w_b B``. No convex decomposition of either part is needed (their
pieces follow the tessellation: hundreds each, and their combinations multiply):

- Every boundary point of ``S(t)`` lies on a face of the reduced convolution
  (:mod:`bipcad.exact.convolution.pair_features`): a triangle of one part plus a locally extreme
  vertex or ridge of the other, two convex edges, or two parallel flat faces.
- Each such face lies in an operand with volume that lies in ``S(t)``: the sum of two
  triangles (one holding each feature), or for parallel faces the sum of a convex piece
  of one and a pyramid under a convex piece of the other
  (:mod:`bipcad.exact.convolution.pair_slabs`).
- So the union ``U`` of the operands and of ``w_a A + w_b b`` and ``w_a a + w_b B``
  (``a``, ``b`` vertices of the parts) lies in ``S(t)`` and holds its boundary; each cell
  of the complement of ``U`` lies in ``S(t)`` or outside it as a whole, and one
  membership test each decides it (:mod:`bipcad.exact.union.cells`).

The operands are sums of two convex polytopes, so their structure is the same at every
pair of positive weights: built once (qhull at a generic weight), a frame is one matrix
product and manifold3d's union. The cost follows the pairs of features that can meet
on the boundary, not the product of the parts' pieces.
"""
from __future__ import annotations

import time

import numpy as np

from bipcad.core.tolerance import TOL, Tolerance
from bipcad.exact.convolution.one_part import Frame, _Whole
from bipcad.exact.faces.operands import Topology
from bipcad.exact.convolution.triangle_operands import newell, sum_hulls
from bipcad.minkowski.bip import _GENERIC_FRACTIONS
from bipcad.minkowski.construct import Structure
from bipcad.minkowski.hull import _facet_loops
from bipcad.exact.convolution.pair_features import Side, parallel_faces, triangle_pairs
from bipcad.exact.convolution.pair_slabs import slab_operands
from bipcad.exact.faces.survivors import Survivors

__all__ = ["PairConvolution"]


class _Faces:
    """Some faces of the operands, as :meth:`Convolution._carrying` reads them: their
    loops and normals, and as ``sum_of`` each face's triangle of one part."""

    def __init__(self, face, sub, triangle):
        sizes = np.diff(face.offsets)[sub]
        starts = face.offsets[sub]
        rows = np.repeat(np.arange(len(sub)), sizes)
        local = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
        self.loops = face.loops[starts[rows] + local]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.normals = face.normals[sub]
        self.sum_of = triangle


class PairConvolution:
    """The frames of ``w_a A + w_b B`` for two non-convex controls.

    Parameters
    ----------
    controls : list of two Polyhedron
    basis
    tolerance : Tolerance

    Attributes
    ----------
    counts : dict
        The sizes of the route: feature pairs, triangle pairs, parallel faces, slab
        operands, operands, and those of no volume left out.
    build_seconds : float
    """

    def __init__(self, controls, basis, tolerance: Tolerance = TOL):
        self.controls = controls
        self.basis = basis
        self.tolerance = Tolerance.loosest(tolerance, *(c.tolerance for c in controls))
        self.build_seconds = 0.0
        self.counts: dict = {}
        self._topology = None
        self._carrying = None
        self._n_ops = 0
        self.surplus = 0  # the regions the last frame from faces took out (inside S(t))

    def __str__(self) -> str:
        return f"two non-convex controls: {self._n_ops} operands from their reduced convolution"

    @staticmethod
    def applies(controls) -> bool:
        """Whether there are exactly two controls, neither convex."""
        return len(controls) == 2 and not any(c.is_convex for c in controls)

    def prepare(self) -> bool:
        """Build the operands now; False where a parallel face has no room for a slab
        under it (the route then does not apply)."""
        if self._topology is not None:
            return True
        start = time.perf_counter()
        a, b = Side(self.controls[0]), Side(self.controls[1])
        pairs, counts = triangle_pairs(a, b)
        faces = parallel_faces(a, b)
        slabs = slab_operands(a, b, faces)
        if slabs is None:
            return False
        pa = [a.X[a.T[f]] for f in pairs[:, 0]] + slabs[0]
        pb = [b.X[b.T[g]] for g in pairs[:, 1]] + slabs[1]
        self.counts = dict(counts, parallel_faces=len(faces), slabs=len(slabs[0]))
        t0 = _GENERIC_FRACTIONS[0]
        tags, points, tri, eqs, owner, sizes, flat = sum_hulls(pa, pb, 1.0 - t0, t0)
        kept = np.flatnonzero(~flat)
        self.counts.update(operands=len(kept), flat=int(flat.sum()))
        face = _facet_loops(points, tri, eqs, owner)
        face.normals = newell(points, face.loops, face.offsets)
        self._topology = _topology(face, tags, sizes, [pa[k] for k in kept], [pb[k] for k in kept])
        self._n_ops = len(kept)
        top = np.concatenate([np.zeros((len(pairs), 3)), slabs[2]])[kept]
        self._carrying = self._carrying_of(face, tags, np.where(kept < len(pairs), kept, -1), pairs, top)
        self.build_seconds += time.perf_counter() - start
        return True

    def _carrying_of(self, face, tags, pair_of, pairs, top) -> np.ndarray:
        """(n,) int: the operands' triangles that can carry the boundary: on a face whose
        feature of each part is locally extreme at its normal (a pair of triangles' sum),
        or the top of a slab (``top``: its normal; ``pair_of`` -1)."""
        from bipcad.exact.convolution.one_part import Convolution

        op = face.sum_of
        out = np.zeros(len(op), dtype=bool)
        sub = np.flatnonzero(pair_of[op] >= 0)
        if len(sub):
            ok = np.ones(len(sub), dtype=bool)
            for k, part in enumerate(self.controls):
                side = Convolution.__new__(Convolution)  # its feature tests, for one part
                side._A = part
                side._prepare_a()
                f = _Faces(face, sub, pairs[pair_of[op[sub]], k])
                ok &= side._carrying(f, np.stack([tags[:, k], tags[:, k]], axis=1), None)
            out[sub] = ok
        slab = np.flatnonzero(pair_of[op] < 0)
        out[slab] = np.einsum("ij,ij->i", face.normals[slab], top[op[slab]]) > 1 - 1e-9
        return np.flatnonzero(out[self._topology.triangle_face])

    def frame_arrays(self, w: np.ndarray) -> Frame:
        """The frame at weights ``w`` (2,): from the operands' carrying faces where they
        close; else the union of the operands whose carrying faces kept a region (the
        others lie inside the rest) and of the two parts each moved by a point of the
        other, checked at sample points (:meth:`_union_frame`). Either way the cells the
        result leaves out are tested and filled; the frame depends on ``w`` alone."""
        w = np.asarray(w, dtype=float)
        live = np.flatnonzero(w != 0)
        if len(live) == 1:
            k = int(live[0])
            part = self.controls[k]
            return Frame(w[k] * part.vertices, part.triangles.copy(), "control", 1, 0, 0)
        if not self.prepare():
            raise RuntimeError("PairConvolution.frame_arrays: the route does not apply (prepare() was False)")
        out, survivors = self._from_faces(w)
        if out is not None:
            v, tri, filled, unsure = out
            return Frame(v, tri, "pair-faces", self._n_ops, filled, unsure)
        return self._union_frame(w, survivors)

    def _membership(self):
        A, B = self.controls
        return [[_Whole(A.vertices)], [_Whole(B.vertices)]], [(A.vertices, A.triangles), (B.vertices, B.triangles)]

    def _from_faces(self, w: np.ndarray):
        """(the frame from faces or None, the operands whose carrying faces kept a region:
        (k,) int, or None where no region was left)."""
        from bipcad.exact.union.frame import with_cells
        from bipcad.exact.faces.operands import Operands
        from bipcad.exact.faces.boundary import boundary_of

        ops = Operands(self._topology, self._topology.vertices(w))
        keep = _OnBoundary(self._membership()[1], w, ops)
        defects: list = []
        out = boundary_of(ops, self._carrying, several=True, keep=keep, defects=defects)
        self.surplus = keep.dropped
        if out is not None:
            return with_cells(*out, *self._membership(), w), keep.survivors.held
        return None, keep.survivors.needed(defects)

    def _union_frame(self, w: np.ndarray, operands: np.ndarray | None = None) -> Frame:
        """The union of ``operands`` (default: all) and of the parts each moved by a point of
        the other, its cells filled. A union of some operands holds the boundary of
        ``S(t)`` where the faces that kept a region met (an operand whose carrying faces
        all lie inside others adds nothing to it but cells, which are filled); where a
        seam between those faces was missed, a cell could reach through it to the
        outside, so that union is taken only if it agrees with the exact membership test
        at sample points across the box of ``S(t)``, else the union of all operands is."""
        from bipcad.exact.union.frame import agrees, union_and_cells

        A, B = self.controls
        topo = self._topology
        every = operands is None
        index = np.arange(len(topo)) if every else operands
        verts = topo.vertices(w)
        meshes = topo.meshes(verts, index)
        meshes.append((w[0] * A.vertices + w[1] * B.vertices[0], A.triangles))
        meshes.append((w[0] * A.vertices[0] + w[1] * B.vertices, B.triangles))
        v, tri, filled, unsure = union_and_cells(meshes, [], *self._membership(), w, passes=4)
        if not every and not agrees(v, tri, self._membership()[1], w):
            return self._union_frame(w)
        return Frame(v, tri, "pair-union", len(index) + 2, filled, unsure)

class _OnBoundary:
    """``keep(planes, region)`` for :func:`bipcad.exact.faces.boundary.boundary_of`: the
    regions less their parts whose outer side lies in ``S(t)``. The reduced convolution
    has faces inside the sum (the AGRELs' surplus, hidden inside), and the operands,
    thin sums along it, do not cover all of them as a convex control's operands do;
    such a part lies whole on one side of ``S(t)``'s boundary (it changes only where an
    operand's section cut the region), so one membership test a connected part decides
    it (Behar and Lien's filter of the convolution's facets).

    Attributes
    ----------
    dropped, tested : int
    """

    def __init__(self, wholes, w, ops):
        from bipcad.exact.union.membership import Membership

        self.step = _STEP * ops.diag
        self.member = Membership(None, wholes, w, ops.centre, 1e-3 * self.step)
        self.dropped = self.tested = 0
        self.survivors = Survivors()

    def __call__(self, planes, region):
        import manifold3d as m3d

        parts = region.decompose()
        points = np.array([_inner_point(p) for p in parts])
        if not len(points):
            return region
        g, x = planes.from_canvas(points)
        inside = self.member(x + self.step * planes.normals[g])
        self.tested, self.dropped = len(parts), int(inside.sum())
        kept = [p for p, y in zip(parts, inside) if not y]
        self.survivors.note(planes, [np.asarray(q) for p in kept for q in p.to_polygons()])
        return m3d.CrossSection.batch_boolean(kept, m3d.OpType.Add) if kept else m3d.CrossSection()


def _inner_point(part) -> np.ndarray:
    """(2,) float: a point inside a region (the centre of its largest triangle)."""
    import manifold3d as m3d

    polys = [np.asarray(p) for p in part.to_polygons()]
    xy = np.concatenate(polys)
    tri = np.asarray(m3d.triangulate(polys))
    p = xy[tri]
    area = np.abs((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))
    return p[int(np.argmax(area))].mean(axis=0)


_STEP = 1e-6  # of the diagonal: the membership test's point off a region, on its outer side


def _topology(face, tags, sizes, pa: list, pb: list) -> Topology:
    """The operands' :class:`Topology`: their faces as loops, triangles as strips, and
    each vertex's point of each part (a frame's vertices: ``w_a`` times one plus ``w_b``
    times the other)."""
    whole = Structure(tags, face.loops, face.offsets, face.normals, closed=False, zigzag=face.zigzag)
    otri, oface = whole.triangles()
    cp = np.zeros((2, len(tags), 3))
    starts = np.concatenate([[0], np.cumsum(sizes)])
    for k in range(len(pa)):
        s = slice(starts[k], starts[k + 1])
        cp[0, s] = pa[k][tags[s, 0]]
        cp[1, s] = pb[k][tags[s, 1]]
    n = len(pa)
    topo = Topology(sizes, otri, np.bincount(face.sum_of[oface], minlength=n), face.normals, face.loops,
                    np.diff(face.offsets), np.bincount(face.sum_of, minlength=n), cp)
    topo.triangle_face, topo.declared = oface, face.normals
    return topo
