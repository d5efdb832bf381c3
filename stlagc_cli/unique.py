"""Sorted unique values and rows of integer arrays, by sorting.

numpy >= 2.3 answers ``np.unique(x)`` (no ``return_*``) with a hash table, and
``np.unique(rows, axis=0)`` through it too: measured on this project's machine (numpy 2.4),
2 s for 10^6 distinct int64 against 0.05 s for a sort, 9 s for the 2x10^6 coupling edges
of rooms N = 10^6, most of ``stlagc check``'s time at that size. These give the same arrays
(sorted, rows in lexicographic order) by sorting.
"""

from __future__ import annotations

import numpy as np

__all__ = ["unique_values", "unique_rows", "is_in"]


def unique_values(x: np.ndarray) -> np.ndarray:
    """``np.unique(x)`` for an integer (or boolean) array: its distinct values, sorted, 1-D."""
    s = np.sort(np.asarray(x).ravel())
    if s.size == 0:
        return s
    keep = np.empty(s.size, bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def unique_rows(rows: np.ndarray) -> np.ndarray:
    """``np.unique(rows, axis=0)`` for an ``(M, k)`` integer array: its distinct rows in
    lexicographic order (column 0 first)."""
    rows = np.asarray(rows)
    if rows.shape[0] == 0:
        return rows
    order = np.lexsort(rows.T[::-1])
    s = rows[order]
    keep = np.empty(s.shape[0], bool)
    keep[0] = True
    np.any(s[1:] != s[:-1], axis=1, out=keep[1:])
    return s[keep]


def is_in(x: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``np.isin(x, values)`` for integer arrays (``values`` sorted once, then a binary search)."""
    x = np.asarray(x)
    v = unique_values(values)
    if v.size == 0:
        return np.zeros(x.shape, bool)
    pos = np.minimum(np.searchsorted(v, x), v.size - 1)
    return v[pos] == x
