"""manifold3d, the exact Boolean kernel: closed meshes in and out, and the
batch union the exact frames are made of. manifold3d is imported on first use."""
from __future__ import annotations

import numpy as np

from bipcad.core.errors import BipcadError

__all__ = ["to_manifold", "from_manifold", "simplified", "union_arrays"]


def to_manifold(vertices: np.ndarray, triangles: np.ndarray):
    """A ``manifold3d.Manifold`` from a closed, oriented triangle mesh (64-bit)."""
    import manifold3d as m3d

    # writeable as well as contiguous: manifold3d's binding refuses a read-only view (a mesh
    # manifold3d itself returned, as from_manifold gives it)
    mesh = m3d.Mesh64(vert_properties=np.require(vertices, dtype=np.float64, requirements=["C", "W"]),
                      tri_verts=np.require(triangles, dtype=np.uint64, requirements=["C", "W"]))
    solid = m3d.Manifold(mesh)
    if solid.status() != m3d.Error.NoError:
        raise BipcadError(f"manifold3d refused the mesh: {solid.status()}")
    return solid


def from_manifold(solid) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float, triangles (T, 3) int) of a manifold3d solid."""
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties, dtype=float)[:, :3], np.asarray(mesh.tri_verts, dtype=np.int64)


def simplified(vertices: np.ndarray, triangles: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed mesh simplified by manifold3d (``Manifold.simplify``): edges collapsed where
    every surface moves by less than ``length`` and the mesh stays a manifold; done about
    the mesh's bounding-box centre, where the numbers are smallest.

    Raises
    ------
    BipcadError
        Where manifold3d refuses the mesh.
    """
    v = np.asarray(vertices, dtype=float)
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    sv, st = from_manifold(to_manifold(v - centre, triangles).simplify(length))
    return sv + centre, st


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
