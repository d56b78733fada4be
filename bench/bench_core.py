"""Core benchmark of bipcad: the convex construction at every scale.

Four convex controls -- a box, a UV sphere, a cone and a cylinder -- at five
tessellations (about 180, 1,500, 6,000, 24,000 and 97,000 input triangles in
all), and the paper's scale (a box, an octahedron, a 6-sided prism and a
6-sided cone: about a dozen faces each). For each row, in one run:

* ``build``: wall clock of ``BIP.build`` on fresh copies of the controls (so
  nothing a previous build cached on them is reused), best of a few; beside
  it the CPU time of that build (``time.process_time``: the machine is
  shared, and wall clock counts the time other work held the cores), and
  the same work in two calls, *analysis* (``Polyhedron.is_convex`` and
  the Gaussian maps: ``polyhedron.py``, ``gauss.GaussMap``) and
  *construction* (``construct.convex_structure`` and the BIP's arrays);
* BIP faces and vertices, and microseconds of build per BIP face;
* peak memory of a build: the peak of ``tracemalloc`` (numpy's arrays
  included) during one more build, as a multiple of the BIP's own arrays,
  and how much the child's peak RSS (``ru_maxrss``) grew from before its
  first build to after its last (one BIP kept alive meanwhile);
* evaluation: BIP vertices times frames per second for one batched call
  ``evaluate`` over 100 values of t (one BLAS thread by default:
  ``--blas-threads``); frame: ``bip.mesh(t)`` (evaluate and build the
  trimesh), best of many;
* a check of the result: the support identity ``h_S(t)(d) = sum w_i(t)
  h_{P_i}(d)`` in 500 directions (the BIP's vertices against the controls'
  raw vertices), and closedness;
* manifold3d's Minkowski-sum chain ``w_0 P_0 (+) w_1 P_1 (+) ...`` of the same
  frame in a child process (operands translated to contain the origin:
  manifold3d 3.5.5 is wrong otherwise), its volume against the BIP's, and the
  ratio of its time to the BIP's frame.

Every build runs in a child process of its own (``spawn``), so that memory
figures are per build and the parent stays small. ``--compare DIR`` builds
every row a second time with the ``bipcad`` package found in ``DIR`` (for
example ``git archive <rev> bipcad | tar -x -C DIR``), in the same run, and
prints its build time and faces beside the current ones.

Goals (PASS/MISS printed next to the numbers):

* <= 10 us of build per BIP face in every row from 1,500 input triangles up;
* 24k input triangles built in < 2 s, 97k in < 17 s;
* paper scale (about a dozen faces per control) built in < 3 ms;
* evaluation > 100 M vertices/s (batched, in every tessellated row);
* a frame >= 100x cheaper than manifold3d's chain, where the chain runs.

The machine is shared: the load average is printed at the start and with
each row, and timings are best-of where the size allows.

Run (from the repository root)::

    .venv/bin/python bench/bench_core.py                 # everything (a few minutes)
    .venv/bin/python bench/bench_core.py --quick         # paper scale and the two smallest rows
    .venv/bin/python bench/bench_core.py --compare /tmp/old --compare-max 25000
"""
from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import platform
import sys
import time
import traceback

import numpy as np

T_FRAME = 0.4          # the t of the frame, the check and the manifold3d comparison
N_BATCH = 100          # t values in the batched evaluation
N_DIRECTIONS = 500     # directions of the support check
TARGETS = (48, 500, 2000, 8050, 32500)   # triangles per curved control, per row
GOAL_US_PER_FACE = 10.0
GOAL_US_FROM = 1500    # input triangles from which the per-face goal applies
GOAL_BUILD = ((24000, 2.0), (97000, 17.0))   # (input triangles at least, seconds)
GOAL_PAPER = 0.003
GOAL_EVAL = 100e6
GOAL_FRAME_RATIO = 100.0


# --------------------------------------------------------------------------- inputs
def paper_controls():
    """Box, octahedron, 6-sided prism, 6-sided cone: about a dozen faces each."""
    from bipcad import shapes

    controls = [shapes.box((2.0, 1.0, 1.0), center=(0, 0, 0)), shapes.octahedron(1.0, center=(3, 0, 1)),
                shapes.cylinder(1.0, 2.0, 6, center=(6, 0, 1)), shapes.cone(1.0, 2.0, 6, center=(9, 0, 0))]
    return controls, ["box", "octahedron", "prism-6", "cone-6"]


