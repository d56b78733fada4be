"""The faces route's inner loops, compiled with numba where it is installed.

:mod:`bipcad.exact.faces.boundary` spends most of a frame on many small convex
problems: the section of one operand (some 20-60 vertices) by one plane, cut to a
box; whether one operand can meet one box. In numpy each becomes a chain of ragged
gathers over millions of entries; here each is a loop over one operand, in cache.
The numpy versions stay (``Planes._sections``, ``Operands.meets``): they are the
reference the tests hold these to, and the engine where numba is missing.

``ENGINE`` picks: ``"numba"`` (the default where numba imports) or ``"numpy"``;
the environment variable ``BIPCAD_KERNELS`` sets the default, :func:`using` sets it
for a block.
"""
from __future__ import annotations

import contextlib
import difflib
import os
import stat
import tempfile
import threading
import warnings

import numpy as np

from bipcad.core.errors import BipcadError

from importlib.util import find_spec

__all__ = ["ENGINES", "engine", "using", "sections", "meeting_pairs", "covered", "KernelWarning"]

ENGINES = ("numba", "numpy")
HAS_NUMBA = find_spec("numba") is not None  # a dependency; without it the numpy loops do the same work, slower
ENGINE = os.environ.get("BIPCAD_KERNELS", "numba" if HAS_NUMBA else "numpy")
_LOOPS = ("_canvas", "_by_angle", "_clip", "_in_sorted", "_may_meet", "_corners_inside", "_sections",
          "_meeting_pairs", "_covered")


def engine() -> str:
    """The engine in use: ``"numba"`` or ``"numpy"`` (``"numpy"`` also where numba is
    asked for but cannot compile the loops: a :class:`KernelWarning` says so, once)."""
    if ENGINE not in ENGINES:
        hint = difflib.get_close_matches(str(ENGINE).lower(), ENGINES, n=1)
        raise BipcadError(f"BIPCAD_KERNELS={ENGINE!r} is not an engine of bipcad's kernels"
                          + (f": did you mean {hint[0]!r}?" if hint else f" (one of {', '.join(ENGINES)})"))
    if ENGINE == "numba" and not HAS_NUMBA:
        raise BipcadError("BIPCAD_KERNELS=numba, but numba is not installed: pip install numba, or set "
                          "BIPCAD_KERNELS=numpy")
    if ENGINE == "numba":
        _compiled()
        if not _READY[0]:  # numba failed (said once, in a warning): the numpy kernels do the work
            return "numpy"
    return ENGINE


@contextlib.contextmanager
def using(name: str):
    """Run a block with the kernels of engine ``name`` (tests compare the two)."""
    global ENGINE
    before, ENGINE = ENGINE, name
    try:
        engine()
        yield
    finally:
        ENGINE = before


class KernelWarning(UserWarning):
    """The compiled kernels are not cached where numba caches (or not compiled at all):
    what bipcad does instead, said once per process."""


_LOCK = threading.Lock()  # the first frames of an edit server's threads compile at once
_READY: list = []  # [True] once compiled, [False] where numba failed (the numpy kernels stand in)


def _compiled():
    """This module's loops, compiled on first use (numba is imported then, not with
    bipcad; compiled once per install, then loaded from numba's cache). Helpers first:
    a compiled loop calls the compiled helpers it finds among the module's globals.
    Once, under a lock: threads that come at once wait for the first (numba refuses
    to compile a loop twice). Where numba fails, the loops stay Python (slow, right)
    and :func:`engine` answers ``"numpy"``."""
    if not _READY:
        with _LOCK:
            if not _READY:
                _READY.append(_compile())
    return globals()


def _compile() -> bool:
    """Compile the loops into the module's globals, cached where numba caches, else in
    a private folder of the temporary folder, else uncached; False (with a warning)
    where numba cannot compile them at all."""
    try:
        import numba
    except Exception as exc:  # an install whose numba does not import (llvmlite mismatch)
        return _without_numba(f"numba does not import ({type(exc).__name__}: {exc})")
    try:
        return _jit_all(numba, cache=True)
    except Exception as exc:  # numba's "cannot cache function ...: no locator available"
        first = f"{type(exc).__name__}: {exc}"
    folder = _private_cache()
    if folder is not None:
        try:
            with _numba_cache_in(folder):
                _jit_all(numba, cache=True)
            _warn(f"numba cannot cache bipcad's kernels where it caches ({first}); caching them in {folder} "
                  f"(set NUMBA_CACHE_DIR to a folder you can write to choose another)")
            return True
        except Exception:
            pass
    try:
        _jit_all(numba, cache=False)
    except Exception as exc:
        return _without_numba(f"numba cannot compile them ({type(exc).__name__}: {exc})")
    _warn(f"numba cannot cache bipcad's kernels ({first}), and no folder of the temporary folder takes the "
          f"cache: compiling them in every run (set NUMBA_CACHE_DIR to a folder you can write)")
    return True


