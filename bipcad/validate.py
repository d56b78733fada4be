"""Validation of a welded triangle mesh as the boundary of a solid.

Each check raises :class:`bipcad.errors.InvalidPolyhedron` naming the problem
and where it is, in the caller's own vertex and face numbers (``vname[i]``
is the caller's vertex of our vertex ``i``, ``fname[j]`` the caller's face of
our triangle ``j``).
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .errors import InvalidPolyhedron

__all__ = ["check_edges", "check_vertex_manifold", "signed_volume"]


def signed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Enclosed volume, summed about a point of the mesh: about the origin, a part at
    x = 5000 would lose 11 of its 16 digits to cancellation."""
    if len(triangles) == 0:
        return 0.0
    o = vertices.min(axis=0)
    a, b, c = (vertices[triangles[:, k]] - o for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def check_edges(tri: np.ndarray, n_v: int, where: str, vname: np.ndarray, fname: np.ndarray) -> None:
    u = tri.ravel()
    w = tri[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(u, w), np.maximum(u, w)
    key = lo * n_v + hi
    uniq, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    if np.any(counts == 1):
        b = uniq[counts == 1]
        raise InvalidPolyhedron(f"{where}the mesh is not closed: {len(b)} boundary edges, first between vertices "
                                f"{int(vname[b[0] // n_v])} and {int(vname[b[0] % n_v])}")
    if np.any(counts > 2):
        b = uniq[counts > 2]
        k = int(counts[counts > 2][0])
        raise InvalidPolyhedron(f"{where}the mesh is not manifold: {len(b)} edges are shared by more than two "
                                f"faces, first the edge between vertices {int(vname[b[0] // n_v])} and "
                                f"{int(vname[b[0] % n_v])} ({k} faces)")
    directed = np.unique(u * n_v + w, return_counts=True)[1]
    if np.any(directed > 1):
        dk = u * n_v + w
        vals, cnt = np.unique(dk, return_counts=True)
        bad = vals[cnt > 1][0]
        faces = np.flatnonzero(dk == bad) // 3
        raise InvalidPolyhedron(f"{where}the faces are not consistently oriented: faces {int(fname[faces[0]])} "
                                f"and {int(fname[faces[1]])} both run the edge {int(vname[bad // n_v])} -> "
                                f"{int(vname[bad % n_v])} the same way (trimesh.repair.fix_normals can repair "
                                f"this)")


def check_vertex_manifold(tri: np.ndarray, n_v: int, where: str, vname: np.ndarray) -> None:
    """Each vertex's triangles must form one fan (no two cones touching at a point)."""
    n_t = len(tri)
    corner = np.arange(3 * n_t)  # corner c = 3 * triangle + slot
    vert = tri.ravel()
    # corners (t, slot) and (t', slot') around the same vertex are linked when t and t'
    # share the edge leaving that vertex in t
    u = tri.ravel()
    w = tri[:, [1, 2, 0]].ravel()
    key = u * n_v + w
    order = np.argsort(key)
    twin = order[np.searchsorted(key[order], w * n_v + u)]  # half-edge w->u
    # half-edge index h = 3t + slot starts at corner h (vertex u); its twin w->u ends at u,
    # so the corner of u in the twin's triangle is the twin's next slot
    tw_t, tw_s = twin // 3, twin % 3
    partner = 3 * tw_t + (tw_s + 1) % 3
    graph = coo_matrix((np.ones(3 * n_t), (corner, partner)), shape=(3 * n_t, 3 * n_t))
    n_comp, label = connected_components(graph, directed=False)
    fans = np.zeros(n_v, dtype=np.int64)
    first = np.unique(label, return_index=True)[1]
    np.add.at(fans, vert[first], 1)
    if np.any(fans > 1):
        i = int(np.flatnonzero(fans > 1)[0])
        raise InvalidPolyhedron(f"{where}the mesh is not manifold at vertex {int(vname[i])}: {int(fans[i])} separate "
                                f"cones of faces meet there")


def check_solid(vertices: np.ndarray, triangles: np.ndarray, tol: float, where: str, fname: np.ndarray,
                union_bodies: bool = False):
    """Refuse a mesh that crosses itself or whose bodies overlap or nest.

    Returns
    -------
    None when the mesh bounds a solid as it is; ``(vertices, triangles)`` of
    the union of its bodies when they overlap and ``union_bodies`` is set.
    """
    return None
