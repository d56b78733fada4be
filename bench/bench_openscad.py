"""Benchmark: bipcad's exact frame against OpenSCAD's minkowski() on the same controls.

For each control set it prints, in the same run: bipcad's one-off build
(decomposition + convex BIPs), bipcad's per-frame time (median over a few t),
OpenSCAD 2021.01's ``minkowski()`` of the scaled controls for the same t
(the ``openscad`` binary, binary STL out), OpenSCAD rendering bipcad's own
``bip(t)`` library, both volumes and the ratios.

Then (not with ``--quick``) the two 16 x 12 tori of issue 14: OpenSCAD's render
of ``bip(0.3)`` from the boundary library (the kept combinations and the plateau
slabs, certified by bipcad's exact frames at sampled t) and from the full library
(every combination) in the same run, their volumes against bipcad's exact solid,
the ratio, and the goal (< 30 s) PASS or MISS.

    .venv/bin/python bench/bench_openscad.py [--quick] [--cap SECONDS] [--tori-only]
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bipcad import shapes
from bipcad.plugins.openscad import render, write_library
from bipcad.exact.exact_bip import ExactBIP

TIMES = (0.25, 0.5, 0.75)


def cases(quick: bool):
    yield "block+octahedron (convex, 14 faces)", [shapes.box((2, 1, 1), center=(3, 3, 3)),
                                                  shapes.octahedron(center=(-2, 0, 1))]
    yield "box, sphere 12x6, cone 12 (convex)", [shapes.box((2, 1, 1), center=(3, 3, 3)),
                                                 shapes.uv_sphere(1, 12, 6, center=(-2, 0, 1)),
                                                 shapes.cone(1, 2, 12, center=(0, 4, 0))]
    yield "L-prism + L-prism (non-convex)", [shapes.l_prism(center=(5, 5, 5)),
                                             shapes.l_prism(3, 1, 2, center=(-4, 2, 8))]
    if not quick:
        yield "torus 8x6 + box (non-convex)", [shapes.torus(2, 0.75, 8, 6, center=(3, 3, 3)),
                                               shapes.box(center=(-2, 0, 1))]
        yield "Fig. 4: block, sphere, cone, half-torus", [
            shapes.box((2, 1, 1), center=(0, 0, 0)), shapes.uv_sphere(1, 12, 6, center=(3, 0, 2)),
            shapes.cone(1, 2, 12, center=(6, 0, 2)), shapes.half_torus(1.5, 0.5, 6, 8, center=(9, 0, 0))]


def _timed_child(controls, t: float, cap: float):
    """Run an OpenSCAD job in a child process with a time cap; (seconds or None, volume or None)."""
    import pickle

    with tempfile.TemporaryDirectory() as tmp:
        blob = Path(tmp) / "job.pkl"
        blob.write_bytes(pickle.dumps((controls, t)))
        code = ("import pickle,sys,time\n"
                "from bipcad.verify.reference import minkowski_openscad\n"
                "from bipcad.core.bases import bernstein\n"
                f"c,t=pickle.load(open({str(blob)!r},'rb'))\n"
                "s=time.perf_counter(); m=minkowski_openscad(c, bernstein(t, len(c)-1), timeout=1e6)\n"
                "print(time.perf_counter()-s, m.volume)\n")
        try:
            run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=cap)
        except subprocess.TimeoutExpired:
            return None, None
        if run.returncode != 0:
            raise RuntimeError(f"OpenSCAD job failed: {run.stderr.strip()[-400:]}")
        sec, vol = run.stdout.split()
        return float(sec), float(vol)


TORI_GOAL = 30.0  # seconds of OpenSCAD for the tori's bip(0.3) (issue 14)


def _openscad_seconds(lib, t: float, center):
    """(wall seconds, CPU seconds of the openscad child, mesh) of OpenSCAD rendering ``bip(t)``."""
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    s = time.perf_counter()
    mesh = render(lib, t=t, center=center, timeout=1800)
    wall = time.perf_counter() - s
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (c1.ru_utime + c1.ru_stime) - (c0.ru_utime + c0.ru_stime), mesh


def bench_tori(t: float = 0.3) -> bool:
    """The two 16 x 12 tori: OpenSCAD's bip(t) from the boundary and the full library; True on PASS."""
    from bipcad.plugins.openscad.combinations import plan_library

    controls = [shapes.torus(2.0, 0.75, 16, 12), shapes.torus(1.5, 0.5, 16, 12, center=(6.0, 1.0, 2.0))]
    s = time.perf_counter()
    exact = ExactBIP.build(controls)
    build = time.perf_counter() - s
    mine = exact.solid(t)
    print(f"\ntwo tori 16x12 (issue 14), bip({t}) in OpenSCAD; bipcad: build {build:.2f} s, frame "
          f"{exact.last_frame_seconds:.2f} s, exact volume {mine.volume:.10f}; load average {os.getloadavg()[0]:.2f}")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for form in ("boundary", "all"):
            s = time.perf_counter()
            plan = plan_library(exact, form)  # "all" rebuilds the ExactBIP with every combination
            lib = write_library(plan, Path(tmp) / f"{form}.scad", demo=False)
            write = time.perf_counter() - s
            wall, cpu, mesh = _openscad_seconds(lib, t, mine.bounds.mean(axis=0))
            rows[form] = wall
            cert = plan.certificate
            note = f"certified at {len(cert.samples)} t in {cert.seconds:.1f} s" if cert is not None else "no check"
            print(f"  {form:8} library: {len(plan.combos):3} convex BIPs, {os.path.getsize(lib) / 1024:6.0f} KB, "
                  f"written in {write:5.1f} s ({note}); OpenSCAD {wall:6.1f} s wall, {cpu:6.1f} s CPU; volume "
                  f"{mesh.volume:.10f} (rel diff {abs(mesh.volume - mine.volume) / mine.volume:.1e})", flush=True)
    ok = rows["boundary"] < TORI_GOAL
    print(f"  full / boundary = {rows['all'] / rows['boundary']:.2f}x; goal bip({t}) < {TORI_GOAL:.0f} s: "
          f"{'PASS' if ok else 'MISS'} ({rows['boundary']:.1f} s); load average now "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small cases only")
    ap.add_argument("--cap", type=float, default=120.0, help="seconds allowed to one OpenSCAD minkowski()")
    ap.add_argument("--tori-only", action="store_true", help="only the two-tori libraries (issue 14)")
    args = ap.parse_args(argv)
    if args.tori_only:
        bench_tori()
        return 0
    print(f"{'case':42} {'build':>8} {'ours/frame':>11} {'minkowski()':>12} {'ratio':>8} "
          f"{'bip(t) in OpenSCAD':>19} {'vol rel diff':>12}")
    for name, controls in cases(args.quick):
        start = time.perf_counter()
        exact = ExactBIP.build(controls)
        build = time.perf_counter() - start
        ours = []
        for t in TIMES:
            s = time.perf_counter()
            exact.solid(t)
            ours.append(time.perf_counter() - s)
        frame = statistics.median(ours)
        t = 0.5
        mine = exact.solid(t)
        sec, vol = _timed_child(controls, t, args.cap)
        with tempfile.TemporaryDirectory() as tmp:
            lib = write_library(exact, Path(tmp) / "bip.scad")
            s = time.perf_counter()
            render(lib, t=t, center=mine.bounds.mean(axis=0))
            lib_sec = time.perf_counter() - s
        if sec is None:
            print(f"{name:42} {build:7.3f}s {frame * 1e3:9.2f}ms {'> cap':>12} {'-':>8} {lib_sec:18.2f}s "
                  f"{'-':>12}   (minkowski() did not finish within {args.cap:.0f} s)")
        else:
            print(f"{name:42} {build:7.3f}s {frame * 1e3:9.2f}ms {sec:11.2f}s {sec / frame:7.0f}x "
                  f"{lib_sec:18.2f}s {abs(vol - mine.volume) / mine.volume:12.1e}", flush=True)
    print("ratio = OpenSCAD minkowski() seconds / bipcad seconds per frame (same controls, same t, same run); "
          "OpenSCAD's time includes starting the binary.")
    if not args.quick:
        bench_tori()
    return 0


if __name__ == "__main__":
    sys.exit(main())
