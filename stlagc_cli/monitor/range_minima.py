"""Exact range minima of a block of samples, vectorised over agents (the monitor's inner layer).

For ``F[a,b] G[c,d]`` the verdict (:mod:`stlagc_cli.monitor.temporal_robustness`) needs, for
``Q`` windows of rows ``[lo_q, hi_q)`` of a block ``x`` of shape ``(R, m)`` (rows are samples,
columns agents), ``min(x[lo_q:hi_q], axis=0)``. The window row ranges are non-decreasing in
``t1``; two exact schemes are implemented and :func:`choose_range_min` takes the one with
fewer estimated row passes:

- *split points* (van Herk / Gil-Werman, generalised to windows of varying sample
  length): greedily pick rows ``s`` stabbing consecutive windows; every window
  containing ``s`` is ``min(suffix-min down to s, prefix-min up from s)``. The suffix
  ranges of successive split points are disjoint and each prefix scan ends at most one
  row past the next split point, so this costs at most about ``2 R + (number of split
  points)`` row passes for ``R`` rows read, whatever the window lengths.
- *sparse table* (log-doubling): level ``k`` holds ``min(x[i : i + 2^k])``, advanced in
  place; a window of ``L`` samples is the min of two overlapping level
  ``floor(log2 L)`` entries: ``R (1 + floor(log2 L_max))`` row passes. Cheaper only for
  very short windows (a split point per window), e.g. ``G[c,c]``-like inner windows.

Both use only comparisons (results are bit-identical to a brute-force min), handle
non-uniform grids, and are vectorised over the agents (columns). Measured on a
160 x 13000 block with 40 windows of 80 samples: split points 3.2 ms, sparse table
9.3 ms, ``scipy.ndimage.minimum_filter1d`` 38 ms (32 ms on a transposed contiguous
copy; it also needs a uniform grid, a fixed window length and computes all ``R``
windows), so scipy's filter is not used.

``np.argmin``/``np.argmax`` along axis 0 copy and transpose the block (30x slower than
``np.min`` when measured), so the attaining sample is found by comparing each row with the
reduced value (:func:`first_equal`), scanning the rows backwards so that the *earliest*
attaining sample wins. numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["choose_range_min", "first_equal", "range_min_sparse", "range_min_split", "split_points"]


def split_points(lo: np.ndarray, hi: np.ndarray) -> list[tuple[int, int, int]]:
    """Greedy stabbing of monotone windows: ``[(s, qa, qb), ...]``.

    Every window ``q`` in ``qa .. qb-1`` contains row ``s`` (``lo[q] <= s < hi[q]``);
    ``s = hi[qa] - 1`` is the last row of the first window not yet stabbed. Requires
    ``lo`` and ``hi`` non-decreasing (true for ``[t1+c, t1+d]`` over increasing ``t1``).
    """
    out = []
    q, Q = 0, lo.size
    while q < Q:
        s = int(hi[q]) - 1
        qb = int(np.searchsorted(lo, s, side="right"))
        out.append((s, q, qb))
        q = qb
    return out


def choose_range_min(lo, hi, level, nrows) -> tuple[str, list[tuple[int, int, int]]]:
    """Pick the cheaper exact range-minimum scheme for one task row (estimated row passes).

    ``split``: suffix scans (disjoint, at most ``R`` rows in all) plus prefix scans (each
    ends at most one row past the next split point): at most about ``2 R + n_splits``.
    ``sparse``: ``R (1 + floor(log2 L_max))``. Sparse wins only for windows of one or two
    samples. Non-monotone windows (impossible for ``[t1+c, t1+d]``) fall back to sparse.
    """
    monotone = bool(np.all(np.diff(lo) >= 0) and np.all(np.diff(hi) >= 0))
    sparse_cost = nrows * (1 + int(level.max()))
    if not monotone:
        return "sparse", []
    splits = split_points(lo, hi)
    split_cost = sum((s - int(lo[qa]) + 1) + (int(hi[qb - 1]) - s) for s, qa, qb in splits)
    if split_cost <= sparse_cost:
        return "split", splits
    return "sparse", []


def range_min_split(
    x: np.ndarray, lo: np.ndarray, hi: np.ndarray, splits: list[tuple[int, int, int]]
) -> np.ndarray:
    """Range minima ``min(x[lo[q]:hi[q]], axis=0)`` by split points (prefix/suffix minima).

    Parameters
    ----------
    x : np.ndarray, shape (R, m)
        Rows are samples, columns agents. Not modified.
    lo, hi : np.ndarray, shape (Q,), int
        Half-open, non-decreasing row ranges.
    splits : list of (s, qa, qb)
        From :func:`split_points`.

    Returns
    -------
    np.ndarray, shape (Q, m)

    Notes
    -----
    For a window ``[lo, hi)`` containing the split row ``s``,
    ``min x[lo:hi] = min(S[lo], P[hi - 1])`` with the suffix minima ``S[r] = min x[r..s]``
    and the prefix minima ``P[r] = min x[s..r]``. The suffix ranges of successive split
    points are disjoint, so they share one buffer; the prefix scan gets its own.
    """
    R, m = x.shape
    out = np.empty((lo.size, m), dtype=x.dtype)
    suf = np.empty((R, m), dtype=x.dtype)
    longest = max(int(hi[qb - 1]) - s for s, qa, qb in splits)
    pre = np.empty((longest, m), dtype=x.dtype)
    for s, qa, qb in splits:
        suf[s] = x[s]
        for r in range(s - 1, int(lo[qa]) - 1, -1):
            np.minimum(x[r], suf[r + 1], out=suf[r])
        pre[0] = x[s]
        for i in range(1, int(hi[qb - 1]) - s):
            np.minimum(pre[i - 1], x[s + i], out=pre[i])
        qs = slice(qa, qb)
        np.minimum(suf[lo[qs]], pre[hi[qs] - 1 - s], out=out[qs])
    return out


def range_min_sparse(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Range minima ``min(x[lo[q]:hi[q]], axis=0)`` for all queries, by a sparse table.

    Parameters
    ----------
    x : np.ndarray, shape (R, m)
        Rows are samples, columns agents. Not modified.
    lo, hi : np.ndarray, shape (Q,), int
        Half-open row ranges, ``0 <= lo < hi <= R``.
    level : np.ndarray, shape (Q,), int
        ``floor(log2(hi - lo))``.

    Returns
    -------
    np.ndarray, shape (Q, m)

    Notes
    -----
    ``buf`` holds level ``k`` of the table, ``buf[i] = min(x[i : i + 2^k])`` for
    ``i <= R - 2^k``; it is advanced in place (``buf[i] = min(buf[i], buf[i + 2^k])``),
    and the queries of level ``k`` are answered from it as
    ``min(buf[lo], buf[hi - 2^k])`` (two overlapping blocks covering ``[lo, hi)``).
    """
    R, m = x.shape
    out = np.empty((lo.size, m), dtype=x.dtype)
    top = int(level.max())
    buf = np.array(x, copy=True)
    for k in range(top + 1):
        w = 1 << k
        qs = np.flatnonzero(level == k)
        if qs.size:
            out[qs] = np.minimum(buf[lo[qs]], buf[hi[qs] - w])
        if k < top:
            # level k+1 is needed at rows 0 .. R - 2^(k+1); advance in place, block by
            # block, so that no call reads rows it writes (no hidden temporary copy).
            valid = R - 2 * w + 1
            for i in range(0, valid, w):
                j = min(i + w, valid)
                np.minimum(buf[i:j], buf[i + w : j + w], out=buf[i:j])
    return out


def first_equal(block: np.ndarray, red: np.ndarray) -> np.ndarray:
    """Index of the first row of ``block`` (R, m) equal to ``red`` (m,), per column.

    Columns without a match (``red`` is nan) get 0; the caller masks them.
    """
    R, m = block.shape
    idx = np.zeros(m, dtype=np.int64)
    for r in range(R - 1, -1, -1):
        np.copyto(idx, r, where=block[r] == red)
    return idx
