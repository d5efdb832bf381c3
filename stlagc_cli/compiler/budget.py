"""One size estimate before allocation: refuse a scenario that cannot fit in memory.

What grows is the sampled run, not the solver (DESIGN.md, "Memory grows with samples x
agents"): the trajectory ``X`` (K, n), the inputs ``U`` (K, m) and three (K, A) robustness
and funnel arrays, each held once more while ``trajectory.npz`` is written. So a run of
``A`` agents with ``n`` states and ``m`` inputs sampled ``K`` times needs about
``2 * 8 * K * (n + m + 3 A)`` bytes (rooms at N = 2x10^5, K = 401: 6.4 GB estimated,
5.8 GiB measured). A scenario whose estimate exceeds the machine's physical memory is
refused with ``[too-large]`` before anything of that size is allocated.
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


def run_bytes(n_agents: float, n_state: float, n_input: float, samples: float) -> float:
    """Estimated peak bytes of a run (module docstring); floats, so 10^12 agents cannot overflow."""
    return 2.0 * 8.0 * float(samples) * (float(n_state) + float(n_input) + 3.0 * float(n_agents))


def _size(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


def refuse_if_too_large(what: str, n_agents: float, n_state: float, n_input: float, samples: float,
                        span: Span, hint: str | None = None) -> None:
    """Raise ``[too-large]`` at ``span`` when the estimate exceeds the machine's memory.

    ``n_state`` of None-like zero means "not known yet" (a selector's range, before the
    layout): one state per agent, a lower bound, is assumed and the message says "at least".
    """
    lower_bound = n_state <= 0
    if lower_bound:
        n_state = n_input = n_agents
    need = run_bytes(n_agents, n_state, n_input, samples)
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
