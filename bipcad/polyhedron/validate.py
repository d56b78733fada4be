"""Validation of a welded triangle mesh as the boundary of a solid.

Each check raises :class:`bipcad.core.errors.InvalidPolyhedron` naming the problem
and where it is, in the caller's own vertex and face numbers (``vname[i]``
is the caller's vertex of our vertex ``i``, ``fname[j]`` the caller's face of
our triangle ``j``).
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from bipcad.core.errors import InvalidPolyhedron
from bipcad.polyhedron.faces import HalfEdges
from bipcad.core.triangles import cross3, triangle_normals

__all__ = ["check_edges", "check_vertex_manifold", "signed_volume"]

_UNION_HINT = "; pass union_bodies=True (bipcad: --union-bodies) to use their union"


def signed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Enclosed volume, summed about a point of the mesh: about the origin, a part at
    x = 5000 would lose 11 of its 16 digits to cancellation."""
    if len(triangles) == 0:
        return 0.0
    o = vertices.min(axis=0)
    a, b, c = (vertices[triangles[:, k]] - o for k in range(3))
    return float(np.einsum("ij,ij->i", a, cross3(b, c)).sum() / 6.0)


def check_edges(tri: np.ndarray, n_v: int, where: str, vname: np.ndarray, fname: np.ndarray) -> None:
    """Every edge must be shared by exactly two triangles that run it opposite ways.

    Parameters
    ----------
    tri : (m, 3) int
    n_v : int, the number of vertices
    where : str, the message prefix ("part.stl: ")
    vname, fname : (n_v,) int and (m,) int, the caller's number of each vertex and triangle

    Raises
    ------
    InvalidPolyhedron
        For a boundary edge (the mesh is not closed), an edge of more than two
        faces (not manifold), or two faces running an edge the same way.
    """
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
    # every corner of one component is at the same vertex: count the components per vertex
    component_vertex = np.empty(n_comp, dtype=np.int64)
    component_vertex[label] = vert
    fans = np.bincount(component_vertex, minlength=n_v)
    if np.any(fans > 1):
        i = int(np.flatnonzero(fans > 1)[0])
        raise InvalidPolyhedron(f"{where}the mesh is not manifold at vertex {int(vname[i])}: {int(fans[i])} separate "
                                f"cones of faces meet there")


def check_solid(vertices: np.ndarray, triangles: np.ndarray, tol: float, where: str, fname: np.ndarray,
                union_bodies: bool = False):
    """Refuse a mesh that crosses itself, or whose bodies overlap or nest.

    A closed, oriented, manifold mesh of one shell that is locally convex at
    every edge and of genus 0 bounds a convex solid and cannot cross itself,
    so that common case costs one pass over the edges; every other mesh gets
    the crossing test of :func:`bipcad.polyhedron.intersect.crossing_triangles` and, with
    several shells, the nesting test of :func:`bipcad.polyhedron.intersect.shell_problems`.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
        Closed, edge- and vertex-manifold, oriented outward overall.
    tol : float
        Crossings shallower than this are touches, not crossings.
    where : str
        Message prefix naming the input ("part.stl: ").
    fname : (m,) int
        The caller's face number of each triangle.
    union_bodies : bool
        Overlapping or nested bodies are unioned instead of refused.

    Returns
    -------
    None when the mesh bounds a solid as it is; ``(vertices, triangles)`` of
    the union of its bodies when they overlap and ``union_bodies`` is set.

    Raises
    ------
    InvalidPolyhedron
        Naming two crossing faces, or the shell that nests wrongly.
    """
    from bipcad.polyhedron.intersect import crossing_triangles, shell_problems, shells, union_shells

    labels = shells(triangles, len(vertices))
    n_shells = int(labels.max()) + 1
    if n_shells == 1 and _convex_sphere(vertices, triangles, tol):
        return None
    pairs = crossing_triangles(vertices, triangles, tol, max_pairs=1)
    if len(pairs):
        a, b = (int(x) for x in pairs[0])
        if labels[a] != labels[b]:
            if union_bodies:
                return union_shells(vertices, triangles, labels)
            raise InvalidPolyhedron(f"{where}the mesh holds {n_shells} bodies that overlap: face {int(fname[a])} "
                                    f"crosses face {int(fname[b])} of another body{_UNION_HINT}")
        raise InvalidPolyhedron(f"{where}the surface crosses itself: faces {int(fname[a])} and {int(fname[b])} "
                                f"cross (repair the mesh, e.g. with a Boolean union of its parts in your CAD tool)")
    if n_shells == 1:
        return None
    problems = shell_problems(vertices, triangles, labels, tol)
    if not problems:
        return None
    if problems[0].kind == "nested" and union_bodies:
        return union_shells(vertices, triangles, labels)
    _refuse_nesting(problems[0], where, fname)


