"""The routes of :meth:`bipcad.exact.exact_bip.ExactBIP.build` that need no convex
pieces for their frames: extrusions along one axis (:mod:`bipcad.exact.extrusion`),
one non-convex control among convex ones (:mod:`bipcad.exact.convolution.one_part`) and two
non-convex controls (:mod:`bipcad.exact.convolution.two_parts`). Each returns
an ExactBIP whose convex BIPs wait for first use, or None where it does not apply."""
from __future__ import annotations

import time

import numpy as np

from bipcad.core.bases import resolve_basis
from bipcad.core.errors import BipcadError
from bipcad.exact.build_steps import whole_of
from bipcad.exact.convolution.one_part import Convolution
from bipcad.decompose.convex import convex_pieces
from bipcad.exact.extrusion import Extrusion
from bipcad.exact.convolution.two_parts import PairConvolution

__all__ = ["without_pieces", "extruded", "convolved", "paired", "MAX_MEAN_NEAR"]

# The convolution's operands hold a triangle and the vertices of the convex controls' sum
# near its normals: with a box, at most 8 and frames 3-10x faster than manifold3d's
# (bench/bench_real.py); with the paper's Fig. 4 (a sphere, a cone and a block: 97 a
# triangle of the half-torus) its frames took 1.7-4.8 s where the 16 convex pieces' union
# took 0.2-0.5 s. Past this mean, the convex pieces' route where the part cuts into at
# most TRIAL_PIECES (found by cuts that stop there: Fig. 4's half-torus 16 in 0.3 s;
# printed parts stop in 1-2 s, where their whole decomposition took 10-50 s).
MAX_MEAN_NEAR = 40.0
TRIAL_PIECES = 64


def extruded(cls, controls, start: float, options: dict) -> "ExactBIP | None":
    """An ExactBIP whose frames are the extrusion of the sections' 2D sum, its convex
    BIPs built on first use; None unless every control is a Polyhedron (a mesh, a
    file), one is not convex, and all are extrusions along one axis."""
    if any(isinstance(c, (list, tuple)) for c in controls):
        return None
    polys = controls  # Polyhedra (loaded)
    if all(p.is_convex for p in polys):
        return None
    extrusion = Extrusion.of(polys)
    if extrusion is None:
        return None
    parts = [len(q) for q in extrusion.parts]
    n = int(np.prod([float(k) for k in parts]))
    # the work a frame does: the sections' convex parts and their 2D sums
    estimate = {"pieces": parts, "combinations": n, "kept": n, "faces": 0, "bytes": 0, "plateaus": 0,
                "decompose_seconds": time.perf_counter() - start, "extrusion": True}
    basis = resolve_basis(options["basis"], options["degree"], options["knots"])
    exact = cls(None, None, None, basis, time.perf_counter() - start, [whole_of(p) for p in polys],
                estimate=estimate, controls=polys, extrusion=extrusion)
    exact._controls = polys
    exact._pending = dict(options, controls=polys)
    return exact

def convolved(cls, controls, start: float, options: dict) -> "ExactBIP | None":
    """An ExactBIP whose frames come from the operands of the one non-convex
    control's triangles (:mod:`bipcad.exact.convolution.one_part`), its convex BIPs built on
    first use; None unless every control is a Polyhedron and exactly one is not convex."""
    if any(isinstance(c, (list, tuple)) for c in controls):
        return None
    a = Convolution.applies(controls)
    if a is None:
        return paired(cls, controls, start, options)
    basis = resolve_basis(options["basis"], options["degree"], options["knots"])
    conv = Convolution(controls, a, basis, options["tolerance"])
    if conv.mean_near() > MAX_MEAN_NEAR and _few_pieces(controls[a]):
        return None
    conv.prepare()  # every span's operands now: frames then cost their union alone
    n = len(controls[a].triangles)
    estimate = {"pieces": [n if i == a else 1 for i in range(len(controls))], "combinations": n, "kept": n,
                "faces": 0, "bytes": 0, "plateaus": 0, "decompose_seconds": 0.0, "convolution": True,
                "operands": n}
    exact = cls(None, None, None, basis, time.perf_counter() - start, [whole_of(p) for p in controls],
                estimate=estimate, controls=controls, convolution=conv)
    exact._controls = controls
    exact._pending = dict(options, controls=controls)
    return exact


def paired(cls, controls, start: float, options: dict) -> "ExactBIP | None":
    """An ExactBIP whose frames come from the reduced convolution of two non-convex
    controls (:mod:`bipcad.exact.convolution.two_parts`), its convex BIPs built on first use;
    None unless there are two controls, neither convex nor cut into at most
    :data:`TRIAL_PIECES` pieces. Where one cuts into few, its pieces' combinations with
    the other's stay few enough, and their frames are faster than the operands' union
    (two 8 x 6 tori from faces in 9-13 ms, the union of their 1,253 operands 1-2 s)."""
    if not PairConvolution.applies(controls) or any(_few_pieces(c) for c in controls):
        return None
    basis = resolve_basis(options["basis"], options["degree"], options["knots"])
    pair = PairConvolution(controls, basis, options["tolerance"])
    if not pair.prepare():
        return None
    n = pair.counts["operands"]
    estimate = {"pieces": [len(c.triangles) for c in controls], "combinations": n, "kept": n, "faces": 0,
                "bytes": 0, "plateaus": 0, "decompose_seconds": 0.0, "pairs": True, "operands": n}
    exact = cls(None, None, None, basis, time.perf_counter() - start, [whole_of(p) for p in controls],
                estimate=estimate, controls=controls, convolution=pair)
    exact._controls = controls
    exact._pending = dict(options, controls=controls)
    return exact


def _few_pieces(poly) -> bool:
    """Whether ``poly`` cuts into at most :data:`TRIAL_PIECES` convex pieces (the cuts
    stop past that; a decomposition that fails for another reason is not few either)."""
    try:
        convex_pieces(poly, max_pieces=TRIAL_PIECES, star=False)
    except BipcadError:
        return False
    return True


def without_pieces(cls, controls, start: float, options: dict, extrusions: bool, convolution: bool):
    """The first route that applies and is asked for (an extrusion, then the convolution),
    or None: the convex pieces' route."""
    out = extruded(cls, controls, start, options) if extrusions else None
    if out is None and convolution:
        out = convolved(cls, controls, start, options)
    return out
