"""The faces of a sum of convex controls, made by the kinds of extreme features.

At a direction ``n`` each control has one extreme feature (a face, an edge or
a vertex) and the face of the sum is their planar Minkowski sum
(docs/design.md, section 2). Most directions need no general planar sum:
one control's face with the others' vertices is that face, translated; the
edges of two or more controls in two directions, with the others' vertices,
make a parallelogram. These cases are made in bulk, the rest by
:func:`~bipcad.minkowski.planar.planar_sums`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipcad.core.tolerance import Tolerance
from bipcad.minkowski.gauss import EDGE, FACE, GaussMap, cross
from bipcad.minkowski.planar import planar_sums

__all__ = ["Extremes", "FaceBlock", "convex_faces"]


@dataclass(frozen=True)
class Extremes:
    """The extreme feature of every control in every direction of the sum.

    Attributes
    ----------
    normals : (N, 3) float, unit
    kind : (N, K) int
        FACE, EDGE or VERTEX of control ``k`` extreme along ``normals[i]``.
    index : (N, K) int
        That face, edge or vertex.
    """

    normals: np.ndarray
    kind: np.ndarray
    index: np.ndarray

    def take(self, rows: np.ndarray) -> "Extremes":
        """The directions ``rows`` ((m,) int) only."""
        return Extremes(self.normals[rows], self.kind[rows], self.index[rows])


@dataclass(frozen=True)
class FaceBlock:
    """Faces of the sum, made one way.

    Attributes
    ----------
    corners : (L, K) int
        The corners of every face, face after face, counter-clockwise about
        its normal, each as one vertex index per control.
    sizes : (F,) int
        Corners of each face.
    normals : (F, 3) float
    """

    corners: np.ndarray
    sizes: np.ndarray
    normals: np.ndarray


def convex_faces(maps: list[GaussMap], ex: Extremes, tol: Tolerance) -> list[FaceBlock]:
    """Every face of the sum of convex controls, each made by the cheapest rule that fits.

    Parameters
    ----------
    maps : list of GaussMap, one per control
    ex : Extremes of every candidate direction

    Returns
    -------
    blocks : list of FaceBlock
        Translated faces (control by control), two-edge parallelograms,
        parallelograms of three or more edges, and general planar sums;
        directions whose sum is no polygon (a point or a segment) give no face.
    """
    n_face = (ex.kind == FACE).sum(axis=1)
    n_edge = (ex.kind == EDGE).sum(axis=1)
    one_face = (n_face == 1) & (n_edge == 0)
    blocks = translated_faces(maps, ex, one_face)
    general = ~one_face & (2 * n_face + n_edge >= 2)
    for rule, rows in ((two_edge_faces, (n_face == 0) & (n_edge == 2)),
                       (edge_parallelograms, (n_face == 0) & (n_edge >= 3))):
        r = np.flatnonzero(rows)
        block, made = rule(maps, ex.take(r), tol)
        blocks.append(block)
        general[r[made]] = False
    blocks.append(general_faces(maps, ex.take(np.flatnonzero(general)), tol))
    return blocks


def translated_faces(maps: list[GaussMap], ex: Extremes, one_face: np.ndarray) -> list[FaceBlock]:
    """The faces where one control has a face and the others a vertex: that
    face's loop, the other controls' vertices fixed.

    Parameters
    ----------
    one_face : (N,) bool, the directions with exactly one FACE and no EDGE

    Returns
    -------
    blocks : list of FaceBlock, one per control that has such faces
    """
    out = []
    for a, g in enumerate(maps):
        r = np.flatnonzero(one_face & (ex.kind[:, a] == FACE))
        if len(r) == 0:
            continue
        f = ex.index[r, a]
        length = g.loop_offset[f + 1] - g.loop_offset[f]
        within = np.arange(int(length.sum())) - np.repeat(np.cumsum(length) - length, length)
        block = np.repeat(ex.index[r], length, axis=0)
        block[:, a] = g.loop_flat[np.repeat(g.loop_offset[f], length) + within]
        out.append(FaceBlock(block, length, ex.normals[r]))
    return out


def two_edge_faces(maps: list[GaussMap], ex: Extremes, tol: Tolerance) -> tuple[FaceBlock, np.ndarray]:
    """The parallelograms of faces where two controls have an edge, the rest a vertex.

    The sides are the two edges, the first along itself, the second turned so
    that the pair runs counter-clockwise about the normal; parallel edges (no
    parallelogram: a sum with a longer edge, left to the general case) are
    not made.

    Parameters
    ----------
    ex : Extremes of R directions, exactly two EDGE in each row

    Returns
    -------
    block : FaceBlock of P parallelograms
    made : (R,) bool, the rows that are parallelograms
    """
    kinds, ids, normals = ex.kind, ex.index, ex.normals
    R, K = kinds.shape
    is_edge = kinds == EDGE
    first = np.argmax(is_edge, axis=1)
    second = K - 1 - np.argmax(is_edge[:, ::-1], axis=1)
    ends, vertex_base, points = _all_edges(maps)
    edge_base = _edge_base(maps)
    rows = np.arange(R)
    e1 = ends[ids[rows, first] + edge_base[first]]  # ends as indices into all controls' vertices
    e2 = ends[ids[rows, second] + edge_base[second]]
    d1 = points[e1[:, 1]] - points[e1[:, 0]]
    d2 = points[e2[:, 1]] - points[e2[:, 0]]
    c = cross(d1, d2)
    sin = np.sqrt(np.einsum("ij,ij->i", c, c) / (np.einsum("ij,ij->i", d1, d1) * np.einsum("ij,ij->i", d2, d2)))
    crossed = sin > np.sin(tol.angle)
    keep = np.flatnonzero(crossed)
    flip = np.einsum("ij,ij->i", c[keep], normals[keep]) < 0  # the second edge runs backwards
    e1, e2 = e1[keep] - vertex_base[first[keep], None], e2[keep] - vertex_base[second[keep], None]
    e2 = np.where(flip[:, None], e2[:, ::-1], e2)
    c1, c2 = first[keep], second[keep]
    tail = ids[keep]
    tail[np.arange(len(keep)), c1], tail[np.arange(len(keep)), c2] = e1[:, 0], e2[:, 0]
    corner = np.repeat(tail, 4, axis=0)  # tail, head of 1, both heads, head of 2
    at = 4 * np.arange(len(keep))
    corner[at + 1, c1] = e1[:, 1]
    corner[at + 2, c1], corner[at + 2, c2] = e1[:, 1], e2[:, 1]
    corner[at + 3, c2] = e2[:, 1]
    return FaceBlock(corner, np.full(len(keep), 4, dtype=np.int64), normals[keep]), crossed


def _all_edges(maps: list[GaussMap]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every control's edges in one table (ends offset into one table of all vertices).

    Returns
    -------
    ends : (sum E_k, 2) int
    vertex_base : (K,) int, where each control's vertices start
    points : (sum V_k, 3) float
    """
    vertex_base = np.concatenate([[0], np.cumsum([len(g.vertices) for g in maps])[:-1]]).astype(np.int64)
    ends = np.concatenate([g.edges + base for g, base in zip(maps, vertex_base)])
    return ends, vertex_base, np.concatenate([g.vertices for g in maps])


