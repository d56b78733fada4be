"""The control polyhedron: a boundary representation with polygon faces.

The paper (section 6) represents a control solid by "a standard bi-directional
incidence graph which defines each face by the set of its bounding edges and
defines each edge by its two vertices". :class:`Polyhedron` is that graph:

* ``vertices``  : (V, 3) float, the points;
* ``faces``     : one :class:`Face` per planar face, with its outward unit
  normal and its loops (outer loop first, counter-clockwise seen from outside;
  then holes, clockwise);
* ``edges``     : (E, 2) int, each edge ``(u, v)`` oriented as it runs in the
  loop of ``edge_faces[:, 0]`` (its *left* face); ``edge_faces[:, 1]`` holds
  the face on the other side, which runs it ``v -> u``;
* vertex -> incident edges in CSR form (:meth:`Polyhedron.vertex_edges`).

Triangle meshes come in through :meth:`Polyhedron.from_mesh`, which validates
them (closed, edge- and vertex-manifold, consistently oriented, positive
volume, finite) and merges adjacent coplanar triangles into polygon faces, so
that a box is 6 faces, not 12 triangles: the Minkowski construction depends on
the faces, and a CAD solid's flat faces are what make it degenerate.
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .errors import InvalidPolyhedron
from .tolerance import TOL, Tolerance

__all__ = ["Face", "Polyhedron"]


@dataclass(frozen=True)
class Face:
    """A planar face of a polyhedron.

    Attributes
    ----------
    normal : (3,) float
        Outward unit normal.
    loops : tuple of (k,) int
        Vertex indices of each loop; the outer loop first (counter-clockwise
        seen from outside), then the holes (clockwise).
    """

    normal: np.ndarray
    loops: tuple

    @property
    def outer(self) -> np.ndarray:
        """(k,) int: the outer loop."""
        return self.loops[0]

    @property
    def holes(self) -> tuple:
        """Tuple of (k,) int: the hole loops (empty for most faces)."""
        return self.loops[1:]


def _unit(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norms = np.linalg.norm(vectors, axis=-1)
    safe = np.where(norms > 0, norms, 1.0)
    return vectors / safe[..., None], norms


def _plane_frame(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (e1, e2) with e1 x e2 = normal."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    return e1, e2


def _triangulate_face(points: np.ndarray, loops: Sequence[np.ndarray], normal: np.ndarray) -> np.ndarray:
    """Triangles (k, 3) of vertex indices covering a planar face with holes."""
    outer = loops[0]
    if len(loops) == 1:
        if len(outer) == 3:
            return outer[None, :].copy()
        e1, e2 = _plane_frame(normal)
        p = points[outer]
        d = np.roll(p, -1, axis=0) - p
        turn = np.cross(d, np.roll(d, -1, axis=0)) @ normal
        if np.all(turn >= 0):  # convex: a fan is exact
            k = len(outer)
            return np.stack([np.full(k - 2, outer[0]), outer[1:-1], outer[2:]], axis=1)
    import mapbox_earcut

    e1, e2 = _plane_frame(normal)
    ring = np.concatenate(loops)
    xy = np.stack([points[ring] @ e1, points[ring] @ e2], axis=1)
    ends = np.cumsum([len(lp) for lp in loops]).astype(np.uint32)
    tri = mapbox_earcut.triangulate_float64(xy, ends).astype(np.int64).reshape(-1, 3)
    tri = ring[tri]
    # earcut's winding follows the input ring; make it agree with the normal
    if len(tri):
        a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
        flip = np.cross(b - a, c - a) @ normal < 0
        tri[flip] = tri[flip][:, ::-1]
    return tri


def _triangulate_faces(points: np.ndarray, face_loops: Sequence[tuple], normals: np.ndarray):
    """Triangles of every face, in face order: ``(triangles (T, 3) int, face of each (T,) int)``.

    Faces of one convex loop (most faces of a tessellated curved solid) are fanned
    in batches of equal loop length; the rest go through :func:`_triangulate_face`."""
    out_tris, out_faces = [], []
    simple = np.array([len(loops) == 1 for loops in face_loops], dtype=bool)
    sizes = np.array([len(loops[0]) for loops in face_loops], dtype=np.int64)
    rest = ~simple
    for k in np.unique(sizes[simple]):
        faces = np.flatnonzero(simple & (sizes == k))
        ring = np.stack([face_loops[f][0] for f in faces])  # (m, k)
        if k == 3:
            convex = np.ones(len(faces), dtype=bool)
        else:
            p = points[ring]
            d = np.roll(p, -1, axis=1) - p
            turn = np.einsum("mkj,mj->mk", np.cross(d, np.roll(d, -1, axis=1)), normals[faces])
            convex = np.all(turn >= 0, axis=1)
            rest[faces[~convex]] = True
        fan = np.stack([np.repeat(ring[convex, :1], k - 2, axis=1), ring[convex, 1:-1], ring[convex, 2:]], axis=2)
        out_tris.append(fan.reshape(-1, 3))
        out_faces.append(np.repeat(faces[convex], k - 2))
    for f in np.flatnonzero(rest):
        ft = _triangulate_face(points, face_loops[f], normals[f])
        out_tris.append(ft)
        out_faces.append(np.full(len(ft), f, dtype=np.int64))
    tris = np.concatenate(out_tris).astype(np.int64) if out_tris else np.zeros((0, 3), dtype=np.int64)
    faces = np.concatenate(out_faces).astype(np.int64) if out_faces else np.zeros(0, dtype=np.int64)
    order = np.argsort(faces, kind="stable")  # face order, as one face after another
    return tris[order], faces[order]


class Polyhedron:
    """A closed, oriented, manifold polyhedron with planar polygon faces.

    Build one with :meth:`from_mesh` or :meth:`load`; the constructor takes
    already validated arrays and is internal.
    """

    def __init__(self, vertices, face_normals, face_loops, triangles, triangle_faces,
                 tolerance: Tolerance = TOL, name: str | None = None):
        self.vertices = np.ascontiguousarray(vertices, dtype=float)
        self.face_normals = np.ascontiguousarray(face_normals, dtype=float)
        # face_loops[f] is a tuple of int arrays: outer loop then holes
        self.face_loops = tuple(tuple(np.asarray(lp, dtype=np.int64) for lp in loops) for loops in face_loops)
        self.triangles = np.ascontiguousarray(triangles, dtype=np.int64).reshape(-1, 3)
        self.triangle_faces = np.ascontiguousarray(triangle_faces, dtype=np.int64)
        self.tolerance = tolerance
        self.name = name
        self._build_edges()
        self._convex = None

    # ------------------------------------------------------------------ faces
    @property
    def faces(self) -> tuple[Face, ...]:
        """One :class:`Face` per planar face."""
        return tuple(Face(self.face_normals[i], loops) for i, loops in enumerate(self.face_loops))

    @property
    def face_offsets(self) -> np.ndarray:
        """(F,) float: ``normal . x`` of each face plane."""
        first = np.array([loops[0][0] for loops in self.face_loops], dtype=np.int64)
        return np.einsum("ij,ij->i", self.face_normals, self.vertices[first])

    @property
    def face_has_holes(self) -> np.ndarray:
        """(F,) bool."""
        return np.array([len(loops) > 1 for loops in self.face_loops], dtype=bool)

    # ------------------------------------------------------------------ edges
    def _build_edges(self) -> None:
        heads, tails, owners = [], [], []
        for f, loops in enumerate(self.face_loops):
            for lp in loops:
                heads.append(lp)
                tails.append(np.roll(lp, -1))
                owners.append(np.full(len(lp), f, dtype=np.int64))
        u = np.concatenate(heads)
        v = np.concatenate(tails)
        f = np.concatenate(owners)
        n_v = len(self.vertices)
        key = np.minimum(u, v) * n_v + np.maximum(u, v)
        order = np.lexsort((u > v, key))  # per key: the u<v half first
        key_s = key[order]
        if len(key_s) % 2 or np.any(key_s[0::2] != key_s[1::2]):
            raise InvalidPolyhedron("internal: face loops do not pair their edges")
        first, second = order[0::2], order[1::2]
        self.edges = np.stack([u[first], v[first]], axis=1)
        self.edge_faces = np.stack([f[first], f[second]], axis=1)
        # vertex -> edges (CSR)
        ends = self.edges.ravel()
        ids = np.repeat(np.arange(len(self.edges)), 2)
        order = np.argsort(ends, kind="stable")
        self._ve_index = ids[order]
        self._ve_offset = np.concatenate([[0], np.cumsum(np.bincount(ends, minlength=n_v))])

    def vertex_edges(self, vertex: int) -> np.ndarray:
        """(k,) int: the edges incident to ``vertex``."""
        return self._ve_index[self._ve_offset[vertex]:self._ve_offset[vertex + 1]]

    @property
    def vertex_degree(self) -> np.ndarray:
        """(V,) int: number of edges at each vertex."""
        return np.diff(self._ve_offset)

    @property
    def edge_convexity(self) -> np.ndarray:
        """(E,) float: ``(n_left x n_right) . unit(v - u)``; > 0 convex, < 0 reflex."""
        nl = self.face_normals[self.edge_faces[:, 0]]
        nr = self.face_normals[self.edge_faces[:, 1]]
        d, _ = _unit(self.vertices[self.edges[:, 1]] - self.vertices[self.edges[:, 0]])
        return np.einsum("ij,ij->i", np.cross(nl, nr), d)

    @property
    def convex_edges(self) -> np.ndarray:
        """(E,) bool: edges whose dihedral angle is convex (within tolerance)."""
        return self.edge_convexity > -self.tolerance.angle

    # --------------------------------------------------------------- measures
    @property
    def volume(self) -> float:
        return _signed_volume(self.vertices, self.triangles)

    @property
    def area(self) -> float:
        t = self.vertices[self.triangles]
        return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float: min and max corner."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def is_convex(self) -> bool:
        """True when the polyhedron is convex (one shell, every edge convex,
        no face with holes, and its volume equals that of its convex hull)."""
        if self._convex is None:
            self._convex = self._check_convex()
        return self._convex

    def _check_convex(self) -> bool:
        if self.face_has_holes.any() or not np.all(self.convex_edges):
            return False
        n_shells, _ = connected_components(
            coo_matrix((np.ones(len(self.edges)), (self.edges[:, 0], self.edges[:, 1])),
                       shape=(len(self.vertices),) * 2), directed=False)
        if n_shells != 1:
            return False
        from scipy.spatial import ConvexHull

        hull = ConvexHull(self.vertices)
        # a vertex pushed inwards by d changes the volume by at most d times the area
        return abs(hull.volume - self.volume) <= 4.0 * self.tolerance.linear(self.vertices) * self.area

    def support(self, directions: np.ndarray) -> np.ndarray:
        """Support function ``h(u) = max_x u . x``.

        Parameters
        ----------
        directions : (3,) or (n, 3) float

        Returns
        -------
        h : float or (n,) float
        """
        d = np.asarray(directions, dtype=float)
        return (d @ self.vertices.T).max(axis=-1)

    # ------------------------------------------------------------- transforms
    def transformed(self, matrix: np.ndarray) -> "Polyhedron":
        """A copy moved by a 4x4 rigid or similarity transform (no reflection)."""
        m = np.asarray(matrix, dtype=float)
        if m.shape != (4, 4):
            raise ValueError(f"expected a 4x4 matrix, got shape {m.shape}")
        lin = m[:3, :3]
        if np.linalg.det(lin) <= 0:
            raise ValueError("the transform reflects or flattens the solid (determinant <= 0)")
        v = self.vertices @ lin.T + m[:3, 3]
        n = np.linalg.inv(lin).T @ self.face_normals.T
        n = (n / np.linalg.norm(n, axis=0)).T
        return Polyhedron(v, n, self.face_loops, self.triangles, self.triangle_faces, self.tolerance, self.name)

    def translated(self, offset) -> "Polyhedron":
        m = np.eye(4)
        m[:3, 3] = offset
        return self.transformed(m)

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.triangles, process=False)

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return (f"<Polyhedron{label}: {len(self.vertices)} vertices, {len(self.edges)} edges, "
                f"{len(self.face_loops)} faces, {'convex' if self.is_convex else 'non-convex'}>")

    # ----------------------------------------------------------- constructors
    @classmethod
    def from_mesh(cls, vertices, faces, tolerance: Tolerance = TOL, name: str | None = None) -> "Polyhedron":
        """Validate a mesh and build its polygon-face boundary representation.

        Parameters
        ----------
        vertices : (n, 3) float
        faces : (m, 3) int, or a sequence of polygons (sequences of vertex
            indices, each planar, counter-clockwise seen from outside)
        tolerance : Tolerance
        name : str, optional
            Used in error messages ("in 'cube.stl': ...").

        Raises
        ------
        InvalidPolyhedron
            With a message naming the problem and where it is.
        """
        where = f"{name}: " if name else ""
        try:
            v = np.asarray(vertices, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidPolyhedron(f"{where}vertices are not an (n, 3) array of numbers ({exc})") from None
        if v.ndim != 2 or v.shape[1] != 3:
            raise InvalidPolyhedron(f"{where}vertices must have shape (n, 3), got {v.shape}")
        bad = ~np.isfinite(v).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InvalidPolyhedron(f"{where}{int(bad.sum())} vertices have non-finite coordinates, "
                                    f"first vertex {i} = {v[i].tolist()}")
        tri, fname = _triangles_from_faces(v, faces, where)
        if len(tri) == 0:
            raise InvalidPolyhedron(f"{where}the mesh has no faces")
        if tri.min() < 0 or tri.max() >= len(v):
            i = int(np.flatnonzero((tri < 0).any(axis=1) | (tri >= len(v)).any(axis=1))[0])
            raise InvalidPolyhedron(f"{where}face {i} refers to vertex {tri[i].tolist()} but there are "
                                    f"only {len(v)} vertices")
        # merge coincident vertices (STL files are triangle soups); messages name the
        # caller's own numbers: vname[i] is the caller's index of our vertex i, fname[j]
        # the caller's face of our triangle j
        v, vname, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
        tri = inverse.reshape(-1)[tri]
        keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
        tri, fname = tri[keep], fname[keep]
        if len(tri) == 0:
            raise InvalidPolyhedron(f"{where}every face is degenerate (repeated vertices)")
        # drop unreferenced vertices
        used = np.unique(tri)
        remap = np.full(len(v), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        v, tri, vname = v[used], remap[tri], vname[used]
        tolerance = tolerance.adapted_to(v)
        lin = tolerance.linear(v)
        a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
        cross = np.cross(b - a, c - a)
        twice_area = np.linalg.norm(cross, axis=1)
        longest = np.maximum.reduce([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                                     np.linalg.norm(a - c, axis=1)])
        # only numerically flat triangles are refused: a thin sliver is a valid face
        flat = twice_area <= 1e-12 * max(diag_of(v), 1e-300) * longest
        if flat.any():
            i = int(np.flatnonzero(flat)[0])
            raise InvalidPolyhedron(f"{where}{int(flat.sum())} triangles have zero area, first face "
                                    f"{int(fname[i])} (vertices {vname[tri[i]].tolist()})")
        _check_edges(tri, len(v), where, vname, fname)
        _check_vertex_manifold(tri, len(v), where, vname)
        volume = _signed_volume(v, tri)
        diag = diag_of(v)
        if abs(volume) <= tolerance.relative * diag ** 3:
            raise InvalidPolyhedron(f"{where}the mesh encloses zero volume (it is flat or its shells cancel)")
        if volume < 0:
            warnings.warn(f"{where}the mesh is oriented inward; flipped it", stacklevel=2)
            tri = tri[:, ::-1].copy()
            cross = -cross
        normals = cross / twice_area[:, None]
        return cls._from_valid_triangles(v, tri, normals, tolerance, lin, name)

    @classmethod
    def from_internal(cls, vertices, triangles, tolerance: Tolerance = TOL, name: str | None = None) -> "Polyhedron":
        """A polyhedron from a mesh that bipcad itself computed (a cut piece, a union).

        Internal results are not user input: rounding slivers, vertex copies and
        zero-area triangles are cleaned here without a warning, and a failure is a
        :class:`bipcad.errors.BipcadError` that names the computation, never the
        user's file.

        Parameters
        ----------
        vertices : (n, 3) float
        triangles : (m, 3) int
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cls.from_mesh(vertices, triangles, tolerance, name=name)

    @classmethod
    def _from_valid_triangles(cls, v, tri, normals, tolerance, lin, name):
        n_t, n_v = len(tri), len(v)
        # half-edges and their twins
        hu = tri.ravel()
        hv = tri[:, [1, 2, 0]].ravel()
        ht = np.repeat(np.arange(n_t), 3)
        key = hu * n_v + hv
        twin_key = hv * n_v + hu
        order = np.argsort(key)
        twin = order[np.searchsorted(key[order], twin_key)]
        # coplanar neighbours: each triangle's far vertex lies on the other's plane
        t1, t2 = ht, ht[twin]
        opposite = tri[:, [2, 0, 1]].ravel()  # vertex facing half-edge 3t+s
        far2 = opposite[twin]  # vertex of t2 not on the shared edge
        offsets = np.einsum("ij,ij->i", normals, v[tri[:, 0]])
        dist_far2 = np.abs(np.einsum("ij,ij->i", normals[t1], v[far2]) - offsets[t1])
        dist_far1 = np.abs(np.einsum("ij,ij->i", normals[t2], v[opposite]) - offsets[t2])
        same = (dist_far2 <= lin) & (dist_far1 <= lin) & (np.einsum("ij,ij->i", normals[t1], normals[t2]) > 0)
        graph = coo_matrix((np.ones(int(same.sum())), (t1[same], t2[same])), shape=(n_t, n_t))
        n_regions, region = connected_components(graph, directed=False)
        # region normals: area-weighted
        a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
        cross = np.cross(b - a, c - a)
        rn = np.zeros((n_regions, 3))
        np.add.at(rn, region, cross)
        rn /= np.linalg.norm(rn, axis=1)[:, None]
        # vertices on the boundary of exactly two regions lie on a straight edge: drop them
        pairs = np.unique(np.stack([tri.ravel(), np.repeat(region, 3)], axis=1), axis=0)
        regions_at = np.bincount(pairs[:, 0], minlength=n_v)
        keep_vertex = regions_at >= 3
        # boundary half-edges of each region, chained into loops
        boundary = region[t1] != region[t2]
        loops_of = _chain_loops(hu, region[ht], twin, boundary, keep_vertex, n_regions)
        # re-index kept vertices
        kept = np.flatnonzero(keep_vertex)
        remap = np.full(n_v, -1, dtype=np.int64)
        remap[kept] = np.arange(len(kept))
        new_v = v[kept]
        face_loops = []
        for r in range(n_regions):
            loops = [remap[lp] for lp in loops_of[r]]
            if not loops:
                raise InvalidPolyhedron(f"{name + ': ' if name else ''}neighbouring facets are coplanar within the "
                                        f"tolerance all the way round a band of the surface (a tessellation "
                                        f"finer than the tolerance); pass a smaller bipcad.Tolerance")
            if len(loops) > 1:  # outer loop first: the one with the largest signed area about the normal
                areas = [float(np.cross(new_v[lp], np.roll(new_v[lp], -1, axis=0)).sum(axis=0) @ rn[r])
                         for lp in loops]
                order = np.argsort(areas)[::-1]
                loops = [loops[i] for i in order]
            face_loops.append(tuple(loops))
        tris, tri_faces = _triangulate_faces(new_v, face_loops, rn)
        return cls(new_v, rn, face_loops, tris, tri_faces, tolerance, name)

    @classmethod
    def load(cls, path, tolerance: Tolerance = TOL) -> "Polyhedron":
        """Read a mesh file (STL, OBJ, OFF, PLY, 3MF, ... through trimesh), or an
        OpenSCAD file (``part.scad`` or ``lib.scad:module(args)``, rendered by ``openscad``).

        Raises
        ------
        InvalidPolyhedron
            When the file is missing, unreadable, empty or not a valid solid.
        """
        import trimesh

        path = os.fspath(path)
        name = os.path.basename(path)
        if path.endswith(".scad") or ".scad:" in path:  # OpenSCAD source: rendered by the openscad binary
            from .plugins.openscad import load_scad

            return load_scad(path, tolerance)
        if not os.path.exists(path):
            raise InvalidPolyhedron(f"{path}: no such file")
        if os.path.isdir(path):
            raise InvalidPolyhedron(f"{path}: is a folder, not a mesh file")
        if os.path.getsize(path) == 0:
            raise InvalidPolyhedron(f"{path}: the file is empty")
        try:
            if path.lower().endswith(".off"):  # trimesh's OFF reader fails on faces of mixed sizes
                from .reference import read_off

                mesh = read_off(path)
            else:
                mesh = trimesh.load(path, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many kinds; report them as one
            raise InvalidPolyhedron(f"{path}: could not read a mesh ({type(exc).__name__}: {exc})") from None
        if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
            raise InvalidPolyhedron(f"{path}: the file contains no triangles")
        return cls.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), tolerance, name)

    @classmethod
    def from_shape(cls, shape, linear_deflection: float | None = None, angular_deflection: float | None = None,
                   pieces: bool = False, name: str | None = None, *, tolerance: float | None = None,
                   angular_tolerance: float | None = None):
        """A polyhedron from a CAD solid (build123d ``Part``/``Solid``/``Compound``,
        CadQuery ``Workplane``/``Shape``, or an OCP ``TopoDS_Shape``).

        Planar B-rep faces stay single polygon faces (with their holes); curved
        faces are tessellated to ``linear_deflection`` (model units; default
        ``bipcad.brep.RELATIVE_DEFLECTION`` of the shape's bounding-box diagonal)
        and ``angular_deflection`` (radians; default ``bipcad.brep.ANGULAR_DEFLECTION``).
        ``tolerance`` / ``angular_tolerance`` are their old names.

        Parameters
        ----------
        pieces : bool
            With several solids in the shape: return one Polyhedron per solid
            (a decomposition for :class:`bipcad.solid.ExactBIP`) instead of
            refusing.

        Raises
        ------
        InvalidPolyhedron
            For a shape with no solid (a face, a wire, an open shell), or with
            several solids when ``pieces`` is False.
        """
        from .brep import absolute_deflection, deflection_parameters, shape_to_meshes

        lin, ang = deflection_parameters(linear_deflection, angular_deflection, tolerance, angular_tolerance)
        label = name or type(shape).__name__
        lin = absolute_deflection(shape, lin)
        meshes = shape_to_meshes(shape, lin, ang, name=label)
        polys = [_convex_if_within(cls.from_mesh(v, t, name=label), lin) for v, t in meshes]
        if pieces:
            return polys
        if len(polys) > 1:
            raise InvalidPolyhedron(f"{label}: the shape holds {len(polys)} solids; fuse them, or pass "
                                    f"pieces=True to use them as a decomposition")
        return polys[0]

    def to_shape(self):
        """This polyhedron as an OCP ``TopoDS_Solid`` with one planar face per face (a
        ``TopoDS_Compound`` of solids when it is in several separate pieces)."""
        from .brep import mesh_to_solid

        return mesh_to_solid(self)

    @classmethod
    def from_trimesh(cls, mesh, tolerance: Tolerance = TOL, name: str | None = None) -> "Polyhedron":
        return cls.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), tolerance, name)


