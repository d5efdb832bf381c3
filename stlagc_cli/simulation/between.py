"""The run between its samples: every solver step's own interpolant, kept for the verdict.

The samples of a run are the integrator's interpolant read at the sample times
(``integrate._integrate``); :class:`StepInterpolants` keeps that interpolant for every
step (scipy's ``dense_output()``: BDF's ``(order + 1) x n`` differences), so the verdict
can read the very same continuous signal between the samples
(``stlagc_cli.monitor.refine``): no re-integration, the same numbers as the samples at the
sample times, exact to the solver's tolerances in between.

Memory is ``steps x (order + 1) x n`` floats, so the interpolants are kept up to
:data:`INTERPOLANT_BYTES` (64 MiB, the size from which a run streams its samples); a run
whose interpolants outgrow it drops them and is verified on its samples only, and its
verdict says so (``StepInterpolants.skipped``).
"""

from __future__ import annotations

import numpy as np

from ..limits import LIMITS
from ..analysis import psi_robustness as robustness

#: Largest memory of kept step interpolants (bytes); beyond it none are kept.
INTERPOLANT_BYTES = LIMITS.interpolant_bytes

#: Bytes counted per state and step: up to BDF's order 5, so 6 rows of differences, and the
#: interpolant's own copies (7 in all, an upper bound for the explicit methods as well).
_ROWS_PER_STEP = 7


class StepInterpolants:
    """Every step's interpolant of a run, and the exact robustness they give between samples.

    Parameters
    ----------
    plan : Plan
        The controller's plan (its tasks give ``rho^{psi_i}``).
    n_state : int
        States of the run.
    budget : int, optional
        Bytes of interpolants kept at most (default :data:`INTERPOLANT_BYTES`, read when built).
    """

    def __init__(self, plan, n_state: int, budget: int | None = None):
        self.plan = plan
        self.per_step = _ROWS_PER_STEP * 8 * max(1, n_state)
        self.limit = max(0, (INTERPOLANT_BYTES if budget is None else budget) // self.per_step)
        self.ends: list[float] = []
        self.dense: list = []
        self.skipped: str | None = None if self.limit else "no step interpolant is kept (budget 0)"

    @property
    def keeping(self):
        """``keep``, or None when nothing is kept (the integrator then builds no extra interpolant)."""
        return self.keep if self.limit else None

    def keep(self, t_old: float, t_new: float, dense) -> bool:
        """Keep the interpolant ``dense`` of the step ``[t_old, t_new]`` (steps in order);
        False once the budget is exceeded (all are dropped; the integrator then stops
        building interpolants for steps that cover no sample)."""
        if self.skipped is not None:
            return False
        if len(self.dense) >= self.limit:
            self.ends, self.dense = [], []
            self.skipped = (f"the run's step interpolants exceed {self.limit * self.per_step / 2**20:.3g} MiB "
                            f"(more than {self.limit} steps of {self.per_step // (8 * _ROWS_PER_STEP)} states)")
            return False
        self.ends.append(float(t_new))
        self.dense.append(dense)
        return True

    @property
    def signal(self):
        """``signal(times, agents) -> (P, S)`` for ``stlagc_cli.monitor.refine``, or None when
        the interpolants were dropped (or the run took no step)."""
        if self.skipped is not None or not self.dense:
            return None
        return self.robustness

    def states(self, times: np.ndarray) -> np.ndarray:
        """``x(times)`` of shape ``(P, n)`` from the step covering each time (times in the run)."""
        ends = np.asarray(self.ends)
        step = np.minimum(np.searchsorted(ends, times, side="left"), len(ends) - 1)
        out = np.empty((len(times), self.per_step // (8 * _ROWS_PER_STEP)))
        for s in np.unique(step):
            rows = np.flatnonzero(step == s)
            out[rows] = np.asarray(self.dense[s](times[rows])).T
        return out

    def robustness(self, times: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """``rho^{psi_i}(x(t))`` (exact: min over the conjuncts) of ``agents`` (increasing
        indices) at ``times``, ``(P, S)``; only the task groups of those agents are evaluated,
        in blocks of times so that a block's ``(P, M)`` stays below about 2^22 values."""
        times = np.asarray(times, float)
        out = np.full((times.size, agents.size), np.inf)
        width = max(1, (1 << 22) // max(1, self.plan.layout.n_agents))
        for lo in range(0, times.size, width):
            X = self.states(times[lo:lo + width])
            for task in self.plan.tasks:
                pos = np.searchsorted(agents, task.agents)
                hit = (pos < agents.size) & (agents[np.minimum(pos, agents.size - 1)] == task.agents)
                if hit.any():
                    out[lo:lo + width, pos[hit]] = robustness.exact(task, X)[:, hit]
        return out
