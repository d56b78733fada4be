"""Benchmark of the CAD front-ends: build123d controls in, S(t) out, against manifold3d on the same job.

Cases (build123d solids, tessellated by ``Polyhedron.from_shape``):

* ``tessellation`` -- the millimetre example of issue 16, ``Box(20, 10, 10)`` and
  ``Sphere(8)``: tessellation (``Polyhedron.from_shape``) time and faces, and the
  whole ``Morph(box, sphere, t=0.5)``, at the new relative defaults
  (``bipcad.cad.brep.RELATIVE_DEFLECTION`` of each control's bounding-box diagonal,
  ``ANGULAR_DEFLECTION``) and at the old absolute ones (1e-3, 0.1 rad), in the same run;
* ``morph`` -- ``bipcad.plugins.build123d.Morph(Box, Sphere, Box, t=0.5)`` at the
  plugin's default tessellation: the whole call, and its parts --
  tessellation, BIP build, the frame, the planar-faced B-rep (with BRepCheck);
* ``fig4`` -- ``models/fig4.py`` at its own tolerances, the exact solid at
  t = 0.3, 0.5, 0.7 (ExactBIP: convex-piece BIPs and one batch union);
* ``fig6`` -- ``models/fig6.py``, the table: the union of its three parts at
  tau = 0.375, 0.5, 0.625;
* ``to_shape`` (issue 15, not in the default set) -- ``Polyhedron.to_shape`` of BIP frames
  of about 2k, 8k and 30k planar faces (``BIP.build([box, uv_sphere(1, n, n / 2)]).mesh(0.5)``,
  cleaned by ``bipcad.export.step.solid_polyhedron``), each in a fresh child process: wall and
  CPU time, microseconds per face, a second BRepCheck of the result on its own (the
  check is part of ``to_shape``), the tracemalloc peak (Python's allocations) and the
  growth of the process's peak RSS (OCCT's allocations, which tracemalloc does not see).
  ``--compare DIR`` runs each row again with the ``bipcad`` package in DIR (a ``git
  worktree`` of an older commit) in the same run. No manifold3d peer (nothing to compare).

The peer, for every frame: ``bipcad.verify.reference.minkowski_manifold`` (manifold3d's
``minkowski_sum`` chain, made correct) on the same tessellated controls and
the same weights, in a child process under a wall-clock cap (``--cap``); for
the table, one sum per part and manifold3d's union of them. The B-rep step is
the same for both (the mesh of S(t) to a planar-faced OCP solid), so it is
printed once, for our frame. Ratios are manifold3d / ours per frame, the
volumes' relative difference beside them.

    .venv/bin/python bench/bench_cad.py            # a few minutes
    .venv/bin/python bench/bench_cad.py --cap 30   # shorter cap per manifold3d frame
    .venv/bin/python bench/bench_cad.py --cases tessellation   # only the tessellation defaults (under a minute)
    .venv/bin/python bench/bench_cad.py --cases to_shape --compare /tmp/old   # B-rep cost against size

Wall clock on a shared machine (the load average is printed).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # its capped child processes import it by name
import bench_solid  # noqa: E402

run_reference, fmt_s, rel = bench_solid.run_reference, bench_solid.fmt_s, bench_solid.rel


def _timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def _peer(controls, weights, cap):
    res = run_reference("manifold", controls, weights, cap, mem_gb=16.0)
    return res


def _row(label, ours_s, ours_volume, peer):
    if "error" in peer:
        ratio = f">= {peer['wall'] / ours_s:,.0f}x" if peer.get("dnf") else "-"
        print(f"  {label:<22} ours {fmt_s(ours_s):>9}   manifold3d {peer['error']:<40} {ratio}")
        return peer["wall"] / ours_s if peer.get("dnf") else None, True
    ratio = peer["seconds"] / ours_s
    print(f"  {label:<22} ours {fmt_s(ours_s):>9}   manifold3d {fmt_s(peer['seconds']):>9}   "
          f"{ratio:>9,.1f}x   volume rel. diff {rel(ours_volume, peer['volume']):.1e}")
    return ratio, False


def case_tessellation(cap=None):
    """Issue 16's millimetre example at the new relative defaults and the old absolute ones."""
    import warnings

    from build123d import Box, Pos, Sphere

    from bipcad import Polyhedron
    from bipcad.cad.brep import ANGULAR_DEFLECTION, RELATIVE_DEFLECTION, TessellationWarning, absolute_deflection
    from bipcad.plugins.build123d import Morph

    box, ball = Box(20, 10, 10), Pos(30, 0, 0) * Sphere(8)
    print(f"tessellation: Box(20, 10, 10) -> Pos(30, 0, 0) * Sphere(8), millimetres; new default "
          f"{RELATIVE_DEFLECTION:g} x diagonal (the sphere: {absolute_deflection(ball):.3g} mm), "
          f"{ANGULAR_DEFLECTION:g} rad; old 1e-3 mm, 0.1 rad")
    rows = []
    for label, kw in (("new defaults", {}), ("old 1e-3 / 0.1", dict(linear_deflection=1e-3, angular_deflection=0.1))):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TessellationWarning)
            sphere, tess = _timed(Polyhedron.from_shape, ball, **kw)
            _, tess_box = _timed(Polyhedron.from_shape, box, **kw)
            part, whole = _timed(Morph, box, ball, t=0.5, **kw)
        warned = sum(issubclass(w.category, TessellationWarning) for w in caught)
        print(f"  {label:<16} sphere {len(sphere.faces):>6,} faces in {fmt_s(tess):>9} (box {fmt_s(tess_box)}); "
              f"Morph(t=0.5) {len(part.faces()):>6,} faces in {fmt_s(whole):>9}"
              f"{f'; {warned} tessellation warning(s)' if warned else ''}")
        rows.append((label, len(sphere.faces), tess, len(part.faces()), whole))
    (_, nf, nt, nm, nw), (_, of, ot, om, ow) = rows
    print(f"BENCH cad tessellation: sphere {nf:,} faces {fmt_s(nt)} vs old {of:,} faces {fmt_s(ot)}; "
          f"Morph {nm:,} faces {fmt_s(nw)} vs old {om:,} faces {fmt_s(ow)} ({ow / nw:,.0f}x)")
    return []


