"""Export throughput: bipcad's frame sequence against recomputing the same frames with manifold3d.

Controls: the paper's Fig. 4 (``bipcad.polyhedron.shapes.fig4_primitives``: block, sphere, cone,
half-torus; ``--quick`` uses a coarser tessellation). Frames: ``-t``
(default ``0:1:9``).

* ours: ``bipcad.export.frames.export_frames`` -- the exact solids S(t)
  (ExactBIP: per frame, the convex-piece BIPs evaluated and one manifold3d
  batch union), written as binary STL with the manifest, all or nothing.
  Reported with and without the one-off build (``BIP.build`` +
  ``ExactBIP.build``), serial and with ``--jobs`` processes;
* manifold3d: for every t, ``bipcad.verify.reference.minkowski_manifold(controls,
  w(t))`` (the Minkowski-sum chain, no BIP) and the same STL export, each
  frame in a child process under a wall-clock cap (``--cap``, default 30 s):
  on this machine manifold3d 3.5.5 did not finish the Fig. 4 frame at
  t = 0.25 in 5 minutes. A frame past the cap counts as the cap, so its
  throughput is then an upper bound (printed with "<=");
* the volume of every frame both ways (relative difference), as a check that
  the two computed the same solids;
* the one-off glTF, HTML viewer and keyframe sheet writes.

Run from the repository root::

    .venv/bin/python bench/bench_export.py           # Fig. 4, 9 frames
    .venv/bin/python bench/bench_export.py --quick

Wall-clock times on a shared 2-core machine (the load average is printed).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import sys
import tempfile
import time



def _manifold_frame(controls, weights, path, conn):
    try:
        from bipcad.verify.reference import minkowski_manifold

        start = time.perf_counter()
        mesh = minkowski_manifold(controls, weights)
        with open(path, "wb") as fh:
            fh.write(mesh.export(file_type="stl"))
        conn.send((time.perf_counter() - start, float(mesh.volume), None))
    except BaseException as exc:  # report, do not hang the parent
        conn.send((None, None, f"{type(exc).__name__}: {exc}"))


def manifold_frames(controls, weights, folder, cap):
    """Per frame (seconds or None, volume or None, note)."""
    ctx = mp.get_context("fork")
    out = []
    for i, w in enumerate(weights):
        recv, send = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_manifold_frame, args=(controls, w, os.path.join(folder, f"m_{i:04d}.stl"), send))
        p.start()
        if recv.poll(cap):
            sec, vol, err = recv.recv()
            out.append((sec, vol, err or ""))
        else:
            out.append((None, None, f"did not finish within {cap:g} s"))
        p.join(1)
        if p.is_alive():
            p.kill()
            p.join()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-t", default="0:1:9", help="frames, as for bipcad morph (default 0:1:9)")
    ap.add_argument("--quick", action="store_true", help="a coarser Fig. 4 (12 segments, 4 arch steps)")
    ap.add_argument("--jobs", type=int, default=2, help="processes for the parallel run (default 2)")
    ap.add_argument("--cap", type=float, default=30.0, help="seconds per manifold3d frame (default 30)")
    args = ap.parse_args(argv)

    from importlib.metadata import version

    import bipcad
    from bipcad import BIP
    from bipcad.cli.parser import parse_times
    from bipcad.export.frames import export_frames
    from bipcad.export.gltf import write_glb
    from bipcad.export.sheet import write_sheet
    from bipcad.export.viewer import write_html
    from bipcad.polyhedron.shapes import fig4_primitives  # Fig. 4 from primitives (models/fig4.py is the build123d one)
    from bipcad.exact.exact_bip import ExactBIP

    times = parse_times(args.t)
    controls = fig4_primitives(segments=12, torus_segments=4) if args.quick else fig4_primitives()
    print(f"bipcad {bipcad.__version__}, manifold3d {version('manifold3d')}, "
          f"Python {platform.python_version()}, {os.cpu_count()} CPUs, load average "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"controls: Fig. 4{' (quick)' if args.quick else ''}: "
          + ", ".join(f"{c.name} ({len(c.triangles)} triangles)" for c in controls))
    print(f"frames  : {len(times)} values of t from {times[0]:g} to {times[-1]:g}, binary STL")

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        bip = BIP.build(controls)
        exact = ExactBIP.build(bip.controls, bip.basis)
        build = time.perf_counter() - start
        start = time.perf_counter()
        ours = export_frames(exact, times, os.path.join(tmp, "serial"), progress=False)
        serial = time.perf_counter() - start
        start = time.perf_counter()
        export_frames(exact, times, os.path.join(tmp, "jobs"), progress=False, jobs=args.jobs)
        parallel = time.perf_counter() - start

        mdir = os.path.join(tmp, "manifold")
        os.makedirs(mdir)
        start = time.perf_counter()
        ref = manifold_frames(controls, [f["weights"] for f in ours["frames"]], mdir, args.cap)
        ref_wall = time.perf_counter() - start

        views = {}
        for name, fn, ext in (("glTF", write_glb, "glb"), ("viewer", write_html, "html"),
                              ("sheet", write_sheet, "png")):
            start = time.perf_counter()
            fn(bip, os.path.join(tmp, f"out.{ext}"))
            views[name] = (time.perf_counter() - start, os.path.getsize(os.path.join(tmp, f"out.{ext}")))

    print(f"\n{'t':>7} {'ours vol':>14} {'manifold vol':>14} {'rel.diff':>9} {'manifold s':>10}  note")
    unfinished = 0
    for f, (sec, vol, note) in zip(ours["frames"], ref):
        unfinished += sec is None
        diff = abs(vol - f["volume"]) / abs(f["volume"]) if vol is not None else float("nan")
        print(f"{f['t']:7.4f} {f['volume']:14.8g} {vol if vol is not None else float('nan'):14.8g} {diff:9.1e} "
              f"{sec if sec is not None else float('nan'):10.3f}  {note}")
    ref_total = sum(s if s is not None else args.cap for s, _, _ in ref)
    bound = "<=" if unfinished else ""
    n = len(times)
    print(f"\nbuild once (BIP + ExactBIP): {build:.3f} s")
    print(f"throughput ours, serial      : {n / serial:8.2f} frames/s ({serial:.3f} s for {n} frames; "
          f"{n / (serial + build):.2f} frames/s with the build)")
    print(f"throughput ours, {args.jobs} processes: {n / parallel:8.2f} frames/s ({parallel:.3f} s)")
    print(f"throughput manifold3d        : {bound}{n / ref_total:8.3f} frames/s ({ref_total:.2f} s of frame time, "
          f"{ref_wall:.2f} s wall" + (f"; {unfinished} frame(s) stopped at the {args.cap:g} s cap" if unfinished
                                      else "") + ")")
    print(f"BENCH export fig4{'-quick' if args.quick else ''}: ours {n / serial:.2f} frames/s, "
          f"manifold3d {bound}{n / ref_total:.3f} frames/s, speed-up {'>=' if unfinished else ''}"
          f"{ref_total / serial:.0f}x")
    for name, (sec, size) in views.items():
        print(f"{name:<7}: {sec:.3f} s, {size / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
