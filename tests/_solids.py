"""Helpers shared by the exact-solid tests (test_solid, test_solid_real, test_carriers,
test_union_boundary, test_convolution, test_pair_convolution, test_extrusion, test_decompose,
test_kernels): the manifold3d checks of a closed solid and of a frame against a reference,
and the non-convex controls several modules morph. Test modules import these from here,
never from one another.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
import trimesh

from bipcad import Polyhedron, shapes
from bipcad.verify.checks import hausdorff, support_error

import manifold3d as m3d

SAMPLES = 500  # surface samples per side for the Hausdorff distance
VOLUME_TOL = 1e-6  # relative, against a reference engine
HAUSDORFF_TOL = 1e-6  # times the bounding-box diagonal
SUPPORT_TOL = 1e-9  # times the bounding-box diagonal


# ------------------------------------------------------------------ checks
def manifold_of(mesh) -> "m3d.Manifold":
    """The mesh as a manifold3d solid; manifold3d must accept it as it is."""
    # np.array, not asarray: trimesh's TrackedArray subclass is refused by manifold3d's bindings
    m = m3d.Manifold(m3d.Mesh64(vert_properties=np.array(mesh.vertices, dtype=np.float64, order="C"),
                                tri_verts=np.array(mesh.faces, dtype=np.uint64, order="C")))
    assert m.status() == m3d.Error.NoError, m.status()
    assert not m.is_empty()
    return m


def manifold_of_poly(p) -> "m3d.Manifold":
    return manifold_of(trimesh.Trimesh(p.vertices, p.triangles, process=False))


def diagonal(mesh) -> float:
    return float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))


def assert_closed_solid(mesh, round_trip=True) -> "m3d.Manifold":
    """Watertight, consistently wound, outward (positive volume), accepted by manifold3d
    (and, with ``round_trip``, read by it as a solid of the same volume)."""
    assert len(mesh.faces) > 0
    assert mesh.is_watertight
    assert mesh.is_winding_consistent
    assert mesh.volume > 0
    m = manifold_of(mesh)
    if round_trip:
        assert math.isclose(m.volume(), mesh.volume, rel_tol=1e-9), (m.volume(), mesh.volume)
    return m


def assert_same_solid(ours, ref, controls, weights, vol_tol=VOLUME_TOL, haus_abs=None):
    """Our frame against a reference mesh of the same S(t)."""
    m = assert_closed_solid(ours)
    diag = diagonal(ref)
    rel = abs(ours.volume - ref.volume) / abs(ref.volume)
    assert rel <= vol_tol, (ours.volume, ref.volume, rel)
    h = hausdorff(ours, ref, samples=SAMPLES, seed=1)
    limit = HAUSDORFF_TOL * diag if haus_abs is None else haus_abs
    assert h <= limit, (h, limit, diag)
    assert support_error(ours.vertices, controls, weights) <= SUPPORT_TOL * diagonal(ours)
    # our bounding box is the reference's
    assert np.allclose(ours.bounds, ref.bounds, rtol=0, atol=limit)
    return m


# ------------------------------------------------------------------ controls
def torus_8x6():
    return shapes.torus(2.0, 0.75, 8, 6, center=(4, 3, 5))


DATA = os.path.join(os.path.dirname(__file__), "data")


def corpus_part(path: str) -> Polyhedron:
    entry = {e["path"]: e for e in json.load(open(os.path.join(DATA, "corpus.json")))}[path]
    assert entry["expect"] == "valid" and entry["nonconvex"]
    return Polyhedron.load(os.path.join(DATA, path))


def star(k: int, outer: float, inner: float, depth: float, center) -> Polyhedron:
    """A prism over a star polygon of ``k`` points."""
    a = np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, outer, inner)
    return shapes._prism(np.c_[r * np.cos(a), r * np.sin(a)], depth, "star", center)


def spiky(seed: int, center, subdivisions: int = 1) -> Polyhedron:
    """A star-shaped solid: an icosphere with random radii (the issue's explosion case at
    subdivision 2, 320 triangles)."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    p = Polyhedron.from_mesh(m.vertices * rng.uniform(0.7, 1.3, len(m.vertices))[:, None], m.faces, name="star")
    return p.translated(center)


