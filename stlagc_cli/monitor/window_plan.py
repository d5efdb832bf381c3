"""The sample index plan of one task row ``(kind, a, b, c, d)``: its windows on the sample
times, the error that makes a window unusable, and the row's evaluation on a block of agents.

:mod:`stlagc_cli.monitor.temporal_robustness` groups the agents by row and calls
:func:`plan_windows` once per row; the window rules (closed windows with the tolerance
``WINDOW_RTOL``, and when a window is an error) are stated in that module's docstring.
Depends on numpy and :mod:`.range_minima` only.
"""

from __future__ import annotations

import numpy as np

from .range_minima import choose_range_min, first_equal, range_min_sparse, range_min_split

KIND_G = 0
KIND_F = 1
KIND_FG = 2
KIND_NAMES = {KIND_G: "G", KIND_F: "F", KIND_FG: "FG"}

#: Relative tolerance on window bounds: ``tol(x) = WINDOW_RTOL * max(1, |x|)``.
WINDOW_RTOL = 1e-9


def window_tolerance(x: np.ndarray | float) -> np.ndarray | float:
    return WINDOW_RTOL * np.maximum(1.0, np.abs(x))


def window_indices(t: np.ndarray, lo, hi):
    """Sample index ranges ``[i0, i1)`` of closed windows ``[lo, hi]`` (with tolerance)."""
    i0 = np.searchsorted(t, lo - window_tolerance(lo), side="left")
    i1 = np.searchsorted(t, hi + window_tolerance(hi), side="right")
    return i0, i1


def _window_error(t: np.ndarray, lo: float, hi: float, i0: int, i1: int, what: str) -> str | None:
    if lo < t[0] - window_tolerance(lo) or hi > t[-1] + window_tolerance(hi):
        return (
            f"{what} [{lo:g}, {hi:g}] is not covered by the samples, which span "
            f"[{t[0]:g}, {t[-1]:g}] (horizon too short?)"
        )
    if i1 <= i0:
        return f"{what} [{lo:g}, {hi:g}] holds no sample (it falls between t={t[i0 - 1]:g} and t={t[i0]:g})"
    return None


class _Plan:
    """Sample index ranges of one task row, and its evaluation on a block of agents."""

    def __init__(self, kind: int) -> None:
        self.kind = kind
        self.error: str | None = None
        self.r0 = 0  # first row read
        self.nrows = 0  # rows read: r0 .. r0 + nrows
        # G/F: the window is rows r0 .. r0+nrows. FG: per t1 query q (rows relative to r0)
        self.q_lo = np.empty(0, np.intp)
        self.q_hi = np.empty(0, np.intp)
        self.q_level = np.empty(0, np.intp)
        self.method = "split"  # FG range minima: "split" or "sparse" (see range_minima.choose_range_min)
        self.splits: list[tuple[int, int, int]] = []

    def evaluate(self, values: np.ndarray, cols) -> tuple[np.ndarray, np.ndarray]:
        """Robustness and attaining sample index for the agents ``cols``.

        Parameters
        ----------
        values : np.ndarray, shape (K, A)
        cols : slice or np.ndarray of int
            Agents of this group in the current block.

        Returns
        -------
        rob : np.ndarray, shape (m,)
        argk : np.ndarray, shape (m,), int64 (absolute sample index)
        """
        block = values[self.r0 : self.r0 + self.nrows, cols]  # view for a slice, else a copy
        if self.kind == KIND_G:
            red = np.min(block, axis=0)
            return red, self.r0 + first_equal(block, red)
        if self.kind == KIND_F:
            red = np.max(block, axis=0)
            return red, self.r0 + first_equal(block, red)
        # F[a,b] G[c,d]: inner minima over the t1 queries' windows, then the outer max.
        if self.method == "split":
            inner = range_min_split(block, self.q_lo, self.q_hi, self.splits)  # (Q, m)
        else:
            inner = range_min_sparse(block, self.q_lo, self.q_hi, self.q_level)
        best = np.max(inner, axis=0)
        q_star = first_equal(inner, best)
        argk = np.empty(best.shape[0], dtype=np.int64)
        for q in np.unique(q_star):
            sel = np.flatnonzero(q_star == q)
            sub = block[self.q_lo[q] : self.q_hi[q]][:, sel]
            argk[sel] = self.r0 + self.q_lo[q] + first_equal(sub, best[sel])
        return best, argk


def plan_windows(t: np.ndarray, kind: int, a: float, b: float, c: float, d: float) -> _Plan:
    p = _Plan(kind)
    i0, i1 = (int(x) for x in window_indices(t, a, b))
    p.error = _window_error(t, a, b, i0, i1, "window")
    if p.error is not None:
        return p
    if kind in (KIND_G, KIND_F):
        p.r0, p.nrows = i0, i1 - i0
        return p
    t1 = t[i0:i1]
    lo, hi = window_indices(t, t1 + c, t1 + d)
    for q in range(t1.size):
        err = _window_error(t, t1[q] + c, t1[q] + d, int(lo[q]), int(hi[q]), f"inner window for t1={t1[q]:g},")
        if err is not None:
            p.error = err
            return p
    p.r0 = int(lo.min())
    p.nrows = int(hi.max()) - p.r0
    p.q_lo = (lo - p.r0).astype(np.intp)
    p.q_hi = (hi - p.r0).astype(np.intp)
    p.q_level = np.floor(np.log2(p.q_hi - p.q_lo)).astype(np.intp)
    # guard against log2 rounding: 2**level <= length < 2**(level+1)
    length = p.q_hi - p.q_lo
    p.q_level[(1 << p.q_level) > length] -= 1
    p.q_level[(1 << (p.q_level + 1)) <= length] += 1
    p.method, p.splits = choose_range_min(p.q_lo, p.q_hi, p.q_level, p.nrows)
    return p
