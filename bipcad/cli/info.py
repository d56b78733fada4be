"""``bipcad info FILE``: what a mesh file, a saved BIP or a model file holds."""
from __future__ import annotations

import numpy as np

from bipcad.cli.modelfile import is_model, load_assembly, load_model, read_model
from bipcad.cli.wording import describe_kind

__all__ = ["cmd_info"]


def cmd_info(args) -> int:
    """``bipcad info``: a few lines describing ``args.file``.

    Parameters
    ----------
    args : argparse.Namespace
        ``file`` (a mesh file, a ``.bip`` or a model file), ``union_bodies``, ``precision``.

    Returns
    -------
    int : the exit status, 0
    """
    path = args.file
    if path.endswith((".bip", ".npz")):
        return _info_bip(path)
    if is_model(path):
        return _info_model(path)
    return _info_polyhedron(path, args.union_bodies, args.precision)


def _info_bip(path: str) -> int:
    """``bipcad info saved.bip``: its basis, controls and spans."""
    from bipcad.minkowski.bip import BIP, PiecewiseBIP

    bip = BIP.load(path)
    print(f"{path}: saved BIP")
    print(f"  basis     : {bip.basis!r}")
    print(f"  controls  : {len(bip.controls)} ({', '.join(c.name or '?' for c in bip.controls)})")
    pieces = bip.pieces if isinstance(bip, PiecewiseBIP) else [bip]
    for p in pieces:
        print(f"  span [{p.span.start:g}, {p.span.stop:g}] over controls {list(p.span.controls)}: "
              f"{p.n_vertices} vertices, {p.n_faces} faces, {'closed' if p.structure.closed else 'open'}")
    print(f"  kind      : {describe_kind(bip)}")
    return 0


def _info_polyhedron(path: str, union_bodies: bool, precision) -> int:
    """``bipcad info part.stl``: the polyhedron's counts, measures and tolerance."""
    from bipcad.polyhedron.base import Polyhedron

    p = Polyhedron.load(path, union_bodies=union_bodies, precision=precision)
    lo, hi = p.bounds
    holes = int(sum(len(f.holes) for f in p.faces))
    print(f"{path}: polyhedron")
    print(f"  vertices  : {len(p.vertices)}")
    print(f"  edges     : {len(p.edges)}")
    print(f"  faces     : {len(p.faces)} planar faces ({len(p.triangles)} triangles, {holes} hole loops)")
    print(f"  volume    : {p.volume:.6g}")
    print(f"  area      : {p.area:.6g}")
    print(f"  bounds    : {np.round(lo, 6).tolist()} .. {np.round(hi, 6).tolist()}")
    print(f"  convex    : {'yes' if p.is_convex else 'no'}")
    print(f"  tolerance : {p.tolerance.linear(p.vertices):.3g} (faces are planar and loops straight within it"
          f"{'; 32-bit data' if p.tolerance.absolute else ''})")
    return 0


def _info_model(path: str) -> int:
    """``bipcad info models/fig4.py``: the model's controls (or parts) as tessellated."""
    model = read_model(path)
    if model.kind == "assembly":
        assembly = load_assembly(model)
        print(f"{path}: an assembly of {assembly.n_components} parts, built in "
              f"{assembly.build_seconds:.3f} s")
        width = max(len(n) for n in assembly.names)
        for name, comp, bip in zip(assembly.names, assembly.components, assembly.bips):
            print(f"  {name:<{width}}: t runs over [{comp.start:g}, {comp.end:g}] of the shared time; "
                  f"{len(bip.controls)} controls ({', '.join(c.name for c in bip.controls)}); "
                  f"{bip.n_faces} faces, {'exact' if bip.exact else 'AGREL surface'}")
        return 0
    controls = load_model(model)
    print(f"{path}: {len(controls)} controls, tessellated at {model.tessellation}")
    width = max(len(c.name or "") for c in controls)
    for i, c in enumerate(controls):
        print(f"  {i}: {c.name:<{width}} {len(c.faces):>6} faces, volume {c.volume:.6g}, "
              f"{'convex' if c.is_convex else 'not convex'}")
    return 0
