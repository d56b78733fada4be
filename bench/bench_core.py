"""Core benchmark of bipcad: BIP build time, evaluation throughput and per-frame cost.

What it measures, for four convex controls of growing size:

* ``paper``  -- the scale of Rossignac & Kaul 1994: a box, an octahedron, a
  6-sided prism (cylinder) and a 6-sided cone, about a dozen faces each;
* ``500``, ``2000``, ``8000`` -- a UV sphere, a cone, a cylinder and a second,
  rotated UV sphere, each of about that many (input trimesh) triangles.

For each size it reports

* build time of ``BIP.build(controls)`` (wall clock around the call, best of
  a few repetitions, each on fresh copies of the controls so that nothing
  cached on them by a previous build is reused; ``bip.build_seconds``, which
  leaves out the Gaussian maps of the controls, and a warm rebuild on the
  same control objects are printed beside it), and the BIP's face and vertex
  counts;
* evaluation throughput in vertices x frames per second, for one batched call
  ``bip.evaluate(ts)`` over 100 values of t and for the single-t call;
* how build time grows with input size: the build-time ratio against the
  input-size ratio between consecutive sizes, the local log-log slope, and a
  least-squares log-log slope over the sized (sphere) rows;
* the per-frame cost against manifold3d: for t = 0.4 every control is scaled
  by its Bernstein weight w_i(t) and the Minkowski-sum chain
  ``P_0' (+) P_1' (+) ...`` is computed with ``manifold3d``; bipcad's frame is
  ``bip.mesh(t)`` (evaluate + build the trimesh). The volumes (and bounding
  boxes) of both results are compared as an independent correctness check.

manifold3d 3.5.5's ``minkowski_sum`` is wrong when an operand does not contain
the origin (it unions the first operand into the result), so every operand is
translated by minus its vertex centroid (inside, as the controls are convex)
and the result is translated back by the sum of those offsets.

The manifold3d chain runs in a child process, under a wall-clock cap
(``--manifold-cap``, 45 s) and an address-space limit (``--child-mem-gb``),
and a step whose convex-hull input (vertices of A times vertices of B, which
is what manifold3d hulls for two convex operands) would exceed a point budget
(``--point-budget``) is skipped with a printed note, so that the largest size
cannot stall or exhaust the machine (at ~8,000 triangles the second step
would hull 3.5e8 points; with no budget it needs > 18 GB and manifold3d
dies with SIGSEGV rather than raising). When the plain chain runs past the
cap (at ~2,000 triangles its third step takes minutes: the result of a
previous sum apparently is no longer recognised as convex and manifold3d
takes its general, decomposing path) the chain is run again with
``acc.hull()`` before each later step -- the identity on a convex solid --
and that time, a lower bound on the plain chain's, is used for the ratio
(marked ``*``).

Goals (PASS/MISS printed next to the numbers):

* paper-scale build < 10 ms;
* four convex controls of ~2,000 triangles each built in < 1 s;
* evaluation > 20 million vertices/s;
* a frame >= 100x cheaper than the manifold3d Minkowski chain.

Run (from the repository root)::

    .venv/bin/python bench/bench_core.py            # everything (a few minutes)
    .venv/bin/python bench/bench_core.py --quick    # paper scale and 500 only
"""
from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
import traceback

import numpy as np
import trimesh

import bipcad
from bipcad import BIP, shapes

T_FRAME = 0.4          # the t of the per-frame comparison
N_BATCH = 100          # t values in the batched evaluation
GOAL_PAPER_BUILD = 0.010
GOAL_2000_BUILD = 1.0
GOAL_EVAL = 20e6
GOAL_FRAME_RATIO = 100.0


# --------------------------------------------------------------------------- inputs
class Case:
    """One row of the table: its label, the controls and their input triangle counts."""

    def __init__(self, label: str, controls, input_triangles, names, build_reps: int):
        self.label = label
        self.controls = controls
        self.input_triangles = list(input_triangles)
        self.names = list(names)
        self.build_reps = build_reps
        self.notes: list[str] = []

    @property
    def total_triangles(self) -> int:
        return int(sum(self.input_triangles))