def case_morph(cap):
    from build123d import Box, Pos, Sphere

    from bipcad import Polyhedron
    from bipcad.plugins.build123d import Morph
    from bipcad.plugins.cad_common import controls_of
    from bipcad.exact.exact_bip import ExactBIP

    shapes_ = [Box(2, 1, 1), Pos(3, 0, 0) * Sphere(1), Pos(6, 0, 0) * Box(1, 1, 2)]
    print("morph: Morph(Box(2,1,1), Pos(3,0,0)*Sphere(1), Pos(6,0,0)*Box(1,1,2), t=0.5), default tessellation")
    part, whole = _timed(Morph, *shapes_, t=0.5)
    controls, tess = _timed(controls_of, shapes_)
    exact, build = _timed(ExactBIP.build, controls)
    (v, tri), frame = _timed(exact.solid_arrays, 0.5)
    poly, merge = _timed(Polyhedron.from_mesh, v, tri)
    solid, brep = _timed(poly.to_shape)
    print(f"  whole call {fmt_s(whole)}: {len(part.faces())} planar faces, valid {part.is_valid}")
    print(f"  parts: tessellate {fmt_s(tess)} ({sum(len(c.faces) for c in controls)} faces), build {fmt_s(build)}, "
          f"frame {fmt_s(frame)}, merge coplanar facets {fmt_s(merge)} ({len(poly.faces)} faces), "
          f"B-rep {fmt_s(brep)}")
    peer = _peer(controls, exact.weights(0.5), cap)
    r, _ = _row("t = 0.5 (frame)", frame, float(part.volume), peer)
    if "error" not in peer:
        # the whole job with manifold3d's sum in place of our build + frame: every other step the same
        wrap = max(whole - tess - build - frame - merge - brep, 0.0)  # build123d's own wrapping and copies
        job = tess + peer["seconds"] + merge + brep + wrap
        print(f"  whole job: Morph {fmt_s(whole)} (build123d's wrapping {fmt_s(wrap)}); the same job around "
              f"manifold3d's sum {fmt_s(job)}: {job / whole:.2f}x (the OCP steps dominate at this size)")
    return [("morph frame", r)]


