"""Frames of a morph with one non-convex control, from the convolution of its facets.

Where one live control ``A`` is not convex and the others are, ``S(t) = w_a A + K(t)``
with ``K(t)`` the (convex) sum of the convex ones. No decomposition of ``A`` is needed:

- Every boundary point of ``S(t)`` is ``x + k`` with ``x`` on a feature ``phi`` of
  ``A`` (a triangle, an edge, a vertex) and ``k`` on the feature of ``K`` extreme at
  a normal ``n`` that is locally extreme for ``A`` at ``phi`` (``n`` in ``A``'s normal
  cone there: the AGREL candidates of the paper, docs/design.md section 5).
- So with, per triangle ``f`` of ``A``, the operand ``O_f = f + K_f``, where ``K_f``
  is the hull of the vertices of ``K`` extreme at some normal near ``f`` (their
  normal cones meet a cap holding every normal of the triangles round ``f``'s
  corners, and the one extreme at ``-n_f`` so that ``O_f`` has volume), the union
  ``U`` of the operands lies in ``S(t)`` (each ``O_f`` lies in ``f + K``) and holds
  its boundary. Each cell of the complement of ``U`` then lies in ``S(t)`` or out of
  it as a whole: one membership test each (:mod:`bipcad.exact.union.cells`).

The operands are convex with fixed structure over a knot span (a sum of convex
polytopes has the same faces at every interior weight), so they are built once per
span, and a frame is one matrix product and the boundary of their union from their
carrying faces (:mod:`bipcad.exact.faces.boundary`); the faces that can carry it are
those whose feature of ``A`` has the face's normal in its normal cone. Where those
faces do not close, the frame is the manifold3d union of the operands and of
``w_a A`` moved by a point of ``K(t)`` (which lies in ``S(t)``), its cells tested
the same way.

The cost follows the part's triangles (one small operand each), not a convex
decomposition's pieces.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from bipcad.core.polygons import diag_of
from bipcad.core.tolerance import TOL, Tolerance
from bipcad.exact.faces.operands import Operands, Topology, ragged
from bipcad.exact.convolution.triangle_operands import caps, first_copies, hulls, near, newell, supports

__all__ = ["Convolution", "Frame"]

_EXACTLY_FLAT = 1e-12  # of the diagonal: a face whose corners lie this near its plane is flat to float64's rounding


class _Whole:
    """A mesh with ``vertices``, as the frame's box reads a piece."""

    def __init__(self, vertices):
        self.vertices = np.asarray(vertices, dtype=float)


@dataclass(frozen=True)
class Frame:
    """One frame of a :class:`Convolution`.

    Attributes
    ----------
    vertices : (V, 3) float
    triangles : (T, 3) int
    method : str
        ``"convolution"`` (the boundary from the operands' carrying faces),
        ``"convolution-union"`` (manifold3d's union of the operands and of ``w_a A``),
        or ``"convex"`` (the convex controls alone have weight).
    operands : int
    filled, unsure : int
        The cells filled (they lie in ``S(t)``), and those too thin for a test point.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    method: str
    operands: int
    filled: int
    unsure: int


def _all_below(X: np.ndarray, others: np.ndarray, start: np.ndarray, stop: np.ndarray, at: np.ndarray,
               normals: np.ndarray, lin: float):
    """(below (n,) bool, rows, idx): whether every point ``X[others[start[i]:stop[i]]]``
    lies on the inner side of the plane through ``X[at[i]]`` with normal ``normals[i]``
    (within ``lin``); ``rows`` and ``idx`` pair each tested entry with its ``i``."""
    rows, local = ragged(stop - start)
    idx = start[rows] + local
    h = np.einsum("ij,ij->i", X[others[idx]] - X[at[rows]], normals[rows])
    bad = np.zeros(len(at), dtype=bool)
    np.logical_or.at(bad, rows, h > lin)
    return ~bad, rows, idx


def _corner_bits(face, tags) -> np.ndarray:
    """(P,) int: per operand face, which corners of its triangle of ``A`` it takes (bits 0-2)."""
    sizes = np.diff(face.offsets)
    bits = np.zeros(len(sizes), dtype=np.int64)
    np.bitwise_or.at(bits, np.repeat(np.arange(len(sizes)), sizes), 1 << tags[face.loops, 0])
    return bits


def _corner_count(face, tags) -> np.ndarray:
    """(P,) int: how many corners of its triangle of ``A`` each operand face takes."""
    return np.array([0, 1, 1, 2, 1, 2, 2, 3])[_corner_bits(face, tags)]


class _Span:
    """The operands of one knot span: their topology, carrying triangles, and K's mesh."""

    def __init__(self, topology, carrying, k_points, k_triangles, n_ops):
        self.topology = topology
        self.carrying = carrying
        self.k_points = k_points  # (C, nK, 3): K's vertex of each convex live control
        self.k_triangles = k_triangles
        self.n_ops = n_ops


