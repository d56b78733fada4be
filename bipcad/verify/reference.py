"""Independent Minkowski combinations to check bipcad against.

Neither engine shares code with bipcad's construction; they only see the
scaled control meshes.

* :func:`minkowski_manifold` — manifold3d's ``minkowski_sum``, chained over
  the controls. manifold3d 3.5.5 has two faults we work around here
  (docs/design.md, section 3, checked on this machine):

  1. when an operand does not contain the origin it unions the *first
     operand itself* into the result (unit cube + unit cube moved by
     (5, 0, 0) has volume 9, not 8). Every operand is therefore translated so
     that it contains the origin, and the result moved back by the sum of the
     offsets;
  2. on the non-convex path (one hull per pair of triangles, plus the first
     operand) it misses the inside of the second operand when that one can
     hold a copy of the first: a small L-prism + a large one comes out
     hollow. With both operands containing the origin, the second operand is
     a subset of the true sum, so it is unioned in.

  A part of several bodies (disjoint solids, each an outer shell with the
  cavities inside it) contains the origin in one body at most, so fault 1
  would strike the others: the sum is taken per combination of bodies, each
  moved to contain the origin, and the sums are unioned
  (``(A1 u A2) + B = (A1 + B) u (A2 + B)``).

* :func:`minkowski_openscad` — OpenSCAD's ``minkowski()`` (CGAL), through the
  ``openscad`` binary.
"""
from __future__ import annotations


import numpy as np

from bipcad.core.errors import BipcadError
from bipcad.core.polygons import diag_of
from bipcad.core.triangles import winding_numbers
from bipcad.io.openscad import openscad_binary, run_openscad  # noqa: F401  (the runner; kept importable here)
from bipcad.io.readers import read_off  # noqa: F401  (moved to readers; kept importable from here)

__all__ = ["interior_point", "scaled_meshes", "solid_bodies", "minkowski_manifold", "minkowski_openscad"]


def interior_point(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """A point strictly inside a closed, outward-oriented triangle mesh.

    Tries points just inside the largest faces (at decreasing depths) and keeps
    the first whose winding number is 1.
    """
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area = np.linalg.norm(cross, axis=1)
    normal = cross / np.where(area > 0, area, 1.0)[:, None]
    centre = v[t].mean(axis=1)
    size = diag_of(v)
    order = np.argsort(area)[::-1][:16]
    for depth in (1e-2, 1e-3, 1e-4, 1e-5):
        cand = centre[order] - depth * size * normal[order]
        w = winding_numbers(v, t, cand)
        good = np.flatnonzero(np.abs(w - 1.0) < 1e-6)
        if len(good):
            return cand[good[0]]
    raise BipcadError("could not find a point inside the mesh (is it closed and oriented outward?)")


def scaled_meshes(controls, weights) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices, triangles) of ``w_i P_i`` for the controls with a non-zero weight."""
    out = []
    for c, w in zip(controls, weights):
        if w != 0:
            out.append((np.asarray(c.vertices, dtype=float) * float(w), np.asarray(c.triangles)))
    return out


def minkowski_manifold(controls, weights):
    """``sum w_i P_i`` by manifold3d, made correct for operands away from the origin and
    for parts of several bodies.

    Parameters
    ----------
    controls : sequence of Polyhedron (anything with ``vertices`` and ``triangles``)
    weights : (K,) float

    Returns
    -------
    trimesh.Trimesh
    """
    import itertools

    import manifold3d as m3d
    import trimesh

    from bipcad.core.manifold import from_manifold, to_manifold

    parts = scaled_meshes(controls, weights)
    if not parts:
        raise BipcadError("every weight is zero")
    bodies = [solid_bodies(v, t) for v, t in parts]
    sums = []
    for combo in itertools.product(*bodies):
        shift = np.zeros(3)
        operands = []
        for v, t in combo:
            c = interior_point(v, t)
            shift += c
            operands.append(to_manifold(v - c, t))
        result = operands[0]
        for op in operands[1:]:
            result = m3d.Manifold.batch_boolean([result.minkowski_sum(op), op], m3d.OpType.Add)
        sums.append(result.translate(tuple(float(x) for x in shift)))
    v, t = from_manifold(sums[0] if len(sums) == 1 else m3d.Manifold.batch_boolean(sums, m3d.OpType.Add))
    return trimesh.Trimesh(v, t, process=False)


def solid_bodies(vertices: np.ndarray, triangles: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The bodies of a closed, outward-oriented mesh: each outer shell (positive volume)
    with the cavity shells (negative volume) it is the smallest outer shell around.

    Returns
    -------
    list of ((V, 3) float, (T, 3) int)
        One mesh per body, its vertices only those its triangles use.
    """
    from bipcad.exact.union.cells import shells

    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    label, volume = shells(v, t)
    if len(volume) == 1:
        return [(v, t)]
    outer = np.flatnonzero(volume > 0)
    owner = {int(s): int(s) for s in outer}
    for s in np.flatnonzero(volume <= 0):  # a cavity: inside which outer shells?
        probe = v[t[np.flatnonzero(label == s)[0]]].mean(axis=0)[None, :]
        around = [int(o) for o in outer if abs(winding_numbers(v, t[label == o], probe)[0]) > 0.5]
        if not around:
            raise BipcadError(f"shell {int(s)} has negative volume and no outer shell around it "
                              "(is the mesh oriented outward?)")
        owner[int(s)] = min(around, key=lambda o: volume[o])
    out = []
    for o in outer:
        keep = np.isin(label, [s for s, own in owner.items() if own == o])
        used, tri = np.unique(t[keep], return_inverse=True)
        out.append((v[used], tri.reshape(-1, 3)))
    return out


_GRID_SCALE = 1024.0


def _scad_polyhedron(v: np.ndarray, t: np.ndarray) -> str:
    pts = ",".join(f"[{x:.17g},{y:.17g},{z:.17g}]" for x, y, z in v)
    # OpenSCAD wants faces clockwise seen from outside
    faces = ",".join(f"[{a},{c},{b}]" for a, b, c in t)
    return f"polyhedron(points=[{pts}],faces=[{faces}],convexity=10);"


def minkowski_openscad(controls, weights, timeout: float = 600.0):
    """``sum w_i P_i`` by OpenSCAD's ``minkowski()``.

    Returns
    -------
    trimesh.Trimesh
    """
    parts = scaled_meshes(controls, weights)
    if not parts:
        raise BipcadError("every weight is zero")
    # each operand centred on the origin (the sum moves by the sum of the centres) and
    # drawn 1024 times larger: OpenSCAD snaps points to a 2^-20 grid, a 1e-6 error otherwise
    centres = [0.5 * (v.min(axis=0) + v.max(axis=0)) for v, _ in parts]
    body = "\n".join(_scad_polyhedron((v - c) * _GRID_SCALE, t) for (v, t), c in zip(parts, centres))
    scad = f"minkowski(convexity=10) {{\n{body}\n}}" if len(parts) > 1 else body
    mesh = run_openscad(f"scale({1.0 / _GRID_SCALE!r}) {scad}", None, timeout, label="minkowski()")
    mesh.apply_translation(np.sum(centres, axis=0))
    return mesh
