"""The band factorisation of BDF's Newton matrix for large local networks (:class:`BandedLU`,
used by ``integrate.LeanBDF``)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import get_lapack_funcs
from scipy.sparse.csgraph import reverse_cuthill_mckee

#: A sparse system of at least this many states whose pattern, in reverse Cuthill-McKee
#: order, has at most ``BANDED_MAX_WIDTH`` sub- and super-diagonals is factorised as a band
#: matrix (:class:`BandedLU`). Below it SuperLU is cheap (about 1 ms a factorisation at
#: 1000 states) and runs keep the very numbers of earlier releases; above it the band saves
#: more the larger the run (BENCHMARKS.md, "At scale").
BANDED_MIN_STATES = 10_000
BANDED_MAX_WIDTH = 64


class BandedLU:
    """The LU factorisation of ``I - c J`` as a band matrix, in the reverse Cuthill-McKee order
    of the pattern ``pattern`` ``(n, n)`` (LAPACK ``gbtrf``/``gbtrs``, partial pivoting).

    A network's coupling and task graphs are local (rooms: neighbours and next-but-one
    rooms, on a ring), so the Newton matrix of BDF, reordered, is a band of a few diagonals:
    5 to 7 below and above for the rooms at any N. SuperLU's general factorisation of it grows
    faster than n (rooms: 12.8 s of LU at 10^5 states, 186 s at 10^6, 30 % of that run);
    the band factorisation is O(n kl (kl + ku)). ``factor`` returns None for a matrix with
    an entry outside the band (the caller then uses SuperLU for that one).
    Self-contained: the emitted program copies it.
    """

    def __init__(self, pattern):
        n = pattern.shape[0]
        # The structure, stored zeros included: a derivative that is 0 at the first state
        # (a task at its kink) is not 0 later, and must lie inside the band.
        coo = sp.coo_matrix(pattern)
        rows, cols = np.concatenate([coo.row, np.arange(n)]), np.concatenate([coo.col, np.arange(n)])
        P = sp.csr_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(n, n))
        self.perm = np.asarray(reverse_cuthill_mckee(P, symmetric_mode=False), np.int64)
        self.inv = np.empty_like(self.perm)
        self.inv[self.perm] = np.arange(n)
        d = self.inv[rows] - self.inv[cols]
        self.kl, self.ku = int(max(d.max(), 0)), int(max(-d.min(), 0))
        self.n = n
        self.narrow = max(self.kl, self.ku) <= BANDED_MAX_WIDTH
        self._structure = None  # (indptr, indices, positions in the band storage) of the last A
        self.gbtrf, self.gbtrs = get_lapack_funcs(("gbtrf", "gbtrs"), (np.zeros(1),))

    def factor(self, A):
        """``(lub, piv)`` of the sparse ``A`` ``(n, n)``, or None when it does not fit the band.

        BDF builds every ``A = I - c J`` with the same structure, so where its entries go
        in the band storage is worked out once per structure and kept (at 10^6 states the
        conversion, a sort of 5 M entries, cost more than LAPACK's factorisation)."""
        A = sp.csc_matrix(A)
        if not A.has_canonical_format:
            A = A.copy()
            A.sum_duplicates()
        kl, ku = self.kl, self.ku
        width = 2 * kl + ku + 1
        known = self._structure
        if known is None or not (np.array_equal(known[0], A.indptr) and np.array_equal(known[1], A.indices)):
            i = self.inv[A.indices]
            j = self.inv[np.repeat(np.arange(self.n), np.diff(A.indptr))]
            inside = not len(i) or ((i - j).max() <= kl and (j - i).max() <= ku)
            flat = (kl + ku + i - j) + width * j if inside else None  # Fortran order: row + width * column
            known = self._structure = (A.indptr.copy(), A.indices.copy(), flat)
        if known[2] is None:
            return None
        ab = np.zeros((width, self.n), order="F")  # LAPACK's band storage
        ab.ravel(order="K")[known[2]] = A.data
        lub, piv, info = self.gbtrf(ab, kl, ku, overwrite_ab=True)
        return (lub, piv) if info == 0 else None

    def solve(self, LU, b):
        x, _ = self.gbtrs(LU[0], self.kl, self.ku, b[self.perm], LU[1])
        out = np.empty_like(x)
        out[self.perm] = x
        return out
