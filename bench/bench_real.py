"""Exact frames of real parts with convex controls, against manifold3d (issue 29).

Per case, each in a fresh process (so the first frame pays what a user's first frame
pays, and the peak memory is the case's own): the route's size (operands, or convex
pieces), ``ExactBIP.build``, the first frame and a later one, manifold3d's one-shot
``minkowski_sum`` of the same frame (origin-safe, ``bipcad.verify.reference``), the
ratios, the frame's volume against manifold3d's, and the peak resident memory.

    .venv/bin/python bench/bench_real.py            # every case
    .venv/bin/python bench/bench_real.py --case plate_holes+box
    .venv/bin/python bench/bench_real.py --pieces   # the convex pieces' route too (slow)

The parts are public files under tests/data (tests/data/SOURCES): printed-part STLs
with holes, pockets, fillets' facets, a hollow box, a calibration cube, build123d's
and CadQuery's example parts (filleted, holed, swept, lofted, revolved), and the
paper's Fig. 4 model (build123d: a block, a sphere, a cone and a half-torus).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "tests", "data")
PARTS = {
    "plate_holes": "meshes/trimesh/plate_holes.STL",
    "idler_riser": "meshes/trimesh/idler_riser.STL",
    "featuretype": "meshes/trimesh/featuretype.STL",
    "octagonal_pocket": "meshes/trimesh/octagonal_pocket.stl",
    "busted": "meshes/trimesh/busted.STL",
    "angle_block": "meshes/trimesh/angle_block.STL",
    "cray-hollow-box": "meshes/manifold/Cray_left.obj",
    "xyz-cube": "meshes/trimesh/20mm-xyz-cube.stl",
    # build123d's and CadQuery's example parts (STL exports, tests/data/README.md)
    "b3d-pillow-block": "meshes/build123d/pillow_block.stl",
    "b3d-handle": "meshes/build123d/handle.stl",
    "b3d-j-hook": "meshes/build123d/pegboard_j_hook.stl",
    "b3d-key-cap": "meshes/build123d/key_cap.stl",
    "b3d-vase": "meshes/build123d/vase.stl",
    "b3d-tea-cup": "meshes/build123d/tea_cup.stl",
    "b3d-loft": "meshes/build123d/loft.stl",
    "cq-lofts": "meshes/cadquery/Ex018_Making_Lofts.stl",
    "cq-countersunk": "meshes/cadquery/Ex019_Counter_Sunk_Holes.stl",
    "cq-swept-helix": "meshes/cadquery/Ex025_Swept_Helix.stl",
    "cq-enclosure": "meshes/cadquery/cq_parametric_enclosure.stl",
    "cq-cycloidal-gear": "meshes/cadquery/cq_cycloidal_gear.stl",
}
TOOLS = ("box", "sphere")


def cases() -> list[str]:
    return [f"{p}+{t}" for p in PARTS for t in TOOLS] + ["fig4"]


def _controls(name: str):
    from bipcad import Polyhedron, shapes

    if name == "fig4":
        sys.path.insert(0, ROOT)
        from models.fig4 import fig4_controls

        return list(fig4_controls())
    part, tool = name.split("+")
    a = Polyhedron.load(os.path.join(DATA, PARTS[part]))
    lo, hi = a.bounds
    d = float(np.linalg.norm(hi - lo))
    b = shapes.box((0.2 * d, 0.1 * d, 0.15 * d), center=hi + d) if tool == "box" else \
        shapes.uv_sphere(0.1 * d, 16, 8, center=hi + d)
    return [a, b]


def run_case(name: str, pieces: bool) -> dict:
    from bipcad.exact.exact_bip import ExactBIP
    from bipcad.verify.reference import minkowski_manifold

    controls = _controls(name)
    start = time.perf_counter()
    exact = ExactBIP.build(controls, convolution=not pieces, extrusions=False)
    build = time.perf_counter() - start
    times, methods, vols = [], [], []
    for t in (0.4, 0.6):
        start = time.perf_counter()
        v, tri = exact.solid_arrays(t)
        times.append(time.perf_counter() - start)
        methods.append(exact.last_frame_method)
        a, b, c = (v[tri[:, k]] for k in range(3))
        vols.append(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0))
    peer, rel = float("nan"), float("nan")
    if len(controls) == 2:  # manifold3d's sum of Fig. 4's four controls (a half-torus) runs for many minutes
        start = time.perf_counter()
        ref = minkowski_manifold(controls, exact.weights(0.6))
        peer = time.perf_counter() - start
        rel = abs(vols[1] - ref.volume) / abs(ref.volume)
    size = exact.estimate.get("operands") or "x".join(str(p) for p in exact.estimate["pieces"])
    return {"case": name, "size": size, "build": build, "first": times[0], "later": times[1], "manifold3d": peer,
            "methods": methods, "rel_volume": rel, "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", choices=cases())
    ap.add_argument("--pieces", action="store_true", help="also the convex pieces' route")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds a case may take (default 600)")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_case(args.case, args.pieces)))
        return
    names = [args.case] if args.case else cases()
    print(f"{'case':<26} {'route':<10} {'size':>9} {'build s':>8} {'1st s':>7} {'later s':>8} {'m3d s':>7} "
          f"{'(b+1st)/m3d':>11} {'m3d/later':>9} {'rel vol':>8} {'peak MiB':>8}  methods")
    for name in names:
        for pieces in ([False, True] if args.pieces else [False]):
            cmd = [sys.executable, __file__, "--child", "--case", name] + (["--pieces"] if pieces else [])
            try:
                out = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
            except subprocess.TimeoutExpired:
                print(f"{name:<26} {'pieces' if pieces else 'faces':<10} did not finish in {args.timeout:.0f} s")
                continue
            if out.returncode != 0:
                print(f"{name:<26} failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else '?'}")
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1])
            route = "operands" if isinstance(r["size"], int) else "pieces"
            print(f"{name:<26} {route:<10} {str(r['size']):>9} {r['build']:8.2f} "
                  f"{r['first']:7.2f} {r['later']:8.3f} {r['manifold3d']:7.2f} "
                  f"{(r['build'] + r['first']) / r['manifold3d']:11.2f} {r['manifold3d'] / r['later']:9.1f} "
                  f"{r['rel_volume']:8.1e} {r['peak_mib']:8.0f}  {','.join(r['methods'])}", flush=True)


if __name__ == "__main__":
    main()
