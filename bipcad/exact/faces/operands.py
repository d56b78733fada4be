"""Convex operands as flat arrays: what :mod:`bipcad.exact.faces.boundary` reads.

:class:`Topology` is what does not change with ``t`` (each operand's triangles,
faces, edges and face normals: a convex BIP's are the same at every interior
weight), built once per knot span; :class:`Operands` adds the vertices of one
frame (and what follows from them: face offsets, boxes, balls).
"""
from __future__ import annotations

import numpy as np

__all__ = ["Topology", "Operands", "ragged"]


class Topology:
    """Operands' triangles, faces and edges, one operand after another.

    Attributes
    ----------
    vstart : (K + 1,) int
        Operand ``k``'s vertices are ``vstart[k]:vstart[k + 1]`` of a frame's vertices.
    triangles : (T, 3) int
        Every operand's triangles, into a frame's vertices.
    tstart : (K + 1,) int
    normals : (P, 3) float
        Every operand's outward face normals.
    first : (P,) int
        A vertex of each face.
    pstart : (K + 1,) int
    edges : (E, 2) int
        Every operand's edges between two faces, operand after operand.
    estart : (K + 1,) int
    points : (C, V, 3) float or None
        For convex BIPs, each vertex's point of each control: a frame's vertices are
        ``sum_c w_c points[c]``.
    triangle_face : (T,) int or None
    declared : (P, 3) float or None
        The face of each triangle, and each face's normal as the data gives it
        (:mod:`bipcad.exact.convolution.one_part`): a carrying triangle is grouped by its face's
        normal, not its corners' (whose cross products round apart). None: each
        triangle's plane is its corners'.
    """

    def __init__(self, counts, triangles, tcounts, normals, loops, sizes, pcounts, points=None):
        self.vstart = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.tstart = np.concatenate([[0], np.cumsum(tcounts)]).astype(np.int64)
        self.pstart = np.concatenate([[0], np.cumsum(pcounts)]).astype(np.int64)
        self.triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        self.normals = np.asarray(normals, dtype=float)
        loops = np.asarray(loops, dtype=np.int64)
        start = np.cumsum(sizes) - sizes
        self.first = loops[start]
        nxt = np.arange(len(loops)) + 1
        nxt[start + sizes - 1] = start
        e = np.sort(np.stack([loops, loops[nxt]], axis=1), axis=1)
        n = int(self.vstart[-1])
        code = np.unique(e[:, 0] * n + e[:, 1])  # sorted by first end, so operand after operand
        self.edges = np.stack([code // n, code % n], axis=1)
        self.estart = np.searchsorted(self.edges[:, 0], self.vstart)
        self.points = points
        self.triangle_face = self.declared = None

    def __len__(self) -> int:
        return len(self.vstart) - 1

    def meshes(self, vertices: np.ndarray, index) -> list:
        """[((V_k, 3) float, (T_k, 3) int)]: operands ``index``, each as its own mesh, at a
        frame's ``vertices`` (what a union of them takes)."""
        return [(vertices[self.vstart[k]:self.vstart[k + 1]],
                 self.triangles[self.tstart[k]:self.tstart[k + 1]] - self.vstart[k]) for k in index]

    @classmethod
    def of_meshes(cls, meshes, faces=None) -> "Topology":
        """From closed convex meshes; ``faces`` (per operand: normals, loops into its
        vertices, loop starts) where known, else each triangle a face."""
        counts = np.array([len(v) for v, _ in meshes], dtype=np.int64)
        vstart = np.concatenate([[0], np.cumsum(counts)])
        tris = [np.asarray(t, dtype=np.int64).reshape(-1, 3) + s for (_, t), s in zip(meshes, vstart)]
        tri = np.concatenate(tris)
        if faces is None:
            p = np.concatenate([np.asarray(v, dtype=float) for v, _ in meshes])[tri]
            n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
            return cls(counts, tri, [len(t) for t in tris], n, tri.ravel(), np.full(len(tri), 3), [len(t) for t in tris])
        loops = np.concatenate([np.asarray(f[1], dtype=np.int64) + s for f, s in zip(faces, vstart)])
        sizes = np.concatenate([np.diff(f[2]) for f in faces])
        normals = np.concatenate([np.asarray(f[0], dtype=float) for f in faces])
        return cls(counts, tri, [len(t) for t in tris], normals, loops, sizes, [len(f[0]) for f in faces])

    @classmethod
    def of_bips(cls, bips) -> "Topology":
        """From convex BIPs of one span (their structures and control points)."""
        s = [b.structure for b in bips]
        counts = np.array([len(x.tuples) for x in s], dtype=np.int64)
        vstart = np.concatenate([[0], np.cumsum(counts)])
        tris = [x.triangles()[0] for x in s]  # the frames' own triangles, as carrying ones are numbered
        loops = np.concatenate([x.loops + o for x, o in zip(s, vstart)])
        sizes = np.concatenate([np.diff(x.offsets) for x in s])
        points = np.concatenate([b.points for b in bips], axis=1)
        return cls(counts, np.concatenate([t + o for t, o in zip(tris, vstart)]), [len(t) for t in tris],
                   np.concatenate([x.normals for x in s]), loops, sizes, [len(x.normals) for x in s], points)

    def vertices(self, w: np.ndarray) -> np.ndarray:
        """(V, 3) float: every operand's vertices at the span's weights ``w`` (C,)."""
        c, v, _ = self.points.shape
        return np.einsum("k,kj->j", np.asarray(w, dtype=float), self.points.reshape(c, v * 3)).reshape(v, 3)


class Operands:
    """One frame's operands: a :class:`Topology` with vertices, about their box's centre.

    Attributes
    ----------
    topology : Topology
    vertices : (V, 3) float
        Less ``centre``.
    offsets : (P,) float
        Face ``p`` is ``normals[p] . x <= offsets[p]`` inside.
    lo, hi, centres : (K, 3) float
        Each operand's box and its centre.
    centre : (3,) float
    diag : float
    """

    def __init__(self, topology: Topology, vertices: np.ndarray):
        t = self.topology = topology
        allv = np.asarray(vertices, dtype=float)
        lo, hi = allv.min(axis=0), allv.max(axis=0)
        self.centre = 0.5 * (lo + hi)
        self.diag = float(np.linalg.norm(hi - lo))
        self.vertices = allv - self.centre
        self.offsets = np.einsum("ij,ij->i", t.normals, self.vertices[t.first])
        self.lo = np.minimum.reduceat(self.vertices, t.vstart[:-1], axis=0)
        self.hi = np.maximum.reduceat(self.vertices, t.vstart[:-1], axis=0)
        self.centres = 0.5 * (self.lo + self.hi)
        self.vstart, self.edges, self.estart = t.vstart, t.edges, t.estart
        self.normals, self.pstart = t.normals, t.pstart

    def __len__(self) -> int:
        return len(self.topology)

    def meets(self, ops: np.ndarray, points: np.ndarray, eps: float) -> np.ndarray:
        """(n,) bool: whether operand ``ops[i]`` may meet the hull of ``points[i]`` ((n, m, 3)):
        False where one of its face planes has all of them outside."""
        out = np.zeros(len(ops), dtype=bool)
        order = np.argsort(ops, kind="stable")
        cuts = np.flatnonzero(np.diff(ops[order])) + 1
        for grp in np.split(order, cuts) if len(order) else []:  # operand by operand: one product each
            k = ops[grp[0]]
            f = slice(self.pstart[k], self.pstart[k + 1])
            h = points[grp] @ self.normals[f].T - self.offsets[f]  # (g, m, F)
            out[grp] = ~(h.min(axis=1) > eps).any(axis=1)
        return out


def ragged(counts) -> tuple[np.ndarray, np.ndarray]:
    """(row, index in row) of every entry of rows of ``counts`` entries."""
    counts = np.asarray(counts, dtype=np.int64)
    row = np.repeat(np.arange(len(counts)), counts)
    start = np.cumsum(counts) - counts
    return row, np.arange(int(counts.sum())) - start[row]
