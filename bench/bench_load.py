"""Loading meshes: the ingestion pipeline (weld, clean, validate, faces) against size.

Prints, for triangle soups of a convex sphere and a non-convex torus at about
1k, 10k and 100k triangles (every corner its own copy, copies 1e-16 apart as
CAD exports write them), the time of ``Polyhedron.from_mesh`` and of each of
its steps, and, in the same run on the same arrays, trimesh's own
``Trimesh(process=True)`` plus its watertight/volume checks (a weld of
bit-identical copies only, no faces, no self-intersection test) as the
reference. The per-triangle cost should stay flat: every step is near linear.

    .venv/bin/python bench/bench_load.py
"""
from __future__ import annotations

import time
import warnings

import numpy as np
import trimesh

from bipcad.faces import HalfEdges, coplanar_regions, region_loops
from bipcad.polyhedron import Polyhedron
from bipcad.tolerance import TOL
from bipcad.triangles import flat_triangles
from bipcad.validate import check_edges, check_solid, check_vertex_manifold
from bipcad.weld import weld_vertices


def _torus(n: int, m: int, R: float = 3.0, r: float = 1.0):
    u = np.linspace(0, 2 * np.pi, n, endpoint=False)
    w = np.linspace(0, 2 * np.pi, m, endpoint=False)
    uu, ww = np.meshgrid(u, w, indexing="ij")
    pts = np.stack([(R + r * np.cos(ww)) * np.cos(uu), (R + r * np.cos(ww)) * np.sin(uu), r * np.sin(ww)],
                   axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a = i * m + j
    b = ((i + 1) % n) * m + j
    c = ((i + 1) % n) * m + (j + 1) % m
    d = i * m + (j + 1) % m
    tri = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return pts, tri


def _soup(v, f, rng):
    s = v[f].reshape(-1, 3)
    return s + rng.normal(scale=1e-16, size=s.shape), np.arange(len(s)).reshape(-1, 3)


def _time(fn, repeat=1):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    rng = np.random.default_rng(0)
    cases = []
    for sub in (3, 5, 7):  # 1,280 / 20,480 / 327,680 triangles
        s = trimesh.creation.icosphere(subdivisions=sub - 1 if sub == 7 else sub)
        cases.append((f"sphere {len(s.faces):,}", np.asarray(s.vertices), np.asarray(s.faces)))
    for n, m in ((32, 16), (100, 50), (320, 160)):
        v, f = _torus(n, m)
        cases.append((f"torus {len(f):,}", v, f))
    print(f"{'mesh (triangles)':<18} {'from_mesh':>10} {'us/tri':>7} {'weld':>7} {'check':>7} {'solid':>7} "
          f"{'faces':>7} {'loops':>7} {'B-rep':>7} | {'trimesh':>8} {'ratio':>6} | faces out")
    for label, v, f in cases:
        sv, sf = _soup(v, f, rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            total, poly = _time(lambda: Polyhedron.from_mesh(sv, sf))
        lin = TOL.linear(sv)
        t_weld, (wv, _, inv) = _time(lambda: weld_vertices(sv, lin))
        tri = inv[sf]
        names = np.arange(len(wv))
        fnames = np.arange(len(tri))
        t_check, _ = _time(lambda: (check_edges(tri, len(wv), "", names, fnames),
                                    check_vertex_manifold(tri, len(wv), "", names)))
        t_solid, _ = _time(lambda: check_solid(wv, tri, lin, "", fnames))
        flat = flat_triangles(wv, tri, 0.5 * lin)
        half = HalfEdges(tri, len(wv))
        t_faces, (region, rn) = _time(lambda: coplanar_regions(wv, tri, lin, flat, half))
        t_loops, (loops_of, kept) = _time(lambda: region_loops(wv, tri, region, lin, half))
        t_brep, _ = _time(lambda: Polyhedron._from_loops(wv, loops_of, kept, rn, TOL, None))

        def reference():
            mesh = trimesh.Trimesh(sv, sf, process=True)
            return mesh.is_watertight, mesh.is_winding_consistent, mesh.volume

        t_ref, _ = _time(reference)
        print(f"{label:<18} {total:>9.3f}s {1e6 * total / len(sf):>7.1f} {t_weld:>6.3f}s {t_check:>6.3f}s "
              f"{t_solid:>6.3f}s {t_faces:>6.3f}s {t_loops:>6.3f}s {t_brep:>6.3f}s | {t_ref:>7.3f}s "
              f"{total / t_ref:>5.1f}x | {len(poly.face_loops):,}")


if __name__ == "__main__":
    main()
