"""Benchmark of the exact non-convex solid: bipcad's ExactBIP against manifold3d and OpenSCAD.

Two sets of controls:

* ``tori`` -- two 16 x 12 tori (``shapes.torus(2, 0.75, 16, 12)`` and
  ``shapes.torus(1.5, 0.5, 16, 12)``, 384 triangles each), a linear (degree 1)
  Bezier BIP;
* ``fig4`` -- the paper's Fig. 4: a block, a sphere, a cone and a half-torus,
  a cubic Bezier BIP.

For each it prints

* our one-off build time, ``ExactBIP.build(controls)`` (wall clock; the
  decomposition into convex pieces and every combination's convex BIP), and
  the number of pieces and convex BIPs;
* our per-frame time, ``solid(exact, t)`` (wall clock: evaluation of every
  convex BIP, the manifold3d batch union and the trimesh), the median over a
  few ``t`` (after one untimed frame);
* manifold3d's per-frame time, ``bipcad.verify.reference.minkowski_manifold`` on the
  same controls and the same weights ``w(t)``, for the same ``t`` (each run
  in a child process, under a wall-clock cap and an address-space limit);
* OpenSCAD's ``minkowski()`` time (``bipcad.verify.reference.minkowski_openscad``)
  at the middle ``t``, in a child process under a wall-clock cap and an
  address-space limit (``resource.setrlimit``, inherited by the ``openscad``
  process); OpenSCAD 2021.01 ran out of 24 GB after 390 s on the two tori, so
  past the cap it prints "did not finish within ...";
* the volumes of each frame, their relative differences, the sampled
  Hausdorff distance to manifold3d's frame over its bounding-box diagonal, and
  the ratios manifold/ours and openscad/ours.

A manifold3d frame stopped at its cap counts as the cap: its median and ratio
are then printed as lower bounds (">=").

OpenSCAD's result comes back through its binary STL (32-bit floats; the
reference draws the operands about their centres and 1024 times larger, past
OpenSCAD's 2^-20 grid), so its volumes agree with ours to about 1e-7.
manifold3d's Fig. 4 frames at t = 0.3 and 0.7 (minutes each: its non-convex
path) miss a thin sliver of S(t), up to about 1e-3 deep (a few 1e-6 of the
volume); where the frames differ past 1e-6 the support-function errors of
both are printed (ours is at rounding level).

Goals (PASS/MISS):

* a frame >= 50x faster than manifold3d's on the 16 x 12 tori;
* a frame >= 10x faster than manifold3d's on Fig. 4.

``--scaling`` (issue 10) measures instead the frame time against the result's
face count for coaxial torus pairs 8x6, 16x12, 24x16, 32x24, the star-shaped
solids (icospheres with random radii; 80 and 320 triangles, the latter the
issue's explosion case), star prisms and a gear-like prism with a star prism (extrusions
along one axis: their frames are the 2D sum of the sections, extruded,
bipcad.exact.extrusion; "star prisms 7/5 solids" is the same pair through the general
union, ``extrusions=False``; "block+round": PrusaSlicer's cube_with_hole.obj and
trimesh's round.stl from tests/data, both ways): pieces per control, combinations (all
and built), build time, frame time (median over t), faces of S(t), with
manifold3d's frame in the same run (one t, in a child process under
``--scaling-cap``); ``operands``: the most convex BIPs a timed frame took (the kept
combinations less those that cannot carry its boundary, bipcad.exact.select.carriers; for an
extrusion, the 2D convex sums); ``via``: how the frames were made (``faces``: the
boundary built from the operands' carrying faces, bipcad.exact.faces.boundary;
``union``: manifold3d's union of the operands; ``extrusion``). Goals: 32x24 tori < 0.5 s per frame, 16x12 < 0.1 s, star
pair (320 triangles each) built < 10 s with frames < 1 s, >= 50x manifold3d.
Each case runs with the default (plateaus left to their slabs) and with
``plateaus=False`` (every normal enumerated).

Run (from the repository root)::

    .venv/bin/python bench/bench_solid.py            # everything (several minutes)
    .venv/bin/python bench/bench_solid.py --quick    # 8 x 6 tori, no OpenSCAD on the tori
    .venv/bin/python bench/bench_solid.py --scaling  # issue 10's table (a few minutes)

Timings are wall clock on a shared machine; other work on it skews them (the
load average is printed).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
import traceback

import numpy as np

import bipcad
from bipcad import shapes
from bipcad.exact.exact_bip import ExactBIP, solid
from bipcad.verify.checks import fibonacci_directions, support_error

GOALS = {"tori": 50.0, "fig4": 10.0}
DIRECTIONS = fibonacci_directions(2000)


# --------------------------------------------------------------------------- cases
def tori_controls(quick: bool):
    n, m = (8, 6) if quick else (16, 12)
    return (f"tori {n}x{m}", [shapes.torus(2.0, 0.75, n, m, center=(0.0, 0.0, 0.0)),
                              shapes.torus(1.5, 0.5, n, m, center=(6.0, 1.0, 2.0))])


def fig4_controls():
    """The paper's Fig. 4: block -> sphere -> cone -> half-torus."""
    return ("fig4 block/sphere/cone/half-torus",
            [shapes.box((2.0, 1.0, 1.0), center=(0.0, 0.0, 0.0)),
             shapes.uv_sphere(1.0, 24, 12, center=(3.0, 0.0, 2.0)),
             shapes.cone(1.0, 2.0, 24, center=(6.0, 0.0, 2.0)),
             shapes.half_torus(2.0, 0.75, 8, 12, center=(9.0, 0.0, 0.0))])


