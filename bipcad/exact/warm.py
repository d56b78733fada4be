"""The compiled kernels made ready before a user's first exact frame needs them.

numba compiles :mod:`bipcad.exact.faces.kernels` on first use (about 20-30 s on this 2-core
machine, once per install: numba caches the result) and loads them from its cache in
each new process (a few tenths of a second). :func:`warm_kernels` builds one tiny exact
frame through the faces route, which compiles and caches every loop with the argument
types real frames give them: ``make`` runs it after installing, and ``bipcad edit``
runs it in the background while the page loads, so no frame waits for a compile.
"""
from __future__ import annotations

import threading

__all__ = ["warm_kernels", "warm_in_background"]


def warm_kernels() -> str:
    """Compile (or load from numba's cache) the faces route's kernels by building one
    small frame of a non-convex control with a convex one; the engine that ran it."""
    from bipcad.exact.faces import kernels
    from bipcad.exact.exact_bip import ExactBIP
    from bipcad.polyhedron import shapes

    if kernels.engine() != "numba":
        return kernels.engine()
    exact = ExactBIP.build([shapes.l_prism(2.0, 1.0, 1.0, center=(1, 2, 3)), shapes.octahedron(0.5)],
                           extrusions=False)
    exact.solid_arrays(0.5)
    return kernels.engine()


def warm_in_background() -> threading.Thread:
    """:func:`warm_kernels` in a daemon thread (the kernels' first use is under a lock:
    a frame that comes meanwhile waits for it, never compiles twice)."""
    thread = threading.Thread(target=_quiet_warm, name="bipcad-warm-kernels", daemon=True)
    thread.start()
    return thread


def _quiet_warm() -> None:
    try:
        warm_kernels()
    except Exception:  # a warm-up only: the frame that needs the kernels reports any failure itself
        pass
