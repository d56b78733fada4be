"""Polygon faces to a B-rep solid: :func:`mesh_to_solid`.

:func:`mesh_to_solid` builds an OCP solid with one planar face per polygon
face of a polyhedron (outer loop and holes), assembled directly from shared
vertices and edges into closed shells (no sewing): one solid per connected
piece of the surface, a cavity as an inner shell of the solid around it, and
a ``TopoDS_Compound`` of the solids when there are several. The steps: the
loops as half-edges (:func:`_loop_half_edges`), a plane per face
(:func:`_face_planes`), the edges' lines and tolerances (:func:`_edge_geometry`),
which shells make which solid (:func:`_shell_solids`), and the OCP shapes
(:func:`_assemble`). OCP is an optional dependency (see
:mod:`bipcad.cad.brep`).
"""
from __future__ import annotations

import gc
from dataclasses import dataclass

import numpy as np

from bipcad.cad.brep import require_ocp
from bipcad.core.errors import InvalidPolyhedron
from bipcad.core.polygons import diag_of
from bipcad.core.triangles import winding_numbers

__all__ = ["mesh_to_solid", "OCCT_CONFUSION"]

#: OCCT's ``Precision::Confusion()``: points closer than this (model units) are one point to
#: its B-rep checks and to a STEP reader, so an edge that short makes an invalid face.
OCCT_CONFUSION = 1e-7


@dataclass(frozen=True)
class _Loops:
    """The loops of a polyhedron as half-edges, in loop order, each matched to its edge.

    Attributes
    ----------
    u, v : (H,) int, the vertices each half-edge runs from and to
    face : (H,) int, the face whose loop it belongs to
    loop_start : (L + 1,) int, the half-edges of loop k are ``loop_start[k]:loop_start[k + 1]``
    loop_face : (L,) int, the face of each loop (a face's outer loop comes first)
    edge : (H,) int, the edge each half-edge runs
    forward : (H,) bool, the half-edge runs its edge ``edges[k, 0] -> edges[k, 1]``
    edges : (E, 2) int
    """

    u: np.ndarray
    v: np.ndarray
    face: np.ndarray
    loop_start: np.ndarray
    loop_face: np.ndarray
    edge: np.ndarray
    forward: np.ndarray
    edges: np.ndarray


@dataclass(frozen=True)
class _Planes:
    """One plane per face, with the measures of the face taken on it.

    Attributes
    ----------
    normals : (F, 3) float, unit normals, turned with each face's loops
    x_dir, y_dir : (F, 3) float, the plane frames (``x_dir``, ``y_dir``, normal right-handed)
    corner : (3,) float, the part's lowest corner, which the planes are taken about
    centre : (F, 3) float, a point of each plane, about ``corner``
    offset : (F,) float, ``normal . x`` of the plane, about ``corner``
    area2 : (F,) float, twice the area of each face
    flatness : (F,) float, the farthest a vertex of the face lies off its plane
    inside_out : bool, the faces enclose a negative volume
    """

    normals: np.ndarray
    x_dir: np.ndarray
    y_dir: np.ndarray
    corner: np.ndarray
    centre: np.ndarray
    offset: np.ndarray
    area2: np.ndarray
    flatness: np.ndarray
    inside_out: bool


@dataclass(frozen=True)
class _EdgeGeometry:
    """The straight line of each edge, its image on each face's plane, and the tolerances.

    Attributes
    ----------
    a : (E, 3) float, the start of each edge
    direction : (E, 3) float, unit direction
    length : (E,) float
    e_tol : (E,) float, the tolerance of each edge
    v_tol : (V,) float, the tolerance of each vertex
    by_edge : (E, 2) int, the two half-edges of each edge, the forward one first
    two_faces : (E,) bool, the edge's curve on each face's plane is stored (its two faces differ)
    start2d, dir2d : (H, 2) float, each half-edge's edge line in its face's plane frame
    """

    a: np.ndarray
    direction: np.ndarray
    length: np.ndarray
    e_tol: np.ndarray
    v_tol: np.ndarray
    by_edge: np.ndarray
    two_faces: np.ndarray
    start2d: np.ndarray
    dir2d: np.ndarray