def paper_case() -> Case:
    """Box, octahedron, 6-sided prism, 6-sided cone: about a dozen faces each."""
    controls = [
        shapes.box((2.0, 1.0, 1.0), center=(0, 0, 0)),
        shapes.octahedron(1.0, center=(3, 0, 1)),
        shapes.cylinder(1.0, 2.0, 6, center=(6, 0, 1)),
        shapes.cone(1.0, 2.0, 6, center=(9, 0, 0)),
    ]
    tris = [12, 8, len(trimesh.creation.cylinder(1.0, 2.0, sections=6).faces),
            len(trimesh.creation.cone(1.0, 2.0, sections=6).faces)]
    return Case("paper", controls, tris, ["box", "octahedron", "prism-6", "cone-6"], build_reps=50)


def _make_with_fallback(kind: str, make, sections: int, notes: list):
    """``make(sections)``; if bipcad refuses that tessellation, report it and retry
    with fewer sections (3/4, then 1/2, ...) so that the size can still be measured."""
    from bipcad import InvalidPolyhedron

    tried = sections
    while True:
        try:
            p = make(tried)
        except InvalidPolyhedron as exc:
            nxt = int(tried * 0.75)
            msg = f"shapes.{kind}(segments={tried}) raised InvalidPolyhedron: {exc}"
            if nxt < sections // 4:
                raise
            notes.append(msg + f"; retrying with segments={nxt}")
            tried = nxt
            continue
        if tried != sections:
            notes.append(f"{kind}: used segments={tried} instead of {sections} (see above)")
        return p, tried


