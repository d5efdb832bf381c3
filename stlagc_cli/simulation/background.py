"""Sampling a large streamed run on a second thread, while the integrator steps on.

For a streamed run, every chunk of samples costs the inputs and robustness of each sample
(``integrate.sample_signals``, one controller evaluation per sample) and a store write:
about a quarter of the solver's time at 10^5 rooms. numpy releases the GIL inside its loops
over large arrays, so on a machine with a second core that work can run beside the
integrator instead of after each step. :class:`BackgroundSink` does it on one worker thread,
chunk after chunk in the order given, so the store receives exactly what the inline sink
would have written: the same functions on the same rows, bit for bit.
"""

from __future__ import annotations

import queue
import threading
import time

import numpy as np

from ..limits import LIMITS

#: Streamed runs of at least this many states sample in the background. Below, arrays are
#: small, numpy holds the GIL for most of the work and a second thread would only contend.
BACKGROUND_MIN_STATES = LIMITS.background_min_states


class BackgroundSink:
    """Run ``work(t_rows, x_rows)`` for each chunk on one worker thread, in order.

    Parameters
    ----------
    work : callable
        What the inline sink would do with a chunk (sample it and write it).
    finish : callable, optional
        Called on the worker thread after the last chunk (by :meth:`close`).
    depth : int
        Chunks that may wait: the caller blocks beyond that, so memory stays a few chunks.

    Chunks are copied on :meth:`put` (the integrator reuses its buffer). The worker's first
    exception is raised in the caller at the next :meth:`put` or at :meth:`close`; after it
    the worker only drains the queue. ``waiting`` is the caller's time blocked on a full queue
    or on :meth:`close`, s.
    """

    def __init__(self, work, finish=None, depth: int = 4):
        self._work, self._finish = work, finish
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self.waiting = 0.0
        self._thread = threading.Thread(target=self._run, name="stlagc-samples", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if self._error is None:
                try:
                    if item is not None:
                        self._work(*item)
                    elif self._finish is not None:
                        self._finish()
                except BaseException as exc:  # handed to the caller, which decides
                    self._error = exc
            if item is None:
                return

    def put(self, t_rows: np.ndarray, x_rows: np.ndarray) -> None:
        """Hand over one chunk (copied)."""
        self._raise()
        item = (np.array(t_rows, dtype=float), np.array(x_rows, dtype=float))
        start = time.perf_counter()
        self._queue.put(item)
        self.waiting += time.perf_counter() - start

    def close(self) -> None:
        """Wait until every chunk is done; raise the worker's exception, if any."""
        start = time.perf_counter()
        self._queue.put(None)
        self._thread.join()
        self.waiting += time.perf_counter() - start
        self._raise()

    def abandon(self) -> None:
        """Stop without doing the chunks still waiting (the caller failed or was interrupted)."""
        self._error = self._error or RuntimeError("abandoned")
        while True:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        self._queue.put(None)
        self._thread.join(timeout=60)

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error
