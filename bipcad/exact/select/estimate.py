"""What an exact build will do, before it does it: convex pieces, combinations, faces
and memory of the convex BIPs, in numbers and in words (the log, the progress bar,
and the refusal past ``max_combinations``)."""
from __future__ import annotations

import numpy as np

__all__ = ["BYTES_PER_FACE", "faces_estimate", "describe", "too_many"]

BYTES_PER_FACE = 600  # measured: structure, points and triangles of a convex BIP, per face


def faces_estimate(pieces, combos, full) -> int:
    """Faces of the convex BIPs to build: per combination the pieces' faces and, per
    pair of controls, about the geometric mean of their edges (arc crossings)."""
    f = [np.array([len(p.face_normals) for p in ps], dtype=float) for ps in pieces]
    e = [np.array([len(p.edges) for p in ps], dtype=float) for ps in pieces]
    if combos is None or len(combos) == 0:
        per = sum(x.mean() for x in f) + sum(np.sqrt(e[a].mean() * e[b].mean())
                                            for a in range(len(e)) for b in range(a + 1, len(e)))
        return int(per * (full if combos is None else 0))
    c = np.asarray(combos)
    per = sum(f[k][c[:, k]] for k in range(len(f)))
    for a in range(len(e)):
        for b in range(a + 1, len(e)):
            per = per + np.sqrt(e[a][c[:, a]] * e[b][c[:, b]])
    return int(per.sum())


def describe(est) -> str:
    """The estimate in words, as the log and the progress bar print it."""
    pcs = " x ".join(str(p) for p in est["pieces"])
    return (f"{pcs} convex pieces, {est['combinations']:,} combinations, {est['kept']:,} to build "
            f"(~{est['faces']:,} faces, ~{est['bytes'] / 2 ** 20:,.0f} MiB)")


def too_many(counts, full, kept, faces, limit, bound: str = "") -> str:
    """The refusal of a build past ``max_combinations``, with the estimate and the ways out."""
    pcs = " x ".join(str(c) for c in counts)
    return (f"S(t) would need {bound}{kept:,} convex BIPs ({pcs} convex pieces, {full:,} combinations; about "
            f"{faces:,} faces, {faces * BYTES_PER_FACE / 2 ** 30:.1f} GiB), more than max_combinations="
            f"{limit:,}; pass a larger max_combinations (or None), coarser controls, or a decomposition of "
            f"your own with fewer pieces")