def sized_controls(target: int):
    """A box and a UV sphere, a cone and a cylinder of about ``target`` triangles each.

    ``uv_sphere(s, s // 2)`` has ``2 s^2`` triangles, ``cone(s)`` ``2 s - 2``
    (its base is one face) and ``cylinder(s)`` ``4 s``.
    """
    from bipcad import shapes

    s = int(round(math.sqrt(target / 2.0)))
    s += s % 2
    cone_s, cyl_s = int(round(target / 2.0)), int(round(target / 4.0))
    controls = [shapes.box((2.0, 1.0, 1.0), center=(-3, 0, 0)), shapes.uv_sphere(1.0, s, s // 2, center=(0, 0, 0)),
                shapes.cone(1.0, 2.0, cone_s, center=(3, 0, 2)), shapes.cylinder(1.0, 2.0, cyl_s, center=(6, 0, 2))]
    return controls, ["box", f"sphere({s}x{s // 2})", f"cone({cone_s})", f"cylinder({cyl_s})"]


def make_controls(spec):
    return paper_controls() if spec == "paper" else sized_controls(int(spec))


def build_reps(n_triangles: int) -> int:
    return 50 if n_triangles < 100 else 10 if n_triangles < 1000 else 3 if n_triangles < 10000 else 1


# --------------------------------------------------------------------------- the build child
def _fresh(controls):
    """Copies without what a build caches on a control (its Gaussian map, convexity)."""
    return [c.transformed(np.eye(4)) for c in controls]


def _output_bytes(bip) -> int:
    s = bip.structure
    return int(s.tuples.nbytes + s.loops.nbytes + s.offsets.nbytes + s.normals.nbytes + bip.points.nbytes
               + bip._triangles.nbytes + bip._triangle_face.nbytes)


def _timed_builds(BIP, controls, reps: int) -> tuple[float, float, object]:
    """(best wall seconds, CPU seconds of that build, the BIP) of ``reps`` cold builds."""
    best, cpu, bip = math.inf, math.inf, None
    for _ in range(reps):
        ctrl = _fresh(controls)
        t0, c0 = time.perf_counter(), time.process_time()
        bip = BIP.build(ctrl)
        wall, used = time.perf_counter() - t0, time.process_time() - c0
        if wall < best:
            best, cpu = wall, used
    return best, cpu, bip


def _split_build(BIP, GaussMap, controls, reps: int) -> tuple[float, float]:
    """(analysis, construction): the same work as one cold build, in two calls."""
    best_a, best_c = math.inf, math.inf
    for _ in range(reps):
        ctrl = _fresh(controls)
        t0 = time.perf_counter()
        for c in ctrl:
            c.is_convex
            GaussMap.of(c)
        t1 = time.perf_counter()
        BIP.build(ctrl)
        t2 = time.perf_counter()
        best_a, best_c = min(best_a, t1 - t0), min(best_c, t2 - t1)
    return best_a, best_c


def _max_rss() -> int:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _peak_memory(BIP, controls) -> int:
    """The tracemalloc peak of one cold build (numpy's arrays included), bytes."""
    import tracemalloc

    ctrl = _fresh(controls)
    tracemalloc.start()
    BIP.build(ctrl)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def _support_error(bip, controls, t: float) -> float:
    """Largest |h_S(t)(d) - sum w_i h_{P_i}(d)| over random directions, relative to the frame's size."""
    rng = np.random.default_rng(11)
    d = rng.normal(size=(N_DIRECTIONS, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    v = bip.evaluate(t)
    h_bip = (d @ v.T).max(axis=1)
    w = bip.weights(t)
    h_ref = sum(wi * (d @ c.vertices.T).max(axis=1) for wi, c in zip(w, controls))
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    return float(np.abs(h_bip - h_ref).max() / size)


def _best_time(fn, budget: float = 0.3, min_reps: int = 3, max_reps: int = 1000) -> float:
    times, start = [], time.perf_counter()
    while len(times) < max_reps and (len(times) < min_reps or time.perf_counter() - start < budget):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _build_child(conn, spec, package_dir, full: bool) -> None:
    """Child process: build one row's BIP (with the ``bipcad`` of ``package_dir``
    if given) and measure it; send a dict of numbers."""
    try:
        import warnings

        warnings.simplefilter("ignore")
        if package_dir:
            sys.path.insert(0, package_dir)
        import bipcad
        from bipcad import BIP
        from bipcad.minkowski.gauss import GaussMap

        controls, names = make_controls(spec)
        tris = [len(c.triangles) for c in controls]
        reps = build_reps(sum(tris))
        out = {"names": names, "triangles": tris, "package": os.path.dirname(bipcad.__file__)}
        rss0 = _max_rss()  # the process with its controls, before any build
        out["build"], out["build_cpu"], bip = _timed_builds(BIP, controls, reps)
        out["reps"] = reps
        out.update(faces=bip.n_faces, vertices=bip.n_vertices, closed=bool(bip.structure.closed),
                   exact=bool(bip.exact))
        if full:
            out["analysis"], out["construction"] = _split_build(BIP, GaussMap, controls, reps)
            out["peak"] = _peak_memory(BIP, controls)
            out["rss"] = _max_rss() - rss0  # the largest of the builds so far, one BIP kept
            out["output_bytes"] = _output_bytes(bip)
            ts = np.linspace(0.0, 1.0, N_BATCH)
            out["batch"] = _best_time(lambda: bip.evaluate(ts), budget=0.5)
            out["frame"] = _best_time(lambda: bip.mesh(T_FRAME))
            out["support_error"] = _support_error(bip, controls, T_FRAME)
            mesh = bip.mesh(T_FRAME)
            out.update(volume=float(mesh.volume), bbox=np.concatenate(mesh.bounds),
                       watertight=bool(mesh.is_watertight), weights=bip.weights(T_FRAME))
        conn.send(out)
    except BaseException as exc:
        conn.send({"error": f"{type(exc).__name__}: {exc}", "trace": traceback.format_exc(limit=6)})
    finally:
        conn.close()


def set_blas_threads(n: int) -> None:
    """Threads of the BLAS in the children (read when they import numpy). On a
    small shared machine a multithreaded BLAS measures the threads' contention:
    the batched evaluation (one matrix product) ran at 21 M vertices/s with
    the default threads and 540 M/s with one, under a load of 5 on 2 cores."""
    if n > 0:
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = str(n)


def run_build(spec, package_dir=None, full: bool = True, cap_s: float = 900.0) -> dict:
    """One row's build and measurements in a fresh child process, under a wall-clock cap."""
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_build_child, args=(child, spec, package_dir, full))
    proc.start()
    child.close()
    try:
        if parent.poll(cap_s):
            try:
                res = parent.recv()
            except EOFError:
                proc.join(5)
                res = {"error": f"the build child died (exit code {proc.exitcode})"}
        else:
            res = {"error": f"did not finish within {cap_s:g} s; stopped"}
    finally:
        proc.join(2)
        if proc.is_alive():
            proc.terminate()  # only the child this function started
            proc.join(5)
    return res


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
    if sec is None or not np.isfinite(sec):
        return "-"
    if sec < 1e-3:
        return f"{sec * 1e6:.0f} us"
    if sec < 1.0:
        return f"{sec * 1e3:.2f} ms"
    return f"{sec:.2f} s"


def fmt_mb(b) -> str:
    return "-" if b is None else f"{b / 2 ** 20:.0f} MB" if b >= 2 ** 20 else f"{b / 2 ** 10:.0f} kB"


def us_per_face(r: dict) -> float:
    return 1e6 * r["build"] / max(r["faces"], 1)


def run_row(spec, args) -> dict:
    label = "paper" if spec == "paper" else f"{spec}/control"
    r = run_build(spec, None, True, args.build_cap)
    r["spec"], r["label"] = spec, label
    if "error" in r:
        print(f"\n== {label}: FAILED -- {r['error']}\n{r.get('trace', '')}", flush=True)
        return r
    r["input"] = int(sum(r["triangles"]))
    print(f"\n== {label}: " + ", ".join(f"{n} {t} tri" for n, t in zip(r["names"], r["triangles"]))
          + f" (total {r['input']}; load average {os.getloadavg()[0]:.2f})", flush=True)
    print(f"   build {fmt_s(r['build'])} (best of {r['reps']}; CPU {fmt_s(r['build_cpu'])}): analysis {fmt_s(r['analysis'])} + construction "
          f"{fmt_s(r['construction'])}; {r['faces']} faces, {r['vertices']} vertices, closed={r['closed']}; "
          f"{us_per_face(r):.1f} us per BIP face", flush=True)
    print(f"   peak memory of a build: tracemalloc {fmt_mb(r['peak'])} ({r['peak'] / r['output_bytes']:.1f}x the "
          f"BIP's arrays, {fmt_mb(r['output_bytes'])}); the child's peak RSS grew by {fmt_mb(r['rss'])} over "
          f"its builds", flush=True)
    r["eval_rate"] = r["vertices"] * N_BATCH / r["batch"]
    print(f"   evaluate({N_BATCH} t) {fmt_s(r['batch'])} -> {r['eval_rate'] / 1e6:.0f} M vertices/s; "
          f"mesh(t) {fmt_s(r['frame'])}; support identity at t={T_FRAME}: max error {r['support_error']:.1e} of the "
          f"size", flush=True)
    if args.compare and r["input"] <= args.compare_max:
        old = run_build(spec, args.compare, False, args.compare_cap)
        r["old"] = old
        if "error" in old:
            print(f"   {args.compare}: {old['error']}", flush=True)
        else:
            print(f"   {args.compare}: build {fmt_s(old['build'])} (best of {old['reps']}), {old['faces']} faces, "
                  f"closed={old['closed']}; {us_per_face(old):.1f} us per BIP face", flush=True)
    if not args.no_manifold:
        controls, _ = make_controls(spec)
        limit = int(args.child_mem_gb * 2 ** 30) or None
        m = manifold_chain(controls, r["weights"], args.manifold_cap, args.point_budget, limit)
        r["manifold"] = m
        if "time" in m:
            r["ratio"] = m["time"] / r["frame"]
            rel = abs(m["volume"] - r["volume"]) / abs(r["volume"])
            r["vol_rel"] = rel
            print(f"   manifold3d chain {fmt_s(m['time'])}: {r['ratio']:.0f}x the frame; volume rel. diff {rel:.1e}",
                  flush=True)
        else:
            print(f"   manifold3d chain: {m.get('skipped') or m.get('error')}", flush=True)
    return r


def print_table(rows: list[dict], compare: str | None) -> None:
    ok = [r for r in rows if "error" not in r]
    print("\n" + "=" * 132)
    print("Summary (BIP.build wall clock, cold, best of reps, and the CPU time of that build; analysis = is_convex "
          "and Gaussian maps, constr. = the rest; memory: tracemalloc peak of one build, x out = per BIP array byte)")
    hdr = (f"{'input tri':>9} {'build':>9} {'CPU':>9} {'analysis':>9} {'constr.':>9} {'BIP faces':>9} {'us/face':>8} "
           f"{'peak mem':>9} {'x out':>6} {'eval':>9} {'frame':>9} {'manifold':>9} {'ratio':>7} {'support':>8}"
           + (f" {'old build':>10} {'old us/f':>8}" if compare else ""))
    print(hdr)
    print("-" * len(hdr))
    for r in ok:
        m = r.get("manifold") or {}
        old = r.get("old") or {}
        line = (f"{r['input']:>9} {fmt_s(r['build']):>9} {fmt_s(r['build_cpu']):>9} {fmt_s(r['analysis']):>9} {fmt_s(r['construction']):>9} "
                f"{r['faces']:>9} {us_per_face(r):>8.1f} {fmt_mb(r['peak']):>9} "
                f"{r['peak'] / r['output_bytes']:>6.1f} {r['eval_rate'] / 1e6:>7.0f}M/s {fmt_s(r['frame']):>9} "
                f"{fmt_s(m.get('time')) if 'time' in m else 'skipped':>9} "
                f"{(str(round(r['ratio'])) + 'x') if 'ratio' in r else '-':>7} {r['support_error']:>8.0e}")
        if compare:
            line += (f" {fmt_s(old['build']) if 'build' in old else ('-' if not old else 'failed'):>10} "
                     f"{(f'{us_per_face(old):.1f}') if 'build' in old else '-':>8}")
        print(line)


def print_goals(rows: list[dict]) -> list[bool]:
    ok = [r for r in rows if "error" not in r]
    paper = [r for r in ok if r["spec"] == "paper"]
    sized = [r for r in ok if r["spec"] != "paper"]
    results = []
    print("\nGoals")

    def goal(text: str, passed: bool, detail: str) -> None:
        results.append(passed)
        print(f"  {text:<52} {mark(passed)}  [{detail}]")

    per_face = [r for r in sized if r["input"] >= GOAL_US_FROM]
    goal(f"<= {GOAL_US_PER_FACE:g} us per BIP face from {GOAL_US_FROM:,} input triangles up",
         bool(per_face) and all(us_per_face(r) <= GOAL_US_PER_FACE for r in per_face),
         ", ".join(f"{r['input']}: {us_per_face(r):.1f}" for r in per_face) or "not measured")
    for at_least, limit in GOAL_BUILD:
        hit = [r for r in sized if r["input"] >= at_least]
        r = min(hit, key=lambda x: x["input"]) if hit else None
        goal(f"{at_least // 1000}k input triangles built in < {limit:g} s", r is not None and r["build"] < limit,
             f"{r['input']}: {fmt_s(r['build'])}" if r else "not measured")
    goal(f"paper scale built in < {GOAL_PAPER * 1e3:g} ms", bool(paper) and paper[0]["build"] < GOAL_PAPER,
         fmt_s(paper[0]["build"]) if paper else "not measured")
    goal(f"evaluation > {GOAL_EVAL / 1e6:g} M vertices/s (batched)",
         bool(sized) and all(r["eval_rate"] > GOAL_EVAL for r in sized),
         ", ".join(f"{r['input']}: {r['eval_rate'] / 1e6:.0f}" for r in sized))
    measured = [r for r in ok if "ratio" in r]
    goal(f"frame >= {GOAL_FRAME_RATIO:g}x cheaper than manifold3d's chain",
         bool(measured) and all(r["ratio"] >= GOAL_FRAME_RATIO for r in measured),
         ", ".join(f"{r['input']}: {r['ratio']:.0f}x" for r in measured) + "; not run: "
         + (", ".join(str(r["input"]) for r in ok if "ratio" not in r) or "none"))
    bad = [r for r in ok if not r["closed"] or r["support_error"] > 1e-9]
    print(f"  correctness: every BIP closed and its support identity within 1e-9 of the size ... "
          f"{'OK' if not bad else 'FAILED at ' + ', '.join(str(r['input']) for r in bad)}")
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="paper scale and the two smallest rows only")
    ap.add_argument("--max-input", type=int, default=0, help="leave out rows of more input triangles (0: none)")
    ap.add_argument("--compare", metavar="DIR", help="also build each row with the bipcad package found in DIR")
    ap.add_argument("--compare-max", type=int, default=30000,
                    help="compare only rows of at most this many input triangles (default 30000)")
    ap.add_argument("--compare-cap", type=float, default=600.0, help="seconds for one compared build (default 600)")
    ap.add_argument("--build-cap", type=float, default=900.0, help="seconds for one row's build child (default 900)")
    ap.add_argument("--no-manifold", action="store_true", help="skip the manifold3d comparison")
    ap.add_argument("--manifold-cap", type=float, default=45.0, help="seconds for one manifold3d chain (default 45)")
    ap.add_argument("--point-budget", type=float, default=1.0e8,
                    help="skip a manifold3d step whose |V_a|*|V_b| vertex sums exceed this (default 1e8)")
    ap.add_argument("--child-mem-gb", type=float, default=12.0,
                    help="address-space limit of the manifold3d child, GiB (0: none; default 12)")
    ap.add_argument("--blas-threads", type=int, default=1,
                    help="BLAS threads of the build children (default 1; 0: the library's default)")
    args = ap.parse_args(argv)
    set_blas_threads(args.blas_threads)

    import bipcad
    from importlib.metadata import version

    print(f"bipcad {bipcad.__version__} ({os.path.dirname(bipcad.__file__)}), numpy {np.__version__}, "
          f"manifold3d {version('manifold3d')}, Python {platform.python_version()}, {platform.machine()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} (other work on the machine skews timings); "
          f"BLAS threads in the children: {args.blas_threads or 'default'}")
    start = time.perf_counter()
    specs = ["paper"] + list(TARGETS[:2] if args.quick else TARGETS)
    rows = []
    for spec in specs:
        if args.max_input and spec != "paper" and 3 * spec > args.max_input:
            continue
        rows.append(run_row(spec, args))
    print_table(rows, args.compare)
    print_goals(rows)
    print(f"\ntotal benchmark time {time.perf_counter() - start:.1f} s")
    return 1 if any("error" in r for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
