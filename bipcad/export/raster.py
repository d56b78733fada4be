"""A small numpy z-buffer rasterizer and a PNG writer (no graphics stack needed).

Used by the keyframe sheet and, in the tests, to compute the silhouette the
viewer must draw.
"""
from __future__ import annotations

import struct
import zlib

import numpy as np

__all__ = ["rasterize", "coverage", "shade", "write_png", "png_bytes", "text_mask"]


def rasterize(screen: np.ndarray, triangles: np.ndarray, colors: np.ndarray, width: int, height: int,
              background=(1.0, 1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Fill triangles with flat colours, nearest depth wins.

    Parameters
    ----------
    screen : (N, 3) float
        Pixel x, pixel y (top-left origin, pixel centres at +0.5) and depth
        (smaller is nearer; NDC z is affine in screen space, so it is
        interpolated linearly).
    triangles : (T, 3) int
    colors : (T, 3) float in [0, 1]
    width, height : int

    Returns
    -------
    image : (height, width, 3) float
    depth : (height, width) float, ``inf`` where nothing was drawn
    """
    image = np.empty((height, width, 3))
    image[:] = background
    depth = np.full((height, width), np.inf)
    tri = screen[np.asarray(triangles)]  # (T, 3, 3)
    x0, y0, z0 = tri[:, 0].T
    x1, y1, z1 = tri[:, 1].T
    x2, y2, z2 = tri[:, 2].T
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    xmin = np.clip(np.floor(tri[:, :, 0].min(axis=1) - 0.5), 0, width).astype(int)
    xmax = np.clip(np.ceil(tri[:, :, 0].max(axis=1) - 0.5), -1, width - 1).astype(int)
    ymin = np.clip(np.floor(tri[:, :, 1].min(axis=1) - 0.5), 0, height).astype(int)
    ymax = np.clip(np.ceil(tri[:, :, 1].max(axis=1) - 0.5), -1, height - 1).astype(int)
    finite = np.isfinite(tri).all(axis=(1, 2)) & (np.abs(area) > 1e-12)
    for i in np.flatnonzero(finite & (xmax >= xmin) & (ymax >= ymin)):
        px = np.arange(xmin[i], xmax[i] + 1) + 0.5
        py = np.arange(ymin[i], ymax[i] + 1) + 0.5
        X, Y = np.meshgrid(px, py)
        # barycentric weights of vertices 1 and 2, and of 0
        b1 = ((X - x0[i]) * (y2[i] - y0[i]) - (x2[i] - x0[i]) * (Y - y0[i])) / area[i]
        b2 = ((x1[i] - x0[i]) * (Y - y0[i]) - (X - x0[i]) * (y1[i] - y0[i])) / area[i]
        b0 = 1.0 - b1 - b2
        inside = (b0 >= -1e-9) & (b1 >= -1e-9) & (b2 >= -1e-9)
        if not inside.any():
            continue
        z = b0 * z0[i] + b1 * z1[i] + b2 * z2[i]
        region = depth[ymin[i]:ymax[i] + 1, xmin[i]:xmax[i] + 1]
        win = inside & (z < region)
        region[win] = z[win]
        image[ymin[i]:ymax[i] + 1, xmin[i]:xmax[i] + 1][win] = colors[i]
    return image, depth


def coverage(screen: np.ndarray, triangles: np.ndarray, width: int, height: int) -> np.ndarray:
    """(height, width) bool: the pixels whose centre some triangle covers (a silhouette)."""
    _, depth = rasterize(screen, triangles, np.zeros((len(triangles), 3)), width, height)
    return np.isfinite(depth)


def shade(normals: np.ndarray, eye_direction: np.ndarray, color=(0.80, 0.52, 0.28), two_sided: bool = True,
          up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(T, 3) flat colours: a key light above-left of the camera and a weak fill
    (the viewer's lighting). ``eye_direction`` points from the scene to the eye."""
    back = np.asarray(eye_direction, dtype=float)
    back = back / np.linalg.norm(back)
    right = np.cross(back, up)
    right /= np.linalg.norm(right)
    upv = np.cross(right, back)
    light = back + 0.5 * upv - 0.4 * right
    light /= np.linalg.norm(light)
    fill = back - upv + right
    fill /= np.linalg.norm(fill)
    n = np.asarray(normals, dtype=float)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    if two_sided:  # faces seen from behind are lit as their other side
        n = np.where((n @ back)[:, None] < 0, -n, n)
    d = 0.62 * np.maximum(n @ light, 0) + 0.18 * np.maximum(n @ fill, 0)
    return np.clip(np.asarray(color)[None, :] * (0.28 + d)[:, None], 0, 1)


def png_bytes(image: np.ndarray) -> bytes:
    """An (H, W, 3) float image in [0, 1] (or uint8) as 8-bit RGB PNG bytes."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(np.round(img * 255), 0, 255).astype(np.uint8)
    h, w, _ = img.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def write_png(image: np.ndarray, path) -> None:
    """Write :func:`png_bytes` to ``path`` atomically (a failure leaves no partial file)."""
    from bipcad.io.transactions import write_atomically

    write_atomically(path, png_bytes(image))


# a 3x5 pixel font for frame labels ("t = 0.25")
_GLYPHS = {
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111", "3": "111001111001111",
    "4": "101101111001001", "5": "111100111001111", "6": "111100111101111", "7": "111001001001001",
    "8": "111101111101111", "9": "111101111001111", ".": "000000000000010", "=": "000111000111000",
    "t": "010111010010011", " ": "000000000000000", "-": "000000111000000",
    # lower case, for the sheet's chart ("volume", "size x y z", "max", "exact"), and "e+03"
    "a": "000111011101111", "c": "000111100100111", "e": "000111111100111", "i": "010000010010010",
    "l": "110010010010111", "m": "000111111101101", "n": "000110101101101", "o": "000111101101111",
    "p": "000111101111100", "r": "000111100100100", "s": "000111110011111", "u": "000101101101111",
    "v": "000101101101010", "x": "000101010101101", "y": "101101111001111", "z": "000111011110111",
    "d": "001001111101111", "f": "011010111010010", "h": "100100111101101", "+": "000010111010000",
    "(": "010100100100010", ")": "010001001001010", ",": "000000000010100", ":": "000010000010000",
}


def text_mask(text: str, scale: int = 2) -> np.ndarray:
    """(5 * scale, ...) bool: ``text`` in the built-in 3x5 font (digits, ``.=-+(),:`` and some lower-case
    letters; others are drawn as spaces)."""
    cols = []
    for ch in text:
        g = np.array([c == "1" for c in _GLYPHS.get(ch, _GLYPHS[" "])]).reshape(5, 3)
        cols += [g, np.zeros((5, 1), bool)]
    m = np.concatenate(cols, axis=1) if cols else np.zeros((5, 0), bool)
    return np.kron(m, np.ones((scale, scale), bool)).astype(bool)
