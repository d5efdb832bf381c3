"""The dynamics library: ``x_dot = f(x) + g(x) u`` of eq. ``eqn:subsys``, vectorised over a family.

Every model maps a family's state block ``X`` of shape ``(M, n)`` to ``f(X)`` of shape
``(M, n)`` and ``g(X)`` of shape ``(M, n, m)``. Parameters are floats or ``(M,)`` arrays
(one value per member, when the scenario writes them as expressions of ``i``).
The coupling term ``h_i(w_i)`` is not part of a model: it comes from the scenario's
``coupling`` expressions (``stlagc_cli.compiler.compile``).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ..expr.lowered import Node, evaluate_taped


def _col(v) -> np.ndarray | float:
    """Parameter as a column so it broadcasts against ``(M, n)``."""
    return v[:, None] if isinstance(v, np.ndarray) and v.ndim == 1 else v


def _at(v, m: int) -> float:
    """Member ``m``'s value of a parameter given as a scalar or one value per member."""
    return float(v[m]) if isinstance(v, np.ndarray) and v.ndim == 1 else float(v)


def g_measure(G: np.ndarray) -> np.ndarray:
    """A signed measure of ``g`` of shape ``(M, n, m)``, ``(M,)``: ``det g`` for a square ``g``
    (its sign change marks a crossing of the singular set), else the smallest eigenvalue of
    ``g g^T`` (which touches 0 there). Models whose ``g g^T`` cannot degenerate return inf."""
    if G.shape[1] == G.shape[2]:
        return np.linalg.det(G)
    return np.linalg.eigvalsh(G @ np.swapaxes(G, 1, 2))[:, 0]


@dataclasses.dataclass(frozen=True)
class ThermalRoom:
    """Room ``i`` of Sec. V-A: ``T_dot = (-2 alpha - alpha_e) T + alpha_e T_e + alpha_h (T_h - T) nu``.

    The paper's ``a = -2 alpha - alpha_e - alpha_h nu_i`` puts the heater valve ``nu_i``
    (the input) in ``alpha_h (T_h - T_i) nu_i``: control-affine with ``g = alpha_h (T_h - T)``,
    so ``g g^T > 0`` wherever ``T != T_h``. The neighbour terms ``d (T_{i-1} + T_{i+1})`` are
    the coupling ``h_i``, written in the scenario.
    """

    alpha: np.ndarray | float
    alpha_e: np.ndarray | float
    alpha_h: np.ndarray | float
    T_e: np.ndarray | float
    T_h: np.ndarray | float
    n_input: int = 1
    PARAMS = ("alpha", "alpha_e", "alpha_h", "T_e", "T_h")
    BATCHED = True  # f and g also take a batch of blocks (B, M, n), elementwise the same

    def f(self, X: np.ndarray) -> np.ndarray:
        a = -2.0 * _col(self.alpha) - _col(self.alpha_e)
        return a * X + _col(self.alpha_e) * _col(self.T_e)

    def g(self, X: np.ndarray) -> np.ndarray:
        return (_col(self.alpha_h) * (_col(self.T_h) - X))[..., None]

    def f_floats(self, m: int, state: list[float]) -> list[float]:
        """Member ``m``'s ``f`` on floats, operation for operation as :meth:`f`."""
        a = -2.0 * _at(self.alpha, m) - _at(self.alpha_e, m)
        return [a * state[0] + _at(self.alpha_e, m) * _at(self.T_e, m)]

    def g_floats(self, m: int, state: list[float]) -> list[list[float]]:
        return [[_at(self.alpha_h, m) * (_at(self.T_h, m) - state[0])]]

    def input_margin(self, X: np.ndarray) -> np.ndarray:
        """Signed ``g``, ``(M,)``: its sign change is the crossing of T = T_h."""
        return self.g(X)[:, 0, 0]

    def singular_where(self) -> str:
        return "T = T_h (the heater temperature)"


