"""Shared by the exporters: flat-shaded corner arrays, the weight curves as
Hermite keyframes, and the default camera.

Any :class:`~bipcad.core.bases.Basis` works: weights that are polynomials of
the degree ``basis.degree_on(span)`` gives are fitted exactly (a Chebyshev
series), and a basis whose ``degree_on`` is None (weights that are not
polynomials) is sampled into keys within ``fit_error``.

Flat shading: the BIP's face normals never change (paper section 2), so every
face gets its own copies of its loop's vertices ("corners") carrying that
face's normal; the morph data (one referenced control point per corner and
active control) is duplicated with them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as C

from bipcad.core.errors import InvalidParameter

__all__ = ["has_parts", "pieces_of", "domain_of", "piece_degree", "FlatPiece", "flat_piece", "WeightKeys",
           "weight_keys", "sampled_keys", "hermite", "SampledWeightsWarning", "Camera", "default_camera", "look_at",
           "perspective"]


class SampledWeightsWarning(UserWarning):
    """The weight curves are not piecewise cubic, so the animation samples them."""


def has_parts(morph) -> bool:
    """A morph of parts on one clock (an :class:`~bipcad.exact.assembly.Assembly`):
    each part has its own ``t``, ``local_times(tau)``."""
    return callable(getattr(morph, "local_times", None))


def pieces_of(bip) -> list:
    """The polynomial pieces of a BIP: ``[bip]``, or a PiecewiseBIP's ``pieces``."""
    if hasattr(bip, "structure") and hasattr(bip, "points"):
        return [bip]
    pieces = getattr(bip, "pieces", None)
    if pieces and all(hasattr(p, "structure") and hasattr(p, "points") for p in pieces):
        return list(pieces)
    # an ExactBIP's frames are unions, with no fixed faces to animate on the GPU
    raise InvalidParameter(f"expected a BIP or PiecewiseBIP (whose fixed faces the animation moves), got "
                           f"{type(bip).__name__}; for the exact solids write frames (export_frames) or a sheet, "
                           f"and animate the BIP of the same controls: bipcad.BIP.build(controls)")


def domain_of(bip) -> tuple[float, float]:
    """(start, stop): the parameter interval of a BIP or PiecewiseBIP, from its first span to its last."""
    p = pieces_of(bip)
    return float(p[0].span.start), float(p[-1].span.stop)


def piece_degree(piece) -> int | None:
    """Polynomial degree of the weight curves on one piece: ``basis.degree_on(span)``
    (:class:`~bipcad.core.bases.Basis`), None when they are not polynomials."""
    d = piece.basis.degree_on(piece.span)
    return None if d is None else int(d)


@dataclass
class FlatPiece:
    """One piece's arrays with vertices unshared per face.

    Attributes
    ----------
    points : (K, L, 3) float
        For each active control and corner, the referenced control point.
    normals : (L, 3) float
        The constant normal of each corner's face.
    triangles : (T, 3) int
        Fan triangles of the face loops, as corner indices.
    face : (L,) int
        The BIP face of each corner.
    """

    points: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    face: np.ndarray

    def positions(self, weights) -> np.ndarray:
        """(L, 3): ``sum_k w_k points[k]``."""
        return np.einsum("k,klj->lj", np.asarray(weights, dtype=float), self.points)


def flat_piece(piece) -> FlatPiece:
    """One piece's :class:`FlatPiece`: its face loops' corners, each with its face's normal,
    and fan triangles of the loops."""
    s = piece.structure
    size = np.diff(s.offsets)
    corner_face = np.repeat(np.arange(len(size)), size)
    points = piece.points[:, s.loops]  # (K, L, 3)
    normals = s.normals[corner_face]
    n_tri = np.maximum(size - 2, 0)
    face = np.repeat(np.arange(len(size)), n_tri)
    k = np.arange(len(face)) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    base = s.offsets[face]
    tri = np.stack([base, base + k + 1, base + k + 2], axis=1).astype(np.int64)
    return FlatPiece(points, normals, tri, corner_face)


# ------------------------------------------------------------------ weights
def _chebyshev_fit(piece):
    """Chebyshev series of the active weights on the piece's span (exact: they
    are polynomials of degree ``piece_degree``); checked at other points."""
    a, b = float(piece.span.start), float(piece.span.stop)
    d = piece_degree(piece)
    m = d + 5
    # Chebyshev points of the first kind: inside the open span, away from knots
    x = np.cos((2 * np.arange(m) + 1) * np.pi / (2 * m))
    t = a + (b - a) * (x + 1) / 2
    coef = C.chebfit(x, piece.weights(t), d)  # (d + 1, K)
    check = np.linspace(-0.999, 0.999, 7)
    err = np.abs(C.chebval(check, coef).T - piece.weights(a + (b - a) * (check + 1) / 2)).max()
    if err > 1e-9:
        raise InvalidParameter(f"the weights on [{a:g}, {b:g}] are not polynomials of degree {d} "
                               f"(fit error {err:.1e}); cannot export this basis")
    return a, b, coef


