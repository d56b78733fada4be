"""Rigid motions over time, combined with a morph (the paper's section 7: "the
deformation may be synchronized and combined with rigid body motions").

A :class:`Motion` is keyframes of a translation and a rotation about a pivot,
interpolated as glTF's LINEAR samplers do (translations linearly, rotations by
spherical linear interpolation of unit quaternions), and held before the first
key and after the last. At time ``tau`` a point ``x`` of the part goes to

    R(tau) (x - pivot) + pivot + T(tau)

so the exact frames (:meth:`bipcad.exact.assembly.Assembly.solid`), STEP frames and
the ``.glb`` (node animation beside the morph-target weights) all move the
part the same way.

    from bipcad.core.motion import Motion
    spin = Motion.keyframes([(0.0, (0, 0, 0), 0.0), (1.0, (5, 0, 0), 180.0)], axis=(0, 0, 1), pivot=(1, 0, 0))
    Component(controls, 0.0, 1.0, "wheel", motion=spin)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bipcad.core.errors import InvalidParameter

__all__ = ["Motion", "quaternion", "slerp", "rotation_matrix"]


def quaternion(axis, angle_degrees: float) -> np.ndarray:
    """(4,) float unit quaternion ``(x, y, z, w)`` (glTF's order) of a rotation about ``axis``."""
    a = np.asarray(axis, dtype=float)
    n = float(np.linalg.norm(a))
    if a.shape != (3,) or not np.isfinite(n) or n == 0:
        raise InvalidParameter(f"a rotation axis must be three finite numbers, not all zero; got {axis!r}")
    half = math.radians(float(angle_degrees)) / 2
    return np.r_[a / n * math.sin(half), math.cos(half)]


def slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (no sign flip: keys are stored
    with non-negative dot products, so this is the short way, as a glTF viewer turns)."""
    d = float(np.clip(np.dot(q0, q1), -1.0, 1.0))
    if d > 1 - 1e-12:
        q = (1 - u) * q0 + u * q1
        return q / np.linalg.norm(q)
    theta = math.acos(d)
    s = math.sin(theta)
    return (math.sin((1 - u) * theta) * q0 + math.sin(u * theta) * q1) / s


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) float rotation of a unit quaternion ``(x, y, z, w)``."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@dataclass(frozen=True)
class Motion:
    """Keyframes of a rigid motion.

    Attributes
    ----------
    times : (n,) float
        Increasing, in the time the motion runs over (an assembly's shared ``tau`` in [0, 1]).
    translations : (n, 3) float
    rotations : (n, 4) float
        Unit quaternions ``(x, y, z, w)``, consecutive ones with non-negative dot products.
    pivot : (3,) float
        The point the rotations turn about.
    """

    times: np.ndarray
    translations: np.ndarray
    rotations: np.ndarray
    pivot: np.ndarray

    @classmethod
    def keyframes(cls, keys, axis=(0.0, 0.0, 1.0), pivot=(0.0, 0.0, 0.0)) -> "Motion":
        """A motion from ``(time, (x, y, z), angle)`` keys: the translation at that time
        and the angle (degrees) about ``axis`` (or ``(time, (x, y, z), (axis, angle))`` for
        a key about its own axis)."""
        keys = list(keys)
        if not keys:
            raise InvalidParameter("a motion needs at least one keyframe (time, (x, y, z), angle)")
        times, moves, quats = [], [], []
        for i, key in enumerate(keys):
            try:
                t, move, turn = key
                move = np.asarray(move, dtype=float)
                if isinstance(turn, (tuple, list)) and len(turn) == 2 and np.ndim(turn[0]) == 1:
                    q = quaternion(turn[0], float(turn[1]))
                else:
                    q = quaternion(axis, float(turn))
                t = float(t)
            except InvalidParameter:
                raise
            except (TypeError, ValueError):
                raise InvalidParameter(f"motion keyframe {i} is {key!r}; give (time, (x, y, z), angle in degrees)") \
                    from None
            if move.shape != (3,) or not np.all(np.isfinite(move)) or not math.isfinite(t):
                raise InvalidParameter(f"motion keyframe {i}: time and translation must be finite, got {key!r}")
            if quats and np.dot(quats[-1], q) < 0:
                q = -q  # the same rotation, the short way from the previous key
            times.append(t), moves.append(move), quats.append(q)
        times = np.array(times)
        if np.any(np.diff(times) <= 0):
            raise InvalidParameter(f"motion keyframe times must increase, got {times.tolist()}")
        p = np.asarray(pivot, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InvalidParameter(f"a motion's pivot must be three finite numbers, got {pivot!r}")
        return cls(times, np.array(moves), np.array(quats), p)

    def at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(translation (3,), rotation quaternion (4,)) at ``tau``, held outside the keys."""
        tau = float(tau)
        t = self.times
        if tau <= t[0]:
            return self.translations[0], self.rotations[0]
        if tau >= t[-1]:
            return self.translations[-1], self.rotations[-1]
        k = int(np.searchsorted(t, tau, side="right")) - 1
        u = (tau - t[k]) / (t[k + 1] - t[k])
        move = (1 - u) * self.translations[k] + u * self.translations[k + 1]
        return move, slerp(self.rotations[k], self.rotations[k + 1], u)

    def matrix(self, tau: float) -> np.ndarray:
        """(4, 4) float: ``x -> R (x - pivot) + pivot + T`` at ``tau``."""
        move, q = self.at(tau)
        m = np.eye(4)
        r = rotation_matrix(q)
        m[:3, :3] = r
        m[:3, 3] = self.pivot + move - r @ self.pivot
        return m

    def apply(self, vertices: np.ndarray, tau: float) -> np.ndarray:
        """(V, 3) float: the points moved to where the motion has them at ``tau``."""
        m = self.matrix(tau)
        return np.asarray(vertices, dtype=float) @ m[:3, :3].T + m[:3, 3]