def mesh_to_solid(poly):
    """An OCP solid (or compound of solids) with one planar face per polygon face of ``poly``.

    The B-rep is assembled directly, without sewing: one ``TopoDS_Vertex`` per
    polyhedron vertex, one straight ``TopoDS_Edge`` per polyhedron edge (shared
    by its two faces, which run it in opposite directions, with its curve on
    each face's plane stored), one wire per loop, one face per polygon face on
    its plane, one closed shell per connected piece of the surface (faces
    joined through shared edges). Tolerances are ``1e-9`` of the part's size,
    raised where a face's vertices lie off its plane by more (points read from
    a 32-bit STL file are planar to a few units of their last digit only).

    A shell facing outward bounds a solid; a shell facing inward (a cavity)
    becomes an inner shell of the solid whose outer shell is the nearest one
    around it. A polyhedron in several pieces (the ``S(t)`` of a morph whose
    result falls apart) gives a ``TopoDS_Compound`` of its solids.

    Parameters
    ----------
    poly : Polyhedron

    Returns
    -------
    TopoDS_Solid
        When the surface is one connected shell (or one shell with cavities).
    TopoDS_Compound
        Of one ``TopoDS_Solid`` per outward shell, when there are several.

    Raises
    ------
    InvalidPolyhedron
        When the loops do not pair their edges, the shells do not nest as the
        boundary of a solid (a cavity inside no solid, a shell inside another
        facing the same way), or the shape is not valid (BRepCheck).
    """
    require_ocp()
    from OCP.BRepCheck import BRepCheck_Analyzer

    x = np.asarray(poly.vertices, dtype=float)
    base = 1e-9 * max(diag_of(x), 1.0)
    loops = _loop_half_edges(poly)
    planes = _face_planes(poly, x, loops)
    geometry = _edge_geometry(x, loops, planes, base)
    shell_of, solids = _shell_solids(poly, loops, planes, geometry)
    # the build makes some ten OCP objects per edge, none of them in a reference cycle: the
    # cyclic garbage collector's passes over them would cost a third of the build
    collecting = gc.isenabled()
    gc.disable()
    try:
        shape = _assemble(x, loops, planes, geometry, base, shell_of, solids)
    finally:
        if collecting:
            gc.enable()
    if not BRepCheck_Analyzer(shape).IsValid():
        raise InvalidPolyhedron("the CAD solid built from the polyhedron is not valid (BRepCheck)")
    return shape


def _loop_half_edges(poly) -> _Loops:
    """The loops of ``poly`` as half-edges, in loop order, each matched to its edge.

    Edges are paired as :class:`~bipcad.polyhedron.base.Polyhedron` pairs them (so
    ``edges`` equals ``poly.edges``): edge ``k`` runs ``edges[k, 0] ->
    edges[k, 1]`` in one loop and the other way in another.
    """
    heads, sizes, loop_face = [], [], []
    for f, loops in enumerate(poly.face_loops):
        for lp in loops:
            heads.append(lp)
            sizes.append(len(lp))
            loop_face.append(f)
    u = np.concatenate(heads).astype(np.int64)
    sizes = np.asarray(sizes, dtype=np.int64)
    loop_start = np.concatenate([[0], np.cumsum(sizes)])
    nxt = np.arange(1, len(u) + 1)
    nxt[loop_start[1:] - 1] = loop_start[:-1]  # the last half-edge of a loop closes it
    v = u[nxt]
    loop_face = np.asarray(loop_face, dtype=np.int64)
    face = np.repeat(loop_face, sizes)
    n_v = len(poly.vertices)
    key = np.minimum(u, v) * n_v + np.maximum(u, v)
    order = np.lexsort((u > v, key))  # per key: the half running u < v first
    key_s = key[order]
    if len(key_s) % 2 or np.any(key_s[0::2] != key_s[1::2]):
        raise InvalidPolyhedron("the face loops of the polyhedron do not pair their edges")
    first, second = order[0::2], order[1::2]
    edges = np.stack([u[first], v[first]], axis=1)
    edge = np.empty(len(u), dtype=np.int64)
    edge[first] = np.arange(len(first))
    edge[second] = np.arange(len(first))
    forward = np.zeros(len(u), dtype=bool)
    forward[first] = True
    return _Loops(u, v, face, loop_start, loop_face, edge, forward, edges)