def _series(a, b, coef, t, derivative=False):
    x = 2 * (np.asarray(t, dtype=float) - a) / (b - a) - 1
    if derivative:
        return C.chebval(x, C.chebder(coef)).T * (2 / (b - a))
    return C.chebval(x, coef).T


@dataclass
class WeightKeys:
    """Hermite keyframes of one piece's active weights, in the parameter ``t``.

    Attributes
    ----------
    times : (N,) float
    values : (N, K) float
    slopes : (N, K) float
        ``dw/dt`` at each key (in- and out-tangent alike: the curves are smooth
        inside a piece).
    exact : bool
        True when the cubic Hermite curve through the keys *is* the weight
        curve (degree <= 3); otherwise it is sampled, within ``max_error``.
    max_error : float
        Largest difference found between the Hermite curve and the weights.
    """

    times: np.ndarray
    values: np.ndarray
    slopes: np.ndarray
    exact: bool
    max_error: float


def hermite(times, values, slopes, t) -> np.ndarray:
    """Evaluate the cubic Hermite spline of keys (``slopes`` per unit of ``times``) at ``t``: (T, K)."""
    times = np.asarray(times, dtype=float)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    h = times[i + 1] - times[i]
    s = ((t - times[i]) / h)[:, None]
    h = h[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * values[i] + (s3 - 2 * s2 + s) * h * slopes[i]
            + (-2 * s3 + 3 * s2) * values[i + 1] + (s3 - s2) * h * slopes[i + 1])


def weight_keys(piece, fit_error: float = 1e-6, max_keys: int = 2049) -> WeightKeys:
    """Keyframes whose cubic Hermite interpolation gives the piece's weights.

    Degree <= 3: the two ends of the span, exact. Higher degrees: uniform keys,
    doubled until the Hermite curve is within ``fit_error`` of the weights (or
    ``max_keys`` is reached). Weights that are not polynomials (``degree_on``
    None): :func:`sampled_keys`.
    """
    d = piece_degree(piece)
    if d is None:
        return sampled_keys(piece, fit_error, max_keys)
    a, b, coef = _chebyshev_fit(piece)
    n = 2 if d <= 3 else max(3, d)
    while True:
        times = np.linspace(a, b, n)
        values = _series(a, b, coef, times)
        slopes = _series(a, b, coef, times, derivative=True)
        for arr in (values, slopes):  # round-off of the fit: 0 and whole numbers stored as such
            near = np.round(arr)
            arr[np.abs(arr - near) < 1e-12] = near[np.abs(arr - near) < 1e-12]
        dense = np.linspace(a, b, 16 * (n - 1) + 1)
        err = float(np.abs(hermite(times, values, slopes, dense) - _series(a, b, coef, dense)).max())
        if d <= 3 or err <= fit_error or n >= max_keys:
            return WeightKeys(times, values, slopes, d <= 3, err)
        n = 2 * n - 1


def _slopes(piece, times: np.ndarray) -> np.ndarray:
    """(N, K): ``dw/dt`` at ``times`` by second-order differences that stay inside the span
    (central inside, one-sided at its ends, where the weights may have a kink)."""
    a, b = float(piece.span.start), float(piece.span.stop)
    h = 1e-6 * (b - a)
    at = np.clip(times, a + h, b - h)  # the stencil's centre, moved in by h at either end
    left, mid, right = piece.weights(at - h), piece.weights(at), piece.weights(at + h)
    central = (right - left) / (2 * h)
    second = (right - 2 * mid + left) / (h * h)
    return central + second * (times - at)[:, None]  # one-sided at the ends: the stencil's Taylor step


def sampled_keys(piece, fit_error: float = 1e-6, max_keys: int = 2049) -> WeightKeys:
    """Keyframes of weights that are not polynomials: uniform keys (their slopes by
    differences), doubled until the Hermite curve is within ``fit_error`` of the weights
    at 16 points per key interval (or ``max_keys`` is reached). Never ``exact``."""
    a, b = float(piece.span.start), float(piece.span.stop)
    n = 3
    while True:
        times = np.linspace(a, b, n)
        values = np.asarray(piece.weights(times), dtype=float).reshape(n, -1)
        slopes = _slopes(piece, times)
        dense = np.linspace(a, b, 16 * (n - 1) + 1)
        err = float(np.abs(hermite(times, values, slopes, dense) - piece.weights(dense)).max())
        if err <= fit_error or n >= max_keys:
            return WeightKeys(times, values, slopes, False, err)
        n = 2 * n - 1