@dataclasses.dataclass(frozen=True)
class OmniRobot:
    """Three-wheel omnidirectional robot of Sec. V-B: ``x_dot = A(theta) (B^T)^{-1} R u``.

    State ``[p (2); theta]``; ``u`` are the three wheel rates. ``B`` is invertible for
    ``L > 0``, so ``g g^T`` is positive definite everywhere. The paper's coupling
    ``- f_i(x)`` (minus sign kept as printed) is written in the scenario.
    """

    wheel_radius: np.ndarray | float = 0.02
    body_radius: np.ndarray | float = 0.2
    p_offset: int = 0
    theta_offset: int = 2
    n_input: int = 3
    PARAMS = ("wheel_radius", "body_radius")
    BATCHED = True

    ZERO_DRIFT = True  # f = 0 (the float loop adds 0.0 without calling f_floats)

    def f(self, X: np.ndarray) -> np.ndarray:
        return np.zeros_like(X)

    @functools.cached_property
    def _wheels(self) -> np.ndarray:
        """``R (B^T)^{-1}``, ``(3, 3)`` or ``(M, 3, 3)``: constant, so computed once, not per evaluation."""
        L = np.asarray(self.body_radius, float)
        R = np.asarray(self.wheel_radius, float)
        shape = np.broadcast_shapes(L.shape, R.shape)
        L, R = np.broadcast_to(L, shape), np.broadcast_to(R, shape)
        c6, s6 = np.cos(np.pi / 6), np.sin(np.pi / 6)
        B = np.zeros(shape + (3, 3))
        B[..., 0, :] = [0.0, c6, -c6]
        B[..., 1, :] = [-1.0, s6, -s6]
        B[..., 2, :] = L[..., None]
        return np.linalg.inv(np.swapaxes(B, -1, -2)) * R[..., None, None]

    def g(self, X: np.ndarray) -> np.ndarray:
        th = X[..., self.theta_offset]
        c, s = np.cos(th)[..., None], np.sin(th)[..., None]
        W = self._wheels
        G = np.zeros(X.shape + (3,))
        p, q = self.p_offset, self.theta_offset
        # A(theta) W with A = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        G[..., p, :] = c * W[..., 0, :] - s * W[..., 1, :]
        G[..., p + 1, :] = s * W[..., 0, :] + c * W[..., 1, :]
        G[..., q, :] = W[..., 2, :]
        return G

    @functools.cached_property
    def _wheel_rows(self) -> list | tuple:
        """``W`` as nested tuples (per member when ``W`` is): rows are shared, never written."""
        rows = self._wheels.tolist()
        return [tuple(map(tuple, w)) for w in rows] if self._wheels.ndim == 3 else tuple(map(tuple, rows))

    def f_floats(self, m: int, state: list[float]) -> list[float]:
        return [0.0] * len(state)

    def g_floats(self, m: int, state: list[float]) -> list[list[float]]:
        """Member ``m``'s ``g`` on floats, entry for entry as :meth:`g`."""
        th = state[self.theta_offset]
        return self._g_rows(m, float(np.cos(th)), float(np.sin(th)))

    def g_floats_block(self, block: list[float]) -> list[list]:
        """:meth:`g_floats` of every member of a block (the family's slice of ``x`` as a
        list): the headings' cos and sin in one numpy call each, as :meth:`g` takes them."""
        th = block[self.theta_offset::3]
        return [self._g_rows(m, c, s) for m, (c, s) in enumerate(zip(np.cos(th).tolist(), np.sin(th).tolist()))]

    def _g_rows(self, m: int, c: float, s: float) -> list:
        """Member ``m``'s ``A(theta) W`` from ``c = cos theta``, ``s = sin theta``, entry for
        entry as :meth:`g`. Written out (three wheels, three rows, each assigned once): a
        deployed campaign sample evaluates it ~140,000 times (controller and plant)."""
        (a0, a1, a2), (b0, b1, b2), w2 = self._wheel_rows if self._wheels.ndim == 2 else self._wheel_rows[m]
        G = [w2, w2, w2]
        p = self.p_offset
        G[p] = (c * a0 - s * b0, c * a1 - s * b1, c * a2 - s * b2)
        G[p + 1] = (s * a0 + c * b0, s * a1 + c * b1, s * a2 + c * b2)
        return G

    def input_margin(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], np.inf)  # g g^T does not depend on the state

    def singular_where(self) -> str:
        return "nowhere (B is invertible for a positive body radius)"


@dataclasses.dataclass(frozen=True)
class Unicycle:
    """A unicycle steered through its look-ahead point (near-identity diffeomorphism).

    A unicycle with axle midpoint ``p``, heading ``theta``, forward speed ``v`` and turn
    rate ``w`` has ``p_dot = v [cos theta, sin theta]``: two inputs for three states, and
    ``p`` alone cannot move sideways, so no ``g`` of ``(p, theta)`` has ``g g^T > 0``
    (Assumption ``assmp:lipschitz``). The standard remedy takes as state the point
    ``q = p + d [cos theta, sin theta]`` at distance ``d = lookahead`` ahead of the axle:

        q_dot = R(theta) diag(1, d) [v, w],    theta_dot = w,

    so ``g`` restricted to ``q`` is ``R(theta) diag(1, d)``, of determinant ``d``: invertible
    for every state when ``d != 0``. The heading is still a state (``g`` depends on it) but
    no input steers it independently of ``q``, so tasks may read ``q`` only
    (``steered_rows``); the controller of eq. ``controller`` then needs ``g`` only on those
    rows, where ``drho/dx`` is non-zero. The axle midpoint is ``q - d [cos theta, sin theta]``.

    State ``[q (2); theta]`` (``q_offset``, ``theta_offset`` within the agent); ``u = [v, w]``
    in state units per second and radians per second.
    """

    lookahead: np.ndarray | float
    q_offset: int = 0
    theta_offset: int = 2
    n_input: int = 2
    PARAMS = ("lookahead",)
    BATCHED = True

    @property
    def steered_rows(self) -> tuple[int, int]:
        """The state rows on which ``g`` has full row rank: the look-ahead point ``q``."""
        return (self.q_offset, self.q_offset + 1)

    ZERO_DRIFT = True  # f = 0 (the float loop adds 0.0 without calling f_floats)

    def f(self, X: np.ndarray) -> np.ndarray:
        return np.zeros_like(X)

    def g(self, X: np.ndarray) -> np.ndarray:
        """``(M, 3, 2)`` (or ``(B, M, 3, 2)``): rows ``q`` are ``R(theta) diag(1, d)``, row ``theta`` is ``[0, 1]``."""
        th = X[..., self.theta_offset]
        c, s = np.cos(th), np.sin(th)
        d = self.lookahead  # a float or (M,): broadcasts against (M,) and (B, M) alike
        G = np.zeros(X.shape + (2,))
        q, h = self.q_offset, self.theta_offset
        G[..., q, 0] = c
        G[..., q, 1] = -d * s
        G[..., q + 1, 0] = s
        G[..., q + 1, 1] = d * c
        G[..., h, 1] = 1.0
        return G

    def f_floats(self, m: int, state: list[float]) -> list[float]:
        return [0.0] * len(state)

    def g_floats(self, m: int, state: list[float]) -> list[list[float]]:
        """Member ``m``'s ``g`` on floats, entry for entry as :meth:`g`."""
        th = state[self.theta_offset]
        c, s = float(np.cos(th)), float(np.sin(th))
        d = _at(self.lookahead, m)
        G = [[0.0, 0.0] for _ in state]
        q, h = self.q_offset, self.theta_offset
        G[q] = [c, -d * s]
        G[q + 1] = [s, d * c]
        G[h] = [0.0, 1.0]
        return G

    def input_margin(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], np.inf)  # det of g on q is d, whatever the state

    def singular_where(self) -> str:
        return "where lookahead = 0 (the look-ahead point must lie off the axle)"