def _face_planes(poly, x: np.ndarray, loops: _Loops) -> _Planes:
    """One plane per face: the face's normal, midway between its vertices."""
    n_f = len(poly.face_loops)
    u, v, face = loops.u, loops.v, loops.face
    o = x.min(axis=0)  # areas and offsets about a point of the part, not the origin
    xo = x - o
    normals = np.array(poly.face_normals, dtype=float)
    newell = np.zeros((n_f, 3))  # twice the vector area of each face (holes count negative)
    np.add.at(newell, face, np.cross(xo[u], xo[v]))
    area2 = np.einsum("ij,ij->i", newell, normals)
    normals[area2 < 0] *= -1.0  # a plane must turn with its face's loops
    area2 = np.abs(area2)
    height = np.einsum("ij,ij->i", normals[face], xo[u])
    hi = np.full(n_f, -np.inf)
    lo = np.full(n_f, np.inf)
    np.maximum.at(hi, face, height)
    np.minimum.at(lo, face, height)
    offset = 0.5 * (hi + lo)
    centre = np.zeros((n_f, 3))
    np.add.at(centre, face, xo[u])
    centre /= np.bincount(face, minlength=n_f)[:, None]
    centre += (offset - np.einsum("ij,ij->i", centre, normals))[:, None] * normals
    helper = np.zeros((n_f, 3))
    helper[np.arange(n_f), np.argmin(np.abs(normals), axis=1)] = 1.0
    x_dir = np.cross(helper, normals)
    x_dir /= np.linalg.norm(x_dir, axis=1)[:, None]
    y_dir = np.cross(normals, x_dir)
    # the divergence theorem over the faces: a negative volume is a shell turned inside out
    inside_out = float(np.dot(offset, area2)) < 0
    return _Planes(normals, x_dir, y_dir, o, centre, offset, area2, 0.5 * (hi - lo), inside_out)


def _edge_geometry(x: np.ndarray, loops: _Loops, planes: _Planes, base: float) -> _EdgeGeometry:
    """The edges' lines (3D, and on each face's plane, with the same parameter) and
    tolerances: tight, but never below the flatness of the faces an edge lies on."""
    edges, edge, face, forward = loops.edges, loops.edge, loops.face, loops.forward
    n_e = len(edges)
    e_tol = np.full(n_e, base)
    np.maximum.at(e_tol, edge, base + 1.5 * planes.flatness[face])
    v_tol = np.full(len(x), base)
    np.maximum.at(v_tol, edges[:, 0], e_tol)
    np.maximum.at(v_tol, edges[:, 1], e_tol)
    a = x[edges[:, 0]]
    length = np.linalg.norm(x[edges[:, 1]] - a, axis=1)
    if np.any(length <= base):
        raise InvalidPolyhedron(f"the polyhedron has an edge shorter than {base:.3g} (1e-9 of its size)")
    direction = (x[edges[:, 1]] - a) / length[:, None]
    x_dir, y_dir = planes.x_dir[face], planes.y_dir[face]
    rel = a[edge] - planes.corner - planes.centre[face]
    start2d = np.stack([np.einsum("ij,ij->i", rel, x_dir), np.einsum("ij,ij->i", rel, y_dir)], axis=1)
    dir2d = np.stack([np.einsum("ij,ij->i", direction[edge], x_dir),
                      np.einsum("ij,ij->i", direction[edge], y_dir)], axis=1)
    by_edge = np.empty((n_e, 2), dtype=np.int64)
    by_edge[edge[forward], 0] = np.flatnonzero(forward)
    by_edge[edge[~forward], 1] = np.flatnonzero(~forward)
    # an edge one face runs both ways (a slit) would need a seam: leave its curves on the plane to OCCT
    two_faces = face[by_edge[:, 0]] != face[by_edge[:, 1]]
    return _EdgeGeometry(a, direction, length, e_tol, v_tol, by_edge, two_faces, start2d, dir2d)


