"""Distributed frames: frames/s serial against 2 and 4 workers, process pool and Dask, in one run.

Morph: two tori (``shapes.torus(2, 0.75, N, M)`` and ``shapes.torus(1.5, 0.5, N, M)``,
32 x 24 by default), whose frames are the exact solids S(t) (a pruned ExactBIP: the
kept convex BIPs, the plateau slabs and one manifold3d union per frame, about 0.27 s).
Frames: ``--frames`` (default 24, one second of animation) values of t in (0, 1): the
end frames are the controls themselves, so they are left out. (16 x 12 tori now take
56 ms a frame: 8 of them measure the pool's start more than the frames.)

Per worker count (``--workers``, default ``2,4``):

* ``jobs=N`` -- ``export_frames(..., jobs=N)``: the pool bipcad makes, the morph
  pickled once and handed to each worker by the pool's initializer, each worker
  pinned to its share of the cores (manifold3d sizes its thread pool from them);
* ``dask N`` -- ``export_frames(..., executor=client)`` on a fresh
  ``LocalCluster(n_workers=N, threads_per_worker=1)``: the pickle scattered to every
  worker once (``broadcast=True``), workers pinned likewise (skipped without dask);
* ``old ...`` -- the way before: every frame's task carries the pickled morph and no
  worker is pinned (``executor.submit(render_frame, morph, t, ...)``; it only
  computes the frames, writing nothing, which favours it slightly).

Every mode's files are compared byte for byte with the serial run's. The timed span of
``jobs=N`` includes starting the pool; each Dask run gets a fresh cluster (so its
workers' thread pools start pinned and the morph is scattered anew), whose start, with
bipcad imported on its workers as on a cluster that is already up, is printed apart.
The modes run ``--repeat`` rounds (default 3), interleaved so that a change in the
machine's load falls on all of them; the table shows medians. Wall-clock times: the
load average is printed per round, and so are this machine's cores; the speedups are
only as good as the cores the other processes on the machine left free.

Run from the repository root::

    .venv/bin/python bench/bench_distributed.py
    .venv/bin/python bench/bench_distributed.py --workers 2 --frames 4 --no-dask
"""
from __future__ import annotations

import argparse
import importlib
import logging
import os
import platform
import statistics
import sys
import tempfile
import time


def _load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def _same(a: str, b: str) -> bool:
    names = sorted(os.listdir(a))
    if names != sorted(os.listdir(b)):
        return False
    for n in names:
        with open(os.path.join(a, n), "rb") as fa, open(os.path.join(b, n), "rb") as fb:
            if fa.read() != fb.read():
                return False
    return True