def case_fig4(cap):
    from bipcad.models import fig4
    from bipcad.exact.exact_bip import ExactBIP

    controls, tess = _timed(fig4.fig4_controls)
    exact, build = _timed(ExactBIP.build, controls)
    print(f"fig4: models/fig4.py at linear deflection {fig4.LINEAR_DEFLECTION}: tessellate {fmt_s(tess)} "
          f"({', '.join(f'{c.name} {len(c.faces)}' for c in controls)} faces); {exact!r} built in {fmt_s(build)}")
    exact.solid(0.5)  # warm
    out = []
    for t in (0.3, 0.5, 0.7):
        mesh, s = _timed(exact.solid, t)
        r, _ = _row(f"t = {t}", s, float(mesh.volume), _peer(controls, exact.weights(t), cap))
        out.append((f"fig4 t={t}", r))
    from bipcad.cad.solid import mesh_to_solid
    from bipcad.polyhedron.base import Polyhedron

    mesh = exact.solid(0.5)
    _, brep = _timed(lambda: mesh_to_solid(Polyhedron.from_mesh(mesh.vertices, mesh.faces)))
    print(f"  B-rep of the t = 0.5 frame (merge + planar faces + BRepCheck): {fmt_s(brep)}")
    return out


def _table_peer(parts, cap):
    """manifold3d: one Minkowski sum per part (each in a capped child process), then their union."""
    import manifold3d as m3d
    import trimesh

    from bipcad.core.manifold import from_manifold, to_manifold

    total, solids = 0.0, []
    for controls, weights in parts:
        res = _peer(controls, weights, cap)
        if "error" in res:
            return res
        total += res["seconds"]
        solids.append((res["vertices"], res["faces"]))
    start = time.perf_counter()
    union = m3d.Manifold.batch_boolean([to_manifold(v, f) for v, f in solids], m3d.OpType.Add)
    v, f = from_manifold(union)
    total += time.perf_counter() - start
    return {"seconds": total, "volume": float(trimesh.Trimesh(v, f).volume)}


def case_fig6(cap):
    from bipcad.exact.assembly import Assembly
    from bipcad.models import fig6

    table, build = _timed(Assembly.build, fig6.fig6_components(), None, fig6.LINEAR_DEFLECTION,
                          fig6.ANGULAR_DEFLECTION)
    print(f"fig6: models/fig6.py, {table!r} built in {fmt_s(build)} (tessellation included)")
    table.solid(0.5)
    out = []
    for tau in (0.375, 0.5, 0.625):
        mesh, s = _timed(table.solid, tau)
        parts = [(list(b.controls), w) for b, w in zip(table.bips, table.weights(tau))]
        r, _ = _row(f"tau = {tau}", s, float(mesh.volume), _table_peer(parts, cap))
        out.append((f"fig6 tau={tau}", r))
    return out


#: sphere segments of the ``to_shape`` rows: frames of about 2k, 8k and 30k faces
TO_SHAPE_SEGMENTS = (44, 88, 172)