def scaled_spiky(seed: int, scale: float, center) -> Polyhedron:
    p = spiky(seed, (0.0, 0.0, 0.0))
    return Polyhedron.from_mesh(p.vertices * scale + np.asarray(center), p.triangles, name="star")


# ------------------------------------------------------------------ real parts
REAL = [
    "meshes/prusaslicer/cube_with_hole.obj",
    "meshes/prusaslicer/cube_with_concave_hole.obj",
    "meshes/trimesh/7_8ths_cube.stl",
    "meshes/trimesh/tube.obj",
    "meshes/manifold/Havocglass8_left.obj",
    "meshes/trimesh/20mm-xyz-cube.stl",
    "scad/example003.scad",
    "scad/example002.scad",
    "scad/example005.scad",  # 32-bit floor: pieces pinched along an edge, convex within it, become hulls
    "scad/offset.scad",  # a ring of walls on a floor: cut by the floor's plane (bisectors ran away)
    "meshes/openscad/far-out-ring.off",  # 3-decimal ring 1200 from the origin: slivers, 2,160 pieces
]


def _scaled(poly: Polyhedron, size: float, center) -> Polyhedron:
    lo, hi = poly.bounds
    s = size / float(np.linalg.norm(hi - lo))
    m = np.eye(4) * s
    m[3, 3] = 1.0
    m[:3, 3] = np.asarray(center) - s * 0.5 * (lo + hi)
    return poly.transformed(m)


MORPHS = {
    "cube_with_hole+octahedron": (lambda: [_scaled(corpus_part(REAL[0]), 4.0, (4, 3, 5)),
                                           shapes.octahedron(1.0, center=(-6, 2, 1))], None),
    "cube_with_concave_hole+torus": (lambda: [_scaled(corpus_part(REAL[1]), 4.0, (4, 3, 5)),
                                              shapes.torus(1.0, 0.4, 8, 6, center=(-6, 2, 1))], [1, 0]),
    "7_8ths_cube+L": (lambda: [_scaled(corpus_part(REAL[2]), 3.0, (4, 3, 5)),
                               shapes.l_prism(2.0, 1.0, 1.0, center=(-6, 2, 1))], None),
    "havocglass+octahedron": (lambda: [corpus_part(REAL[4]), shapes.octahedron(60.0, center=(-6, 2, 1))], None),
    "xyz-cube+sphere": (lambda: [corpus_part(REAL[5]), shapes.uv_sphere(2.0, 8, 4, center=(-6, 2, 1))], None),
    "example003+cube_with_hole": (lambda: [_scaled(corpus_part(REAL[6]), 4.0, (4, 3, 5)),
                                           _scaled(corpus_part(REAL[0]), 2.0, (-6, 2, 1))], None),
    # 45 separate bodies: the reference is taken per body (manifold3d's own sum was 10% short)
    "offset2-45-bodies+torus": (lambda: [_scaled(corpus_part("meshes/manifold/Offset2.obj"), 4.0, (4, 3, 5)),
                                         shapes.torus(1.0, 0.4, 8, 6, center=(-6, 2, 1))], None),
    # OpenSCAD's example004 (a cube less a sphere) with a torus: removing a wall of no
    # thickness joined two vertices of one sliver, which was left as a triangle with a
    # vertex twice (an edge of four triangles, not watertight)
    "example004+torus": (lambda: [_scaled(corpus_part("scad/example004.scad"), 4.0, (4, 3, 5)),
                                  shapes.torus(1.0, 0.4, 8, 6, center=(-6, 2, 1))], None),
    # a hollow box: an outer shell and a cavity shell, one body
    "cray-hollow-box+octahedron": (lambda: [_scaled(corpus_part("meshes/manifold/Cray_left.obj"), 4.0, (4, 3, 5)),
                                            shapes.octahedron(1.0, center=(-6, 2, 1))], None),
}
