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
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from bipcad.core import display
from bipcad.core.errors import InvalidPolyhedron
from bipcad.core.polygons import unit
from bipcad.core.tolerance import TOL, Tolerance
from bipcad.core.triangles import cross3, hull_triangles
from bipcad.io.registry import control_reader
from bipcad.io.readers import read_mesh
from bipcad.polyhedron.ingest import PolygonMesh, ingest, ingest_internal
from bipcad.polyhedron.validate import signed_volume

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
        every = [lp for loops in self.face_loops for lp in loops]
        sizes = np.array([len(lp) for lp in every], dtype=np.int64)
        u = np.concatenate(every)
        # the next vertex round each loop: one further along, the loop's first after its last
        nxt = np.arange(1, len(u) + 1)
        ends = np.cumsum(sizes)
        nxt[ends - 1] = ends - sizes
        v = u[nxt]
        f = np.repeat(np.repeat(np.arange(len(self.face_loops)), [len(loops) for loops in self.face_loops]), sizes)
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
        d, _ = unit(self.vertices[self.edges[:, 1]] - self.vertices[self.edges[:, 0]])
        return np.einsum("ij,ij->i", cross3(nl, nr), d)

    @property
    def convex_edges(self) -> np.ndarray:
        """(E,) bool: edges that are convex within the tolerance.

        An edge bent inward by ``c`` (the sine of its :attr:`edge_convexity`)
        puts the far side of a neighbouring face of size ``s`` about ``c * s``
        below the other face's plane: the edge is reflex only when that depth
        passes the linear tolerance (and the bend passes the angular one), so
        data accurate to a stated precision is convex to that precision."""
        lin = self.tolerance.linear(self.vertices)
        size = self.face_sizes
        reach = np.maximum(size[self.edge_faces[:, 0]], size[self.edge_faces[:, 1]])
        return self.edge_convexity > -np.maximum(self.tolerance.angle, lin / np.where(reach > 0, reach, 1.0))

    @property
    def face_sizes(self) -> np.ndarray:
        """(F,) float: the bounding-box diagonal of each face."""
        every = [loops[0] for loops in self.face_loops]
        sizes = np.array([len(lp) for lp in every], dtype=np.int64)
        p = self.vertices[np.concatenate(every)]
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        lo = np.minimum.reduceat(p, starts, axis=0)
        hi = np.maximum.reduceat(p, starts, axis=0)
        return np.linalg.norm(hi - lo, axis=1)

    # --------------------------------------------------------------- measures
    @property
    def volume(self) -> float:
        """The enclosed volume (positive: the faces face outward)."""
        return signed_volume(self.vertices, self.triangles)

    @property
    def area(self) -> float:
        """The surface area."""
        t = self.vertices[self.triangles]
        return float(0.5 * np.linalg.norm(cross3(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float: min and max corner."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def is_convex(self) -> bool:
        """True when the polyhedron is convex (one shell, every edge convex,
        no face with holes, no vertex beyond a face's plane, and its volume equals
        that of its convex hull)."""
        if self._convex is None:
            self._convex = self._check_convex()
        return self._convex

    def _check_convex(self) -> bool:
        if self.face_has_holes.any() or not np.all(self.convex_edges):
            return False
        if _count_components(self.edges, len(self.vertices)) != 1:
            return False
        # a surface folded over itself can have every edge convex and the hull's volume
        # (a cut piece of far-out-ring.off: a face and its reverse, 1.46 apart from the
        # vertices beyond it); a convex one has every vertex behind every face's plane
        lin = self.tolerance.linear(self.vertices)
        if len(self.vertices) * len(self.face_normals) > 4_000_000:
            return self._planes_support(2.0 * lin)
        if np.any(self.vertices @ self.face_normals.T - self.face_offsets[None, :] > 2.0 * lin):
            return False
        from scipy.spatial import ConvexHull

        # qhull's joggle and its rounding bounds are not all relative to the points' size
        # (a 1e-5 cube's joggled hull was 5e-7 of its volume off: "not convex"): the hull
        # is taken of the vertices about their centre, scaled to a unit size
        size = float(np.ptp(self.vertices, axis=0).max())
        unit = (self.vertices - 0.5 * (self.vertices.min(axis=0) + self.vertices.max(axis=0))) / size
        volume = self.volume / size ** 3
        # a vertex pushed inwards by d changes the volume by at most d times the area
        allowed = 4.0 * (lin / size) * (self.area / size ** 2)
        # qhull is slow on many points on a circle (a fine cylinder's rims: 1.3 s for 8,000
        # points) unless it joggles them (QJ: 0.03 s); a joggle moves each point by about
        # 1e-11 of the largest coordinate, so its answer is taken only when that cannot
        # change it, else the hull is taken again without the joggle
        joggle = 1e-10 * float(np.abs(unit).max()) * (self.area / size ** 2)
        gap = abs(ConvexHull(unit, qhull_options="QJ").volume - volume)
        if gap <= allowed - joggle:
            return True
        if gap > allowed + joggle:
            return False
        return abs(ConvexHull(unit).volume - volume) <= allowed

    def _planes_support(self, slack: float) -> bool:
        """The convexity test for many vertices and faces (near-linear, see
        :mod:`bipcad.polyhedron.convexity`): every face's plane supports the vertices, and
        the surface covers the hull once (not twice: half its volume would differ)."""
        from bipcad.polyhedron.convexity import planes_support

        start = np.array([loops[0][0] for loops in self.face_loops], dtype=np.int64)
        ok, hull_volume = planes_support(self.vertices, self.face_normals, self.face_offsets, start, slack)
        return ok and abs(hull_volume - self.volume) <= 0.5 * hull_volume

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
        # an absolute floor is a length: it scales with the part (a part in millimetres scaled
        # to metres keeps the precision it had, not a tolerance 1000 times its size)
        tolerance = self.tolerance.scaled(abs(np.linalg.det(lin)) ** (1.0 / 3.0))
        out = Polyhedron(v, n, self.face_loops, self.triangles, self.triangle_faces, tolerance, self.name)
        # a similarity keeps convexity: what was found (or proved, as for a cut piece too
        # thin for qhull's hull) holds for the copy, whose own check could round otherwise
        out._convex = self._convex
        return out

    def translated(self, offset) -> "Polyhedron":
        """A copy moved by ``offset`` : (3,) float."""
        m = np.eye(4)
        m[:3, 3] = offset
        return self.transformed(m)

    def to_trimesh(self):
        """The triangles as a ``trimesh.Trimesh`` (the same vertices, not processed)."""
        import trimesh

        return trimesh.Trimesh(self.vertices, self.triangles, process=False)

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return (f"<Polyhedron{label}: {len(self.vertices)} vertices, {len(self.edges)} edges, "
                f"{len(self.face_loops)} faces, {'convex' if self.is_convex else 'non-convex'}>")

    def _repr_html_(self):
        """The solid inline in a notebook, in the viewer (:mod:`bipcad.core.display`)."""
        return display.html(self)

    # ----------------------------------------------------------- constructors
    @classmethod
    def from_mesh(cls, vertices, faces, tolerance: Tolerance = TOL, name: str | None = None,
                  precision=None, union_bodies: bool = False) -> "Polyhedron":
        """Validate a mesh and build its polygon-face boundary representation.

        The steps (:func:`bipcad.polyhedron.ingest.ingest`), each a function of its own:
        weld vertex copies (:func:`bipcad.core.weld.weld_vertices`), clean triangles of no
        area (:mod:`bipcad.core.triangles`), validate the solid (:mod:`bipcad.polyhedron.validate`,
        :mod:`bipcad.polyhedron.intersect`), group coplanar triangles into faces
        (:mod:`bipcad.polyhedron.faces`) and trace their loops (:mod:`bipcad.polyhedron.loops`).
        No vertex is moved: every vertex of a face lies
        within the tolerance of the face's plane, and a vertex leaves a loop
        only within the tolerance of the line through its kept neighbours.

        Parameters
        ----------
        vertices : (n, 3) float
        faces : (m, 3) int, or a sequence of polygons (sequences of vertex
            indices, each planar, counter-clockwise seen from outside)
        tolerance : Tolerance
        name : str, optional
            Used in error messages ("cube.stl: ...").
        precision : None, "float32" or float
            How precisely the numbers were stored: ``None`` (exact, the default
            for arrays and text files), ``"float32"`` (binary STL), or an
            absolute length. See :meth:`bipcad.core.tolerance.Tolerance.for_precision`.
        union_bodies : bool
            A mesh of several closed bodies that overlap (a multi-body export) is
            refused unless this is True; then its solid is their union.

        Raises
        ------
        InvalidPolyhedron
            With a message naming the problem and where it is.
        """
        return cls._of(ingest(vertices, faces, tolerance, name, precision, union_bodies, internal=False), name)

    @classmethod
    def from_internal(cls, vertices, triangles, tolerance: Tolerance = TOL, name: str | None = None) -> "Polyhedron":
        """A polyhedron from a mesh that bipcad itself computed (a cut piece, a union).

        Internal results are not user input: vertex copies, rounding slivers and
        triangles of no area are cleaned here without a warning, and no
        self-intersection test is run (manifold3d's results are manifold). A
        failure is a :class:`bipcad.core.errors.BipcadError` naming the computation,
        never the user's file.

        Parameters
        ----------
        vertices : (n, 3) float
        triangles : (m, 3) int
        """
        return cls._of(ingest_internal(vertices, triangles, tolerance, name), name)

    @classmethod
    def _of(cls, mesh: PolygonMesh, name: str | None) -> "Polyhedron":
        """The polyhedron of the arrays the ingestion pipeline made."""
        return cls(mesh.vertices, mesh.face_normals, mesh.face_loops, mesh.triangles, mesh.triangle_faces,
                   mesh.tolerance, name)

    @classmethod
    def load(cls, path, tolerance: Tolerance = TOL, union_bodies: bool = False, precision=None) -> "Polyhedron":
        """Read a mesh file (STL, OBJ, OFF, PLY, 3MF, glTF: :func:`bipcad.io.readers.read_mesh`),
        or an OpenSCAD file (``part.scad`` or ``lib.scad:module(args)``, rendered by ``openscad``).

        The numbers are taken as exact, except where the format stores 32-bit
        floats (binary STL, ``float`` PLY, glTF): there the tolerance gets a
        floor of their precision. ``precision`` (a length, or ``"float32"``) says
        otherwise: the file's numbers are only that accurate (an OBJ exporter that
        writes 8 decimals, say), so faces are planar and loops straight to it.

        Raises
        ------
        InvalidPolyhedron
            When the file is missing, unreadable, empty or not a valid solid;
            the message starts with the path.
        """
        path = os.fspath(path)
        reader = control_reader(path)  # a plugin's format (.scad: rendered by the openscad binary)
        if reader is not None:
            return reader(path, tolerance)

        data = read_mesh(path)
        poly = cls.from_mesh(data.vertices, data.faces, tolerance, path,
                             precision=data.precision if precision is None else precision,
                             union_bodies=union_bodies)
        # messages name the path as given; the control itself is named by its file's name
        # (manifests, glTF extras and saved BIPs carry no folders of the user's machine)
        poly.name = os.path.basename(path)
        return poly

    @classmethod
    def from_shape(cls, shape, linear_deflection: float | None = None, angular_deflection: float | None = None,
                   pieces: bool = False, name: str | None = None, *, tolerance: float | None = None,
                   angular_tolerance: float | None = None):
        """A polyhedron from a CAD solid (build123d ``Part``/``Solid``/``Compound``,
        CadQuery ``Workplane``/``Shape``, or an OCP ``TopoDS_Shape``).

        Planar B-rep faces stay single polygon faces (with their holes); curved
        faces are tessellated to ``linear_deflection`` (model units; default
        ``bipcad.cad.brep.RELATIVE_DEFLECTION`` of the shape's bounding-box diagonal)
        and ``angular_deflection`` (radians; default ``bipcad.cad.brep.ANGULAR_DEFLECTION``).
        ``tolerance`` / ``angular_tolerance`` are their old names.

        Parameters
        ----------
        pieces : bool
            With several solids in the shape: return one Polyhedron per solid
            (a decomposition for :class:`bipcad.exact.exact_bip.ExactBIP`) instead of
            refusing.

        Raises
        ------
        InvalidPolyhedron
            For a shape with no solid (a face, a wire, an open shell), or with
            several solids when ``pieces`` is False.
        """
        from bipcad.cad.brep import absolute_deflection, deflection_parameters, shape_to_meshes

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
        from bipcad.cad.solid import mesh_to_solid

        return mesh_to_solid(self)

    @classmethod
    def from_trimesh(cls, mesh, tolerance: Tolerance = TOL, name: str | None = None) -> "Polyhedron":
        """:meth:`from_mesh` of a ``trimesh.Trimesh``'s vertices and faces."""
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
    return Polyhedron.from_internal(poly.vertices, hull_triangles(poly.vertices, hull), poly.tolerance, name=poly.name)


def _count_components(edges: np.ndarray, n: int, small: int = 2000) -> int:
    """The number of connected components of the graph of ``n`` vertices and ``edges``.

    Small graphs (the controls of the paper's scale) by label propagation with
    shortcuts in numpy: a few passes of a few microseconds, where scipy's sparse
    matrix and ``connected_components`` cost some 400 us of overhead; large ones
    by scipy (propagation needs as many passes as the graph is wide)."""
    if len(edges) > small:
        return int(connected_components(coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])),
                                                   shape=(n, n)), directed=False)[0])
    label = np.arange(n)
    e0, e1 = edges[:, 0], edges[:, 1]
    while True:
        low = np.minimum(label[e0], label[e1])
        new = label.copy()
        np.minimum.at(new, e0, low)
        np.minimum.at(new, e1, low)
        new = new[new]  # shortcut: each vertex to its label's label
        if np.array_equal(new, label):  # every edge's ends agree and every label is a root
            return int(np.count_nonzero(label == np.arange(n)))
        label = new
