"""Measures that compare a frame with a reference: volume, Hausdorff distance, support function.

The support function test needs no reference engine at all: for every
direction ``u``, ``h_S(t)(u) = sum_i w_i(t) h_{P_i}(u)`` (docs/design.md, section 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FrameCheck", "hausdorff", "support_error", "fibonacci_directions", "check_frame", "support_deviation",
           "check_frame_sums", "ENGINE_NAMES"]

#: how the reports name each reference engine
ENGINE_NAMES = {"manifold": "manifold3d's minkowski_sum", "openscad": "OpenSCAD's minkowski()"}


def fibonacci_directions(n: int = 500) -> np.ndarray:
    """(n, 3) float: nearly uniform unit vectors (a Fibonacci lattice), deterministic."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + 5 ** 0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _one_sided(points: np.ndarray, mesh) -> float:
    import trimesh

    _, dist, _ = trimesh.proximity.closest_point(mesh, points)
    return float(dist.max()) if len(dist) else 0.0


def hausdorff(a, b, samples: int = 4000, seed: int = 0) -> float:
    """Symmetric Hausdorff distance between two meshes, sampled.

    Each side takes its vertices and ``samples`` random surface points (a fixed
    seed) and measures their exact distance to the other surface.
    """
    import trimesh

    rng = np.random.default_rng(seed)
    pa = np.concatenate([a.vertices, trimesh.sample.sample_surface(a, samples, seed=int(rng.integers(1 << 31)))[0]])
    pb = np.concatenate([b.vertices, trimesh.sample.sample_surface(b, samples, seed=int(rng.integers(1 << 31)))[0]])
    return max(_one_sided(pa, b), _one_sided(pb, a))


def support_error(vertices: np.ndarray, controls, weights, directions: np.ndarray | None = None) -> float:
    """``max_u |h_frame(u) - sum_i w_i h_{P_i}(u)|`` over directions."""
    u = fibonacci_directions() if directions is None else np.asarray(directions, dtype=float)
    expected = sum(float(w) * (u @ np.asarray(c.vertices).T).max(axis=1) for c, w in zip(controls, weights))
    got = (u @ np.asarray(vertices).T).max(axis=1)
    return float(np.abs(got - expected).max())


@dataclass
class FrameCheck:
    """One row of ``bipcad verify``: our frame against a reference."""

    t: float
    volume: float
    reference_volume: float
    relative_volume_error: float
    hausdorff: float
    support_error: float
    diagonal: float
    seconds: float
    reference_seconds: float

    #: the direction ``u`` of the largest support error, and there our frame's support
    #: ``h_frame(u)`` and the expected ``sum_i w_i h_{P_i}(u)`` (:func:`check_frame_sums`)
    worst_direction: tuple | None = None
    support_ours: float | None = None
    support_expected: float | None = None
    #: the reference engine ("manifold", "openscad") and the Hausdorff samples per side
    engine: str = ""
    samples: int = 0

    def passed(self, rel_tol: float | None = None, *, tolerance: float | None = None) -> bool:
        """Whether each measure is within ``rel_tol`` (``tolerance``: its old name)."""
        rel_tol = _rel_tol(rel_tol, tolerance)
        return (self.relative_volume_error <= rel_tol and self.hausdorff <= rel_tol * self.diagonal
                and self.support_error <= rel_tol * self.diagonal)

    # ------------------------------------------------ reports (additions for bipcad.testing)
    def measures(self) -> dict:
        """The three compared measures, each relative (volume: to the reference's volume;
        Hausdorff and support error: to the reference's bounding-box diagonal)."""
        diag = self.diagonal if self.diagonal > 0 else float("nan")
        return {"volume": self.relative_volume_error, "hausdorff": self.hausdorff / diag,
                "support": self.support_error / diag}

    def failures(self, rel_tol: float | None = None, *, tolerance: float | None = None) -> list[str]:
        """The measures past ``rel_tol`` (``volume``, ``hausdorff``, ``support``); a NaN fails.
        ``tolerance`` is ``rel_tol``'s old name."""
        rel_tol = _rel_tol(rel_tol, tolerance)
        return [k for k, v in self.measures().items() if not v <= rel_tol]

    def report(self, rel_tol: float | None = None, *, tolerance: float | None = None) -> str:
        """Our frame against the reference, one line per measure with ``ok`` or ``FAIL``: a
        diff to read in a test's failure or a CI log (``tolerance``: ``rel_tol``'s old name).

        Returns
        -------
        str, several lines
        """
        rel_tol = _rel_tol(rel_tol, tolerance)
        m, bad = self.measures(), set(self.failures(rel_tol))
        engine = ENGINE_NAMES.get(self.engine, self.engine or "the reference")

        fail = f"FAIL (> {rel_tol:g})"

        def mark(key):
            return f"{fail if key in bad else 'ok':<{len(fail)}}"

        what = f"S(t={self.t:g})" if np.isfinite(self.t) else "the frame"
        head = (f"{what} " + ("differs from" if bad else "matches") + f" {engine}" +
                (" beyond" if bad else " within") + f" rel_tol={rel_tol:g}:")
        lines = [head,
                 f"  volume     {mark('volume')}  relative difference {m['volume']:.2e}: ours {self.volume:.10g}, "
                 f"reference {self.reference_volume:.10g}",
                 f"  hausdorff  {mark('hausdorff')}  {m['hausdorff']:.2e} of the diagonal: {self.hausdorff:.3g} of "
                 f"{self.diagonal:.6g} (sampled{f', {self.samples} points a side' if self.samples else ''})"]
        where = ""
        if self.worst_direction is not None:
            u = ", ".join(f"{x:.4f}" for x in self.worst_direction)
            where = (f"; worst in direction ({u}): ours {self.support_ours:.10g}, expected "
                     f"{self.support_expected:.10g}")
        lines.append(f"  support    {mark('support')}  {m['support']:.2e} of the diagonal: {self.support_error:.3g}"
                     f"{where} (h_frame(u) against sum_i w_i h_Pi(u), no engine)")
        return "\n".join(lines)

    def as_dict(self, rel_tol: float | None = None, *, tolerance: float | None = None) -> dict:
        """The row as plain numbers for JSON (NaN and infinities as None); with ``rel_tol``
        (``tolerance``: its old name) also ``passed`` and ``failures``."""
        def num(x):
            return None if x is None or not np.isfinite(x) else float(x)

        m = self.measures()
        out = {"t": num(self.t), "volume": num(self.volume), "reference_volume": num(self.reference_volume),
               "relative_volume_error": num(self.relative_volume_error), "hausdorff": num(self.hausdorff),
               "hausdorff_relative": num(m["hausdorff"]), "support_error": num(self.support_error),
               "support_relative": num(m["support"]),
               "worst_direction": None if self.worst_direction is None else [num(x) for x in self.worst_direction],
               "support_ours": num(self.support_ours), "support_expected": num(self.support_expected),
               "diagonal": num(self.diagonal), "seconds": num(self.seconds),
               "reference_seconds": num(self.reference_seconds), "engine": self.engine, "samples": self.samples}
        rel_tol = _rel_tol(rel_tol, tolerance, required=False)
        if rel_tol is not None:
            out["passed"] = self.passed(rel_tol)
            out["failures"] = self.failures(rel_tol)
        return out