# --------------------------------------------------------------------------- child processes
def _reference_child(conn, engine, controls, weights, as_limit, timeout):
    """Child process: one reference Minkowski sum, timed around the call itself."""
    import resource

    try:
        if as_limit:
            resource.setrlimit(resource.RLIMIT_AS, (as_limit, as_limit))
        from bipcad.verify.reference import minkowski_manifold, minkowski_openscad

        t0 = time.perf_counter()
        if engine == "manifold":
            mesh = minkowski_manifold(controls, weights)
        else:
            mesh = minkowski_openscad(controls, weights, timeout=timeout)
        seconds = time.perf_counter() - t0
        conn.send({"seconds": seconds, "volume": float(mesh.volume), "vertices": np.asarray(mesh.vertices),
                   "faces": np.asarray(mesh.faces), "watertight": bool(mesh.is_watertight)})
    except BaseException as exc:  # MemoryError under the address-space limit, openscad's timeout, ...
        conn.send({"error": f"{type(exc).__name__}: {str(exc)[:300]}"})
    finally:
        conn.close()


def run_reference(engine: str, controls, weights, cap_s: float, mem_gb: float, grace_s: float = 0.0) -> dict:
    """Run one reference engine in a spawned child under a wall-clock cap and a memory limit.

    ``grace_s``: extra time for the child to start and report (OpenSCAD enforces ``cap_s`` itself)."""
    as_limit = int(mem_gb * 2 ** 30) if mem_gb > 0 else 0
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_reference_child,
                       args=(child, engine, list(controls), np.asarray(weights, dtype=float), as_limit, cap_s))
    start = time.monotonic()
    proc.start()
    child.close()
    res = None
    try:
        # openscad's own subprocess timeout is cap_s; allow the child a little for start-up and loading
        if parent.poll(cap_s + grace_s):
            try:
                res = parent.recv()
            except EOFError:
                proc.join(5)
                res = {"error": f"the {engine} child died (exit code {proc.exitcode}; out of memory under "
                                f"the {mem_gb:g} GiB limit?)"}
        else:
            res = {"error": f"did not finish within {cap_s:g} s (stopped)", "dnf": True}
    finally:
        proc.join(5)
        if proc.is_alive():
            proc.terminate()  # only the child started here; its openscad has its own timeout
            proc.join(5)
    if "error" in res and "TimeoutExpired" in res["error"]:
        res = {"error": f"did not finish within {cap_s:g} s (openscad stopped)", "dnf": True}
    if "error" in res and ("MemoryError" in res["error"] or "bad_alloc" in res["error"]):
        res["error"] += f" (address-space limit {mem_gb:g} GiB)"
    res["wall"] = time.monotonic() - start
    return res


# --------------------------------------------------------------------------- measuring
def fmt_s(sec: float) -> str:
    if sec < 1e-3:
        return f"{sec * 1e6:.0f} us"
    if sec < 1.0:
        return f"{sec * 1e3:.1f} ms"
    return f"{sec:.2f} s"


