"""Exact convex decomposition by cuts through reflex edges.

Minkowski sums distribute over unions (DESIGN section 1), so the exact
``S(t)`` of non-convex controls is the union of the convex BIPs of every
combination of their convex pieces. The pieces come from cutting: while a
piece has a reflex edge, split it by the plane through that edge that
bisects its dihedral angle. Both halves are convex at that edge, and the new
edges a plane makes across a face are convex, so the number of reflex edges
falls with every cut and the loop ends. A ring of reflex edges in one plane
(the inner side of a torus's cross-section) goes in one cut.

Where a reflex cut cannot be made or makes no progress, the piece is cut by the
plane of one of its own faces instead (a binary space partition by face planes
always ends in convex cells). Pieces are internal data: they are built with
``Polyhedron.from_internal`` (cleaned, never judged as user input), and a
rounding sliver that cleaning leaves without volume is dropped.

The cuts are done by manifold3d (an exact-predicate Boolean kernel); nothing
here approximates: the union of the pieces is the input solid.
"""
from __future__ import annotations

import time

import numpy as np

from .errors import BipcadError
from .polyhedron import Polyhedron

__all__ = ["convex_pieces", "to_manifold", "from_manifold", "union_arrays"]


def to_manifold(vertices: np.ndarray, triangles: np.ndarray):
    """A ``manifold3d.Manifold`` from a closed, oriented triangle mesh (64-bit)."""
    import manifold3d as m3d

    mesh = m3d.Mesh64(vert_properties=np.ascontiguousarray(vertices, dtype=np.float64),
                      tri_verts=np.ascontiguousarray(triangles, dtype=np.uint64))
    solid = m3d.Manifold(mesh)
    if solid.status() != m3d.Error.NoError:
        raise BipcadError(f"manifold3d refused the mesh: {solid.status()}")
    return solid