# ------------------------------------------------------------------- camera
@dataclass
class Camera:
    """An orbit camera around ``target``, z up.

    ``azimuth`` is measured in the xy-plane from +x towards +y, ``elevation``
    up from the xy-plane (degrees); ``fov`` is the vertical field of view.
    """

    target: tuple
    distance: float
    azimuth: float = -60.0
    elevation: float = 25.0
    fov: float = 30.0
    near: float = 0.01
    far: float = 1000.0

    @property
    def eye(self) -> np.ndarray:
        """(3,) float: the camera's position."""
        az, el = np.radians(self.azimuth), np.radians(self.elevation)
        d = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        return np.asarray(self.target, dtype=float) + self.distance * d

    def matrices(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection), 4x4 each, OpenGL conventions (the viewer's own formulas)."""
        return (look_at(self.eye, np.asarray(self.target, dtype=float), np.array([0.0, 0.0, 1.0])),
                perspective(self.fov, width / height, self.near, self.far))

    def to_dict(self) -> dict:
        """The camera as JSON numbers (the viewer's starting camera)."""
        return {"target": [float(x) for x in self.target], "distance": float(self.distance),
                "azimuth": self.azimuth, "elevation": self.elevation, "fov": self.fov, "near": self.near,
                "far": self.far}


def look_at(eye, target, up) -> np.ndarray:
    """(4, 4) float: the view matrix of a camera at ``eye`` (3,) looking at ``target`` (3,), ``up`` (3,) up."""
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) float: OpenGL's perspective projection (vertical field of view in degrees)."""
    f = 1.0 / np.tan(np.radians(fov_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def bounds_of(bip, samples: int = 257) -> np.ndarray:
    """(2, 3): the box swept by ``S(t)``. Each frame's box is ``sum_i w_i(t) box(P_i)``
    (support functions add), so it is sampled densely from the weights alone."""
    boxes = np.stack([c.bounds for c in bip.controls])  # (n, 2, 3)
    lo, hi = domain_of(bip)
    w = bip.basis.weights(np.linspace(lo, hi, samples), len(bip.controls))  # (S, n)
    mins, maxs = w @ boxes[:, 0], w @ boxes[:, 1]
    out = np.stack([mins.min(axis=0), maxs.max(axis=0)])
    pad = 1e-3 * float(np.linalg.norm(out[1] - out[0]))
    return out + np.array([[-pad], [pad]])


def fit_distance(bounds, azimuth: float, elevation: float, fov: float, aspect: float, margin: float = 1.06) -> float:
    """The distance from the box's centre at which all 8 corners of ``bounds`` are in view
    (the viewer computes the same for its canvas)."""
    lo, hi = np.asarray(bounds, dtype=float)
    centre = (lo + hi) / 2
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - centre
    az, el = np.radians(azimuth), np.radians(elevation)
    back = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.cross(-back, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -back)
    ty = np.tan(np.radians(fov) / 2)
    tx = ty * aspect
    d = np.maximum(np.abs(corners @ right) / tx, np.abs(corners @ up) / ty) + corners @ back
    return float(max(d.max() * margin, 1e-9))


def default_camera(bip, azimuth: float = -60.0, elevation: float = 25.0, fov: float = 30.0,
                   aspect: float = 4 / 3, bounds=None) -> Camera:
    """A deterministic camera that sees every frame: it looks at the centre of
    :func:`bounds_of` from the :func:`fit_distance` of its corners."""
    lo, hi = bounds_of(bip) if bounds is None else np.asarray(bounds, dtype=float)
    centre = (lo + hi) / 2
    distance = fit_distance((lo, hi), azimuth, elevation, fov, aspect)
    return Camera(tuple(float(x) for x in centre), distance, azimuth, elevation, fov,
                  near=distance / 50, far=distance * 10)


def project(camera: Camera, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """(N, 3): pixel x, pixel y (top-left origin) and NDC depth of world points."""
    view, proj = camera.matrices(width, height)
    return project_with(view, proj, points, width, height)


def project_with(view, proj, points, width, height) -> np.ndarray:
    """(N, 3): pixel x, pixel y (top-left origin) and NDC depth of ``points`` (N, 3) through
    the (4, 4) ``view`` and ``proj`` matrices."""
    p = np.c_[np.asarray(points, dtype=float), np.ones(len(points))]
    clip = p @ (proj @ view).T
    ndc = clip[:, :3] / clip[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height, ndc[:, 2]]
