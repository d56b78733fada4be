"""Built-in control solids: the demo's controls and the test and benchmark inputs.

Each function returns a :class:`~bipcad.polyhedron.base.Polyhedron` placed by
``center`` (default: the origin). Curved solids are tessellated by
``segments`` around their axis.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.triangles import hull_triangles
from bipcad.polyhedron.base import Polyhedron

__all__ = ["box", "octahedron", "uv_sphere", "cone", "cylinder", "half_sphere", "l_prism", "torus",
           "half_torus", "plate_with_hole", "random_convex", "demo_controls", "fig4_primitives"]


def _poly(mesh, name: str, center) -> Polyhedron:
    p = Polyhedron.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), name=name)
    return p.translated(center) if center is not None else p


def box(size=(1.0, 1.0, 1.0), center=None) -> Polyhedron:
    """An axis-aligned block of the given edge lengths."""
    import trimesh

    return _poly(trimesh.creation.box(extents=size), "box", center)


def octahedron(radius: float = 1.0, center=None) -> Polyhedron:
    """The regular octahedron with vertices at distance ``radius`` on the axes."""
    v = radius * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    f = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    p = Polyhedron.from_mesh(v, f, name="octahedron")
    return p.translated(center) if center is not None else p


def uv_sphere(radius: float = 1.0, segments: int = 16, rings: int = 8, center=None) -> Polyhedron:
    """A latitude-longitude sphere (trimesh's generator): ``4 * segments * rings`` triangles."""
    import trimesh

    return _poly(trimesh.creation.uv_sphere(radius=radius, count=[rings + 1, segments]), "sphere", center)


def cone(radius: float = 1.0, height: float = 2.0, segments: int = 16, center=None) -> Polyhedron:
    """A cone on the z = 0 plane, apex up."""
    import trimesh

    return _poly(trimesh.creation.cone(radius=radius, height=height, sections=segments), "cone", center)


def cylinder(radius: float = 1.0, height: float = 2.0, segments: int = 16, axis="z", center=None) -> Polyhedron:
    """A cylinder centred on the origin along ``axis`` ("x", "y" or "z")."""
    import trimesh

    m = trimesh.creation.cylinder(radius=radius, height=height, sections=segments)
    turn = {"z": np.eye(4), "x": trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]),
            "y": trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])}[axis]
    m.apply_transform(turn)
    return _poly(m, "cylinder", center)


def half_sphere(radius: float = 1.0, segments: int = 16, rings: int = 4, center=None) -> Polyhedron:
    """The upper half of a latitude-longitude sphere (``rings`` bands), closed by its flat disc."""
    lat = np.linspace(0.0, np.pi / 2, rings + 1)[:-1]  # equator .. last ring below the pole
    lon = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    ring_pts = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1).reshape(-1, 3)
    pts = np.concatenate([ring_pts, [[0.0, 0.0, 1.0]]]) * radius
    pole = len(pts) - 1
    faces = [list(range(segments))[::-1]]  # the disc, seen from below
    for r in range(rings - 1):
        for i in range(segments):
            j = (i + 1) % segments
            a, b = r * segments + i, r * segments + j
            faces.append([a, b, b + segments, a + segments])
    top = (rings - 1) * segments
    faces += [[top + i, top + (i + 1) % segments, pole] for i in range(segments)]
    p = Polyhedron.from_mesh(pts, faces, name="half-sphere")
    return p.translated(center) if center is not None else p


def l_prism(size: float = 2.0, thickness: float = 1.0, depth: float = 1.0, center=None) -> Polyhedron:
    """An L-shaped prism: an ``size x size`` square minus its upper-right corner."""
    s, w = size, thickness
    outline = np.array([[0, 0], [s, 0], [s, w], [w, w], [w, s], [0, s]], dtype=float)
    return _prism(outline, depth, "L-prism", center)


def _prism(outline: np.ndarray, depth: float, name: str, center) -> Polyhedron:
    n = len(outline)
    v = np.concatenate([np.c_[outline, np.zeros(n)], np.c_[outline, np.full(n, depth)]])
    faces = [list(range(n))[::-1], list(range(n, 2 * n))]
    faces += [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n)]
    p = Polyhedron.from_mesh(v, faces, name=name)
    return p.translated(center) if center is not None else p


def _tube(major: float, minor: float, angles: np.ndarray, sections: int, closed: bool):
    """Points and triangles of a tube of radius ``minor`` swept round z at radius ``major``
    through ``angles``; ``closed`` joins the last ring back to the first."""
    v = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    uu, vv = np.meshgrid(angles, v, indexing="ij")
    r = major + minor * np.cos(vv)
    pts = np.stack([r * np.cos(uu), r * np.sin(uu), minor * np.sin(vv)], axis=-1).reshape(-1, 3)
    rings = len(angles)
    faces = []
    for i in range(rings if closed else rings - 1):
        nxt = (i + 1) % rings
        for j in range(sections):
            a, b = i * sections + j, nxt * sections + j
            c, d = nxt * sections + (j + 1) % sections, i * sections + (j + 1) % sections
            faces += [[a, b, c], [a, c, d]]
    return pts, faces