def _refuse_nesting(problem, where: str, fname: np.ndarray):
    """Raise the :class:`InvalidPolyhedron` of a shell that nests wrongly (a
    :class:`bipcad.polyhedron.intersect.ShellProblem`), naming the caller's face."""
    face = int(fname[problem.triangle])
    if problem.kind == "nested":
        raise InvalidPolyhedron(f"{where}a body lies inside another body with the same orientation (the shell of "
                                f"face {face}): its volume would count twice{_UNION_HINT}")
    raise InvalidPolyhedron(f"{where}an inward-facing shell (face {face}) lies inside no body: a cavity outside "
                            f"the solid (is that shell's orientation reversed?)")


def _across_edges(vertices: np.ndarray, triangles: np.ndarray):
    """Per half-edge: its triangle, the triangle across it, the triangles' unit normals
    and twice their areas, and how far the far corner of the neighbour lies above
    this triangle's plane (signed: > 0 is a reflex edge)."""
    t = np.asarray(triangles, dtype=np.int64)
    half = HalfEdges(t, len(vertices))
    normals, twice = triangle_normals(vertices, t)
    own, other = half.triangle, half.triangle[half.twin]
    far = half.opposite[half.twin]
    height = np.einsum("ij,ij->i", normals[own], vertices[far] - vertices[t[own, 0]])
    return own, other, normals, twice, height


def _convex_sphere(vertices: np.ndarray, triangles: np.ndarray, tol: float) -> bool:
    """One shell of genus 0 that is convex (within ``tol``) at every edge: the
    boundary of a convex solid (a closed locally convex surface of Euler
    characteristic 2 is embedded)."""
    n_v, n_t = len(vertices), len(triangles)
    if n_v - 3 * n_t // 2 + n_t != 2:
        return False
    own, _, _, twice, height = _across_edges(vertices, triangles)
    return bool(np.all((height <= tol) | (twice[own] == 0)))


def check_folds(vertices: np.ndarray, triangles: np.ndarray, tol: float, flat: np.ndarray, where: str,
                fname: np.ndarray) -> None:
    """Refuse a surface that folds back on itself: two neighbouring triangles in one
    plane (within ``tol``) that face opposite ways enclose a fin or a crack of no
    thickness, which the crossing test (proper crossings only) does not see.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
        Closed, edge-manifold, oriented.
    tol : float
    flat : (m,) bool
        Triangles of no area (no normal to compare).
    where : str
    fname : (m,) int
        The caller's face of each triangle.
    """
    own, other, normals, _, height = _across_edges(vertices, triangles)
    facing = np.einsum("ij,ij->i", normals[own], normals[other]) < 0
    coplanar = np.abs(height) <= tol
    folded = facing & coplanar & ~flat[own] & ~flat[other]
    if folded.any():
        h = int(np.flatnonzero(folded)[0])
        raise InvalidPolyhedron(f"{where}the surface folds back on itself: faces {int(fname[own[h]])} and "
                                f"{int(fname[other[h]])} lie in one plane facing opposite ways (a fin or crack "
                                f"of no thickness)")
