"""Measures that compare a frame with a reference: volume, Hausdorff distance, support function.

The support function test needs no reference engine at all: for every
direction ``u``, ``h_S(t)(u) = sum_i w_i(t) h_{P_i}(u)`` (DESIGN section 1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FrameCheck", "hausdorff", "support_error", "fibonacci_directions", "check_frame"]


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

    def passed(self, tolerance: float) -> bool:
        return (self.relative_volume_error <= tolerance and self.hausdorff <= tolerance * self.diagonal
                and self.support_error <= tolerance * self.diagonal)


def check_frame(t, ours, reference, controls, weights, seconds=0.0, reference_seconds=0.0,
                samples: int = 4000) -> FrameCheck:
    """Compare our frame mesh with a reference mesh of the same ``S(t)``."""
    diag = float(np.linalg.norm(reference.bounds[1] - reference.bounds[0]))
    rv = float(reference.volume)
    return FrameCheck(float(t), float(ours.volume), rv, abs(float(ours.volume) - rv) / max(abs(rv), 1e-300),
                      hausdorff(ours, reference, samples), support_error(ours.vertices, controls, weights),
                      diag, seconds, reference_seconds)