def _jit_all(numba, cache: bool) -> bool:
    """Compile every loop (all or none: the globals change only once all compiled)."""
    where = globals()
    jitted = {name: numba.njit(cache=cache, nogil=True)(where[name]) for name in _LOOPS}
    where.update(jitted)
    return True


def _without_numba(why: str) -> bool:
    _warn(f"{why}; the faces route runs its numpy kernels (slower; BIPCAD_KERNELS=numpy says so without "
          f"this warning)")
    return False


def _warn(text: str) -> None:
    warnings.warn(f"bipcad's compiled kernels: {text}", KernelWarning, stacklevel=2)


def _private_cache() -> str | None:
    """A folder of the temporary folder that only this user can write (made if need be),
    for numba's cache; None where there is none."""
    uid = getattr(os, "getuid", lambda: None)()
    folder = os.path.join(tempfile.gettempdir(), "bipcad-numba" + ("" if uid is None else f"-{uid}"))
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        st = os.lstat(folder)
        if not stat.S_ISDIR(st.st_mode) or (uid is not None and (st.st_uid != uid or st.st_mode & 0o022)):
            return None  # another user's, or one others can write into: numba loads what it finds there
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return None
    return folder


@contextlib.contextmanager
def _numba_cache_in(folder: str):
    """Numba caches the loops decorated in the block in ``folder`` (the locator is chosen,
    and its folder fixed, when a loop is decorated): its settings as they were after."""
    from numba.core import config

    before = config.CACHE_DIR, getattr(config, "CACHE_LOCATOR_CLASSES", None)
    config.CACHE_DIR, config.CACHE_LOCATOR_CLASSES = folder, "UserProvidedCacheLocator"
    try:
        yield
    finally:
        config.CACHE_DIR, config.CACHE_LOCATOR_CLASSES = before


def sections(pg, po, boxes, vertices, vstart, edges, estart, normals, offsets, u, v, band, scale, eps):
    """The polygons operands ``po`` cover in planes ``pg``, on the canvas, cut to
    ``boxes``: see ``Planes._sections``, which this computes the same way.

    Parameters
    ----------
    pg, po : (n,) int
        Each pair's plane and operand.
    boxes : (n, 4) float
        Each pair's box on the canvas (lower, upper corner).
    vertices : (V, 3) float
    vstart, estart : (K + 1,) int
    edges : (E, 2) int
        Into ``vertices``.
    normals, u, v : (G, 3) float
    offsets : (G,) float
    band, scale, eps : float

    Returns
    -------
    points : (M, 2) float
        The polygons' corners, counter-clockwise, one polygon after another.
    start : (p + 1,) int
        Polygon ``i`` is ``points[start[i]:start[i + 1]]`` (each has 3 corners or more).
    """
    args = [np.ascontiguousarray(pg, dtype=np.int64), np.ascontiguousarray(po, dtype=np.int64),
            np.ascontiguousarray(boxes, dtype=float), vertices, vstart, edges, estart, normals, offsets, u, v]
    return _compiled()["_sections"](*args, float(band), float(scale), float(eps))