def _shell_solids(poly, loops: _Loops, planes: _Planes, geometry: _EdgeGeometry):
    """The shells (the faces joined through shared edges) and the solids they make.

    Returns
    -------
    shell_of : (F,) int, the shell of each face
    solids : list of list of int, per solid its shells (outer shell first, then its cavities)
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n_f, n_e = len(planes.normals), len(loops.edges)
    ends = loops.face[geometry.by_edge]
    n_shells, shell_of = connected_components(
        coo_matrix((np.ones(n_e), (ends[:, 0], ends[:, 1])), shape=(n_f, n_f)), directed=False)
    if n_shells == 1:
        return shell_of, [[0]]
    volume6 = np.bincount(shell_of, weights=planes.offset * planes.area2, minlength=n_shells)  # 6 x signed volume
    return shell_of, _nest_shells(poly, shell_of, volume6 if not planes.inside_out else -volume6)


def _nest_shells(poly, shell_of, volume6):
    """Which shells make which solid: a list, per solid, of its shells (outer shell first).

    ``volume6`` is six times each shell's signed volume, positive for a shell facing
    outward. Each shell is placed in the innermost shell around it (bounding boxes
    first, then the winding number of one of its vertices: the shells of a valid
    polyhedron do not cross, so one vertex tells). An outward shell must lie in no
    shell or in a cavity; a cavity in an outward shell, whose solid it joins."""
    n = len(volume6)
    tri_shell = shell_of[poly.triangle_faces]
    corners = poly.vertices[poly.triangles]  # (T, 3, 3)
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    np.minimum.at(lo, tri_shell, corners.min(axis=1))
    np.maximum.at(hi, tri_shell, corners.max(axis=1))
    probe = np.empty((n, 3))
    probe[tri_shell] = corners[:, 0]  # a vertex of each shell (any one will do)
    # box r holds box s: only then can shell r hold shell s
    holds = np.all(lo[:, None] <= lo[None], axis=2) & np.all(hi[None] <= hi[:, None], axis=2)
    np.fill_diagonal(holds, False)
    size = np.abs(volume6)
    parent = np.full(n, -1, dtype=np.int64)
    # the triangles of each shell as one slice of a sort (not a pass over all per pair)
    by_shell = np.argsort(tri_shell, kind="stable")
    bounds = np.searchsorted(tri_shell[by_shell], np.arange(n + 1))
    for r, s in zip(*np.nonzero(holds)):
        if parent[s] >= 0 and size[r] >= size[parent[s]]:
            continue  # not smaller than the smallest shell around s so far
        if abs(winding_numbers(poly.vertices, poly.triangles[by_shell[bounds[r]:bounds[r + 1]]], probe[s])[0]) > 0.5:
            parent[s] = r  # the smallest shell around s so far: shells that do not cross nest
    return _solids_of(parent, volume6 > 0)


def _solids_of(parent: np.ndarray, outward: np.ndarray) -> list:
    """The solids of nested shells: per outward shell, itself and the cavities whose
    innermost shell around them it is (``parent[s]``, -1 for none).

    Raises
    ------
    InvalidPolyhedron
        For an outward shell directly inside another, or a cavity inside no
        outward shell.
    """
    solids, index = [], {}
    for s in np.flatnonzero(outward):
        if parent[s] >= 0 and outward[parent[s]]:
            raise InvalidPolyhedron("the polyhedron has a shell inside another shell that faces the same way "
                                    "(outward); a solid in a solid must lie in a cavity (a shell facing inward)")
        index[s] = len(solids)
        solids.append([int(s)])
    for s in np.flatnonzero(~outward):
        if parent[s] < 0 or not outward[parent[s]]:
            where = "in no other shell" if parent[s] < 0 else "directly inside another cavity"
            raise InvalidPolyhedron(f"the polyhedron has a cavity (a shell facing inward) {where}; "
                                    f"a cavity must lie inside a solid")
        solids[index[parent[s]]].append(int(s))
    return solids


def _assemble(x, loops: _Loops, planes: _Planes, geometry: _EdgeGeometry, base: float, shell_of, solids):
    """The OCP shapes of :func:`mesh_to_solid`: ``solids`` lists the shells (labels of
    ``shell_of``, the shell of each face) of each solid, outer shell first."""
    from OCP.BRep import BRep_Builder

    B = BRep_Builder()
    faces = _plane_faces(B, planes, base)
    verts = _vertices(B, x, geometry.v_tol)
    half = _half_edges(B, loops, geometry, faces, verts)
    _add_wires(B, loops, half, faces)
    return _solid_shape(B, faces, shell_of, solids, planes.inside_out)


def _plane_faces(B, planes: _Planes, base: float) -> list:
    """One empty ``TopoDS_Face`` per face, on its plane."""
    from OCP.Geom import Geom_Plane
    from OCP.gp import gp_Ax3, gp_Dir, gp_Pln, gp_Pnt
    from OCP.TopoDS import TopoDS_Face

    faces = []
    for c, n, d in zip((planes.centre + planes.corner).tolist(), planes.normals.tolist(), planes.x_dir.tolist()):
        fc = TopoDS_Face()
        B.MakeFace(fc, Geom_Plane(gp_Pln(gp_Ax3(gp_Pnt(*c), gp_Dir(*n), gp_Dir(*d)))), base)
        faces.append(fc)
    return faces


def _vertices(B, x: np.ndarray, v_tol: np.ndarray) -> list:
    """One ``TopoDS_Vertex`` per vertex, with its tolerance."""
    from OCP.gp import gp_Pnt
    from OCP.TopoDS import TopoDS_Vertex

    verts = []
    for p, t in zip(x.tolist(), v_tol.tolist()):
        vx = TopoDS_Vertex()
        B.MakeVertex(vx, gp_Pnt(*p), t)
        verts.append(vx)
    return verts


def _half_edges(B, loops: _Loops, geometry: _EdgeGeometry, faces: list, verts: list) -> list:
    """One straight ``TopoDS_Edge`` per edge, shared by its two faces; returned per
    half-edge, oriented as the half-edge runs it."""
    from OCP.Geom import Geom_Line
    from OCP.Geom2d import Geom2d_Line
    from OCP.gp import gp_Dir, gp_Dir2d, gp_Pnt, gp_Pnt2d
    from OCP.TopoDS import TopoDS_Edge

    g = geometry
    shapes = []  # per edge: (reversed, forward)
    face_l, vt, s2, d2 = loops.face.tolist(), g.v_tol.tolist(), g.start2d.tolist(), g.dir2d.tolist()
    for (i, j), p, d, n, t, (h0, h1), pc in zip(loops.edges.tolist(), g.a.tolist(), g.direction.tolist(),
                                                g.length.tolist(), g.e_tol.tolist(), g.by_edge.tolist(),
                                                g.two_faces.tolist()):
        e = TopoDS_Edge()
        B.MakeEdge(e, Geom_Line(gp_Pnt(*p), gp_Dir(*d)), t)
        if pc:
            B.UpdateEdge(e, Geom2d_Line(gp_Pnt2d(*s2[h0]), gp_Dir2d(*d2[h0])), faces[face_l[h0]], t)
            B.UpdateEdge(e, Geom2d_Line(gp_Pnt2d(*s2[h1]), gp_Dir2d(*d2[h1])), faces[face_l[h1]], t)
        B.Range(e, 0.0, n)
        vi, vj = verts[i], verts[j]
        B.Add(e, vi)  # a new vertex is FORWARD: the start of the edge
        B.Add(e, vj.Reversed())
        B.UpdateVertex(vi, 0.0, e, vt[i])
        B.UpdateVertex(vj, n, e, vt[j])
        shapes.append((e.Reversed(), e))
    return [shapes[k][fw] for k, fw in zip(loops.edge.tolist(), loops.forward.tolist())]


def _add_wires(B, loops: _Loops, half: list, faces: list) -> None:
    """One closed wire per loop, added to its face (a face's outer loop comes first)."""
    from OCP.TopoDS import TopoDS_Wire

    starts = loops.loop_start.tolist()
    for k, f in enumerate(loops.loop_face.tolist()):
        w = TopoDS_Wire()
        B.MakeWire(w)
        for h in half[starts[k]:starts[k + 1]]:
            B.Add(w, h)
        w.Closed(True)
        B.Add(faces[f], w)


def _solid_shape(B, faces: list, shell_of, solids, inside_out: bool):
    """The faces as closed shells, the shells as solids: one ``TopoDS_Solid``, or a
    ``TopoDS_Compound`` of them."""
    from OCP.TopoDS import TopoDS_Compound, TopoDS_Shell, TopoDS_Solid

    if len(solids) == 1 and len(solids[0]) == 1:  # one connected surface: all the faces make the shell
        shell = TopoDS_Shell()
        B.MakeShell(shell)
        for fc in faces:
            B.Add(shell, fc)
        shell.Closed(True)
        solid = TopoDS_Solid()
        B.MakeSolid(solid)
        B.Add(solid, shell.Reversed() if inside_out else shell)
        return solid
    shells = []
    for _ in range(int(shell_of.max()) + 1):
        shell = TopoDS_Shell()
        B.MakeShell(shell)
        shells.append(shell)
    for fc, s in zip(faces, shell_of.tolist()):
        B.Add(shells[s], fc)
    out = []
    for members in solids:  # its outer shell, then its cavities (their faces already face into the cavity)
        solid = TopoDS_Solid()
        B.MakeSolid(solid)
        for s in members:
            shells[s].Closed(True)
            B.Add(solid, shells[s].Reversed() if inside_out else shells[s])
        out.append(solid)
    if len(out) == 1:
        return out[0]
    comp = TopoDS_Compound()
    B.MakeCompound(comp)
    for solid in out:
        B.Add(comp, solid)
    return comp