def _frame_polyhedron(segments: int):
    """The planar-faced polyhedron of a BIP frame: box -> UV sphere of ``segments`` x
    ``segments / 2``, t = 0.5, cleaned for a B-rep as ``Morph`` cleans its frames."""
    import numpy as np

    from bipcad import shapes
    from bipcad.minkowski.bip import BIP
    from bipcad.export.step import solid_polyhedron

    bip = BIP.build([shapes.box((2.0, 1.0, 1.0)), shapes.uv_sphere(1.0, segments, segments // 2, center=(3, 0, 0))])
    mesh = bip.mesh(0.5)
    return solid_polyhedron(np.asarray(mesh.vertices), np.asarray(mesh.faces))


def _to_shape_child(segments: int) -> dict:
    """One ``to_shape`` row in this process."""
    import resource
    import tracemalloc

    from OCP.BRepCheck import BRepCheck_Analyzer

    import bipcad

    poly = _frame_polyhedron(segments)
    poly.to_shape()  # warm: OCP's modules loaded, nothing of the frame kept
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0, c0 = time.perf_counter(), time.process_time()
    shape = poly.to_shape()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0
    c0 = time.process_time()
    valid = BRepCheck_Analyzer(shape).IsValid()
    check = time.process_time() - c0
    del shape
    tracemalloc.start()
    shape = poly.to_shape()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {"package": os.path.dirname(bipcad.__file__), "faces": len(poly.face_loops), "edges": len(poly.edges),
            "wall": wall, "cpu": cpu, "check": check, "valid": bool(valid), "peak": peak, "rss_kb": rss}


def _run_to_shape_row(segments: int, package_dir=None) -> dict:
    env = dict(os.environ)
    if package_dir:
        env["PYTHONPATH"] = os.path.abspath(package_dir) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--to-shape-child", str(segments)], env=env,
                         capture_output=True, text=True)
    if out.returncode:
        return {"error": (out.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def case_to_shape(cap=None, compare=None):
    """``Polyhedron.to_shape`` of BIP frames of growing size (issue 15)."""
    print("to_shape: BIP frames box -> uv_sphere(1, n, n/2) at t = 0.5, one child process per row (CPU times)")
    print(f"  {'n':>4} {'faces':>7} {'edges':>7} {'wall':>8} {'CPU':>8} {'us/face':>8} {'BRepCheck':>10} "
          f"{'peak MB':>8} {'RSS MB':>7}" + (f" | {'old CPU':>8} {'old us/f':>8} {'old chk':>8}" if compare else ""))
    for n in TO_SHAPE_SEGMENTS:
        r = _run_to_shape_row(n)
        if "error" in r:
            print(f"  {n:>4} error: {r['error']}")
            continue
        line = (f"  {n:>4} {r['faces']:>7,} {r['edges']:>7,} {fmt_s(r['wall']):>8} {fmt_s(r['cpu']):>8} "
                f"{1e6 * r['cpu'] / r['faces']:>8.0f} {fmt_s(r['check']):>10} {r['peak'] / 2**20:>8.1f} "
                f"{r['rss_kb'] / 1024:>7.1f}{'' if r['valid'] else ' INVALID'}")
        if compare:
            o = _run_to_shape_row(n, compare)
            line += (f" | old: {o['error']}" if "error" in o else
                     f" | {fmt_s(o['cpu']):>8} {1e6 * o['cpu'] / o['faces']:>8.0f} {fmt_s(o['check']):>8}")
        print(line, flush=True)
    print("  us/face: CPU per face of the whole to_shape (BRepCheck included); BRepCheck: a second check of the "
          "result alone; peak: tracemalloc (Python), RSS: growth of the peak resident set (OCCT's allocations)")
    return []


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cap", type=float, default=120.0, help="seconds per manifold3d frame (default 120)")
    ap.add_argument("--cases", default="tessellation,morph,fig4,fig6",
                    help="comma-separated, of tessellation, morph, fig4, fig6, to_shape (default: all but to_shape)")
    ap.add_argument("--compare", metavar="DIR", help="to_shape: also run each row with the bipcad package in DIR")
    ap.add_argument("--to-shape-child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.to_shape_child:
        print(json.dumps(_to_shape_child(args.to_shape_child)))
        return 0
    cases = {"tessellation": case_tessellation, "morph": case_morph, "fig4": case_fig4, "fig6": case_fig6,
             "to_shape": lambda cap: case_to_shape(cap, args.compare)}
    chosen = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in chosen if c not in cases]
    if unknown:
        ap.error(f"unknown case(s) {', '.join(unknown)}; choose from {', '.join(cases)}")
    from importlib.metadata import version

    import bipcad
    from bipcad.cad.compat import host_versions

    hosts = host_versions()  # the kernel is cadquery-ocp or, from build123d 0.11 on, cadquery-ocp-novtk
    print(f"bipcad {bipcad.__version__}, build123d {hosts['build123d']}, cadquery-ocp {hosts['cadquery-ocp']}, "
          f"manifold3d {version('manifold3d')}, Python {platform.python_version()}, {os.cpu_count()} CPUs, "
          f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rows = [row for c in chosen for row in cases[c](args.cap)]
    ratios = [r for _, r in rows if r is not None]
    if ratios:
        print(f"BENCH cad: frame ratios manifold3d/ours {', '.join(f'{k} {r:,.0f}x' for k, r in rows if r)}; "
              f"median {statistics.median(ratios):,.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