def _edge_base(maps: list[GaussMap]) -> np.ndarray:
    """(K,) int: where each control's edges start in :func:`_all_edges`."""
    return np.concatenate([[0], np.cumsum([len(g.edges) for g in maps])[:-1]]).astype(np.int64)


@dataclass(frozen=True)
class _EdgeClasses:
    """The edges of each row (one per control at most) sorted into two directions.

    Attributes
    ----------
    tails, heads : (R, K) int
        Each control's edge ends where it has an edge, its vertex (twice) where not.
    unit : (R, K, 3) float, each edge's direction (zero where no edge)
    class1, class2 : (R, K) bool, edges parallel to the row's first edge, and the others
    first, second : (R, 3) float, the first edge of each class
    two_way : (R,) bool, the rows whose second class is all parallel (a parallelogram)
    """

    tails: np.ndarray
    heads: np.ndarray
    unit: np.ndarray
    class1: np.ndarray
    class2: np.ndarray
    first: np.ndarray
    second: np.ndarray
    two_way: np.ndarray


def _edge_classes(maps: list[GaussMap], ex: Extremes, tol: Tolerance) -> _EdgeClasses:
    """Each row's edges, split into those parallel to its first edge and the rest."""
    R, K = ex.kind.shape
    tails = ex.index.copy()
    heads = ex.index.copy()
    direction = np.zeros((R, K, 3))
    for k, g in enumerate(maps):
        m = ex.kind[:, k] == EDGE
        e = g.edges[ex.index[m, k]]
        tails[m, k], heads[m, k] = e[:, 0], e[:, 1]
        direction[m, k] = g.vertices[e[:, 1]] - g.vertices[e[:, 0]]
    length = np.linalg.norm(direction, axis=2)
    unit = direction / np.where(length > 0, length, 1.0)[..., None]
    is_edge = length > 0
    first = unit[np.arange(R), is_edge.argmax(axis=1)]
    sin1 = np.linalg.norm(cross(unit, first[:, None, :]), axis=2)
    class1 = is_edge & (sin1 <= np.sin(tol.angle))
    class2 = is_edge & ~class1
    second = unit[np.arange(R), class2.argmax(axis=1)]
    sin2 = np.linalg.norm(cross(unit, second[:, None, :]), axis=2)
    two_way = class2.any(axis=1) & np.all(~class2 | (sin2 <= np.sin(tol.angle)), axis=1)
    return _EdgeClasses(tails, heads, unit, class1, class2, first, second, two_way)


