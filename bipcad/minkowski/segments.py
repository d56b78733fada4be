"""Sorted runs and CSR rows of flat integer arrays, by sorting.

The construction works on flat arrays: a sorted array split into runs of
equal values, or rows of a CSR table (``offset[r]:offset[r + 1]``). These
are the few operations on them it needs, without ``np.unique`` (which
hashes plain integer arrays in numpy 2.4) or Python loops over rows.
"""
from __future__ import annotations

import numpy as np

__all__ = ["unique_ints", "group_ints", "run_starts", "segments", "segment_argmax", "segment_argmin"]


def unique_ints(x: np.ndarray) -> np.ndarray:
    """Sorted distinct values of an integer array, by one sort.

    ``np.unique`` of numpy 2.4 hashes plain integer arrays, which costs about
    1.5 us per element at a million elements (a sort costs 0.02 us).

    Parameters
    ----------
    x : (n,) int

    Returns
    -------
    values : (m,) int, sorted
    """
    s = np.sort(x)
    return s[run_starts(s)]


def group_ints(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct values of an integer array with where each first occurs and the
    group of every element (``np.unique`` with ``return_index`` and
    ``return_inverse``, by one stable sort).

    Returns
    -------
    values : (m,) int, sorted
    first : (m,) int, index into ``x`` of the first occurrence of each value
    inverse : (n,) int, ``values[inverse] == x``
    """
    order = np.argsort(x, kind="stable")
    s = x[order]
    start = run_starts(s)
    group = np.cumsum(start) - 1
    inverse = np.empty(len(x), dtype=np.int64)
    inverse[order] = group
    return s[start], order[start], inverse


def run_starts(s: np.ndarray) -> np.ndarray:
    """(n,) bool: where a sorted array starts a run of equal values."""
    start = np.ones(len(s), dtype=bool)
    np.not_equal(s[1:], s[:-1], out=start[1:])
    return start


def segments(offset: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flattened positions of CSR rows ``which`` and the row (0..len(which)) of each.

    Parameters
    ----------
    offset : (R + 1,) int, CSR offsets
    which : (m,) int, rows wanted (repeats allowed)

    Returns
    -------
    pos : (P,) int, positions into the flat array, row after row
    row : (P,) int, index into ``which`` of each position
    """
    length = offset[which + 1] - offset[which]
    row = np.repeat(np.arange(len(which)), length)
    pos = np.repeat(offset[which], length) + (np.arange(len(row)) - np.repeat(np.cumsum(length) - length, length))
    return pos, row


def segment_argmax(values: np.ndarray, row: np.ndarray, n_rows: int) -> np.ndarray:
    """Position (into ``values``) of the largest value of each row (the first of a tie).

    Parameters
    ----------
    values : (P,) float
    row : (P,) int, non-decreasing; every row in ``0..n_rows`` non-empty

    Returns
    -------
    pos : (n_rows,) int
    """
    starts = np.searchsorted(row, np.arange(n_rows))
    top = np.maximum.reduceat(values, starts)
    pos = np.flatnonzero(values >= top[row])
    return pos[np.searchsorted(row[pos], np.arange(n_rows))]


def segment_argmin(values: np.ndarray, row: np.ndarray, n_rows: int) -> np.ndarray:
    """Position (into ``values``) of the smallest value of each row (``row`` non-decreasing, rows non-empty)."""
    return segment_argmax(-values, row, n_rows)
