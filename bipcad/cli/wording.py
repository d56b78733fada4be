"""How the commands word what they report: counts (``3 frames``), sizes
(``1.2 MB``), and what kind of solid a BIP's frames are."""
from __future__ import annotations

__all__ = ["count", "size", "describe_kind"]


def count(n: int, word: str) -> str:
    """``1 control``, ``3 controls``.

    Parameters
    ----------
    n : int
    word : str
        The singular; the plural adds ``s``.

    Returns
    -------
    str
    """
    return f"{n} {word}" + ("" if n == 1 else "s")


def size(n: float) -> str:
    """A byte count as a person reads it: ``512 bytes``, ``1.2 MB`` (powers of 1000).

    Parameters
    ----------
    n : float
        Bytes, 0 or more.

    Returns
    -------
    str
    """
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000


def describe_kind(bip, surface: bool = False) -> str:
    """What each frame of ``bip`` is: the closed solid S(t), or (non-convex controls with
    ``--surface``) the paper's AGREL display surface.

    Parameters
    ----------
    bip : BIP or PiecewiseBIP
    surface : bool
        ``--surface`` was given.

    Returns
    -------
    str
        One line, starting ``exact:`` or ``AGREL surface:``.
    """
    if bip.exact:
        return "exact: every control is convex, each frame is the closed solid S(t)"
    if surface:
        return ("AGREL surface: some controls are not convex and --surface was given, so each frame is the "
                "paper's display surface (contains the boundary of S(t) but is not a closed solid to print)")
    return "exact: non-convex controls, each frame is the closed solid S(t)"
