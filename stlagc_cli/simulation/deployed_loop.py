"""The closed loop of a deployment: the controller as synthesised, the plant as it really is.

::

    x_dot = f_p(x) + g_p(x) u_c(x, t) + h_p(x) + w(t)

``u_c`` is eq. ``controller`` computed with the *nominal* model (the controller's ``g``,
funnels and gains); ``f_p, g_p, h_p`` are the plant's dynamics and couplings with the
deployment's parameter values; ``w`` is a bounded disturbance on chosen state columns.
With no parameter change and no disturbance this is exactly the nominal closed loop.
"""

from __future__ import annotations

import math

import numpy as np

from .controller import ClosedLoop

#: Piecewise-constant disturbances hold this many values at most; later times keep the last.
MAX_LEVELS = 1 << 16


def disturbance_signal(kind: str, bound: float, hold: float, period: float, seed: int, sample: int, width: int,
                       horizon: float):
    """``w(t)`` of shape ``(width,)``, ``|w_c(t)| <= bound``, drawn from (seed, sample) alone.

    Parameters
    ----------
    kind : {"piecewise_constant", "sinusoid"}
        Values uniform in ``[-bound, bound]`` held for ``hold`` time units each, or
        ``bound sin(2 pi t / period + phase_c)`` with uniform random phases.
    seed, sample : int
        The same (seed, sample) always gives the same signal (``SeedSequence`` stream 1).
    """
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(sample), 1)))
    if kind == "sinusoid":
        phase = rng.uniform(0.0, 2.0 * math.pi, width)
        omega = 2.0 * math.pi / period

        def sinusoid(t: float) -> np.ndarray:
            return bound * np.sin(omega * t + phase)
        return sinusoid
    n = min(MAX_LEVELS, int(math.ceil(horizon / hold)) + 1)
    levels = rng.uniform(-bound, bound, (n, width))

    def held(t: float) -> np.ndarray:
        return levels[min(max(int(t // hold), 0), n - 1)]
    return held


class DeployedLoop:
    """The controller of ``controller`` driving the plant ``plant`` (a ClosedLoop of the perturbed
    plan, used only for its dynamics), with ``disturbance = (columns, w)`` added.

    It offers what the integrator reads from a ClosedLoop: the vector field (one state or
    a batch), ``inputs``, ``funnel_margin`` and ``input_measures`` (the controller's: the
    funnels are its), and ``evaluations``.
    """

    def __init__(self, controller: ClosedLoop, plant: ClosedLoop | None, disturbance=None):
        self.controller = controller
        self.plant = plant
        self.disturbance = disturbance
        self.evaluations = 0
        # the columns the disturbance pushes, as ints for the float path ([] without one)
        self._disturbed: list[int] = [] if disturbance is None else [int(c) for c in disturbance[0]]

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        self.evaluations += 1 if x.ndim == 1 else x.shape[0]
        if self.plant is None:
            xdot = self.controller(t, x)
        else:
            xs = None
            if x.ndim == 1 and self.controller.float_loop is not None and self.plant.float_loop is not None:
                try:  # a small team on floats (float_loop.py), bit for bit the numpy lines below
                    xs = self.controller.float_loop.deployed(self.plant.float_loop, t, x)
                except ArithmeticError:  # numpy's inf/nan semantics decide
                    pass
            if xs is not None:
                if self.disturbance is not None:  # the columns are distinct: one add each, as below
                    for c, w in zip(self._disturbed, self.disturbance[1](t).tolist()):
                        xs[c] += w
                return np.array(xs)
            xdot = self.plant.open_loop(x, self.controller.inputs(x, t))
        if self.disturbance is not None:
            cols, w = self.disturbance
            xdot = np.array(xdot, copy=True)
            xdot[..., cols] += w(t)
        return xdot

    def inputs(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.controller.inputs(x, t)

    def funnel_margin(self, t: float, x: np.ndarray) -> float:
        return self.controller.funnel_margin(t, x)

    def input_measures(self, x: np.ndarray) -> list[np.ndarray]:
        return self.controller.input_measures(x)

    def __getattr__(self, name: str):
        # everything else (groups, funnels, plan, ...) is the controller's
        return getattr(self.controller, name)
