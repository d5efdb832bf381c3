"""One size estimate before allocation: refuse a scenario that cannot fit in memory.

Two runs, two estimates (DESIGN.md, "Memory grows with samples x agents"):

* in memory (``simulate()`` for a library caller, no results directory): the trajectory
  ``X`` (K, n), the inputs ``U`` (K, m) and three (K, A) robustness and funnel arrays,
  each held once more while they are post-processed: about ``2 * 8 * K * (n + m + 3 A)``
  bytes (rooms at N = 2x10^5, K = 401: 6.4 GB estimated, 5.8 GiB measured);
* streamed (``stlagc simulate --out DIR``, ``outputs/streaming.py``): the samples go to
  disk as they are computed, so what stays is per agent and per column (the plan, the
  funnels, the solver's history and Jacobian, the verdict's records) plus a few
  ``(K,)`` time arrays: about ``STREAM_AGENT_BYTES * A + STREAM_COLUMN_BYTES * (n + m)
  + 32 K`` bytes (calibrated on rooms, BENCHMARKS.md "At scale").

The check and the selectors use the streamed estimate (what ``stlagc simulate`` needs);
a scenario whose estimate exceeds the machine's physical memory is refused with
``[too-large]`` before anything of that size is allocated.
"""

from __future__ import annotations

import os

from ..diagnostics import Span, StlagcError, error

#: Samples of a run with the default resolution (horizon / 400, plus the grid's end point).
DEFAULT_SAMPLES = 401


def physical_memory() -> int:
    """Bytes of physical memory (a generous bound when the platform does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 64 * 2 ** 30


#: Bytes per agent and per state/input column of a streamed run (module docstring).
STREAM_AGENT_BYTES, STREAM_COLUMN_BYTES = 6144.0, 1024.0


def run_bytes(n_agents: float, n_state: float, n_input: float, samples: float, streamed: bool = True) -> float:
    """Estimated peak bytes of a run (module docstring); floats, so 10^12 agents cannot overflow."""
    if streamed:
        return (STREAM_AGENT_BYTES * float(n_agents) + STREAM_COLUMN_BYTES * (float(n_state) + float(n_input))
                + 32.0 * float(samples))
    return 2.0 * 8.0 * float(samples) * (float(n_state) + float(n_input) + 3.0 * float(n_agents))


def _size(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


def refuse_if_too_large(what: str, n_agents: float, n_state: float, n_input: float, samples: float,
                        span: Span, hint: str | None = None, streamed: bool = True) -> None:
    """Raise ``[too-large]`` at ``span`` when the estimate exceeds the machine's memory.

    ``n_state`` of None-like zero means "not known yet" (a selector's range, before the
    layout): one state per agent, a lower bound, is assumed and the message says "at least".
    """
    lower_bound = n_state <= 0
    if lower_bound:
        n_state = n_input = n_agents
    need = run_bytes(n_agents, n_state, n_input, samples, streamed)
    if need <= physical_memory():
        return
    # The machine's size stays out of the message, so the same scenario reads the same everywhere.
    if lower_bound:
        message = (f"{what} selects {n_agents:,.0f} agents: sampled {samples:,.0f} times they need at least "
                   f"{_size(need)}, more than this machine's memory")
    else:
        message = (f"{what}: {n_agents:,.0f} agents with {n_state:,.0f} states in all, sampled {samples:,.0f} "
                   f"times, need about {_size(need)}, more than this machine's memory")
    raise StlagcError(error("too-large", message, span,
                            hint=hint or "use a smaller N (--set N=...), fewer state components or a coarser "
                                         "resolution"))