class Convolution:
    """The frames of ``w_a A + K(t)`` for one non-convex control ``A`` (index ``a``).

    Parameters
    ----------
    controls : list of Polyhedron
    a : int
        The non-convex control.
    basis
    tolerance : Tolerance
    """

    def __init__(self, controls, a: int, basis, tolerance: Tolerance = TOL):
        self.controls = controls
        self.a = a
        self.basis = basis
        self.tolerance = Tolerance.loosest(tolerance, *(c.tolerance for c in controls))
        self._spans: dict = {}
        self.build_seconds = 0.0
        A = controls[a]
        self._A = A
        self._prepare_a()

    def __str__(self) -> str:
        return f"control {self.a} not convex: {len(self._A.triangles)} operands, one per triangle"

    @staticmethod
    def applies(controls) -> int | None:
        """The index of the one non-convex control, or None."""
        bad = [i for i, c in enumerate(controls) if not c.is_convex]
        return bad[0] if len(bad) == 1 else None

    # ------------------------------------------------------------------ A
    def _prepare_a(self) -> None:
        A = self._A
        X, T = A.vertices, A.triangles
        n = A.face_normals[A.triangle_faces]  # each triangle's plane: its face's, exactly
        self._n = n
        m, nv = len(T), len(X)
        # per vertex: the caps of its triangles' normals, then per triangle the cap of its corners' caps
        owner = T.ravel()
        vc, vr = caps(np.repeat(n, 3, axis=0), owner, nv)
        tot = vc[T].sum(axis=1) + n
        length = np.linalg.norm(tot, axis=1)
        centre = tot / np.where(length > 1e-12, length, 1.0)[:, None]
        ang = np.arccos(np.clip(np.einsum("ijk,ik->ij", vc[T], centre), -1, 1)) + vr[T]
        radius = np.maximum(ang.max(axis=1), np.arccos(np.clip(np.einsum("ij,ij->i", n, centre), -1, 1)))
        radius[length <= 1e-12] = np.pi
        self._cap = (centre, radius)
        # each vertex's pseudo-normal (angle-weighted): a normal with every neighbour on its
        # inner side is extreme only if it also points out of the solid, not into a pit
        P = X[T]
        ang = np.zeros((m, 3))
        for k in range(3):
            a_, b_ = P[:, (k + 1) % 3] - P[:, k], P[:, (k + 2) % 3] - P[:, k]
            cosk = np.einsum("ij,ij->i", a_, b_) / np.maximum(np.linalg.norm(a_, axis=1) * np.linalg.norm(b_, axis=1),
                                                              1e-300)
            ang[:, k] = np.arccos(np.clip(cosk, -1, 1))
        pseudo = np.zeros((nv, 3))
        np.add.at(pseudo, T.ravel(), (ang[:, :, None] * n[:, None, :]).reshape(-1, 3))
        self._pseudo = pseudo
        # vertex neighbours (CSR) through the triangles' edges
        e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
        e = np.unique(np.concatenate([e, e[:, ::-1]]), axis=0)
        self._nbr_start = np.searchsorted(e[:, 0], np.arange(nv + 1))
        self._nbr = e[:, 1]
        # per directed edge (u, v) of a triangle, the third corner; both sides of an edge
        keys = np.concatenate([T[:, [0, 1, 2]], T[:, [1, 2, 0]], T[:, [2, 0, 1]]])
        etri = np.tile(np.arange(m), 3)
        self._edge_key = np.minimum(keys[:, 0], keys[:, 1]) * nv + np.maximum(keys[:, 0], keys[:, 1])
        self._edge_third = keys[:, 2]
        order = np.argsort(self._edge_key, kind="stable")
        self._edge_key, self._edge_third = self._edge_key[order], self._edge_third[order]
        self._edge_tri = etri[order]
        self._lin = A.tolerance.linear(X)
        # the flat faces of A whose corners lie in their plane but for float64's rounding: their
        # copies in the operands are given its plane (_declared_normals); a face flat only to a
        # 32-bit file's last bits is not (its copies, planes apart by that, were tried in one
        # plane: more frames failed to close, bench/bench_real.py)
        dev = np.abs(np.einsum("ijk,ik->ij", X[T], n) - A.face_offsets[A.triangle_faces][:, None]).max(axis=1)
        face_dev = np.zeros(len(A.face_normals))
        np.maximum.at(face_dev, A.triangle_faces, dev)
        self._flat = (face_dev <= _EXACTLY_FLAT * diag_of(X))[A.triangle_faces]

    # ------------------------------------------------------------------ spans
    def _generic(self, live: tuple) -> list[np.ndarray]:
        """The live controls' weights at the two generic fractions of the span where they are live
        (the whole domain where no span has exactly these: an end of a B-spline span)."""
        from bipcad.minkowski.bip import _GENERIC_FRACTIONS

        n = len(self.controls)
        spans = [s for s in self.basis.spans(n) if tuple(s.controls) == live]
        lo, hi = (spans[0].start, spans[0].stop) if spans else self.basis.domain(n)
        return [self.basis.weights(lo + f * (hi - lo), n)[list(live)] for f in _GENERIC_FRACTIONS]

    def _span_of(self, live: tuple):
        if live in self._spans:
            return self._spans[live]
        start = time.perf_counter()
        ws = self._generic(live)
        out = self._build_span(live, ws)
        self._spans[live] = out
        self.build_seconds += time.perf_counter() - start
        return out

    def _k_structure(self, convex: list[int], w0: np.ndarray, w1: np.ndarray):
        from bipcad.minkowski.gauss import GaussMap
        from bipcad.minkowski.hull import checked_hull_structure, hull_structure

        maps = [GaussMap.of(self.controls[c], known_convex=True) for c in convex]
        s = checked_hull_structure(maps, w0, w1, self.tolerance)
        if s is None:
            s = hull_structure(maps, w0)
        return s

    def _near_of(self, live: tuple, ws):
        """(K's structure, its control points (C, nK, 3), its vertices at ``ws[0]``, and per
        triangle of ``A`` the vertices of K near its normals) of the span of ``live``."""
        convex = [c for c in live if c != self.a]
        wc0 = np.array([ws[0][live.index(c)] for c in convex])
        wc1 = np.array([ws[1][live.index(c)] for c in convex])
        ks = self._k_structure(convex, wc0, wc1)
        k_points = np.stack([self.controls[c].vertices[ks.tuples[:, j]] for j, c in enumerate(convex)])
        kp0 = np.einsum("c,cvk->vk", wc0, k_points)
        # K's vertex cones: the normals of the faces round each vertex
        face_of = np.repeat(np.arange(ks.n_faces), np.diff(ks.offsets))
        kc, kr = caps(ks.normals[face_of], ks.loops, len(kp0))
        centre, radius = self._cap
        rows = near(centre, radius, kc, kr, np.argmax(-(self._n @ kp0.T), axis=1))
        return ks, k_points, kp0, rows

    def mean_near(self) -> float:
        """The mean count of K's vertices in an operand, over the spans' largest: the
        route's cost per triangle (a box: at most 8; the paper's Fig. 4, a sphere, a cone
        and a block: about 100)."""
        out = 0.0
        for span in self.basis.spans(len(self.controls)):
            live = tuple(int(k) for k in span.controls)
            if self.a in live and len(live) > 1:
                rows = self._near_of(live, self._generic(live))[3]
                out = max(out, float(np.mean([len(r) for r in rows])))
        return out

    def _build_span(self, live: tuple, ws):
        from bipcad.minkowski.hull import _facet_loops

        ia = live.index(self.a)
        convex = [c for c in live if c != self.a]
        ks, k_points, kp0, sel_rows = self._near_of(live, ws)
        nK = len(kp0)
        lin_k = self.tolerance.linear(kp0)
        A = self._A
        X, T, n = A.vertices, A.triangles, self._n
        wa = ws[0][ia]
        every = np.arange(nK)
        for _ in range(2):  # a second pass only where a carrying face's K part was not K's own
            tags, points, tri, eqs, owner, counts = hulls(wa * X[T], kp0, sel_rows)
            face = _facet_loops(points, tri, eqs, owner)
            vowner = np.repeat(np.arange(len(T)), counts)
            face.normals = newell(points, face.loops, face.offsets)
            carry_face = self._carrying(face, tags, vowner)
            # a face of K_f that is no face of K (K_f is cut short away from f's normals) must not carry
            kq = kp0[tags[face.loops[face.offsets[:-1]], 1]]
            faithful = np.einsum("ij,ij->i", face.normals, kq) >= supports(face.normals, kp0) - 4 * lin_k
            wrong = np.unique(face.sum_of[carry_face & ~faithful])
            if not len(wrong) or all(len(sel_rows[f]) == nK for f in wrong):
                break
            for f in wrong:
                sel_rows[f] = every
        carry_face &= faithful
        carry_face &= first_copies(face, T[vowner, tags[:, 0]] * nK + tags[:, 1])
        C = len(live)
        # the control points of each operand vertex: A's corner, and each convex control's
        cp = np.zeros((C, len(points), 3))
        cp[ia] = X[T[vowner, tags[:, 0]]]
        for j, c in enumerate(convex):
            cp[live.index(c)] = k_points[j][tags[:, 1]]
        from bipcad.minkowski.construct import Structure

        whole = Structure(tags, face.loops, face.offsets, face.normals, closed=False, zigzag=face.zigzag)
        otri, oface = whole.triangles()
        sizes = np.diff(face.offsets)
        tcounts = np.bincount(face.sum_of[oface], minlength=len(T))
        pcounts = np.bincount(face.sum_of, minlength=len(T))
        # faces and triangles come in the order of their sums (operand after operand)
        topology = Topology(counts, otri, tcounts, face.normals, face.loops, sizes, pcounts, cp)
        carrying = np.flatnonzero(carry_face[oface])
        # the planes the carrying triangles are grouped in: their faces' as the data gives them
        topology.declared, topology.triangle_face = self._declared_normals(face, tags, kp0), oface
        k_tri = ks.triangles()[0]
        return _Span(topology, carrying, k_points, k_tri, len(T))

    def _declared_normals(self, face, tags, kp0) -> np.ndarray:
        """(P, 3) float: each operand face's normal as the data gives it: K's face normal
        where K's part of the face is a face of K; else ``A``'s face normal where ``A``'s
        part is a whole triangle of a flat face; else the loop's own (Newell's). The copies
        of one face in several operands then have one normal to the last bit (Newell's
        sums over their loops differ in it), and fall in one plane (b3d-vase with a box:
        both frames then close, 0.36 s where the union took 3.9-5.2 s)."""
        out = face.normals.copy()  # Newell's, computed with the faces
        k_raw = newell(kp0[tags[:, 1]], face.loops, face.offsets, unit=False)
        k_len = np.linalg.norm(k_raw, axis=1)
        size = float(np.ptp(kp0, axis=0).max()) if len(kp0) else 0.0
        k_face = k_len > 1e-12 * size * size  # twice the K part's area: a polygon of K, not an edge or a point
        a_face = (_corner_count(face, tags) == 3) & self._flat[face.sum_of] & ~k_face
        out[a_face] = self._n[face.sum_of[a_face]]
        out[k_face] = k_raw[k_face] / k_len[k_face, None]
        return out

    def _carrying(self, face, tags, vowner) -> np.ndarray:
        """(P,) bool: faces of the operands whose feature of ``A`` has the face's normal
        in its normal cone (where ``A`` lies locally on the inner side of the face's plane)."""
        X, T = self._A.vertices, self._A.triangles
        nv = len(X)
        lin = self._lin
        bits = _corner_bits(face, tags)
        op = face.sum_of
        normal = face.normals
        count = np.array([0, 1, 1, 2, 1, 2, 2, 3])[bits]
        out = np.zeros(len(bits), dtype=bool)
        # a face of the triangle: the normal is the triangle's own
        tri_n = self._n[op]
        out[count == 3] = np.einsum("ij,ij->i", normal[count == 3], tri_n[count == 3]) > 1 - 1e-6
        # a vertex: every neighbour on the inner side
        one = np.flatnonzero(count == 1)
        corner_of = np.array([-1, 0, 1, -1, 2, -1, -1, -1])[bits[one]]
        v = T[op[one], corner_of]
        below, _, _ = _all_below(X, self._nbr, self._nbr_start[v], self._nbr_start[v + 1], v, normal[one], lin)
        out[one] = below & (np.einsum("ij,ij->i", normal[one], self._pseudo[v]) > 0)
        # an edge: both triangles' third corners on the inner side
        two = np.flatnonzero(count == 2)
        pair = {3: (0, 1), 6: (1, 2), 5: (2, 0)}
        ci = np.array([pair.get(b, (0, 0))[0] for b in bits[two]], dtype=np.int64)
        cj = np.array([pair.get(b, (0, 0))[1] for b in bits[two]], dtype=np.int64)
        u, w = T[op[two], ci], T[op[two], cj]
        key = np.minimum(u, w) * nv + np.maximum(u, w)
        lo = np.searchsorted(self._edge_key, key, side="left")
        hi = np.searchsorted(self._edge_key, key, side="right")
        below, rows, idx = _all_below(X, self._edge_third, lo, hi, u, normal[two], lin)
        # and it points out of the solid: towards the side of the two faces' normals, not into a groove
        side = np.zeros(len(two))
        np.add.at(side, rows, np.einsum("ij,ij->i", normal[two][rows], self._n[self._edge_tri[idx]]))
        out[two] = below & (side > 0)
        return out

    # ------------------------------------------------------------------ frames
    def prepare(self) -> None:
        """Build every knot span's operands now (where the non-convex control is live)."""
        for span in self.basis.spans(len(self.controls)):
            if self.a in span.controls and len(span.controls) > 1:
                self._span_of(tuple(int(k) for k in span.controls))

    def frame_arrays(self, w: np.ndarray) -> Frame:
        """The frame at weights ``w`` (one per control, at least two nonzero).

        From faces where they close; else the union of the operands whose carrying faces
        kept a region and of those round where the regions failed, checked at sample
        points, and of ``w_a A`` moved into ``S(t)`` (:meth:`_union_frame`). The frame
        depends on ``w`` alone."""
        w = np.asarray(w, dtype=float)
        live = tuple(int(k) for k in np.flatnonzero(w != 0))
        if self.a not in live:  # the convex controls alone: their sum's hull
            return self._convex_frame(live, w)
        sp = self._span_of(live)
        out, needed = self._from_faces(sp, live, w)
        if out is None:
            return self._union_frame(sp, live, w, needed)
        v, tri, filled, unsure = out
        return Frame(v, tri, "convolution", sp.n_ops, filled, unsure)

    def _pair(self, sp, live, w):
        """(wholes, weights) of the membership test: ``A`` and ``K(t)``'s mesh, as two controls."""
        convex = [c for c in live if c != self.a]
        kv = np.einsum("c,cvk->vk", w[convex], sp.k_points)
        A = self._A
        return [(A.vertices, A.triangles), (kv, sp.k_triangles)], np.array([w[self.a], 1.0])

    def _from_faces(self, sp, live, w):
        """(the frame from faces or None, the operands a union needs where they did not
        close: (k,) int, or None for every operand)."""
        from bipcad.exact.faces.boundary import boundary_of
        from bipcad.exact.faces.survivors import Survivors
        from bipcad.exact.union.frame import with_cells

        verts = sp.topology.vertices(w[list(live)])
        held, defects = Survivors(), []
        out = boundary_of(Operands(sp.topology, verts), sp.carrying, several=True, keep=held, defects=defects)
        if out is None:
            return None, held.needed(defects)
        wholes, ww = self._pair(sp, live, w)
        return with_cells(*out, None, wholes, ww), None

    def _union_frame(self, sp, live, w, operands: np.ndarray | None = None) -> Frame:
        """The union of ``operands`` (default: all) and of ``w_a A`` moved by a point of
        ``K(t)``, its cells filled; a union of some operands only where it agrees with
        ``S(t)`` at the sample points (:func:`~bipcad.exact.union.frame.agrees`), else of
        all (:mod:`bipcad.exact.faces.survivors`)."""
        from bipcad.exact.union.frame import agrees, union_and_cells

        topo = sp.topology
        index = np.arange(len(topo)) if operands is None else operands
        verts = topo.vertices(w[list(live)])
        meshes = topo.meshes(verts, index)
        wholes, ww = self._pair(sp, live, w)
        kv = wholes[1][0]
        meshes.append((w[self.a] * self._A.vertices + kv[0], self._A.triangles))  # w_a A + a point of K(t)
        pieces = [[_Whole(self._A.vertices)], [_Whole(kv)]]
        v, tri, filled, unsure = union_and_cells(meshes, [], pieces, wholes, ww)
        if operands is not None and not agrees(v, tri, wholes, ww):
            return self._union_frame(sp, live, w)
        return Frame(v, tri, "convolution-union", len(index) + 1, filled, unsure)

    def _convex_frame(self, live, w) -> Frame:
        """The sum of convex controls alone (a span of a B-spline where ``A`` has no weight)."""
        key = ("convex",) + live
        if key not in self._spans:
            span_ws = self._generic(live)
            ks = self._k_structure(list(live), span_ws[0], span_ws[1])
            pts = np.stack([self.controls[c].vertices[ks.tuples[:, j]] for j, c in enumerate(live)])
            self._spans[key] = (pts, ks.triangles()[0])
        pts, tri = self._spans[key]
        return Frame(np.einsum("c,cvk->vk", w[list(live)], pts), tri, "convex", 1, 0, 0)
