"""Loading meshes: the ingestion pipeline (weld, clean, validate, faces) against size.

Prints, for triangle soups of a convex sphere and a non-convex torus at about
1k, 10k and 100k triangles (every corner its own copy, copies 1e-16 apart as
CAD exports write them), the time of ``Polyhedron.from_mesh`` and of each of
its steps, and, in the same run on the same arrays, trimesh's own
``Trimesh(process=True)`` plus its watertight/volume checks (a weld of
bit-identical copies only, no faces, no self-intersection test) as the
reference. The per-triangle cost should stay flat: every step is near linear.

    .venv/bin/python bench/bench_load.py

``--scaling`` (issue 15): ``Polyhedron.from_mesh`` of an icosphere (every
triangle its own face), a fine cylinder (two rims of many points) and a torus
(non-convex: the crossing test runs) at about 25k, 100k and 400k triangles,
each in a fresh child process: wall and CPU time (best of a few below 50k
triangles), microseconds per output face and per input triangle, and the
tracemalloc peak of the call against what the result itself holds
(``x out``: peak / the traced bytes the Polyhedron keeps). ``--compare DIR``
runs each row again with the ``bipcad`` package found in DIR (a ``git
worktree`` of an older commit), in the same run:

    git worktree add /tmp/old <commit>
    .venv/bin/python bench/bench_load.py --scaling --compare /tmp/old
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import warnings

import numpy as np
import trimesh

from bipcad.polyhedron.faces import HalfEdges, coplanar_regions
from bipcad.polyhedron.ingest import polygon_mesh
from bipcad.polyhedron.loops import region_loops
from bipcad.polyhedron.base import Polyhedron
from bipcad.core.tolerance import TOL
from bipcad.core.triangles import flat_triangles
from bipcad.polyhedron.validate import check_edges, check_solid, check_vertex_manifold
from bipcad.core.weld import weld_vertices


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
        t_brep, _ = _time(lambda: Polyhedron._of(polygon_mesh(wv, loops_of, kept, rn, TOL), None))

        def reference():
            mesh = trimesh.Trimesh(sv, sf, process=True)
            return mesh.is_watertight, mesh.is_winding_consistent, mesh.volume

        t_ref, _ = _time(reference)
        print(f"{label:<18} {total:>9.3f}s {1e6 * total / len(sf):>7.1f} {t_weld:>6.3f}s {t_check:>6.3f}s "
              f"{t_solid:>6.3f}s {t_faces:>6.3f}s {t_loops:>6.3f}s {t_brep:>6.3f}s | {t_ref:>7.3f}s "
              f"{total / t_ref:>5.1f}x | {len(poly.face_loops):,}")


#: (name, maker, sizes): each size gives about 25k, 100k and 400k triangles
SCALING = (("icosphere", "ico", (5, 6, 7)),        # 20,480 / 81,920 / 327,680 triangles
           ("cylinder", "cyl", (6250, 25000, 100000)),  # 4 x sections: 25k / 100k / 400k
           ("torus", "torus", (160, 320, 640)))     # n x n / 2 grid, 2 triangles a cell: 25.6k / 102k / 410k


def scaling_mesh(kind: str, size: int):
    """The (vertices, triangles) of one ``--scaling`` row."""
    if kind == "ico":
        s = trimesh.creation.icosphere(subdivisions=size)
    elif kind == "cyl":
        s = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=size)
    else:
        return _torus(size, size // 2)
    return np.asarray(s.vertices, dtype=float), np.asarray(s.faces, dtype=np.int64)


def _scaling_child(kind: str, size: int) -> dict:
    """One ``--scaling`` row in this process: times, faces and memory of ``from_mesh``."""
    import tracemalloc

    import bipcad

    v, f = scaling_mesh(kind, size)
    reps = 3 if len(f) < 50_000 else 1
    wall = cpu = np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(reps):
            t0, c0 = time.perf_counter(), time.process_time()
            poly = Polyhedron.from_mesh(v, f)
            wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
            del poly
        tracemalloc.start()
        poly = Polyhedron.from_mesh(v, f)
        kept, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return {"package": os.path.dirname(bipcad.__file__), "triangles": len(f), "faces": len(poly.face_loops),
            "wall": wall, "cpu": cpu, "peak": peak, "kept": kept}


def run_scaling_row(kind: str, size: int, package_dir: str | None = None) -> dict:
    """One row in a fresh child process (``bipcad`` from ``package_dir`` when given)."""
    env = dict(os.environ)
    if package_dir:
        env["PYTHONPATH"] = os.path.abspath(package_dir) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", kind, str(size)], env=env,
                         capture_output=True, text=True)
    if out.returncode:
        return {"error": (out.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def scaling(compare: str | None) -> None:
    print(f"from_mesh scaling (issue 15), one child process per row; load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    head = (f"{'mesh':<10} {'triangles':>9} {'faces':>8} {'wall':>8} {'CPU':>8} {'us/face':>8} {'us/tri':>7} "
            f"{'peak MB':>8} {'x out':>6}")
    print(head + (f" | {'old wall':>8} {'old CPU':>8} {'old us/f':>8} {'old MB':>7} {'same faces':>10}"
                  if compare else ""))
    for name, kind, sizes in SCALING:
        for size in sizes:
            r = run_scaling_row(kind, size)
            if "error" in r:
                print(f"{name:<10} {size:>9} error: {r['error']}")
                continue
            line = (f"{name:<10} {r['triangles']:>9,} {r['faces']:>8,} {r['wall']:>7.2f}s {r['cpu']:>7.2f}s "
                    f"{1e6 * r['cpu'] / r['faces']:>8.1f} {1e6 * r['cpu'] / r['triangles']:>7.1f} "
                    f"{r['peak'] / 2**20:>8.1f} {r['peak'] / r['kept']:>6.1f}")
            if compare:
                o = run_scaling_row(kind, size, compare)
                if "error" in o:
                    line += f" | old: {o['error']}"
                else:
                    line += (f" | {o['wall']:>7.2f}s {o['cpu']:>7.2f}s {1e6 * o['cpu'] / o['faces']:>8.1f} "
                             f"{o['peak'] / 2**20:>7.1f} {str(o['faces'] == r['faces']):>10}")
            print(line, flush=True)
    print("us/face, us/tri: CPU time per output face / input triangle; x out: tracemalloc peak of the call over "
          "the bytes the result keeps")


def cli(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scaling", action="store_true", help="from_mesh at 25k / 100k / 400k triangles (issue 15)")
    ap.add_argument("--compare", metavar="DIR", help="with --scaling: also run each row with the bipcad in DIR")
    ap.add_argument("--child", nargs=2, metavar=("KIND", "SIZE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(_scaling_child(args.child[0], int(args.child[1]))))
    elif args.scaling:
        scaling(args.compare)
    else:
        main()
    return 0


if __name__ == "__main__":
    sys.exit(cli())
