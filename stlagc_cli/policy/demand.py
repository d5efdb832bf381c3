"""The inputs eq. ``controller`` demands at t = 0+ and the bound they are held to: what the
bounded policy's passes (``initial_inputs``) and the narrowing of a cluster's funnels together
(``narrowing``) both read, so neither imports the other for it."""

from __future__ import annotations

import numpy as np

from ..analysis.synthesis import Funnels
from ..compiler.plan import Plan
from ..simulation.controller import ClosedLoop

#: ``|u_i(0+)|`` up to this relative excess over ``max_initial_input`` meets the bound: a cap
#: is met to rounding (``bounded_gamma_0`` rounds towards zero effort, the controller's sums
#: round as they fall), and the capped agent of the second pass sits exactly at the bound.
BOUND_RTOL = 1e-9


def over_bound(norms: np.ndarray, bound: float) -> np.ndarray:
    """``(A,)`` bool: ``|u_i(0+)|`` (``norms``, :func:`~stlagc_cli.compiler.layout.input_norms`)
    above ``bound`` by more than :data:`BOUND_RTOL`; NaN (not computed) is not above."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(norms) & (norms > bound * (1.0 + BOUND_RTOL))


def demand_at_start(plan: Plan, funnels: Funnels) -> np.ndarray:
    """``u(x0, 0+)`` whatever failed: NaN (or garbage, never used) where a failed agent's
    funnel enters, finite elsewhere."""

    with np.errstate(all="ignore"):
        return np.asarray(ClosedLoop(plan, funnels, limits=False).inputs(np.asarray(plan.x0, float), 0.0), float)