def _convex_if_within(poly: "Polyhedron", tolerance: float) -> "Polyhedron":
    """A tessellated convex CAD solid (a sphere, a cone) is not always a convex mesh: the
    mesher may join its points across the hull. When the mesh is within the
    tessellation tolerance of its convex hull (no point deeper than the tolerance
    inside it), use the hull of the same points: still a tessellation of the
    surface to that tolerance, and convex, so the BIP stays exact and fast."""
    if poly.is_convex:
        return poly
    from scipy.spatial import ConvexHull

    hull = ConvexHull(poly.vertices)
    if hull.volume - poly.volume > tolerance * poly.area:  # a dent: cheap to see first
        return poly
    # every point must lie within the tolerance of the hull's surface (a dent's do not);
    # the hull's own corners lie on it, so only the others are measured
    others = poly.vertices[np.setdiff1d(np.arange(len(poly.vertices)), hull.vertices)]
    depth = 0.0
    for chunk in np.array_split(others, max(1, len(others) // 2000)) if len(others) else []:
        inside = -(chunk @ hull.equations[:, :3].T + hull.equations[:, 3])
        depth = max(depth, float(inside.min(axis=1).max()))
    if depth > tolerance:
        return poly
    tri = hull.simplices.copy()
    a, b, c = (poly.vertices[tri[:, k]] for k in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
    tri[inward] = tri[inward][:, ::-1]
    return Polyhedron.from_mesh(poly.vertices, tri, poly.tolerance, name=poly.name)


def _signed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Enclosed volume, summed about a point of the mesh: about the origin, a part at
    x = 5000 would lose 11 of its 16 digits to cancellation."""
    o = vertices.min(axis=0)
    a, b, c = (vertices[triangles[:, k]] - o for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def diag_of(points: np.ndarray) -> float:
    """Bounding-box diagonal of a point set."""
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) if len(points) else 0.0


def _triangles_from_faces(v: np.ndarray, faces, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3) int triangles from triangles or polygons, and the face each came from."""
    try:
        arr = np.asarray(faces)
        if arr.dtype != object and arr.ndim == 2 and arr.shape[1] == 3:
            if not np.issubdtype(arr.dtype, np.integer):
                if not np.all(np.equal(np.mod(arr, 1), 0)):
                    raise InvalidPolyhedron(f"{where}face indices must be integers")
            return arr.astype(np.int64), np.arange(len(arr))
        if arr.dtype != object and arr.ndim == 2 and arr.shape[0] == 0:
            return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    except ValueError:
        pass  # ragged: polygons of several sizes
    out, source = [], []
    for i, poly in enumerate(faces):
        poly = np.asarray(poly, dtype=np.int64).ravel()
        if len(poly) < 3:
            raise InvalidPolyhedron(f"{where}face {i} has {len(poly)} vertices; a face needs at least 3")
        if poly.min() < 0 or poly.max() >= len(v):
            raise InvalidPolyhedron(f"{where}face {i} refers to a vertex outside 0..{len(v) - 1}")
        if len(poly) == 3:
            out.append(poly[None])
            source.append([i])
            continue
        p = v[poly]
        newell = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
        norm = np.linalg.norm(newell)
        if norm == 0:
            raise InvalidPolyhedron(f"{where}face {i} has zero area")
        out.append(_triangulate_face(v, [poly], newell / norm))
        source.append([i] * len(out[-1]))
    if not out:
        return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(out), np.concatenate(source).astype(np.int64)


def _check_edges(tri: np.ndarray, n_v: int, where: str, vname: np.ndarray, fname: np.ndarray) -> None:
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


def _check_vertex_manifold(tri: np.ndarray, n_v: int, where: str, vname: np.ndarray) -> None:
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


def _chain_loops(hu, hregion, twin, boundary, keep_vertex, n_regions):
    """Chain the boundary half-edges of each region (planar face) into loops.

    The successor of a boundary half-edge u -> v is found by turning about v
    inside the region (next half-edge of the triangle, across its twin, ...)
    until the region's boundary is met again. That stays right where a face
    touches itself at a vertex (a hole touching the outer loop), where "the
    boundary half-edge leaving v" is ambiguous. Only vertices flagged in
    ``keep_vertex`` stay in the loops.

    Parameters
    ----------
    hu : (3T,) int, the vertex each half-edge 3t+s leaves
    hregion : (3T,) int, the region of each half-edge's triangle
    twin : (3T,) int, the opposite half-edge
    boundary : (3T,) bool, half-edges whose twin is in another region
    """
    def nxt(h):
        return 3 * (h // 3) + (h % 3 + 1) % 3

    hb = np.flatnonzero(boundary)
    # visit boundary half-edges by region, then by tail vertex (a stable order for loop starts)
    hb = hb[np.lexsort((hu[hb], hregion[hb]))]
    where = np.full(len(hu), -1, dtype=np.int64)
    where[hb] = np.arange(len(hb))
    c = nxt(hb)
    active = np.flatnonzero(~boundary[c])
    while len(active):  # turn about the head vertex until the region's boundary
        c[active] = nxt(twin[c[active]])
        active = active[~boundary[c[active]]]
    succ = where[c]
    loops_of = [[] for _ in range(n_regions)]
    seen = np.zeros(len(hb), dtype=bool)
    for start in range(len(hb)):
        if seen[start]:
            continue
        loop = []
        i = start
        while not seen[i]:
            seen[i] = True
            loop.append(hu[hb[i]])
            i = succ[i]
        loop = np.array(loop, dtype=np.int64)
        loop = loop[keep_vertex[loop]]
        if len(loop) >= 3:
            loops_of[hregion[hb[start]]].append(loop)
    return loops_of
