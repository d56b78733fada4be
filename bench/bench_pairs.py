"""Two non-convex parts: the size of each candidate route, measured on real parts (issue 29).

A frame of ``w_a A + w_b B`` with both parts non-convex has no route of its own yet
(the convex pieces' combinations are refused or run for minutes). Before one is
chosen, this prints what each candidate would have to build, per pair of public parts
(tests/data/SOURCES):

- **pieces**: the convex pieces of each part and the seconds their decomposition
  takes (``--pieces``: slow), and the combinations ``n_a x n_b``;
- **triangle pairs, caps**: the pairs of triangles whose caps of normals meet (the
  filter the one-part convolution uses against a convex tool);
- **reduced convolution** (Behar & Lien 2011; the paper's AGREL candidates), feature
  by feature: a triangle of one part with a vertex of the other locally extreme at its
  normal (FV, VF), and a convex edge of each whose arcs of normals cross (EE); how many
  of the FV and VF lie on two parallel flat faces (one face of the sum each), those
  pairs of faces, and the triangle pairs the features imply (each an operand);
- ``--peer``: manifold3d's ``minkowski_sum`` of the pair at equal weights (minutes);
- ``--route``: the route built on it (:mod:`bipcad.exact.convolution.two_parts`): its
  operands, build, each frame (each tries faces at its own t) and how it was made,
  its volume against manifold3d's where ``--peer`` is given too, the ratio, and the
  process's peak memory.

    .venv/bin/python bench/bench_pairs.py
    .venv/bin/python bench/bench_pairs.py --pair plate_holes+idler_riser --pieces --peer
    .venv/bin/python bench/bench_pairs.py --route --peer --pair example016+havocglass
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from bipcad.exact.convolution.pair_features import PARALLEL, Side, edge_edge, face_vertex  # noqa: E402 (after the path)
DATA = os.path.join(ROOT, "tests", "data", "meshes")
PARTS = {
    "plate_holes": "trimesh/plate_holes.STL",
    "idler_riser": "trimesh/idler_riser.STL",
    "angle_block": "trimesh/angle_block.STL",
    "b3d-pillow-block": "build123d/pillow_block.stl",
    "b3d-j-hook": "build123d/pegboard_j_hook.stl",
    "b3d-key-cap": "build123d/key_cap.stl",
    "cq-countersunk": "cadquery/Ex019_Counter_Sunk_Holes.stl",
    "cq-enclosure": "cadquery/cq_parametric_enclosure.stl",
    "example016": "openscad/example016.stl",
    "havocglass": "manifold/Havocglass8_left.obj",
    "xyz-cube": "trimesh/20mm-xyz-cube.stl",
}
PAIRS = ["plate_holes+idler_riser", "angle_block+plate_holes", "b3d-pillow-block+b3d-j-hook",
         "cq-countersunk+b3d-key-cap", "example016+havocglass", "xyz-cube+example016", "havocglass+xyz-cube"]
FRACTIONS = (0.5, 0.3, 0.7)  # the frames --route times, in this order


def _triangles_of(side, v: int) -> np.ndarray:
    return side.tri_of[side.tri_start[v]:side.tri_start[v + 1]]


def on_parallel(fv: np.ndarray, a, b) -> np.ndarray:
    """(k,) bool: FV pairs whose vertex lies on a triangle of ``b`` parallel to the triangle of ``a``."""
    out = np.zeros(len(fv), dtype=bool)
    for i, (f, v) in enumerate(fv):
        out[i] = bool(np.any(b.n[_triangles_of(b, v)] @ a.n[f] > PARALLEL))
    return out


def cap_pairs(a, b) -> int:
    """Triangle pairs whose caps (every normal round the triangle's corners) meet."""
    from bipcad.core.bases import resolve_basis
    from bipcad.exact.convolution.one_part import Convolution
    from bipcad import shapes

    caps = []
    for f in (a, b):
        box = shapes.box((1.0, 1.0, 1.0))
        caps.append(Convolution([f.poly, box], 0, resolve_basis("bezier"))._cap)
    (c1, r1), (c2, r2) = caps
    total = 0
    for s in range(0, len(c1), 1024):
        total += int((np.arccos(np.clip(c1[s:s + 1024] @ c2.T, -1, 1)) <= r1[s:s + 1024, None] + r2[None] + 1e-9).sum())
    return total


def implied_pairs(fv, vf, ee, a, b) -> int:
    """The (triangle of a, triangle of b) pairs the features imply: each an operand."""
    pairs = set()
    for f, v in fv:
        pairs.update((int(f), int(g)) for g in _triangles_of(b, v))
    for g, u in vf:
        pairs.update((int(f), int(g)) for f in _triangles_of(a, u))
    for ea, eb in ee:
        pairs.update((int(f), int(g)) for f in (a.t1[ea], a.t2[ea]) for g in (b.t1[eb], b.t2[eb]))
    return len(pairs)


def measure(name: str, pieces: bool, peer: bool) -> dict:
    from bipcad import Polyhedron

    pa, pb = (Polyhedron.load(os.path.join(DATA, PARTS[p])) for p in name.split("+"))
    a, b = Side(pa), Side(pb)
    start = time.perf_counter()
    fv, vf, ee = face_vertex(a, b), face_vertex(b, a), edge_edge(a, b)
    par_fv, par_vf = on_parallel(fv, a, b), on_parallel(vf, b, a)
    faces = {(int(pa.triangle_faces[f]), int(pb.triangle_faces[g])) for f, v in fv[par_fv] for g in _triangles_of(b, v)
             if b.n[g] @ a.n[f] > PARALLEL}
    row = {"pair": name, "triangles": f"{len(pa.triangles)}x{len(pb.triangles)}",
           "cap_pairs": cap_pairs(a, b), "all_pairs": len(pa.triangles) * len(pb.triangles),
           "FV": len(fv), "VF": len(vf), "EE": len(ee), "FV_VF_parallel": int(par_fv.sum() + par_vf.sum()),
           "parallel_faces": len(faces), "operands": implied_pairs(fv, vf, ee, a, b)}
    row["count_s"] = time.perf_counter() - start
    if pieces:
        from bipcad.decompose.convex import convex_pieces

        for key, poly in (("a", pa), ("b", pb)):
            start = time.perf_counter()
            row[f"pieces_{key}"] = len(convex_pieces(poly))
            row[f"decompose_{key}_s"] = time.perf_counter() - start
    if peer:
        from bipcad.verify.reference import minkowski_manifold

        start = time.perf_counter()
        minkowski_manifold([pa, pb], np.array([0.5, 0.5]))
        row["manifold3d_s"] = time.perf_counter() - start
    return row


def route(name: str, peer: bool) -> dict:
    """The two parts' route on the pair (the second part moved off the first), frame by
    frame, with manifold3d's sum of the same frame where ``peer``."""
    import resource

    import trimesh

    from bipcad import Polyhedron
    from bipcad.core.bases import resolve_basis
    from bipcad.exact.convolution.two_parts import PairConvolution
    from bipcad.verify.reference import minkowski_manifold

    pa, pb = (Polyhedron.load(os.path.join(DATA, PARTS[p])) for p in name.split("+"))
    pb = pb.translated(np.array([3.0, 1.0, 2.0]))
    pair = PairConvolution([pa, pb], resolve_basis("bezier"))
    start = time.perf_counter()
    pair.prepare()
    row = {"pair": name, "operands": pair.counts["operands"], "build_s": time.perf_counter() - start}
    for t in FRACTIONS:
        w = np.array([1 - t, t])
        start = time.perf_counter()
        frame = pair.frame_arrays(w)
        row[f"t{t}_s"] = time.perf_counter() - start
        row[f"t{t}_route"] = frame.method
        if peer:
            start = time.perf_counter()
            ref = minkowski_manifold([pa, pb], w)
            row[f"t{t}_manifold3d_s"] = time.perf_counter() - start
            row[f"t{t}_ratio"] = row[f"t{t}_manifold3d_s"] / row[f"t{t}_s"]
            vol = trimesh.Trimesh(frame.vertices, frame.triangles, process=False).volume
            row[f"t{t}_volume_rel"] = f"{abs(vol - ref.volume) / abs(ref.volume):.1e}"
    row["peak_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pair", choices=PAIRS)
    ap.add_argument("--pieces", action="store_true", help="decompose each part too (slow)")
    ap.add_argument("--peer", action="store_true", help="manifold3d's minkowski_sum of the pair (minutes)")
    ap.add_argument("--route", action="store_true", help="the two parts' route, frame by frame")
    args = ap.parse_args()
    for name in [args.pair] if args.pair else PAIRS:
        row = route(name, args.peer) if args.route else measure(name, args.pieces, args.peer)
        parts = [f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()]
        print("  ".join(parts), flush=True)


if __name__ == "__main__":
    main()