def _sections(pg, po, boxes, vertices, vstart, edges, estart, normals, offsets, u, v, band, scale, eps):
    n = len(pg)
    cap = 0
    for i in range(n):  # a section has at most one corner per vertex on the plane or edge crossing, 4 more cut
        k = po[i]
        cap += vstart[k + 1] - vstart[k] + estart[k + 1] - estart[k] + 4
    out = np.empty((cap, 2))
    start = np.empty(n + 1, dtype=np.int64)
    start[0] = 0
    npoly = 0
    m = 0
    big, most = 0, 0
    for i in range(n):
        k = po[i]
        big = max(big, vstart[k + 1] - vstart[k] + estart[k + 1] - estart[k] + 4)
        most = max(most, vstart[k + 1] - vstart[k])
    h = np.empty(most)
    ring = np.empty((2 * big + 8, 2))
    tmp = np.empty((2 * big + 8, 2))
    angle = np.empty(big)
    for i in range(n):
        g, k = pg[i], po[i]
        v0, v1 = vstart[k], vstart[k + 1]
        nx, ny, nz, d = normals[g, 0], normals[g, 1], normals[g, 2], offsets[g]
        low, high = np.inf, -np.inf
        for j in range(v0, v1):
            x = vertices[j, 0] * nx + vertices[j, 1] * ny + vertices[j, 2] * nz - d
            h[j - v0] = x
            low, high = min(low, x), max(high, x)
        if not (high > eps and low <= eps):  # inside its plane's inner side, or wholly outside: covers nothing
            continue
        c = 0
        for j in range(v0, v1):
            if abs(h[j - v0]) <= eps:
                tmp[c, 0], tmp[c, 1] = _canvas(vertices[j, 0], vertices[j, 1], vertices[j, 2], g, u, v, band, scale)
                c += 1
        for e in range(estart[k], estart[k + 1]):
            a, b = edges[e, 0], edges[e, 1]
            h0, h1 = h[a - v0], h[b - v0]
            if (h0 < -eps and h1 > eps) or (h1 < -eps and h0 > eps):
                s = h0 / (h0 - h1)
                x = vertices[a, 0] + s * (vertices[b, 0] - vertices[a, 0])
                y = vertices[a, 1] + s * (vertices[b, 1] - vertices[a, 1])
                z = vertices[a, 2] + s * (vertices[b, 2] - vertices[a, 2])
                tmp[c, 0], tmp[c, 1] = _canvas(x, y, z, g, u, v, band, scale)
                c += 1
        if c < 3:
            continue
        c = _by_angle(tmp, c, ring, angle)  # the section of a convex body is convex: its corners by angle
        for axis in range(2):
            for side in range(2):
                c = _clip(ring, c, tmp, axis, side, boxes[i, axis + 2 * side])
        if c < 3:
            continue
        out[m:m + c] = ring[:c]
        m += c
        npoly += 1
        start[npoly] = m
    return out[:m], start[:npoly + 1]


def _canvas(x, y, z, g, u, v, band, scale):
    return ((x * u[g, 0] + y * u[g, 1] + z * u[g, 2]) * scale,
            (x * v[g, 0] + y * v[g, 1] + z * v[g, 2] + g * band) * scale)


def _by_angle(src, c, dst, angle):
    """Sort the ``c`` points of ``src`` by angle about their mean into ``dst`` (insertion
    sort: a section has a few points)."""
    mx, my = 0.0, 0.0
    for j in range(c):
        mx += src[j, 0]
        my += src[j, 1]
    mx, my = mx / c, my / c
    for j in range(c):
        a = np.arctan2(src[j, 1] - my, src[j, 0] - mx)
        q = j
        while q > 0 and angle[q - 1] > a:
            angle[q] = angle[q - 1]
            dst[q, 0], dst[q, 1] = dst[q - 1, 0], dst[q - 1, 1]
            q -= 1
        angle[q] = a
        dst[q, 0], dst[q, 1] = src[j, 0], src[j, 1]
    return c


def _clip(ring, c, tmp, axis, side, bound):
    """Cut the convex polygon ``ring[:c]`` to one side of a box (Sutherland-Hodgman),
    in place; its new corner count."""
    if c == 0:
        return 0
    sign = 1.0 if side == 0 else -1.0
    m = 0
    for j in range(c):
        q = j + 1 if j + 1 < c else 0
        dj = (ring[j, axis] - bound) * sign
        dq = (ring[q, axis] - bound) * sign
        if dj >= 0:
            tmp[m, 0], tmp[m, 1] = ring[j, 0], ring[j, 1]
            m += 1
        if (dj >= 0) != (dq >= 0):
            s = dj / (dj - dq)
            tmp[m, 0] = ring[j, 0] + s * (ring[q, 0] - ring[j, 0])
            tmp[m, 1] = ring[j, 1] + s * (ring[q, 1] - ring[j, 1])
            m += 1
    ring[:m] = tmp[:m]
    return m


def meeting_pairs(lo, hi, lg, corners, live, olo, ohi, normals, offsets, pstart, done_start, done, eps):
    """(region, operand) pairs whose boxes meet, of the ``live`` operands, less those
    ``done`` in the region's plane, and where none of the operand's face planes has
    all of the region's ``corners`` outside: ``Planes.box_pairs``'s candidates.

    Parameters
    ----------
    lo, hi : (L, 3) float
        The regions' boxes.
    lg : (L,) int
        The plane of each.
    corners : (L, 4, 3) float
        Each region's box in its plane, its corners.
    live : (A,) int
        The operands that may cut.
    olo, ohi : (A, 3) float
        Their boxes (grown by ``eps``).
    normals : (P, 3) float
    offsets : (P,) float
    pstart : (K + 1,) int
        Every operand's face planes.
    done_start : (G + 1,) int
    done : (D,) int
        Plane ``g``'s pairs already cut, ``done[done_start[g]:done_start[g + 1]]``, sorted.
    eps : float

    Returns
    -------
    (regions (n,) int, operands (n,) int)
    """
    arrays = [np.ascontiguousarray(a, dtype=t) for a, t in ((lo, float), (hi, float), (lg, np.int64),
                                                             (corners, float), (live, np.int64), (olo, float),
                                                             (ohi, float))]
    return _compiled()["_meeting_pairs"](*arrays, normals, offsets, pstart, np.asarray(done_start, dtype=np.int64),
                          np.asarray(done, dtype=np.int64), float(eps))


