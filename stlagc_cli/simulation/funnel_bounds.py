"""The funnel bounds at the samples, ``rho_max - gamma(t)`` and ``rho_max`` (eq. ``goalineq``),
computed for the block a reader asks for instead of being stored.

Both are closed-form in the funnel parameters and the sample times, so a streamed run of
10^6 agents does not write them during the run (two (K, A) arrays of the six, ~6 GB at
10^6 agents) nor read them back for the verdict: :class:`FunnelBound` indexes like the
(K, A) array it stands for. The values are those of the in-memory run bit for bit: the
same elementwise operations in the same order (``Funnels.gamma``), and numpy's ``exp``
gives each element the same result whatever block it is computed in.
"""

from __future__ import annotations

import numpy as np


class FunnelBound:
    """A (K, A) funnel bound at the samples ``t``, evaluated on indexing.

    Parameters
    ----------
    values : dict
        The funnel parameters by name (``Funnels.values``), each ``(A,)``.
    t : (K,) sample times, s.
    upper : bool
        ``rho_max`` (True) or ``rho_max - gamma(t)`` (False).

    ``bound[rows]``, ``bound[rows, cols]`` (slices, index arrays or ints) and
    ``np.asarray(bound)`` give numpy arrays, like a zarr or numpy array of that shape.
    """

    ndim = 2
    dtype = np.dtype(np.float64)

    def __init__(self, values: dict, t: np.ndarray, upper: bool):
        self.values, self.t, self.upper = values, np.asarray(t, float), upper
        self.shape = (len(self.t), len(values["rho_max"]))

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key) -> np.ndarray:
        rows, cols = key if isinstance(key, tuple) else (key, slice(None))
        t = self.t[rows]
        one_row, one_col = np.ndim(t) == 0, np.ndim(cols) == 0 and not isinstance(cols, slice)
        t = np.atleast_1d(t)[:, None]
        cols = [cols] if one_col else cols
        v = self.values
        rho_max = v["rho_max"][cols]
        if self.upper:
            out = np.array(np.broadcast_to(rho_max, (t.shape[0], len(rho_max))))
        else:
            g0, gi, l = v["gamma_0"][cols], v["gamma_inf"][cols], v["l"][cols]
            out = rho_max - ((g0 - gi) * np.exp(-l * t) + gi)  # Funnels.gamma, term for term
        if one_col:
            out = out[:, 0]
        return out[0] if one_row else out

    def get_orthogonal_selection(self, selection) -> np.ndarray:
        return self[selection]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        out = self[:, :]
        return out if dtype is None else out.astype(dtype)


def funnel_bounds(values: dict, t: np.ndarray) -> tuple[FunnelBound, FunnelBound]:
    """``(lower, upper)``: the bounds of every agent's funnel at the samples ``t`` (K,)."""
    return FunnelBound(values, t, upper=False), FunnelBound(values, t, upper=True)
