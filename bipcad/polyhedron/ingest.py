"""The ingestion pipeline: a triangle or polygon mesh to the arrays of a polygon-face solid.

The steps, each a function of its own: check the arrays
(:func:`_checked_input`), weld vertex copies (:func:`bipcad.core.weld.weld_vertices`)
and clean triangles of no area (:func:`_welded`, :mod:`bipcad.core.triangles`),
validate the solid (:func:`_checked_solid`, :mod:`bipcad.polyhedron.validate`,
:mod:`bipcad.polyhedron.intersect`), group coplanar triangles into faces
(:mod:`bipcad.polyhedron.faces`) and trace their loops
(:mod:`bipcad.polyhedron.loops`), then triangulate the faces
(:func:`polygon_mesh`). No vertex is moved: every vertex of a face lies
within the tolerance of the face's plane, and a vertex leaves a loop only
within the tolerance of the line through its kept neighbours.

Messages name the caller's numbers: ``vname[i]`` is the caller's index of
our vertex ``i``, ``fname[j]`` the caller's face of our triangle ``j``.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from bipcad.core.errors import BipcadError, InvalidPolyhedron
from bipcad.core.polygons import triangles_from_faces, triangulate_faces
from bipcad.core.tolerance import Tolerance
from bipcad.core.triangles import drop_cancelling_pairs, drop_collapsed, flat_triangles, triangle_normals
from bipcad.core.weld import weld_vertices
from bipcad.io import limits
from bipcad.polyhedron.faces import HalfEdges, coplanar_regions
from bipcad.polyhedron.loops import region_loops
from bipcad.polyhedron.validate import check_edges, check_folds, check_solid, check_vertex_manifold, signed_volume

__all__ = ["PolygonMesh", "ingest", "ingest_internal", "polygon_mesh"]


@dataclass(frozen=True)
class PolygonMesh:
    """The validated arrays a :class:`~bipcad.polyhedron.base.Polyhedron` is made of.

    Attributes
    ----------
    vertices : (V, 3) float
    face_normals : (F, 3) float, outward unit normals
    face_loops : list of tuple of (k,) int, per face its outer loop, then its holes
    triangles : (T, 3) int, the faces triangulated, face after face
    triangle_faces : (T,) int, the face of each triangle
    tolerance : Tolerance, with the floor of the data's precision
    """

    vertices: np.ndarray
    face_normals: np.ndarray
    face_loops: list
    triangles: np.ndarray
    triangle_faces: np.ndarray
    tolerance: Tolerance


@dataclass(frozen=True)
class _Welded:
    """A mesh after the weld and the clean-up: its vertices, triangles and the caller's
    numbers of each (``vname``: vertices, ``fname``: faces)."""

    v: np.ndarray
    tri: np.ndarray
    vname: np.ndarray
    fname: np.ndarray


def ingest(vertices, faces, tolerance: Tolerance, name: str | None, precision, union_bodies: bool,
           internal: bool) -> PolygonMesh:
    """Validate a mesh and merge its coplanar triangles into polygon faces.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int, or a sequence of polygons (vertex indices)
    tolerance : Tolerance
    name : str or None, the message prefix ("cube.stl: ")
    precision : None, "float32" or float, see :meth:`bipcad.core.tolerance.Tolerance.for_precision`
    union_bodies : bool
        Overlapping bodies are unioned instead of refused.
    internal : bool
        A mesh bipcad computed: cleaned without warnings, no self-intersection test.

    Returns
    -------
    PolygonMesh

    Raises
    ------
    InvalidPolyhedron
        With a message naming the problem and where it is.

    Warns
    -----
    UserWarning
        (Not ``internal``) a mesh oriented inward (flipped), triangles of no area (joined
        to a neighbour); at the caller of this function's caller (``Polyhedron.from_mesh``).
    """
    where = f"{name}: " if name else ""
    v, tri, fname = _checked_input(vertices, faces, where)
    used = _used_vertices(tri, len(v))
    tolerance = tolerance.for_precision(v[used], precision)
    lin = tolerance.linear(v[used])
    mesh = _welded(v, tri, fname, lin, where, precision, keep_shared=not (internal or union_bodies))
    v, tri, vname, fname = mesh.v, mesh.tri, mesh.vname, mesh.fname
    volume = _checked_closed(v, tri, vname, fname, lin, where, precision)
    if volume < 0:
        if not internal:
            warnings.warn(f"{where}the mesh is oriented inward; flipped it", stacklevel=3)
        tri = tri[:, ::-1].copy()
    if not internal:
        solid = check_solid(v, tri, lin, where, fname, union_bodies)
        if solid is not None:  # the union of overlapping bodies, as the user asked
            return ingest_internal(solid[0], solid[1], tolerance, name)
    flat = flat_triangles(v, tri, 0.5 * lin)
    if flat.any() and not internal:
        warnings.warn(f"{where}{int(flat.sum())} triangles have no area within the tolerance (first face "
                      f"{int(fname[np.flatnonzero(flat)[0]])}); each joined the face next to it", stacklevel=3)
    if not internal:
        check_folds(v, tri, lin, flat, where, fname)
    half = HalfEdges(tri, len(v))
    try:
        region, rn = coplanar_regions(v, tri, lin, flat, half)
    except InvalidPolyhedron as exc:
        raise InvalidPolyhedron(f"{where}{exc}") from None
    loops_of, kept = region_loops(v, tri, region, lin, half)
    return polygon_mesh(v, loops_of, kept, rn, tolerance)


def ingest_internal(vertices, triangles, tolerance: Tolerance, name: str | None = None) -> PolygonMesh:
    """:func:`ingest` of a mesh that bipcad itself computed (a cut piece, a union).

    Vertex copies, rounding slivers and triangles of no area are cleaned without
    a warning, and no self-intersection test is run (manifold3d's results are
    manifold).

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int

    Raises
    ------
    BipcadError
        Naming the computation, never the user's file, when the mesh is not a solid.
    """
    try:
        return ingest(vertices, triangles, tolerance, name, None, False, internal=True)
    except InvalidPolyhedron as exc:
        raise BipcadError(f"internal: a computed mesh is not a solid ({exc}); please report this") from None


def polygon_mesh(v: np.ndarray, loops_of: list, kept: np.ndarray, rn: np.ndarray,
                 tolerance: Tolerance) -> PolygonMesh:
    """The faces' loops in the numbers of the kept vertices, outer loop first, triangulated.

    Parameters
    ----------
    v : (n, 3) float
    loops_of : list of list of (k,) int, per face its loops (from :func:`bipcad.polyhedron.loops.region_loops`)
    kept : (n,) bool, the vertices on some loop
    rn : (F, 3) float, the faces' outward unit normals
    tolerance : Tolerance

    Returns
    -------
    PolygonMesh
    """
    idx = np.flatnonzero(kept)
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[idx] = np.arange(len(idx))
    new_v = v[idx]
    face_loops = []
    for r, loops in enumerate(loops_of):
        loops = [remap[lp] for lp in loops]
        if len(loops) > 1:  # outer loop first: the one with the largest signed area about the normal
            areas = [float(np.cross(new_v[lp], np.roll(new_v[lp], -1, axis=0)).sum(axis=0) @ rn[r])
                     for lp in loops]
            order = np.argsort(areas)[::-1]
            loops = [loops[i] for i in order]
        face_loops.append(tuple(loops))
    tris, tri_faces = triangulate_faces(new_v, face_loops, rn)
    return PolygonMesh(new_v, rn, face_loops, tris, tri_faces, tolerance)


def _checked_input(vertices, faces, where: str):
    """The vertices as an (n, 3) float array of finite numbers, the faces as triangles.

    Returns
    -------
    v : (n, 3) float
    tri : (m, 3) int, indices into ``v``
    fname : (m,) int, the caller's face of each triangle
    """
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
    limits.within_range(v, where, InvalidPolyhedron)  # before any product (a cKDTree overflowed past 1e154)
    tri, fname = triangles_from_faces(v, faces, where)
    if len(tri) == 0:
        raise InvalidPolyhedron(f"{where}the mesh has no faces")
    if tri.min() < 0 or tri.max() >= len(v):
        i = int(np.flatnonzero((tri < 0).any(axis=1) | (tri >= len(v)).any(axis=1))[0])
        raise InvalidPolyhedron(f"{where}face {i} refers to vertex {tri[i].tolist()} but there are "
                                f"only {len(v)} vertices")
    return v, tri, fname


def _welded(v, tri, fname, lin: float, where: str, precision, keep_shared: bool) -> _Welded:
    """Copies of a vertex closer than ``lin`` welded into one; triangles the weld
    collapsed, and pairs of opposite triangles on the same corners, dropped; the
    vertices no triangle uses dropped.

    Two triangles on the same corners facing apart are a flap of no area (junk on an
    edge), a sliver of no volume in a computed mesh, or the face two bodies of a
    user's file share (their union drops it). With ``keep_shared`` a user's shared
    face (a pair with area) stays, to be reported as an error (zero volume, a
    non-manifold edge)."""
    v, vname, inverse = weld_vertices(v, lin)
    tri = inverse[tri]
    keep = drop_collapsed(tri)
    tri, fname = tri[keep], fname[keep]
    if len(tri) == 0:
        raise InvalidPolyhedron(f"{where}every face is degenerate (its vertices coincide within the tolerance"
                                f"{_precision_hint(v, precision)})")
    cancelling = ~drop_cancelling_pairs(tri)
    if keep_shared:
        cancelling &= flat_triangles(v, tri, 0.5 * lin)
    if cancelling.any():
        tri, fname = tri[~cancelling], fname[~cancelling]
        if len(tri) == 0:
            raise InvalidPolyhedron(f"{where}the mesh encloses zero volume (its faces cancel in pairs)")
    used = _used_vertices(tri, len(v))
    remap = np.full(len(v), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return _Welded(v[used], remap[tri], vname[used], fname)


def _checked_closed(v, tri, vname, fname, lin: float, where: str, precision) -> float:
    """The signed volume of a mesh that is closed, manifold and oriented, and encloses
    more than a sheet of the tolerance's thickness (a needle does)."""
    check_edges(tri, len(v), where, vname, fname)
    check_vertex_manifold(tri, len(v), where, vname)
    volume = signed_volume(v, tri)
    area = float(0.5 * triangle_normals(v, tri)[1].sum())
    if abs(volume) <= lin * area:  # flatter than the tolerance everywhere (a needle is not)
        raise InvalidPolyhedron(f"{where}the mesh encloses zero volume (it is flat or its shells cancel"
                                f"{_precision_hint(v, precision)})")
    return volume


def _used_vertices(tri: np.ndarray, n: int) -> np.ndarray:
    """(k,) int: the vertices that some triangle uses, in increasing order (``np.unique(tri)``
    by a mask: numpy's unique of integers hashes, some 30 times slower here)."""
    used = np.zeros(n, dtype=bool)
    used[tri.ravel()] = True
    return np.flatnonzero(used)


def _precision_hint(vertices: np.ndarray, precision) -> str:
    """Why a part may have collapsed: 32-bit floats far from the origin hold few digits."""
    if precision != "float32" or len(vertices) == 0:
        return ""
    scale = float(np.abs(vertices).max())
    step = float(np.spacing(np.float32(scale)))
    return (f"; the file stores 32-bit floats, which at coordinates up to {scale:.3g} are {step:.3g} apart: "
            f"export it nearer the origin, or as OBJ, 3MF or ASCII STL")