@dataclasses.dataclass(frozen=True)
class SingleIntegrator:
    """``x_dot = gain * u``: ``g = gain I``."""

    n: int
    gain: np.ndarray | float = 1.0
    PARAMS = ("gain",)
    BATCHED = True

    @property
    def n_input(self) -> int:
        return self.n

    ZERO_DRIFT = True  # f = 0 (the float loop adds 0.0 without calling f_floats)

    def f(self, X: np.ndarray) -> np.ndarray:
        return np.zeros_like(X)

    def g(self, X: np.ndarray) -> np.ndarray:
        eye = np.broadcast_to(np.eye(self.n), X.shape[:-1] + (self.n, self.n))
        return eye * np.asarray(_col(self.gain))[..., None] if np.ndim(self.gain) else eye * float(self.gain)

    def f_floats(self, m: int, state: list[float]) -> list[float]:
        return [0.0] * self.n

    def g_floats(self, m: int, state: list[float]) -> list[list[float]]:
        gain = _at(self.gain, m)
        return [[(1.0 if i == j else 0.0) * gain for j in range(self.n)] for i in range(self.n)]

    def input_margin(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], np.inf)  # constant g

    def singular_where(self) -> str:
        return "where gain = 0"


@dataclasses.dataclass(frozen=True)
class Linear:
    """``x_dot = A x + B u`` with constant matrices."""

    A: np.ndarray  # (n, n)
    B: np.ndarray  # (n, m)
    BATCHED = True

    @property
    def n_input(self) -> int:
        return self.B.shape[1]

    def f(self, X: np.ndarray) -> np.ndarray:
        return X @ self.A.T

    def g(self, X: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.B, X.shape[:-1] + self.B.shape)

    def input_margin(self, X: np.ndarray) -> np.ndarray:
        return np.full(X.shape[0], np.inf)  # constant g = B

    def singular_where(self) -> str:
        return "everywhere, when B has fewer than n independent columns"


@dataclasses.dataclass(frozen=True)
class ExpressionModel:
    """``f`` and ``g`` written as expressions of the agent's own state and parameters.

    ``f_nodes[r]`` / ``g_nodes[r][c]`` are lowered scalar nodes whose leaf columns are
    *local* to the family block, evaluated on ``X.ravel()``.
    """

    n: int
    n_input: int
    f_nodes: tuple[Node, ...]
    g_nodes: tuple[tuple[Node, ...], ...]
    cols: tuple[np.ndarray, ...]  # local leaf columns (M,) per slot

    def _leaves(self, X: np.ndarray) -> list[np.ndarray]:
        flat = X.reshape(-1)
        return [flat[c] for c in self.cols]

    def f(self, X: np.ndarray) -> np.ndarray:
        leaves = self._leaves(X)
        out = np.empty_like(X)
        for r, node in enumerate(self.f_nodes):
            out[:, r] = evaluate_taped(node, leaves)
        return out

    def g(self, X: np.ndarray) -> np.ndarray:
        leaves = self._leaves(X)
        out = np.empty((X.shape[0], self.n, self.n_input))
        for r, row in enumerate(self.g_nodes):
            for c, node in enumerate(row):
                out[:, r, c] = evaluate_taped(node, leaves)
        return out

    def input_margin(self, X: np.ndarray) -> np.ndarray:
        return g_measure(self.g(X))

    def singular_where(self) -> str:
        return "where g loses row rank (not known in closed form: checked at the initial states and along the run)"


Model = ThermalRoom | OmniRobot | Unicycle | SingleIntegrator | Linear | ExpressionModel
