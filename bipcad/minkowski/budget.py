"""How much memory a BIP's construction will take, estimated before it is built.

The paper's construction intersects the Gaussian maps of every pair of a span's
controls: pairs of small controls (a box's 12 arcs) are tested all at once, in
arrays of one entry per pair of arcs, beside two (A, A) tables over their A arcs.
Both grow with the square of the controls in a span: 1,030 boxes under one Bezier
curve ask for about 12 GB. They are counted here and a span past
:data:`MAX_BUILD_BYTES` refused, with the fix, before any of it is allocated.
"""
from __future__ import annotations

import numpy as np

from bipcad.core.errors import InvalidParameter
from bipcad.minkowski.crossings import _FEW_PAIRS

__all__ = ["MAX_BUILD_BYTES", "build_bytes", "check_build_size"]

MAX_BUILD_BYTES = 3 << 30
_PER_ARC_PAIR = 120   # bytes per tested pair of arcs (indices, crossings, sides: measured 81 to 116)
_PER_ARC_SQUARED = 16  # the two (A, A) float tables of arc heights


def build_bytes(arcs) -> int:
    """Estimated peak bytes of the pairwise arc tests of one span.

    Parameters
    ----------
    arcs : sequence of int, each control's number of edges (arcs of its Gaussian map)
    """
    e = np.asarray(arcs, dtype=float)
    product = np.triu(e[:, None] * e[None, :], 1)
    few = (product > 0) & (product <= _FEW_PAIRS)
    tested = float(product[few].sum())
    involved = np.flatnonzero(few.any(axis=0) | few.any(axis=1))
    a = float(e[involved].sum())
    return int(_PER_ARC_PAIR * tested + _PER_ARC_SQUARED * a * a)


def check_build_size(controls, spans, limit: int = MAX_BUILD_BYTES) -> None:
    """Refuse, in one line, a basis whose span would need more than ``limit`` bytes to build.

    Parameters
    ----------
    controls : sequence of Polyhedron
    spans : sequence of Span (each with its ``controls``)
    """
    arcs = [len(c.edges) for c in controls]
    for span in spans:
        need = build_bytes([arcs[i] for i in span.controls])
        if need > limit:
            raise InvalidParameter(
                f"{len(span.controls)} controls under one curve: building their BIP would take about "
                f"{need / 2**30:.1f} GB of memory (bipcad stops at {limit / 2**30:.0f} GB); give fewer controls "
                f"or a B-spline basis of lower degree (--basis bspline --degree 3)")