def _meeting_pairs(lo, hi, lg, corners, live, olo, ohi, normals, offsets, pstart, done_start, done, eps):
    cap = 1024
    ri = np.empty(cap, dtype=np.int64)
    ro = np.empty(cap, dtype=np.int64)
    n = 0
    for i in range(len(lo)):
        g = lg[i]
        d0, d1 = done_start[g], done_start[g + 1]
        for a in range(len(live)):
            if (lo[i, 0] > ohi[a, 0] or hi[i, 0] < olo[a, 0] or lo[i, 1] > ohi[a, 1] or hi[i, 1] < olo[a, 1]
                    or lo[i, 2] > ohi[a, 2] or hi[i, 2] < olo[a, 2]):
                continue
            k = live[a]
            if _in_sorted(done, d0, d1, k):
                continue
            if not _may_meet(corners, i, normals, offsets, pstart[k], pstart[k + 1], eps):
                continue
            if n == cap:
                cap *= 2
                ri2, ro2 = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
                ri2[:n], ro2[:n] = ri[:n], ro[:n]
                ri, ro = ri2, ro2
            ri[n], ro[n] = i, k
            n += 1
    return ri[:n], ro[:n]


def _in_sorted(values, a, b, x):
    """Whether ``x`` is in ``values[a:b]`` (sorted)."""
    lo, hi = a, b
    while lo < hi:
        mid = (lo + hi) // 2
        if values[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo < b and values[lo] == x


def _may_meet(corners, i, normals, offsets, f0, f1, eps):
    """False where one face plane of ``f0:f1`` has the four ``corners[i]`` all outside."""
    for f in range(f0, f1):
        outside = True
        for q in range(4):
            x = (corners[i, q, 0] * normals[f, 0] + corners[i, q, 1] * normals[f, 1]
                 + corners[i, q, 2] * normals[f, 2] - offsets[f])
            if x <= eps:
                outside = False
                break
        if outside:
            return False
    return True


def covered(points, owner, group, near, vertices, vstart, normals, offsets, pstart, plane_normals, plane_offsets,
            eps):
    """(F,) bool: the triangles ``points`` ((F, 3, 3), of operands ``owner``, in planes
    ``group``) that one of their ``near`` ((F, k)) operands other than their own covers
    whole from outside: every corner inside each of its face planes (``normals``,
    ``offsets``, operand ``q``'s ``pstart[q]:pstart[q + 1]``; no tolerance), and
    some of its vertices more than ``eps`` beyond the triangle's plane
    (``plane_normals``, ``plane_offsets``), some less (``Planes.covered``)."""
    return _compiled()["_covered"](np.ascontiguousarray(points, dtype=float), owner, group, near, vertices, vstart,
                                   normals, offsets, pstart, plane_normals, plane_offsets, float(eps))


def _covered(points, owner, group, near, vertices, vstart, normals, offsets, pstart, plane_normals,
             plane_offsets, eps):
    out = np.zeros(len(points), dtype=np.bool_)
    for f in range(len(points)):
        g = group[f]
        for j in range(near.shape[1]):
            q = near[f, j]
            if q == owner[f] or not _corners_inside(points, f, normals, offsets, pstart[q], pstart[q + 1]):
                continue
            low, high = np.inf, -np.inf
            for i in range(vstart[q], vstart[q + 1]):
                x = (vertices[i, 0] * plane_normals[g, 0] + vertices[i, 1] * plane_normals[g, 1]
                     + vertices[i, 2] * plane_normals[g, 2] - plane_offsets[g])
                low, high = min(low, x), max(high, x)
            if high > eps and low <= eps:
                out[f] = True
                break
    return out


def _corners_inside(points, f, normals, offsets, f0, f1):
    """Whether the three corners of triangle ``f`` lie inside every face plane ``f0:f1``
    (without a tolerance: one that lies a little outside is left to the 2D union)."""
    for q in range(f0, f1):
        for c in range(3):
            if (points[f, c, 0] * normals[q, 0] + points[f, c, 1] * normals[q, 1] + points[f, c, 2] * normals[q, 2]
                    - offsets[q]) > 0.0:
                return False
    return True