def edge_parallelograms(maps: list[GaussMap], ex: Extremes, tol: Tolerance) -> tuple[FaceBlock, np.ndarray]:
    """The parallelograms of faces where three or more controls have an edge, in
    two directions, the rest a vertex (parallel edges of several controls add
    up to one side).

    Parameters
    ----------
    ex : Extremes of R directions, no FACE and three or more EDGE in each row

    Returns
    -------
    block : FaceBlock of the P rows whose edges run two ways
    made : (R,) bool, those rows
    """
    ec = _edge_classes(maps, ex, tol)
    w = ec.two_way
    tails, heads, unit, class1, class2 = ec.tails[w], ec.heads[w], ec.unit[w], ec.class1[w], ec.class2[w]
    first, second, normals = ec.first[w], ec.second[w], ex.normals[w]
    # orient every edge of a class along the class's first edge, and the second
    # class so that (d1, d2) turns counter-clockwise about the normal
    ccw = np.einsum("ij,ij->i", cross(first, second), normals) > 0
    along1 = np.einsum("ikj,ij->ik", unit, first) > 0
    along2 = np.einsum("ikj,ij->ik", unit, second) > 0
    flip = (class1 & ~along1) | (class2 & (along2 != ccw[:, None]))
    tails, heads = np.where(flip, heads, tails), np.where(flip, tails, heads)
    block = np.stack([tails, np.where(class1, heads, tails), heads, np.where(class2, heads, tails)], axis=1)
    K = ex.kind.shape[1]
    return FaceBlock(block.reshape(-1, K), np.full(len(normals), 4, dtype=np.int64), normals), w


def general_faces(maps: list[GaussMap], ex: Extremes, tol: Tolerance) -> FaceBlock:
    """Every other face (parallel faces, a face on an edge, three arcs through one
    point, ...) by the planar sum of the features; directions whose sum is no
    polygon give no face."""
    loops, size = planar_sums(ex.normals, _feature_lists(maps, ex.kind, ex.index), [g.vertices for g in maps], tol)
    return FaceBlock(loops, size[size > 0], ex.normals[size > 0])


def _feature_lists(maps: list[GaussMap], kind: np.ndarray, index: np.ndarray) -> list:
    """The vertices of every control's features in CSR form: a face's loop, an
    edge's two ends, or the vertex (all controls in one pass).

    Parameters
    ----------
    kind, index : (R, K) int, as :func:`~bipcad.minkowski.extreme.extreme_features` returns, per control

    Returns
    -------
    features : list of (flat (L_k,) int, offset (R + 1,) int), one per control
    """
    R, K = kind.shape
    kind, index = kind.T.ravel(), index.T.ravel()  # control after control
    ctrl = np.repeat(np.arange(K), R)
    loop_base = np.cumsum([0] + [len(g.loop_flat) for g in maps])
    loop_offset = np.concatenate([g.loop_offset[:-1] + b for g, b in zip(maps, loop_base)] + [loop_base[-1:]])
    face_base = np.cumsum([0] + [len(g.face_normals) for g in maps])
    edge_base = np.cumsum([0] + [len(g.edges) for g in maps])
    is_face, is_edge = kind == FACE, kind == EDGE
    face = np.where(is_face, index + face_base[ctrl], 0)
    m = np.where(is_face, loop_offset[face + 1] - loop_offset[face], np.where(is_edge, 2, 1))
    offset = np.concatenate([[0], np.cumsum(m)]).astype(np.int64)
    row = np.repeat(np.arange(len(kind)), m)
    within = np.arange(offset[-1]) - offset[row]
    k, i = kind[row], index[row]
    loop_flat = np.concatenate([g.loop_flat for g in maps])
    edges = np.concatenate([g.edges for g in maps])
    edge = np.where(k == EDGE, i + edge_base[ctrl[row]], 0)
    flat = np.where(k == FACE, loop_flat[loop_offset[face[row]] + np.where(k == FACE, within, 0)],
                    np.where(k == EDGE, edges[edge, np.minimum(within, 1)], i)).astype(np.int64)
    return [(flat[offset[j * R]:offset[(j + 1) * R]], offset[j * R:(j + 1) * R + 1] - offset[j * R]) for j in range(K)]