def _rel_tol(rel_tol: float | None, tolerance: float | None, required: bool = True) -> float | None:
    """The relative tolerance given as ``rel_tol`` or by its old keyword ``tolerance`` (not both)."""
    if rel_tol is not None and tolerance is not None:
        raise TypeError("give rel_tol or its old name tolerance, not both")
    value = tolerance if rel_tol is None else rel_tol
    if value is None and required:
        raise TypeError("missing the relative tolerance rel_tol (e.g. row.passed(1e-6))")
    return value


def check_frame(t, ours, reference, controls, weights, seconds=0.0, reference_seconds=0.0,
                samples: int = 4000) -> FrameCheck:
    """Compare our frame mesh with a reference mesh of the same ``S(t)``."""
    diag = float(np.linalg.norm(reference.bounds[1] - reference.bounds[0]))
    rv = float(reference.volume)
    return FrameCheck(float(t), float(ours.volume), rv, abs(float(ours.volume) - rv) / max(abs(rv), 1e-300),
                      hausdorff(ours, reference, samples), support_error(ours.vertices, controls, weights),
                      diag, seconds, reference_seconds)


def support_deviation(vertices: np.ndarray, sums, directions: np.ndarray | None = None):
    """Per direction, the frame's support function less the one ``S(t)`` must have.

    For one Minkowski combination ``h_S(u) = sum_i w_i h_{P_i}(u)``; for a union of
    several (an assembly's parts) the support of the union is the largest of theirs.

    Parameters
    ----------
    vertices : (V, 3) float
        The frame's vertices.
    sums : sequence of (controls, weights)
        The combinations whose union ``S(t)`` is: one pair for a BIP. Controls are
        anything with ``vertices``.
    directions : (D, 3) float, optional
        Unit vectors; by default :func:`fibonacci_directions` (500).

    Returns
    -------
    deviation : (D,) float
        ``h_frame(u) - h_S(u)``, signed (positive: the frame reaches too far).
    directions : (D, 3) float
    got, expected : (D,) float
        ``h_frame(u)`` and ``h_S(u)``.
    """
    u = fibonacci_directions() if directions is None else np.asarray(directions, dtype=float)
    expected = np.full(len(u), -np.inf)
    for controls, weights in sums:
        h = sum(float(w) * (u @ np.asarray(c.vertices, dtype=float).T).max(axis=1)
                for c, w in zip(controls, weights) if w != 0)
        expected = np.maximum(expected, h)
    got = (u @ np.asarray(vertices, dtype=float).T).max(axis=1)
    return got - expected, u, got, expected


def check_frame_sums(t, ours, reference, sums, seconds=0.0, reference_seconds=0.0, samples: int = 4000,
                     engine: str = "") -> FrameCheck:
    """:func:`check_frame` for a frame that is the union of Minkowski combinations (one for
    a BIP, one per part for an assembly), with the direction of the worst support error.

    Parameters
    ----------
    t : float
    ours, reference : trimesh.Trimesh
        Our frame and the reference engine's mesh of the same ``S(t)``.
    sums : sequence of (controls, weights)
        As for :func:`support_deviation`.
    seconds, reference_seconds : float
        How long each side took (reported).
    samples : int
        Surface samples per side for :func:`hausdorff`.
    engine : str
        The reference engine's name, for the reports.

    Returns
    -------
    FrameCheck
    """
    diag = float(np.linalg.norm(reference.bounds[1] - reference.bounds[0]))
    rv = float(reference.volume)
    dev, u, got, expected = support_deviation(ours.vertices, sums)
    k = int(np.argmax(np.abs(dev)))
    return FrameCheck(float(t), float(ours.volume), rv, abs(float(ours.volume) - rv) / max(abs(rv), 1e-300),
                      hausdorff(ours, reference, samples), float(np.abs(dev[k])), diag, seconds, reference_seconds,
                      tuple(float(x) for x in u[k]), float(got[k]), float(expected[k]), engine, samples)