def sized_case(target: int, build_reps: int) -> Case:
    """UV sphere, cone, cylinder and a rotated UV sphere of ~``target`` triangles each.

    Triangle counts of the trimesh generators used by ``bipcad.shapes``:
    ``uv_sphere(segments=s, rings=s // 2)`` gives ``2 s^2`` triangles,
    ``cone(segments=s)`` gives ``2 s`` and ``cylinder(segments=s)`` ``4 s``.
    (The docstring of ``shapes.uv_sphere`` says ``2 s (rings - 1)``; trimesh
    doubles the longitude count, so the real count is checked and printed.)
    """
    s = int(round(math.sqrt(target / 2.0)))
    s += s % 2                       # rings = s // 2 must be exact
    rot = trimesh.transformations.rotation_matrix(0.3, [1.0, 2.0, 3.0])
    notes: list[str] = []
    cone, cone_s = _make_with_fallback("cone", lambda k: shapes.cone(1.0, 2.0, k, center=(3, 0, 2)),
                                       int(round(target / 2.0)), notes)
    cyl, cyl_s = _make_with_fallback("cylinder", lambda k: shapes.cylinder(1.0, 2.0, k, center=(6, 0, 2)),
                                     int(round(target / 4.0)), notes)
    controls = [
        shapes.uv_sphere(1.0, s, s // 2, center=(0, 0, 0)),
        cone,
        cyl,
        shapes.uv_sphere(1.0, s, s // 2).transformed(rot).translated((9, 0, 0)),
    ]
    sphere_t = len(trimesh.creation.uv_sphere(radius=1.0, count=[s // 2 + 1, s]).faces)
    tris = [sphere_t, len(trimesh.creation.cone(1.0, 2.0, sections=cone_s).faces),
            len(trimesh.creation.cylinder(1.0, 2.0, sections=cyl_s).faces), sphere_t]
    names = [f"sphere({s}x{s // 2})", f"cone({cone_s})", f"cylinder({cyl_s})", f"sphere-rot({s}x{s // 2})"]
    case = Case(str(target), controls, tris, names, build_reps)
    case.notes = notes
    return case


# --------------------------------------------------------------------------- timing
def best_of(fn, reps: int):
    """(best seconds, last result) of ``reps`` calls of ``fn``."""
    best, out = math.inf, None
    for _ in range(max(1, reps)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def repeated(fn, budget: float = 0.25, min_reps: int = 3, max_reps: int = 2000):
    """Best and median seconds per call of ``fn``, repeating for about ``budget`` seconds."""
    times = []
    start = time.perf_counter()
    while len(times) < max_reps and (len(times) < min_reps or time.perf_counter() - start < budget):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


def fresh_copies(controls):
    """Copies of the controls without anything a previous build cached on them
    (bipcad keeps a control's Gaussian map and its convexity on the object)."""
    return [c.transformed(np.eye(4)) for c in controls]


def measure_build(case: Case) -> dict:
    """Cold builds (fresh control objects each time); then, where cheap, one warm
    rebuild on the same objects to show what the per-control caches save."""
    times, inner = [], []
    bip = None
    for _ in range(case.build_reps):
        ctrl = fresh_copies(case.controls)
        t0 = time.perf_counter()
        bip = BIP.build(ctrl)
        times.append(time.perf_counter() - t0)
        inner.append(bip.build_seconds)
    warm = None
    if min(times) < 5.0:
        t0 = time.perf_counter()
        BIP.build(ctrl)
        warm = time.perf_counter() - t0
    return {"bip": bip, "build": min(times), "build_all": times, "build_inner": min(inner), "build_warm": warm,
            "faces": bip.n_faces, "vertices": bip.n_vertices, "exact": bip.exact}


def measure_eval(bip) -> dict:
    V = bip.n_vertices
    ts = np.linspace(0.0, 1.0, N_BATCH)
    batch_reps = 5 if V * N_BATCH < 5e6 else 3
    t_batch, out = best_of(lambda: bip.evaluate(ts), batch_reps)
    assert out.shape == (N_BATCH, V, 3)
    del out
    tvals = iter(np.linspace(0.01, 0.99, 100_000))
    t_single, t_single_med = repeated(lambda: bip.evaluate(next(tvals)))
    t_frame, t_frame_med = repeated(lambda: bip.mesh(T_FRAME))
    return {"batch": t_batch, "batch_rate": V * N_BATCH / t_batch,
            "single": t_single, "single_med": t_single_med, "single_rate": V / t_single,
            "frame": t_frame, "frame_med": t_frame_med}


# --------------------------------------------------------------------------- manifold3d
def _manifold_child(conn, payload):
    """Child process: scale, centre, build Manifolds, chain minkowski_sum, report.

    Sends ("step", info) after each operation so that the parent knows how far
    it got if the child is stopped or dies, then ("done", result)."""
    import resource

    if payload["as_limit"]:
        resource.setrlimit(resource.RLIMIT_AS, (payload["as_limit"], payload["as_limit"]))
    import manifold3d as m3d

    try:
        t0 = time.perf_counter()
        offset = np.zeros(3)
        operands = []
        for verts, tris, w in payload["controls"]:
            v = w * verts
            c = v.mean(axis=0)               # inside the (convex) operand
            offset += c
            m = m3d.Manifold(m3d.Mesh(vert_properties=np.ascontiguousarray(v - c, dtype=np.float32),
                                      tri_verts=np.ascontiguousarray(tris, dtype=np.uint32)))
            if m.status() != m3d.Error.NoError:
                conn.send(("done", {"error": f"manifold3d rejected an operand: {m.status()}"}))
                return
            operands.append(m)
        t_setup = time.perf_counter() - t0
        conn.send(("setup", t_setup))
        acc = operands[0]
        for k, b in enumerate(operands[1:], start=1):
            points = acc.num_vert() * b.num_vert()
            if points > payload["point_budget"]:
                conn.send(("done", {"skipped": f"step {k} would hull {acc.num_vert()} x {b.num_vert()} = "
                                               f"{points:.3g} vertex sums, over the budget of "
                                               f"{payload['point_budget']:.3g} (--point-budget)"}))
                return
            conn.send(("start", (k, points)))
            s0 = time.perf_counter()
            if payload["rehull"] and k > 1:
                acc = acc.hull()             # identity on a convex solid; see the module docstring
            acc = acc.minkowski_sum(b)
            conn.send(("step", (k, points, time.perf_counter() - s0, acc.num_vert())))
        total = time.perf_counter() - t0
        result = acc.translate(tuple(offset))
        conn.send(("done", {"time": total, "volume": result.volume(), "bbox": np.array(result.bounding_box()),
                            "tris": result.num_tri(), "status": str(result.status())}))
    except BaseException as exc:  # MemoryError from the address-space limit, ...
        conn.send(("done", {"error": f"{type(exc).__name__}: {exc}"}))
    finally:
        conn.close()


def manifold_chain(controls, weights, cap_s: float, point_budget: float, as_limit: int | None,
                   rehull: bool = False) -> dict:
    """Run the weighted Minkowski chain in a child process, under a wall-clock cap."""
    payload = {"controls": [(c.vertices, c.triangles, float(w)) for c, w in zip(controls, weights)],
               "point_budget": point_budget, "as_limit": as_limit, "rehull": rehull}
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_manifold_child, args=(child, payload))
    proc.start()
    child.close()
    res, steps, setup, running = None, [], None, None
    deadline = time.monotonic() + cap_s
    try:
        while res is None:
            left = deadline - time.monotonic()
            if left <= 0 or not parent.poll(left):
                res = {"skipped": f"did not finish within the {cap_s:g} s cap (--manifold-cap); stopped"
                                  + (f" during step {running[0]} ({running[1]:.3g} vertex sums)" if running else "")}
                break
            try:
                kind, info = parent.recv()
            except EOFError:
                proc.join(5)
                res = {"error": f"the manifold3d child died (exit code {proc.exitcode})"
                                + (f" during step {running[0]} ({running[1]:.3g} vertex sums; out of memory "
                                   f"under the {as_limit / 2 ** 30:g} GiB limit?)" if running and as_limit else
                                   (f" during step {running[0]}" if running else ""))}
                break
            if kind == "setup":
                setup = info
            elif kind == "start":
                running = info
            elif kind == "step":
                steps.append(info)
                running = None
            else:
                res = info
    finally:
        proc.join(2)
        if proc.is_alive():
            proc.terminate()          # only the child this function started
            proc.join(5)
    res["steps"], res["setup"] = steps, setup
    return res


# --------------------------------------------------------------------------- report
def mark(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def fmt_s(sec: float) -> str:
    if sec < 1e-3:
        return f"{sec * 1e6:.0f} us"
    if sec < 1.0:
        return f"{sec * 1e3:.2f} ms"
    return f"{sec:.2f} s"


def fmt_rate(r: float) -> str:
    return f"{r / 1e6:.1f} M/s"


def report_manifold(title: str, res: dict, r: dict) -> None:
    """Print one manifold3d chain result; on success store the checks and the ratio in ``r``."""
    steps = "; ".join(f"step {k}: {p:.3g} sums {fmt_s(s)} -> {nv} verts" for k, p, s, nv in res.get("steps", []))
    if "time" in res:
        rel = abs(res["volume"] - r["bip_volume"]) / abs(r["bip_volume"])
        bdiff = float(np.abs(res["bbox"] - r["bip_bbox"]).max())
        r["vol_rel"], r["bbox_diff"] = rel, bdiff
        r["ratio"] = res["time"] / r["frame"]
        r["manifold_time"] = res["time"]
        print(f"   {title} at t={T_FRAME}: {fmt_s(res['time'])} (operand setup {fmt_s(res['setup'])}; "
              f"{steps}); result {res['tris']} triangles, status {res['status']}", flush=True)
        print(f"   volume: bipcad {r['bip_volume']:.9g}  manifold3d {res['volume']:.9g}  rel. diff {rel:.2e}"
              f"  (bbox max |diff| {bdiff:.2e}; bipcad mesh watertight={r['bip_watertight']})", flush=True)
        print(f"   frame ratio manifold3d / bipcad mesh(t): {r['ratio']:.0f}x  {mark(r['ratio'] >= GOAL_FRAME_RATIO)}",
              flush=True)
        return
    if "skipped" in res:
        print(f"   {title}: SKIPPED -- {res['skipped']}", flush=True)
    else:
        print(f"   {title}: ERROR -- {res['error']}", flush=True)
    if steps:
        print(f"     (completed before that: {steps})", flush=True)


def run_case(case: Case, args) -> dict:
    print(f"\n== {case.label}: " + ", ".join(f"{n} {t} tri" for n, t in zip(case.names, case.input_triangles))
          + f"  (total {case.total_triangles} input triangles)", flush=True)
    print("   control B-rep faces: " + ", ".join(str(len(c.face_loops)) for c in case.controls)
          + "; vertices: " + ", ".join(str(len(c.vertices)) for c in case.controls)
          + "; convex: " + ", ".join(str(c.is_convex) for c in case.controls), flush=True)
    for n in case.notes:
        print(f"   NOTE: {n}", flush=True)
    r = {"case": case}
    r.update(measure_build(case))
    bip = r["bip"]
    print(f"   build: best {fmt_s(r['build'])} of {case.build_reps}, median {fmt_s(statistics.median(r['build_all']))}"
          f" (first: "
          + ", ".join(fmt_s(x) for x in r["build_all"][:5]) + (" ..." if len(r["build_all"]) > 5 else "")
          + f"); bip.build_seconds {fmt_s(r['build_inner'])}"
          + (f"; warm rebuild on the same controls {fmt_s(r['build_warm'])}" if r["build_warm"] is not None else "")
          + f"; {r['faces']} faces, {r['vertices']} vertices, exact={r['exact']}", flush=True)
    r.update(measure_eval(bip))
    print(f"   evaluate({N_BATCH} t): {fmt_s(r['batch'])} -> {fmt_rate(r['batch_rate'])}; "
          f"evaluate(t): best {fmt_s(r['single'])} (median {fmt_s(r['single_med'])}) -> "
          f"{fmt_rate(r['single_rate'])}; mesh(t): best {fmt_s(r['frame'])} (median {fmt_s(r['frame_med'])})",
          flush=True)
    mesh = bip.mesh(T_FRAME)
    r["bip_volume"] = float(mesh.volume)
    r["bip_bbox"] = np.concatenate(mesh.bounds)
    r["bip_watertight"] = bool(mesh.is_watertight)
    weights = bip.weights(T_FRAME)
    r["manifold"] = None
    if args.no_manifold:
        print("   manifold3d: skipped (--no-manifold)")
        return r
    limit = int(args.child_mem_gb * 2 ** 30) or None
    r["manifold"] = res = manifold_chain(case.controls, weights, args.manifold_cap, args.point_budget, limit)
    report_manifold("manifold3d chain", res, r)
    if "time" not in res and "step" in res.get("skipped", "") and "cap" in res["skipped"]:
        # the plain chain ran into manifold3d's slow path; the re-hulled chain gives a lower bound on its cost
        r["manifold_rehull"] = res2 = manifold_chain(case.controls, weights, args.manifold_cap, args.point_budget,
                                                     limit, rehull=True)
        report_manifold("manifold3d chain, re-hulled between steps", res2, r)
        if "time" in res2:
            r["ratio_kind"] = f"re-hulled; the plain chain took > {args.manifold_cap:g} s"
    if "time" not in (r.get("manifold_rehull") or res):
        print(f"   bipcad mesh volume {r['bip_volume']:.9g} (watertight={r['bip_watertight']}); "
              f"no independent check at this size")
    return r


def print_table(rows: list[dict]) -> None:
    print("\n" + "=" * 118)
    print("Summary (times on this machine; build = wall clock of BIP.build, best of reps)")
    hdr = (f"{'size':>6} {'in tri':>7} {'build':>10} {'goal':>9} {'faces':>8} {'verts':>8} "
           f"{'eval batch':>11} {'eval 1 t':>10} {'mesh(t)':>10} {'manifold':>10} {'ratio':>7} "
           f"{'vol rel diff':>12}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        c = r["case"]
        goal = ""
        if c.label == "paper":
            goal = f"<10ms {mark(r['build'] < GOAL_PAPER_BUILD)}"
        elif c.label == "2000":
            goal = f"<1s {mark(r['build'] < GOAL_2000_BUILD)}"
        m = r.get("manifold") or {}
        mt = fmt_s(m["time"]) if "time" in m else ("skipped" if "skipped" in m else ("error" if m else "-"))
        if "manifold_time" in r and "time" not in m:
            mt = fmt_s(r["manifold_time"]) + "*"
        ratio = f"{r['ratio']:.0f}x" + ("*" if "ratio_kind" in r else "") if "ratio" in r else "-"
        vol = f"{r['vol_rel']:.2e}" if "vol_rel" in r else "-"
        print(f"{c.label:>6} {c.total_triangles:>7} {fmt_s(r['build']):>10} {goal:>9} {r['faces']:>8} "
              f"{r['vertices']:>8} {fmt_rate(r['batch_rate']):>11} {fmt_rate(r['single_rate']):>10} "
              f"{fmt_s(r['frame']):>10} {mt:>10} {ratio:>7} {vol:>12}")
    if any("ratio_kind" in r for r in rows):
        print("  * manifold3d chain re-hulled between steps (the plain chain did not finish within the cap): "
              "a lower bound on the plain chain's cost")


def print_growth(rows: list[dict]) -> None:
    print("\nBuild-time growth (input size = total input triangles of the four controls)")
    print(f"{'from -> to':>16} {'size ratio':>11} {'build ratio':>12} {'local slope':>12} "
          f"{'faces ratio':>12} {'build/face ratio':>17}")
    for a, b in zip(rows, rows[1:]):
        sr = b["case"].total_triangles / a["case"].total_triangles
        br = b["build"] / a["build"]
        fr = b["faces"] / a["faces"]
        print(f"{a['case'].label + ' -> ' + b['case'].label:>16} {sr:>11.2f} {br:>12.2f} "
              f"{math.log(br) / math.log(sr):>12.2f} {fr:>12.2f} {br / fr:>17.2f}")
    sized = [r for r in rows if r["case"].label != "paper"]
    for name, sel in (("sized rows (500..)", sized), ("all rows", rows)):
        if len(sel) >= 2:
            x = np.log([r["case"].total_triangles for r in sel])
            y = np.log([r["build"] for r in sel])
            f = np.log([r["faces"] for r in sel])
            print(f"log-log slope over {name}: build time ~ input^{np.polyfit(x, y, 1)[0]:.2f}; "
                  f"BIP faces ~ input^{np.polyfit(x, f, 1)[0]:.2f}; build ~ faces^{np.polyfit(f, y, 1)[0]:.2f}")


def print_goals(rows: list[dict]) -> None:
    print("\nGoals")
    by = {r["case"].label: r for r in rows}
    if "paper" in by:
        print(f"  paper-scale build < 10 ms ............ {fmt_s(by['paper']['build']):>10}  "
              f"{mark(by['paper']['build'] < GOAL_PAPER_BUILD)}")
    if "2000" in by:
        print(f"  4 x ~2,000-triangle build < 1 s ...... {fmt_s(by['2000']['build']):>10}  "
              f"{mark(by['2000']['build'] < GOAL_2000_BUILD)}")
    else:
        print("  4 x ~2,000-triangle build < 1 s ...... not measured")
    sized = [r for r in rows if r["case"].label != "paper"]
    for key, what in (("batch_rate", f"batched, {N_BATCH} t"), ("single_rate", "single t")):
        parts = ", ".join(f"{r['case'].label}: {fmt_rate(r[key])} {mark(r[key] > GOAL_EVAL)}" for r in rows)
        ok = all(r[key] > GOAL_EVAL for r in sized) if sized else False
        print(f"  evaluation > 20 M vertices/s ({what}) {mark(ok)} over sized rows  [{parts}]")
    parts = []
    for r in rows:
        if "ratio" in r:
            kind = f" ({r['ratio_kind']})" if "ratio_kind" in r else ""
            parts.append(f"{r['case'].label}: {r['ratio']:.0f}x{kind} {mark(r['ratio'] >= GOAL_FRAME_RATIO)}")
        else:
            parts.append(f"{r['case'].label}: not measured")
    print("  frame >= 100x cheaper than manifold3d  [" + ", ".join(parts) + "]")
    checks = [(r["case"].label, r["vol_rel"]) for r in rows if "vol_rel" in r]
    if checks:
        worst = max(checks, key=lambda x: x[1])
        print(f"  volume check bipcad vs manifold3d: worst rel. diff {worst[1]:.2e} (size {worst[0]})  "
              f"{'OK' if worst[1] < 1e-4 else 'MISMATCH'} (manifold3d gets float32 operands: ~1e-7 expected)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="paper scale and 500 triangles only (smoke test)")
    ap.add_argument("--no-manifold", action="store_true", help="skip the manifold3d comparison")
    ap.add_argument("--manifold-cap", type=float, default=45.0,
                    help="wall-clock cap in seconds for one manifold3d chain (default 45)")
    ap.add_argument("--point-budget", type=float, default=1.0e8,
                    help="skip a manifold3d step whose |V_a|*|V_b| vertex sums exceed this (default 1e8, ~2.4 GB)")
    ap.add_argument("--child-mem-gb", type=float, default=12.0,
                    help="address-space limit of the manifold3d child process, GiB (0: none; default 12)")
    args = ap.parse_args(argv)

    from importlib.metadata import version

    print(f"bipcad {bipcad.__version__}, numpy {np.__version__}, trimesh {trimesh.__version__}, "
          f"manifold3d {version('manifold3d')}, Python {platform.python_version()}, {platform.machine()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} (other work on the machine skews timings)")
    start = time.perf_counter()
    makers = [("paper", paper_case), ("500", lambda: sized_case(500, build_reps=5))]
    if not args.quick:
        makers += [("2000", lambda: sized_case(2000, build_reps=2)), ("8000", lambda: sized_case(8000, build_reps=1))]
    rows, failures = [], []
    for label, make in makers:
        try:  # a failure of one size (bad control, build error) is reported, the others still run
            rows.append(run_case(make(), args))
        except Exception as exc:
            msg = f"{type(exc).__name__}: {exc}"
            failures.append((label, msg))
            print(f"\n== {label}: FAILED -- {msg}", flush=True)
            traceback.print_exc(limit=4)
    print_table(rows)
    print_growth(rows)
    print_goals(rows)
    problems = [(r["case"].label, n) for r in rows for n in r["case"].notes]
    for r in rows:
        for key, what in (("manifold", "manifold3d chain"), ("manifold_rehull", "manifold3d re-hulled chain")):
            m = r.get(key)
            if m and "time" not in m:
                problems.append((r["case"].label, f"{what}: " + (m.get("skipped") or m.get("error"))))
    problems += [(label, f"FAILED, not measured -- {msg}") for label, msg in failures]
    if problems:
        print("\nNotes and problems")
        for label, msg in problems:
            print(f"  size {label}: {msg}")
    print(f"\ntotal benchmark time {time.perf_counter() - start:.1f} s")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