def _old_way(executor, morph, times, fmt):
    """Before: the morph pickled into every frame's task; frames computed, not written."""
    from bipcad.export.frames import render_frame

    futs = [executor.submit(render_frame, morph, float(t), fmt, f"frame_{i:04d}") for i, t in enumerate(times)]
    return [f.result()["data"] for f in futs]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=24, help="frames, t evenly spaced in (0, 1) (default 24)")
    ap.add_argument("--workers", default="2,4", help="worker counts, comma-separated (default 2,4)")
    ap.add_argument("--size", default="32x24", help="torus segments x sections (default 32x24)")
    ap.add_argument("--format", default="stl", choices=("stl", "3mf"))
    ap.add_argument("--no-dask", action="store_true", help="process pools only")
    ap.add_argument("--no-old", action="store_true", help="skip the per-task-pickle runs")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of every mode, interleaved; medians (default 3)")
    args = ap.parse_args(argv)

    from concurrent.futures import ProcessPoolExecutor
    from importlib.metadata import version

    import numpy as np

    import bipcad
    from bipcad import shapes
    from bipcad.export.frames import export_frames, worker_cores
    from bipcad.export.workers import morph_payload
    from bipcad.exact.exact_bip import ExactBIP

    try:
        if args.no_dask:
            raise ImportError
        from distributed import Client, LocalCluster

        dask = f"dask {version('distributed')}"
    except ImportError:
        Client = LocalCluster = None
        dask = "no dask" if not args.no_dask else "dask skipped"
    n, m = (int(x) for x in args.size.split("x"))
    counts = [int(x) for x in args.workers.split(",")]
    times = np.linspace(0, 1, args.frames + 2)[1:-1]
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count()))
    print(f"bipcad {bipcad.__version__}, manifold3d {version('manifold3d')}, {dask}, Python "
          f"{platform.python_version()}, {os.cpu_count()} CPUs ({len(cpus)} usable: {cpus})")
    print(f"load average before: {_load()}")

    start = time.perf_counter()
    exact = ExactBIP.build([shapes.torus(2.0, 0.75, n, m), shapes.torus(1.5, 0.5, n, m, center=(6.0, 1.0, 2.0))])
    build = time.perf_counter() - start
    key, data = morph_payload(exact)
    print(f"morph: {exact}, built in {build:.2f} s; pickled {len(data) / 1e6:.1f} MB (key {key[:12]})")
    print(f"frames: {len(times)}, t = {times[0]:.3f} .. {times[-1]:.3f}, {args.format}")
    for w in counts:
        print(f"  {w} workers on {len(cpus)} cores: " + ", ".join(
            f"worker {s} -> cores {worker_cores(cpus, w, s)}" for s in range(w)))

    def run_serial(tmp):
        out = os.path.join(tmp, "serial")
        start = time.perf_counter()
        export_frames(exact, times, out, fmt=args.format, progress=False)
        return time.perf_counter() - start, out

    def run_jobs(tmp, w):
        out = os.path.join(tmp, f"jobs{w}")
        start = time.perf_counter()
        export_frames(exact, times, out, fmt=args.format, progress=False, jobs=w)
        return time.perf_counter() - start, out

    def run_old_pool(tmp, w):
        start = time.perf_counter()
        with ProcessPoolExecutor(w) as pool:
            got = _old_way(pool, exact, times, args.format)
        return time.perf_counter() - start, got

    def run_dask(tmp, w, old):
        start = time.perf_counter()
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None,
                          silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
            client.wait_for_workers(w)
            client.run(importlib.import_module, "bipcad.export.frames")  # as a cluster that is up would have
            client.run(importlib.import_module, "bipcad.exact.exact_bip")
            ups.append(time.perf_counter() - start)
            start = time.perf_counter()
            if old:
                got = _old_way(client.get_executor(), exact, times, args.format)
                return time.perf_counter() - start, got
            out = os.path.join(tmp, f"dask{w}")
            export_frames(exact, times, out, fmt=args.format, progress=False, executor=client)
            return time.perf_counter() - start, out

    modes = [("serial", 1, run_serial, "this process (manifold3d on every core)")]
    for w in counts:
        modes.append((f"jobs={w}", w, lambda tmp, w=w: run_jobs(tmp, w), "initializer, pinned; pool start timed"))
        if not args.no_old:
            modes.append((f"old pool {w}", w, lambda tmp, w=w: run_old_pool(tmp, w),
                          f"per-task pickle ({len(times)} x {len(data) / 1e6:.1f} MB), unpinned; no writes"))
        if LocalCluster is not None:
            modes.append((f"dask {w}", w, lambda tmp, w=w: run_dask(tmp, w, False), "scatter broadcast, pinned"))
            if not args.no_old:
                modes.append((f"old dask {w}", w, lambda tmp, w=w: run_dask(tmp, w, True),
                              "per-task pickle, unpinned; no writes"))
    ups: list[float] = []
    secs: dict[str, list[float]] = {name: [] for name, *_ in modes}
    same: dict[str, bool] = {name: True for name, *_ in modes}
    for rep in range(args.repeat):  # the modes interleaved, so that a change of load falls on all of them
        with tempfile.TemporaryDirectory() as tmp:
            serial_dir = None
            for name, w, fn, _ in modes:
                sec, got = fn(tmp)
                secs[name].append(sec)
                if name == "serial":
                    serial_dir = got
                    serial_bytes = [open(os.path.join(got, f), "rb").read()
                                    for f in sorted(os.listdir(got)) if not f.endswith(".json")]
                else:
                    same[name] &= (got == serial_bytes) if isinstance(got, list) else _same(serial_dir, got)
        print(f"round {rep + 1}/{args.repeat}: " + ", ".join(f"{k} {v[-1]:.2f} s" for k, v in secs.items())
              + f"; load average {_load()}", flush=True)
    med = {k: statistics.median(v) for k, v in secs.items()}
    serial = med["serial"]
    rows = [(name, w, med[name], same[name], note) for name, w, _, note in modes]
    if ups:
        print(f"Dask cluster start (with bipcad imported on the workers), not timed: "
              f"{min(ups):.1f}..{max(ups):.1f} s")
    print(f"\nmedians of {args.repeat} round(s)")
    print(f"{'mode':<14} {'workers':>7} {'seconds':>8} {'min..max':>13} {'frames/s':>9} {'speedup':>8} {'bytes':>6}  note")
    for mode, w, sec, same, note in rows:
        spread = f"{min(secs[mode]):.2f}..{max(secs[mode]):.2f}"
        print(f"{mode:<14} {w:>7} {sec:8.2f} {spread:>13} {len(times) / sec:9.2f} {serial / sec:7.2f}x "
              f"{'same' if same else 'DIFF':>6}  {note}")
    print(f"\nload average after: {_load()}")
    if max(os.getloadavg()[:2]) > len(cpus) - 1:
        print(f"note: other processes kept the machine busy (load average above {len(cpus) - 1} on {len(cpus)} "
              f"cores): the times vary with them, see min..max; the speedups are not the code's alone")
    best2 = [serial / sec for mode, w, sec, _, _ in rows if w == 2 and not mode.startswith("old")]
    if best2:
        print(f"BENCH distributed tori {n}x{m}: serial {len(times) / serial:.2f} frames/s; 2 workers "
              f"{max(best2):.2f}x (goal >= 1.6x where the machine has the cores: this one has {len(cpus)})")
    return 0 if all(same for *_, same, _ in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
