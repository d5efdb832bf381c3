"""Reading a run's sampled arrays a block of rows at a time, each store chunk decompressed once.

A streamed run's arrays are lazy ``zarr.Array`` chunked ``(time_chunk, columns)``
(``outputs.streaming``). The verdict's scans read them in blocks of rows sized for their
own memory (``ledger._scan_samples``: about 4 M values over every array; at 10^5 rooms 6
samples a block, against a time chunk of 83): reading ``array[lo:lo + 6]`` straight from
the store decompresses every chunk the rows touch, so each chunk was decompressed 14 times
at 10^5 rooms (8 times at 10^6) for each of ``x``, ``u`` and ``rho_smooth``.
:class:`RowBlocks` reads whole time chunks once, keeps the rows not yet asked for, and
hands out the same rows as before: the values (and so every result computed from them)
are bit for bit those of the direct reads. It holds at most the chunk rows that cover one
block plus one chunk (``ROW_BUDGET`` values, 64 MiB, per array for a streamed store).
A numpy array (a run held in memory) is sliced as before, without a copy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["RowBlocks"]


class RowBlocks:
    """Rows ``[lo, hi)`` of ``array`` as float64, asked for in increasing ``lo`` order.

    Parameters
    ----------
    array : ``(K, w)`` numpy array or a chunked array with ``chunks`` (zarr).

    Asking for rows before those of the last call still works (a direct read).
    """

    def __init__(self, array):
        self.array = array
        chunks = getattr(array, "chunks", None)
        self.chunk_rows = int(chunks[0]) if not isinstance(array, np.ndarray) and chunks else 0
        self.start = 0
        self.rows: np.ndarray | None = None  # rows [start, start + len(rows)) read

    def __call__(self, lo: int, hi: int) -> np.ndarray:
        if not self.chunk_rows:
            return np.asarray(self.array[lo:hi], float)
        c, K = self.chunk_rows, int(self.array.shape[0])
        hi = min(hi, K)
        if self.rows is None or lo < self.start or lo > self.start + len(self.rows):
            self.start, self.rows = lo - lo % c, None  # reads start at a chunk's first row
        elif lo > self.start:  # the rows before lo are not asked for again
            self.rows, self.start = self.rows[lo - self.start:], lo
        end = self.start + (0 if self.rows is None else len(self.rows))
        if hi > end:  # the whole chunks that hold the rows still missing, each read once
            new = np.asarray(self.array[end:min(K, -(-hi // c) * c)], float)
            self.rows = new if self.rows is None or not len(self.rows) else np.concatenate([self.rows, new])
        assert self.rows is not None
        return self.rows[lo - self.start:hi - self.start]
