"""Gaussian maps: where on the sphere of directions each feature is extreme.

For a convex polyhedron every direction ``n`` selects one *extreme feature*,
the face, edge or vertex maximising ``n . x``. On the unit sphere the faces
are points (their normals), the edges are great-circle arcs between the
normals of their two faces, and the vertices are the spherical polygons those
arcs bound. The faces of a Minkowski combination are the points of the
overlay of the controls' maps: the controls' face normals and the crossings of
arcs of two different controls (docs/design.md, section 1).

This module holds the map of one control (:class:`GaussMap`) and the local
test of a possibly non-convex one (:func:`local_features`); the crossings of
two maps are in :mod:`bipcad.minkowski.crossings`, the extreme feature of a
convex control in many directions at once in :mod:`bipcad.minkowski.extreme`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from bipcad.core.tolerance import TOL, Tolerance

__all__ = ["GaussMap", "local_features", "in_arc", "cross", "unit", "VERTEX", "EDGE", "FACE", "DENSE_DEGREE"]

VERTEX, EDGE, FACE = 0, 1, 2
# vertices (and face loops) with more edges than this, a cone's apex or a cylinder's
# cap, are searched by angle (bipcad.minkowski.extreme) and kept apart in the arc search
DENSE_DEGREE = 32


def unit(v: np.ndarray) -> np.ndarray:
    """(..., 3) float: each row of ``v`` scaled to length 1 (zero rows stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis of (..., 3) arrays (written out:
    ``np.cross`` costs about 50 us a call in axis handling, and it is called
    many times a build).

    Returns
    -------
    c : (..., 3) float, broadcast shape of ``a`` and ``b``
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    # np.broadcast_shapes alone costs a few us: most calls have equal shapes
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


@dataclass
class GaussMap:
    """The arrays of one control that the construction reads.

    Attributes
    ----------
    vertices : (V, 3) float
    face_normals : (F, 3) float
    edges : (E, 2) int
        Oriented as in the loop of the left face.
    arc_start, arc_end : (E, 3) float
        Normals of the left and right face of each edge.
    arc_axis : (E, 3) float
        ``unit(arc_start x arc_end)``: parallel to the edge, the pole of its arc.
    arc_angle : (E,) float
        Length of each arc in radians (the exterior dihedral angle).
    convex : (E,) bool
        Convex edges; only they are ever extreme.
    face_first_vertex : (F,) int
    arc_faces : (E, 2) int
        The faces whose normals are ``arc_start`` and ``arc_end``.
    face_loops : tuple of (k,) int
        Outer loop of each face.
    face_pieces : tuple of tuples of (k,) int
        Convex pieces of each face: the face itself if it is a convex polygon
        without holes, else its triangles (made on first use: only the AGREL
        construction reads them).
    triangles, triangle_faces, face_has_holes : (T, 3) int, (T,) int, (F,) bool
        The control's triangulation and which faces have holes (for ``face_pieces``).
    loop_flat, loop_offset : (L,) int, (F + 1,) int
        The outer loops in CSR form.
    ve_offset, ve_index, nb_index : (V + 1,) int, (2E,) int, (2E,) int
        Per vertex (CSR): incident edges and the neighbour across each.
    """

    vertices: np.ndarray
    face_normals: np.ndarray
    edges: np.ndarray
    arc_start: np.ndarray
    arc_end: np.ndarray
    arc_axis: np.ndarray
    arc_angle: np.ndarray
    convex: np.ndarray
    face_first_vertex: np.ndarray
    arc_faces: np.ndarray
    face_loops: tuple
    triangles: np.ndarray
    triangle_faces: np.ndarray
    face_has_holes: np.ndarray
    loop_flat: np.ndarray
    loop_offset: np.ndarray
    ve_offset: np.ndarray
    ve_index: np.ndarray
    nb_index: np.ndarray

    @classmethod
    def of(cls, poly, known_convex: bool = False) -> "GaussMap":
        """The Gaussian map of a :class:`~bipcad.polyhedron.base.Polyhedron` (kept on it for reuse).

        Parameters
        ----------
        known_convex : bool
            The caller knows ``poly.is_convex``: every edge is convex then, and
            the per-edge test (``poly.convex_edges``) is not run again.
        """
        cached = getattr(poly, "_gauss_map", None)
        if cached is not None:
            return cached
        poly._gauss_map = g = cls._of(poly, known_convex)
        return g

    @classmethod
    def _of(cls, poly, known_convex: bool) -> "GaussMap":
        n1 = poly.face_normals[poly.edge_faces[:, 0]]
        n2 = poly.face_normals[poly.edge_faces[:, 1]]
        axis = unit(cross(n1, n2))
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", n1, n2), -1.0, 1.0))
        first = np.array([loops[0][0] for loops in poly.face_loops], dtype=np.int64)
        outer = tuple(loops[0] for loops in poly.face_loops)
        # is_convex implies every edge convex (Polyhedron._check_convex tests that first)
        convex = np.ones(len(poly.edges), dtype=bool) if known_convex else poly.convex_edges
        loop_flat = np.concatenate(outer)
        loop_offset = np.concatenate([[0], np.cumsum([len(lp) for lp in outer])]).astype(np.int64)
        ve_offset, ve_index = poly._ve_offset, poly._ve_index
        owner = np.repeat(np.arange(len(poly.vertices)), np.diff(ve_offset))
        ends = poly.edges[ve_index]
        nb_index = np.where(ends[:, 0] == owner, ends[:, 1], ends[:, 0])
        return cls(poly.vertices, poly.face_normals, poly.edges, n1, n2, axis, angle, convex, first,
                   poly.edge_faces, outer, poly.triangles, poly.triangle_faces, poly.face_has_holes, loop_flat,
                   loop_offset, ve_offset, ve_index, nb_index)

    @property
    def face_pieces(self) -> tuple:
        """Convex pieces of each face (tuple of tuples of (k,) int): the face itself
        when it is a convex polygon without holes, else its triangles (a Minkowski
        sum distributes over them)."""
        if self._face_pieces is None:
            outer = self.face_loops
            order = np.argsort(self.triangle_faces, kind="stable")
            split = np.cumsum(np.bincount(self.triangle_faces, minlength=len(outer)))[:-1]
            tris_of = np.split(self.triangles[order], split)
            convex_face = _convex_loops(self.vertices, outer, self.face_normals) & ~self.face_has_holes
            self._face_pieces = tuple((outer[f],) if convex_face[f] else tuple(tris_of[f]) for f in range(len(outer)))
        return self._face_pieces

    def downhill_slopes(self, normal: np.ndarray) -> np.ndarray:
        """(2E,) float: ``normal . T`` for the unit tangent T of each edge leaving each vertex (CSR order)."""
        if self._tangents is None:
            owner = np.repeat(np.arange(len(self.vertices)), np.diff(self.ve_offset))
            d = self.vertices[self.nb_index] - self.vertices[owner]
            self._tangents = d / np.linalg.norm(d, axis=1)[:, None]
        return self._tangents @ normal

    # lazily built search structures
    _face_tree: cKDTree | None = None
    _arc_tree: tuple | None = None
    _tangents: np.ndarray | None = None
    _vertex_tree: cKDTree | None = None
    _fans: dict = field(default_factory=dict)
    _rims: tuple | None = None
    _edge_vectors: tuple | None = None
    _face_pieces: tuple | None = None

    @property
    def vertex_tree(self) -> cKDTree:
        """KD-tree over each vertex's mean incident face normal: a good first guess
        of the vertex extreme in a direction."""
        if self._vertex_tree is None:
            owner = np.repeat(np.arange(len(self.vertices)), np.diff(self.ve_offset))
            mean = np.zeros((len(self.vertices), 3))
            np.add.at(mean, owner, self.arc_start[self.ve_index] + self.arc_end[self.ve_index])
            self._vertex_tree = cKDTree(unit(mean))
        return self._vertex_tree

    @property
    def face_tree(self) -> cKDTree:
        """KD-tree over the face normals (built on first use)."""
        if self._face_tree is None:
            self._face_tree = cKDTree(self.face_normals)
        return self._face_tree

    def arc_samples(self) -> tuple[cKDTree, np.ndarray, float]:
        """Cover every convex arc with short pieces for a spatial search.

        Returns
        -------
        tree : cKDTree over piece midpoints
        edge : (P,) int, the edge of each piece
        radius : float, the largest angular half-length of a piece
        """
        if self._arc_tree is None:
            idx = np.flatnonzero(self.convex)
            n_conv = max(len(idx), 1)
            # pieces about as long as the typical spacing of arcs on the sphere
            step = float(np.clip(2.0 * np.sqrt(4.0 * np.pi / n_conv), 0.02, 0.6))
            angle = self.arc_angle[idx]
            pieces = np.maximum(1, np.ceil(angle / step).astype(np.int64))
            edge = np.repeat(idx, pieces)
            k = np.arange(len(edge)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
            frac = (k + 0.5) / np.repeat(pieces, pieces)
            phi = frac * self.arc_angle[edge]
            start = self.arc_start[edge]
            towards = cross(self.arc_axis[edge], start)
            mid = start * np.cos(phi)[:, None] + towards * np.sin(phi)[:, None]
            radius = float((angle / pieces).max() / 2.0) if len(idx) else 0.0
            self._arc_tree = (cKDTree(mid), edge, radius)
        return self._arc_tree


def _convex_loops(points: np.ndarray, loops, normals: np.ndarray) -> np.ndarray:
    """(F,) bool: which loops turn left (about their normal) at every vertex."""
    size = np.array([len(lp) for lp in loops])
    flat = np.concatenate(loops)
    start = np.repeat(np.cumsum(size) - size, size)
    k = np.arange(len(flat)) - start
    nxt = flat[start + (k + 1) % np.repeat(size, size)]
    nxt2 = flat[start + (k + 2) % np.repeat(size, size)]
    d1 = points[nxt] - points[flat]
    d2 = points[nxt2] - points[nxt]
    turn = np.einsum("ij,ij->i", cross(d1, d2), np.repeat(normals, size, axis=0))
    return np.minimum.reduceat(turn, np.cumsum(size) - size) >= 0


def in_arc(g: GaussMap, edge: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed position of directions against arcs: both > 0 inside the arc.

    Parameters
    ----------
    edge : (m,) int
    n : (m, 3) float, one direction per arc (on or near its great circle)

    Returns
    -------
    p, q : (m,) float, ``n`` past the arc's start and before its end
    """
    axis = g.arc_axis[edge]
    p = np.einsum("ij,ij->i", cross(g.arc_start[edge], n), axis)
    q = np.einsum("ij,ij->i", cross(n, g.arc_end[edge]), axis)
    return p, q


def local_features(g: GaussMap, normal: np.ndarray, tol: Tolerance = TOL) -> tuple[list, list, list]:
    """All features of a (possibly non-convex) polyhedron locally extreme in one direction.

    A face is locally extreme when its normal is ``normal``; a convex edge
    when ``normal`` lies inside its arc; a vertex when every edge leaving it
    runs downhill (``normal . T <= 0``, the paper's test) and it is not already
    part of a selected face or edge.

    Returns
    -------
    faces, edges, vertices : lists of int
    """
    eps = np.sin(tol.angle)
    faces = g.face_tree.query_ball_point(normal, tol.chord)
    axis = g.arc_axis
    on = np.abs(axis @ normal) <= eps
    cand = np.flatnonzero(on & g.convex)
    if len(cand):
        p, q = in_arc(g, cand, np.broadcast_to(normal, (len(cand), 3)))
        cand = cand[(p > eps) & (q > eps)]
    covered = set()
    for f in faces:
        for piece in g.face_pieces[f]:
            covered.update(np.ravel(piece).tolist())
    covered.update(g.edges[cand].ravel().tolist())
    # vertices whose every edge runs downhill (the paper's N . T <= 0)
    slope = g.downhill_slopes(normal)
    top = np.flatnonzero(np.maximum.reduceat(slope, g.ve_offset[:-1]) <= eps)
    verts = [int(v) for v in top if int(v) not in covered]
    return sorted(faces), cand.tolist(), verts