def mark(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def run_case(key: str, label: str, controls, ts, args, run_openscad: bool) -> dict:
    import trimesh

    from bipcad.verify.checks import hausdorff

    print(f"\n== {label}: {len(controls)} controls, triangles "
          f"{' + '.join(str(len(c.triangles)) for c in controls)}", flush=True)
    t0 = time.perf_counter()
    exact = ExactBIP.build(controls)
    build = time.perf_counter() - t0
    print(f"  ours: build {fmt_s(build)} (build_seconds {fmt_s(exact.build_seconds)}); pieces per control "
          f"{[len(p) for p in exact.pieces]}, {len(exact.bips)} convex BIPs", flush=True)

    solid(exact, 0.5 * (ts[0] + ts[1]) if len(ts) > 1 else ts[0])  # warm-up, not timed
    ours = {}
    for t in ts:
        s0 = time.perf_counter()
        mesh = solid(exact, t)
        ours[t] = {"seconds": time.perf_counter() - s0, "mesh": mesh, "union": exact.last_frame_seconds}
        print(f"  ours      t={t:.2f}: {fmt_s(ours[t]['seconds']):>9}  (in ExactBIP {fmt_s(ours[t]['union'])}); "
              f"volume {mesh.volume:.12g}, {len(mesh.faces)} triangles, watertight {mesh.is_watertight}",
              flush=True)
    ours_med = statistics.median(o["seconds"] for o in ours.values())

    for t in ts:
        ours[t]["support"] = support_error(ours[t]["mesh"].vertices, controls, exact.weights(t), DIRECTIONS)
    man = {}
    for t in ts:
        w = exact.weights(t)
        r = run_reference("manifold", controls, w, args.manifold_cap, args.child_mem_gb, grace_s=10.0)
        man[t] = r
        if "error" in r:
            print(f"  manifold3d t={t:.2f}: {r['error']}", flush=True)
            continue
        ref = trimesh.Trimesh(r["vertices"], r["faces"], process=False)
        diag = float(np.linalg.norm(ref.bounds[1] - ref.bounds[0]))
        r["hausdorff"] = hausdorff(ours[t]["mesh"], ref, samples=args.samples) / diag
        r["rel_volume"] = rel(ours[t]["mesh"].volume, r["volume"])
        r["support"] = support_error(r["vertices"], controls, w, DIRECTIONS)
        print(f"  manifold3d t={t:.2f}: {fmt_s(r['seconds']):>9}; volume {r['volume']:.12g}, "
              f"|ours - manifold| / manifold = {r['rel_volume']:.2e}, Hausdorff / diagonal = "
              f"{r['hausdorff']:.2e}; ratio manifold/ours {r['seconds'] / ours[t]['seconds']:.0f}x", flush=True)
        if r["rel_volume"] > 1e-6 or r["hausdorff"] > 1e-6:
            print(f"      frames differ past 1e-6: support-function error over the diagonal, ours "
                  f"{ours[t]['support'] / diag:.1e}, manifold3d {r['support'] / diag:.1e} (a support function "
                  f"misses dents; see the module docstring)", flush=True)
    # a run stopped at the cap counts as the cap: the median and the ratio are then lower bounds
    times = [r["seconds"] if "error" not in r else (args.manifold_cap if r.get("dnf") else None)
             for r in man.values()]
    man_lower = any(r.get("dnf") for r in man.values())
    man_med = statistics.median(times) if times and None not in times else None

    osc = None
    if run_openscad:
        t = ts[len(ts) // 2]
        osc = run_reference("openscad", controls, exact.weights(t), args.openscad_cap, args.child_mem_gb, grace_s=30.0)
        osc["t"] = t
        if "error" in osc:
            print(f"  OpenSCAD  t={t:.2f}: {osc['error']}", flush=True)
        else:
            osc["rel_volume"] = rel(ours[t]["mesh"].volume, osc["volume"])
            print(f"  OpenSCAD  t={t:.2f}: {fmt_s(osc['seconds']):>9}; volume {osc['volume']:.12g}, "
                  f"|ours - openscad| / openscad = {osc['rel_volume']:.2e} (32-bit floats), "
                  f"watertight {osc['watertight']}; ratio openscad/ours "
                  f"{osc['seconds'] / ours[t]['seconds']:.0f}x", flush=True)
    else:
        print("  OpenSCAD: not run (--quick skips it on the tori; --no-openscad)")
    return {"key": key, "label": label, "build": build, "ours": ours, "ours_med": ours_med, "man": man,
            "man_med": man_med, "man_lower": man_lower, "osc": osc}


def print_summary(rows, quick: bool) -> None:
    print("\nSummary (per-frame times are medians over t; OpenSCAD at the middle t)")
    head = (f"{'case':<36}{'build':>10}{'ours/frame':>12}{'manifold/frame':>16}{'openscad':>12}"
            f"{'manifold/ours':>15}{'openscad/ours':>15}")
    print(head)
    print("-" * len(head))
    for r in rows:
        m = r["man_med"]
        o = r["osc"]
        o_txt = "not run" if o is None else (("DNF" if o.get("dnf") else "failed") if "error" in o else fmt_s(o["seconds"]))
        o_ratio = "-" if o is None or "error" in o else f"{o['seconds'] / r['ours'][o['t']]['seconds']:.0f}x"
        ge = ">=" if r["man_lower"] else ""
        m_txt = ge + fmt_s(m) if m else "failed"
        m_ratio = f"{ge}{m / r['ours_med']:.0f}x" if m else "-"
        print(f"{r['label']:<36}{fmt_s(r['build']):>10}{fmt_s(r['ours_med']):>12}{m_txt:>16}{o_txt:>12}"
              f"{m_ratio:>15}{o_ratio:>15}")
    print("\nVolumes (ours, manifold3d, OpenSCAD) and relative differences")
    for r in rows:
        for t, o in r["ours"].items():
            mm = r["man"].get(t, {})
            line = f"  {r['key']:<5} t={t:.2f}: ours {o['mesh'].volume:.12g}"
            if "volume" in mm:
                line += f"  manifold {mm['volume']:.12g} (rel {mm['rel_volume']:.1e}, Hausdorff/diag {mm['hausdorff']:.1e})"
            osc = r["osc"]
            if osc is not None and osc.get("t") == t and "volume" in osc:
                line += f"  openscad {osc['volume']:.12g} (rel {osc['rel_volume']:.1e})"
            print(line)
    print("\nGoals")
    for r in rows:
        goal = GOALS[r["key"]]
        m = r["man_med"]
        note = " (goal set for the 16x12 tori; --quick uses 8x6)" if quick and r["key"] == "tori" else ""
        if m is None:
            print(f"  MISS  {r['label']}: frame >= {goal:g}x faster than manifold3d -- manifold3d failed")
            continue
        ratio = m / r["ours_med"]
        ge = ">= " if r["man_lower"] else ""
        lower = (f" (lower bound: manifold3d frames stopped at the {r['cap']} cap count as {r['cap']})"
                 if r["man_lower"] else "")
        print(f"  {mark(ratio >= goal)}  {r['label']}: frame >= {goal:g}x faster than manifold3d: "
              f"{ge}{ratio:.0f}x ({fmt_s(r['ours_med'])} vs {ge}{fmt_s(m)}){lower}{note}")


# --------------------------------------------------------------------------- --scaling
def spiky(seed: int, center, subdivisions: int):
    """A star-shaped solid: an icosphere with random radii in [0.7, 1.3]."""
    import trimesh

    from bipcad import Polyhedron

    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    p = Polyhedron.from_mesh(m.vertices * rng.uniform(0.7, 1.3, len(m.vertices))[:, None], m.faces, name="star")
    return p.translated(center)


def star_prism(k: int, outer: float, inner: float, depth: float, center):
    a = np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, outer, inner)
    return shapes._prism(np.c_[r * np.cos(a), r * np.sin(a)], depth, "star", center)


def gear_prism(teeth: int, outer: float, inner: float, depth: float, center):
    """A gear-like extrusion: ``teeth`` trapezoidal teeth round a disc (4 points a tooth)."""
    a = np.repeat(np.arange(teeth), 4) * 2 * np.pi / teeth + np.tile([0.0, 0.25, 0.5, 0.75], teeth) * 2 * np.pi / teeth
    r = np.tile([inner, outer, outer, inner], teeth)
    return shapes._prism(np.c_[r * np.cos(a), r * np.sin(a)], depth, "gear", center)


def _corpus(*names):
    """Meshes from the test corpus (tests/data/SOURCES: repository, path, licence)."""
    from pathlib import Path

    from bipcad import Polyhedron

    root = Path(__file__).resolve().parent.parent / "tests" / "data" / "meshes"
    return [Polyhedron.load(root / n) for n in names]


def _holed_block_and_round():
    return _corpus("prusaslicer/cube_with_hole.obj", "trimesh/round.stl")


def _star_prisms():
    return [star_prism(7, 2.0, 1.0, 0.5, (0, 0, 0)), star_prism(5, 1.5, 0.7, 0.8, (5, 1, 2))]


# label, controls, frame goal (s), build goal (s), ExactBIP.build options
SCALING = [
    ("tori 8x6", lambda: [shapes.torus(2.0, 0.75, 8, 6), shapes.torus(1.5, 0.5, 8, 6, center=(6.0, 1.0, 2.0))], None, None,
     {}),
    ("tori 16x12", lambda: [shapes.torus(2.0, 0.75, 16, 12), shapes.torus(1.5, 0.5, 16, 12, center=(6.0, 1.0, 2.0))],
     0.1, None, {}),
    ("tori 24x16", lambda: [shapes.torus(2.0, 0.75, 24, 16), shapes.torus(1.5, 0.5, 24, 16, center=(6.0, 1.0, 2.0))],
     None, None, {}),
    ("tori 32x24", lambda: [shapes.torus(2.0, 0.75, 32, 24), shapes.torus(1.5, 0.5, 32, 24, center=(6.0, 1.0, 2.0))],
     0.5, None, {}),
    # extrusions along one axis: their 2D sum, extruded (bipcad.exact.extrusion); "solids": the general union
    ("star prisms 7/5 points", _star_prisms, None, None, {}),
    ("star prisms 7/5 solids", _star_prisms, None, None, {"extrusions": False}),
    ("gear 24 + star prism 7", lambda: [gear_prism(24, 2.0, 1.6, 0.6, (0, 0, 0)), star_prism(7, 1.5, 0.7, 0.8, (6, 1, 2))],
     None, None, {}),
    ("block+round (corpus)", _holed_block_and_round, None, None, {}),
    ("block+round solids", _holed_block_and_round, None, None, {"extrusions": False}),
    ("stars 80 tri", lambda: [spiky(0, (0, 0, 0), 1), spiky(1, (4, 1, 1), 1)], None, None, {}),
    ("stars 320 tri", lambda: [spiky(0, (0, 0, 0), 2), spiky(1, (4, 1, 1), 2)], 1.0, 10.0, {}),
]


def run_scaling(args) -> int:
    ts = [float(x) for x in args.ts.split(",")]
    print("case                      mode      pieces      combos      built     build     frame   faces   cells operands via        "
          "manifold3d (t=0.5)")
    for label, make, goal, build_goal, options in SCALING:
        if args.only and args.only not in label:
            continue
        controls = make()
        ref = None
        for mode in ("default", "enumerated"):  # plateaus left to their slabs (the default), or enumerated
            t0 = time.perf_counter()
            try:
                exact = ExactBIP.build(controls, plateaus=(mode == "default"), **options)
            except bipcad.BipcadError as exc:
                print(f"{label:<26}{mode:<9} refused after {fmt_s(time.perf_counter() - t0)}: {exc}", flush=True)
                continue
            build = time.perf_counter() - t0
            est = exact.estimate
            solid(exact, 0.4)  # warm-up
            frames, faces, cells, operands, via = [], [], [], [], set()
            for t in ts:
                s0 = time.perf_counter()
                mesh = solid(exact, t)
                frames.append(time.perf_counter() - s0)
                faces.append(len(mesh.faces))
                cells.append(exact.last_frame_cells)
                operands.append(exact.last_frame_operands)
                via.add(exact.last_frame_method)
            med = statistics.median(frames)
            if ref is None:
                ref = run_reference("manifold", controls, exact.weights(0.5), args.scaling_cap, args.child_mem_gb,
                                    grace_s=10.0)
                if "error" not in ref:
                    ref["mesh_volume"] = ref["volume"]
            i = ts.index(0.5) if 0.5 in ts else 0
            if "error" in ref:
                rtxt = ref["error"]
            else:
                vol = solid(exact, 0.5).volume
                ratio = ref["seconds"] / frames[i]
                rtxt = (f"{fmt_s(ref['seconds'])}, {len(ref['faces'])} faces, |dV|/V {rel(vol, ref['volume']):.1e}, "
                        f"{ratio:.0f}x ours" + (f" (goal >= 50x: {mark(ratio >= 50)})" if mode == "default" else ""))
            goal_txt = "" if goal is None or mode != "default" else f"  goal < {fmt_s(goal)}: {mark(med < goal)}"
            if build_goal is not None and mode == "default":
                goal_txt += f"  build goal < {fmt_s(build_goal)}: {mark(build < build_goal)}"
            print(f"{label:<26}{mode:<9}{'x'.join(map(str, est['pieces'])):>8}{est['combinations']:>12,}"
                  f"{est['kept']:>11,}{fmt_s(build):>10}{fmt_s(med):>10}{max(faces):>8}{max(cells):>8}{max(operands):>9,} "
                  f"{'+'.join(sorted(via)):<11}"
                  f"{rtxt}{goal_txt}",
                  flush=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="8x6 tori and no OpenSCAD on the tori (smoke test)")
    ap.add_argument("--ts", default="0.3,0.5,0.7", help="frames to time, comma-separated (default 0.3,0.5,0.7)")
    ap.add_argument("--manifold-cap", type=float, default=None,
                    help="wall-clock cap in seconds for one manifold3d frame (default 300; 60 with --quick); "
                         "a frame stopped there counts as the cap (a lower bound)")
    ap.add_argument("--openscad-cap", type=float, default=120.0,
                    help="wall-clock cap in seconds for the OpenSCAD run (default 120)")
    ap.add_argument("--child-mem-gb", type=float, default=8.0,
                    help="address-space limit of each reference child process, GiB (0: none; default 8)")
    ap.add_argument("--no-openscad", action="store_true", help="skip OpenSCAD everywhere")
    ap.add_argument("--samples", type=int, default=2000, help="surface samples per side for the Hausdorff distance")
    ap.add_argument("--scaling", action="store_true", help="issue 10: frame time against face count (tori, stars)")
    ap.add_argument("--scaling-cap", type=float, default=30.0,
                    help="wall-clock cap of manifold3d's frame in --scaling (default 30 s)")
    ap.add_argument("--only", default="", help="with --scaling: only the cases whose label contains this")
    args = ap.parse_args(argv)
    if args.scaling:
        return run_scaling(args)
    ts = [float(x) for x in args.ts.split(",")]
    if args.manifold_cap is None:
        args.manifold_cap = 60.0 if args.quick else 300.0

    from importlib.metadata import version

    import trimesh

    from bipcad.io.openscad import openscad_binary

    try:
        exe = openscad_binary()
    except bipcad.BipcadError as exc:
        exe = None
        print(f"note: {exc}; OpenSCAD is skipped")
    print(f"bipcad {bipcad.__version__}, numpy {np.__version__}, trimesh {trimesh.__version__}, "
          f"manifold3d {version('manifold3d')}, OpenSCAD {exe or 'absent'}, Python {platform.python_version()}, "
          f"{platform.machine()}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} "
          f"(other work on the machine skews timings)")
    print(f"frames t = {ts}; manifold3d cap {args.manifold_cap:g} s, OpenSCAD cap {args.openscad_cap:g} s, "
          f"child address-space limit {args.child_mem_gb:g} GiB")
    start = time.perf_counter()
    rows, failures = [], []
    want_osc = exe is not None and not args.no_openscad
    for key, make, osc in (("tori", lambda: tori_controls(args.quick), want_osc and not args.quick),
                           ("fig4", fig4_controls, want_osc)):
        try:
            label, controls = make()
            row = run_case(key, label, controls, ts, args, osc)
            row["cap"] = f"{args.manifold_cap:g} s"
            rows.append(row)
        except Exception as exc:  # one case failing still reports the other
            failures.append((key, f"{type(exc).__name__}: {exc}"))
            print(f"\n== {key}: FAILED -- {type(exc).__name__}: {exc}", flush=True)
            traceback.print_exc(limit=4)
    print_summary(rows, args.quick)
    for key, msg in failures:
        print(f"  FAILED {key}: {msg}")
    print(f"\ntotal benchmark time {time.perf_counter() - start:.1f} s (load average now {os.getloadavg()[0]:.2f})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