def from_manifold(solid) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float, triangles (T, 3) int) of a manifold3d solid."""
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties, dtype=float)[:, :3], np.asarray(mesh.tri_verts, dtype=np.int64)


def union_arrays(meshes) -> tuple[np.ndarray, np.ndarray]:
    """The union of closed meshes, by one manifold3d batch union taken about their
    common bounding-box centre (far from the origin, coordinates about it keep
    their digits).

    Parameters
    ----------
    meshes : sequence of ((V, 3) float, (T, 3) int)

    Returns
    -------
    vertices : (V, 3) float
    triangles : (T, 3) int
    """
    import manifold3d as m3d

    lo = np.min([np.asarray(v).min(axis=0) for v, _ in meshes], axis=0)
    hi = np.max([np.asarray(v).max(axis=0) for v, _ in meshes], axis=0)
    centre = 0.5 * (lo + hi)
    union = m3d.Manifold.batch_boolean([to_manifold(np.asarray(v) - centre, t) for v, t in meshes], m3d.OpType.Add)
    v, tri = from_manifold(union)
    return v + centre, tri


def _reflex_cut(poly: Polyhedron) -> tuple[np.ndarray, float] | None:
    """The bisecting plane (normal, offset) of the reflex edge that takes the most
    reflex edges with it, or None when the polyhedron is convex."""
    conv = poly.edge_convexity
    reflex = np.flatnonzero(conv < -poly.tolerance.angle)
    if len(reflex) == 0:
        return None
    nl = poly.face_normals[poly.edge_faces[reflex, 0]]
    nr = poly.face_normals[poly.edge_faces[reflex, 1]]
    m = nl - nr  # the bisector that runs into the solid
    m /= np.linalg.norm(m, axis=1)[:, None]
    a = poly.vertices[poly.edges[reflex, 0]]
    b = poly.vertices[poly.edges[reflex, 1]]
    off = np.einsum("ij,ij->i", m, a)
    lin = poly.tolerance.linear(poly.vertices)
    sample = reflex if len(reflex) <= 400 else reflex[np.linspace(0, len(reflex) - 1, 400).astype(int)]
    idx = np.searchsorted(reflex, sample)
    # how many reflex edges lie in each candidate plane
    da = np.abs(m[idx] @ a.T - off[idx, None]) <= lin
    db = np.abs(m[idx] @ b.T - off[idx, None]) <= lin
    best = idx[np.argmax((da & db).sum(axis=1))]
    return m[best], float(off[best])


def convex_pieces(poly: Polyhedron, max_pieces: int = 10000, stats: dict | None = None) -> list[Polyhedron]:
    """Split a polyhedron into convex polyhedra whose union is exactly it.

    Parameters
    ----------
    poly : Polyhedron
    max_pieces : int
        Give up (with an error) past this many pieces.
    stats : dict, optional
        Filled with the number of cuts of each kind (``reflex_cuts``, ``face_cuts``)
        and ``seconds``.

    Returns
    -------
    pieces : list of Polyhedron, each convex
    """
    if poly.is_convex:
        return [poly]
    start = time.perf_counter()
    # cut in coordinates about the part itself: far from the origin (CAD coordinates in
    # the thousands) the cuts' rounding and manifold3d's tolerance grow with the distance
    origin = 0.5 * (poly.vertices.min(axis=0) + poly.vertices.max(axis=0))
    pieces = _cut_convex(poly.translated(-origin), max_pieces, stats)
    if stats is not None:
        stats["seconds"] = time.perf_counter() - start
        stats["pieces"] = len(pieces)
    return [p.translated(origin) for p in pieces]


def _face_plane_cut(piece: Polyhedron) -> tuple[np.ndarray, float] | None:
    """The plane of the face that the most of the piece lies beyond (a non-convex
    piece has one), or None when every vertex lies below every face plane."""
    lin = piece.tolerance.linear(piece.vertices)
    over = piece.vertices @ piece.face_normals.T - piece.face_offsets[None, :]
    worst = over.max(axis=0)
    f = int(np.argmax(worst))
    if worst[f] <= lin:
        return None
    return piece.face_normals[f], float(piece.face_offsets[f])


def _triangle_planes(v: np.ndarray, t: np.ndarray, lin: float, limit: int = 24) -> list:
    """Planes of the mesh's own triangles that it reaches beyond by more than ``lin``,
    the farthest first (a non-convex closed mesh has one): (normal, offset) pairs.
    Triangles too thin to carry a trustworthy normal are skipped."""
    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    longest = np.max([np.linalg.norm(v[t[:, i]] - v[t[:, (i + 1) % 3]], axis=1) for i in range(3)], axis=0)
    ok = np.flatnonzero(area > 1e-6 * longest ** 2)
    n = cross[ok] / area[ok, None]
    d = np.einsum("ij,ij->i", n, v[t[ok, 0]])
    worst = (v @ n.T - d[None, :]).max(axis=0)
    order = np.argsort(worst)[::-1][:limit]
    return [(n[f], float(d[f])) for f in order if worst[f] > lin]


def _piece_of(v: np.ndarray, t: np.ndarray, poly: Polyhedron) -> Polyhedron | None:
    """A cut piece as a Polyhedron: internal data, cleaned by ``from_internal``; a piece
    that cleaning leaves without volume (a sliver of rounding) is None."""
    try:
        return Polyhedron.from_internal(v, t, poly.tolerance, name=poly.name)
    except BipcadError:
        return None


def _is_convex(piece: Polyhedron) -> bool:
    """``piece.is_convex``; a piece too thin for qhull's hull counts as not convex (it
    is then cut, or proved convex by its face planes)."""
    try:
        return piece.is_convex
    except Exception:
        piece._convex = None
        return False


def _hull_piece(solid, v: np.ndarray, poly: Polyhedron) -> Polyhedron | None:
    """A piece that is its own convex hull (within 1e-9 of its volume), as that hull."""
    from scipy.spatial import ConvexHull

    try:
        hull = ConvexHull(v)
    except Exception:
        return None
    if abs(hull.volume - abs(solid.volume())) > 1e-9 * hull.volume:
        return None
    tri = hull.simplices.copy()
    centre = v[hull.vertices].mean(axis=0)
    flip = np.einsum("ij,ij->i", np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]),
                     v[tri[:, 0]] - centre) < 0
    tri[flip] = tri[flip][:, ::-1]
    return _piece_of(v, tri, poly)


def _plane_split(solid, planes, volume: float, negligible: float):
    """The parts of the first of ``planes`` that really cuts the solid, or None."""
    for normal, offset in planes:
        halves = _split(solid, normal, offset)
        if not all(abs(h.volume()) > volume - negligible for h in halves):
            return halves
    return None


def _split(solid, normal, offset) -> list:
    out = []
    for half in solid.split_by_plane(tuple(normal), offset):
        if not half.is_empty():
            out.extend(half.decompose())
    return out


_DUST = 1e-6  # a sliver that neither cleans into a solid nor cuts, up to this part of the volume, is dropped


def _face_cut(solid, planes, volume: float, negligible: float, poly: Polyhedron, stats: dict, failure: str) -> list:
    """The fallback cut: the halves of the first of ``planes`` that really cuts ``solid``;
    none for a sliver of rounding that neither cleans into a solid nor cuts (its volume
    is measured in ``stats["dropped_volume"]``); an error naming ``failure`` otherwise."""
    halves = _plane_split(solid, planes, volume, negligible)
    if halves is None and volume <= _DUST * abs(poly.volume):
        stats["dropped_volume"] = stats.get("dropped_volume", 0.0) + volume
        return []
    if halves is None:
        raise BipcadError(f"{poly.name or 'polyhedron'}: internal: {failure}; please report this with the mesh")
    stats["face_cuts"] += 1
    return halves


def _cut_convex(poly: Polyhedron, max_pieces: int, stats: dict | None = None) -> list[Polyhedron]:
    """Cut until every piece is convex.

    Each piece is cut by the bisecting plane of a reflex edge (the number of reflex
    edges falls with every cut). Where that cut is not possible or makes no progress
    (a piece locally convex everywhere within the tolerance, but not convex; a cut
    that leaves the piece whole), the piece is cut by the plane of one of its own
    faces that it reaches beyond: a piece never meets a plane again once cut by it,
    and there are finitely many face planes, so that always terminates (the cells
    of a binary space partition by face planes are convex).
    """
    todo = [(to_manifold(poly.vertices, poly.triangles), False)]
    done: list[Polyhedron] = []
    stats = stats if stats is not None else {}
    stats.setdefault("reflex_cuts", 0)
    stats.setdefault("face_cuts", 0)
    # a cut through vertices that sit a rounding error off its plane leaves slivers
    # of no volume; they add nothing to the union (the other pieces' closure holds them)
    negligible = 1e-14 * abs(poly.volume)
    while todo:
        solid, by_faces = todo.pop()
        volume = abs(solid.volume())
        if volume <= negligible:
            continue
        v, t = from_manifold(solid)
        piece = _piece_of(v, t, poly)
        if piece is None:
            piece = _hull_piece(solid, v, poly)
        if piece is None:
            # not a clean solid as it stands (parts pinched together along an edge, say):
            # cut it by one of its own triangles' planes, read off the raw mesh
            halves = _face_cut(solid, _triangle_planes(v, t, poly.tolerance.linear(v)), volume, negligible, poly,
                               stats, f"a cut piece of volume {volume:.6g} could not be cleaned into a solid nor cut")
            todo.extend((h, True) for h in halves)
            continue
        if _is_convex(piece):
            done.append(piece)
            continue
        halves = None
        if not by_faces:
            cut = _reflex_cut(piece)
            if cut is None:  # locally convex everywhere but not one convex shell: split the shells
                parts = solid.decompose()
                if len(parts) >= 2:
                    todo.extend((p, False) for p in parts)
                    continue
            else:
                normal, offset = cut
                # snap vertices within tolerance onto the plane first, so that the other reflex
                # edges of a ring (a rounding error off the plane) go with this cut instead of
                # leaving slivers behind
                dist = v @ normal - offset
                # only rounding is snapped: a file's own precision floor (32-bit STL) would
                # move real vertices
                near = np.abs(dist) <= 1e-9 * float(np.linalg.norm(np.ptp(v, axis=0)))
                snapped = solid
                if near.any():
                    v2 = v.copy()
                    v2[near] -= dist[near, None] * normal
                    try:
                        snapped = to_manifold(v2, t)
                    except BipcadError:
                        snapped = solid
                halves = _split(snapped, normal, offset)
                if all(abs(h.volume()) > volume - negligible for h in halves):
                    halves = None  # the cut left the piece whole
                else:
                    stats["reflex_cuts"] += 1
        if halves is None:
            cut = _face_plane_cut(piece)
            if cut is None:  # every vertex below every face plane: convex within the tolerance
                piece._convex = True
                done.append(piece)
                continue
            planes = [cut] + _triangle_planes(v, t, piece.tolerance.linear(v))
            halves = _face_cut(solid, planes, volume, negligible, poly, stats,
                               "no plane of a piece's own faces cuts it")
            todo.extend((h, True) for h in halves)
        else:
            todo.extend((h, False) for h in halves)
        if len(done) + len(todo) > max_pieces:
            raise BipcadError(f"{poly.name or 'polyhedron'}: more than {max_pieces} convex pieces; "
                              f"give a decomposition of your own")
    return _weld(done, poly)


def _weld(pieces: list[Polyhedron], poly: Polyhedron) -> list[Polyhedron]:
    """Give the vertices that neighbouring pieces share one position.

    Cuts made at different times round a shared corner differently (by about
    1e-15); a union of the pieces would then keep their common faces as thin
    walls. Points closer than 1e-12 of the model's size become the same point.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if len(pieces) < 2:
        return pieces
    allv = np.concatenate([p.vertices for p in pieces])
    size = float(np.linalg.norm(allv.max(axis=0) - allv.min(axis=0)))
    pairs = cKDTree(allv).query_pairs(1e-12 * size, output_type="ndarray")
    if len(pairs) == 0:
        return pieces
    n = len(allv)
    _, label = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)),
                                    directed=False)
    _, first = np.unique(label, return_index=True)
    welded = allv[first[label]]
    out, start = [], 0
    for p in pieces:
        v = welded[start:start + len(p.vertices)]
        start += len(p.vertices)
        if np.array_equal(v, p.vertices):
            out.append(p)
            continue
        q = _piece_of(v, p.triangles, poly)
        out.append(q if q is not None and _is_convex(q) else p)
    return out