def torus(major: float = 2.0, minor: float = 0.75, segments: int = 16, sections: int = 12, center=None) -> Polyhedron:
    """A torus around z: ``2 * segments * sections`` triangles."""
    pts, faces = _tube(major, minor, np.linspace(0, 2 * np.pi, segments, endpoint=False), sections, closed=True)
    p = Polyhedron.from_mesh(pts, faces, name="torus")
    return p.translated(center) if center is not None else p


def half_torus(major: float = 2.0, minor: float = 0.75, segments: int = 8, sections: int = 12,
               center=None) -> Polyhedron:
    """The half of a torus around z with y >= 0 (``segments`` steps over 180 degrees),
    closed by its two cross-section discs."""
    pts, faces = _tube(major, minor, np.linspace(0, np.pi, segments + 1), sections, closed=False)
    faces.append(list(range(sections)))  # the disc at u = 0 faces -y
    last = segments * sections
    faces.append([last + j for j in range(sections)][::-1])
    p = Polyhedron.from_mesh(pts, faces, name="half-torus")
    return p.translated(center) if center is not None else p


def plate_with_hole(size: float = 3.0, hole: float = 1.0, thickness: float = 0.5, center=None) -> Polyhedron:
    """A square plate with a square through-hole in its middle."""
    a, b = size / 2.0, hole / 2.0
    outer = np.array([[-a, -a], [a, -a], [a, a], [-a, a]])
    inner = np.array([[-b, -b], [b, -b], [b, b], [-b, b]])
    v2 = np.concatenate([outer, inner])
    v = np.concatenate([np.c_[v2, np.zeros(8)], np.c_[v2, np.full(8, thickness)]])
    tri = []
    for i in range(4):  # top and bottom rings of quads between outer and inner squares
        j = (i + 1) % 4
        tri += [[8 + i, 8 + j, 12 + j], [8 + i, 12 + j, 12 + i]]  # top (z = thickness)
        tri += [[i, 4 + j, j], [i, 4 + i, 4 + j]]  # bottom
        tri += [[i, j, 8 + j], [i, 8 + j, 8 + i]]  # outer wall
        tri += [[4 + i, 12 + j, 4 + j], [4 + i, 12 + i, 12 + j]]  # hole wall
    p = Polyhedron.from_mesh(v, tri, name="plate-with-hole")
    return p.translated(center) if center is not None else p


def random_convex(n_points: int = 12, seed: int = 0, scale: float = 1.0, center=None) -> Polyhedron:
    """The convex hull of random points on or in a unit ball (deterministic by ``seed``)."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n_points, 3))
    p *= (rng.uniform(0.5, 1.0, size=n_points) / np.linalg.norm(p, axis=1))[:, None] * scale
    poly = Polyhedron.from_mesh(p, hull_triangles(p, ConvexHull(p)), name=f"random-convex-{seed}")
    return poly.translated(center) if center is not None else poly


def demo_controls() -> list[Polyhedron]:
    """Four convex controls for the demo: block -> sphere -> cone -> block on its side."""
    return [
        box((2.0, 1.0, 1.0), center=(0, 0, 0)),
        uv_sphere(1.0, 24, 12, center=(3, 0, 2)),
        cone(1.0, 2.0, 24, center=(6, 0, 2)),
        box((1.0, 1.0, 2.0), center=(9, 0, 0)),
    ]


def fig4_primitives(spacing: float = 3.5, segments: int = 24, block=(2.0, 1.0, 1.0), radius: float = 1.0,
                    cone_height: float = 2.0, torus_major: float = 1.2, torus_minor: float = 0.45,
                    torus_segments: int = 8):
    """The paper's Fig. 4 from tessellated primitives (no CAD kernel needed):
    block, sphere, cone and half-torus, left to right along +x, ``spacing`` apart.
    The same sizes and placements as ``models/fig4.py``'s ``fig4_controls`` (the
    build123d model, tessellated by OCCT, which the demo uses); this one is
    instant, coarser on the torus, and what the benchmarks and fast tests use.

    Parameters
    ----------
    spacing : float
        Distance between the controls' centres along x.
    segments : int
        Tessellation around the axis of the sphere and the cone (the sphere
        has ``segments // 2`` rings).
    block : (3,) float
        Edge lengths of the block.
    radius : float
        Radius of the sphere and of the cone's base.
    cone_height : float
    torus_major, torus_minor : float
        Radii of the half-torus, which stands upright as an arch in the
        xz-plane (its flat ends on z = 0).
    torus_segments : int
        Steps over the arch's 180 degrees (each one a convex piece of the
        exact solid).

    Returns
    -------
    list of Polyhedron : block, sphere, cone, half-torus
    """
    arch = half_torus(torus_major, torus_minor, torus_segments, max(8, segments // 2))
    turn = np.eye(4)
    turn[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]  # +90 degrees about x: y >= 0 becomes z >= 0
    turn[:3, 3] = (3 * spacing, 0.0, 0.0)
    return [
        box(block, center=(0.0, 0.0, 0.0)),
        uv_sphere(radius, segments, max(4, segments // 2), center=(spacing, 0.0, 0.5)),
        cone(radius, cone_height, segments, center=(2 * spacing, 0.0, -0.5)),
        arch.transformed(turn),
    ]

