"""The closed loop of eq. ``controller`` against hand computations (``stlagc_cli.simulation.controller``).

Everything "by hand" here is written from the paper and the scenario files, sharing no
code with the compiler or the controller: the robustness of every task is a plain numpy
function of the global state, its gradient a 4th-order central finite difference of that
function, ``g_i`` is written from Sec. V-B / V-A, and only the funnel *parameters*
(``rho_max, gamma_0, gamma_inf, l``) are taken from the synthesis (they are its output,
tested elsewhere). The paper (Sec. IV-A) defines, for every task ``j``::

    e_j     = rho_j(x) - rho_max_j,          e_hat_j = e_j / gamma_j(t)   in (-1, 0)
    gamma_j = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf
    eps_j   = ln(-(e_hat_j + 1) / e_hat_j)                       eq. eq:epsilon
    J_j     = -1 / (gamma_j e_hat_j (1 + e_hat_j))                eq. eq:J
    u_i     = -g_i(x_i)^T sum_{j in I_k} d rho_j/d x_i J_j eps_j  eq. controller

and the closed loop is ``x_dot_i = f_i(x_i) + g_i(x_i) u_i + h_i(w_i)`` (eq. ``eqn:subsys``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stlagc_cli.simulation.controller import ClosedLoop
from stlagc_cli.pipeline import check

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"

ETA = 10.0  # soft_min of both scenarios (robots.yaml sets it, rooms.yaml uses the default)


# ----------------------------------------------------------------------------- helpers
def soft_min(values) -> float:
    """The paper's conjunction, Sec. II-A: -1/eta ln sum exp(-eta rho_l)."""
    v = np.asarray(values, float)
    if v.size == 1:
        return float(v[0])
    return float(-np.log(np.sum(np.exp(-ETA * v))) / ETA)


def fd_gradient(fun, x: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """4th-order central differences: error O(h^4) + O(1e-16 |f| / h), about 1e-11 here."""
    g = np.zeros_like(x)
    for k in range(x.size):
        e = np.zeros_like(x)
        e[k] = h
        g[k] = (fun(x - 2 * e) - 8 * fun(x - e) + 8 * fun(x + e) - fun(x + 2 * e)) / (12 * h)
    return g


def hand_inputs(result, rho_funcs: dict, g_of, x: np.ndarray, t: float):
    """``u`` of eq. controller for every agent, from hand robustness functions.

    rho_funcs: agent id -> rho_j(x) (the *smooth* robustness the funnel constrains).
    g_of: agent id -> (state slice, input slice, g_i at x_i).
    Returns (u, e_hat) with e_hat per agent id (for the 'inside the funnel' precondition).
    """
    plan, f = result.plan, result.funnels
    ids = list(plan.layout.agent_ids())
    weighted = np.zeros_like(x)
    e_hat = {}
    for j, rho in rho_funcs.items():
        a = ids.index(j)
        v = {k: float(f.values[k][a]) for k in ("rho_max", "gamma_0", "gamma_inf", "l")}
        gamma = (v["gamma_0"] - v["gamma_inf"]) * np.exp(-v["l"] * t) + v["gamma_inf"]
        e = (rho(x) - v["rho_max"]) / gamma
        e_hat[j] = e
        eps = np.log(-(e + 1.0) / e)
        J = -1.0 / (gamma * e * (1.0 + e))
        weighted += fd_gradient(rho, x) * J * eps
    u = np.zeros(plan.layout.n_input)
    for i in ids:
        xs, us, g = g_of(i, x)
        u[us] = -g.T @ weighted[xs]
    return u, e_hat


# ----------------------------------------------------------------------------- robots
def robot_slices(i: int):
    return slice(3 * (i - 1), 3 * i), slice(3 * (i - 1), 3 * i)


def robot_g(theta: float, R: float = 0.02, L: float = 0.2) -> np.ndarray:
    """Sec. V-B: x_dot = A_i (B_i^T)^{-1} R_i u_i."""
    A = np.array([[np.cos(theta), -np.sin(theta), 0.0], [np.sin(theta), np.cos(theta), 0.0], [0.0, 0.0, 1.0]])
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    B = np.array([[0.0, c, -c], [-1.0, s, -s], [L, L, L]])
    return A @ np.linalg.inv(B.T) * R


def robot_rho(x: np.ndarray) -> dict:
    """The five tasks of robots.yaml (psi only), exact predicates, soft-min conjunctions."""
    p = {i: x[3 * (i - 1):3 * (i - 1) + 2] for i in range(1, 6)}
    th = {i: x[3 * (i - 1) + 2] for i in range(1, 6)}
    deg = 180.0 / np.pi
    n = np.linalg.norm
    return {
        1: soft_min([1 - n(p[1] - p[2]), 1 - n(p[1] - p[3])]),
        2: soft_min([1 - n(p[2] - p[3]), 7.5 - abs(deg * th[2] - deg * th[3])]),
        3: soft_min([0.1 - n(p[3] - np.array([14.0, 7.0])), 7.5 - abs(deg * th[3])]),
        4: soft_min([0.1 - n(p[4] - np.array([14.0, 7.5])), 7.5 - abs(deg * th[4])]),
        5: 1 - n(p[5] - p[4]),
    }


def robot_coupling(x: np.ndarray, k: float = 0.1, eps: float = 1e-5) -> np.ndarray:
    """h_i = -f_i(x) of Sec. V-B: -k sum_j (p_i - p_j)/(||p_i - p_j|| + 1e-5), minus sign as printed."""
    neighbours = {2: [4], 3: [4, 5], 4: [2, 3], 5: [3]}
    h = np.zeros_like(x)
    for i, js in neighbours.items():
        pi = x[3 * (i - 1):3 * (i - 1) + 2]
        for j in js:
            pj = x[3 * (j - 1):3 * (j - 1) + 2]
            h[3 * (i - 1):3 * (i - 1) + 2] += -k * (pi - pj) / (np.linalg.norm(pi - pj) + eps)
    return h


@pytest.fixture(scope="module")
def robots():
    result = check(SPECS / "robots.yaml")
    assert result.ok, result.message
    return result


def robots_state(result, seed=1):
    rng = np.random.default_rng(seed)
    x = result.plan.x0 + rng.normal(0.0, 0.05, result.plan.x0.shape)
    return x


def robot_g_of(i, x):
    xs, us = robot_slices(i)
    return xs, us, robot_g(x[xs][2])


def test_robot_layout_is_what_the_hand_computation_assumes(robots):
    L = robots.plan.layout
    assert L.n_state == 15 and L.n_input == 15
    assert [tuple(s) for s in L.agent_slices()] == [(3 * k, 3 * k + 3) for k in range(5)]
    assert [tuple(s) for s in L.input_slices()] == [(3 * k, 3 * k + 3) for k in range(5)]
    np.testing.assert_allclose(robots.plan.x0, [2, 2, -np.pi / 4, 4, 0, 0, 6, 2, np.pi / 4, 8, 0, 0, 10, 2, -np.pi / 4])


def test_robot_input_matrix_is_the_papers(robots):
    fam = robots.plan.families[0]
    x = robots_state(robots)
    G = fam.model.g(x.reshape(5, 3))
    for i in range(1, 6):
        np.testing.assert_allclose(G[i - 1], robot_g(x[3 * i - 1]), rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("t", [0.0, 0.3, 1.0])
def test_robot_inputs_match_hand_computation(robots, t):
    x = robots_state(robots)
    u_hand, e_hat = hand_inputs(robots, {j: (lambda x, j=j: robot_rho(x)[j]) for j in range(1, 6)}, robot_g_of, x, t)
    for j, e in e_hat.items():
        assert -1.0 < e < 0.0, f"precondition: agent {j} must be inside its funnel, e_hat = {e}"
    loop = ClosedLoop(robots.plan, robots.funnels)
    u = loop.inputs(x, t)
    assert np.max(np.abs(u_hand)) > 1e-3  # a non-trivial input
    np.testing.assert_allclose(u, u_hand, rtol=1e-7, atol=1e-8)
    # robot 3 is read by tasks 1, 2 and 3: the sum over j in I_k matters for it
    xs, us = robot_slices(3)
    only_own = hand_inputs(robots, {3: lambda x: robot_rho(x)[3]}, robot_g_of, x, t)[0][us]
    assert np.max(np.abs(u[us] - only_own)) > 1e-6


def test_robot_closed_loop_rhs_matches_hand_computation(robots):
    x, t = robots_state(robots, seed=7), 1.3
    u_hand, _ = hand_inputs(robots, {j: (lambda x, j=j: robot_rho(x)[j]) for j in range(1, 6)}, robot_g_of, x, t)
    xdot = np.zeros_like(x)
    for i in range(1, 6):
        xs, us, g = robot_g_of(i, x)
        xdot[xs] = g @ u_hand[us]  # f_i = 0 for the omnidirectional robot
    xdot += robot_coupling(x)
    loop = ClosedLoop(robots.plan, robots.funnels)
    np.testing.assert_allclose(loop(t, x), xdot, rtol=1e-7, atol=1e-9)
    # the coupling alone (paper's sign: it pulls robot i towards its adversarial neighbours j)
    np.testing.assert_allclose(loop.coupling(x), robot_coupling(x), rtol=1e-13, atol=1e-15)
    h = loop.coupling(x)
    p2, p4 = x[3:5], x[9:11]
    assert np.dot(h[3:5], p4 - p2) > 0  # N_2 = {4}: robot 2 is pulled towards robot 4
    assert np.all(h[0:3] == 0) and np.all(h[[5, 8, 11, 14]] == 0)  # robot 1 uncoupled, no heading term


def test_robot_locality(robots):
    """u_i reads only its cluster ({1,2,3} or {4,5}); changes elsewhere leave it bit-identical."""
    loop = ClosedLoop(robots.plan, robots.funnels)
    x, t = robots_state(robots, seed=3), 0.5
    u = loop.inputs(x, t)
    rng = np.random.default_rng(11)
    c1, c2 = slice(0, 9), slice(9, 15)  # states and inputs of cluster {1,2,3} / {4,5}
    y = x.copy()
    y[c2] += rng.normal(0, 0.3, 6)  # move robots 4, 5
    v = loop.inputs(y, t)
    assert np.array_equal(v[c1], u[c1])
    assert np.all(v[c2] != u[c2])
    y = x.copy()
    y[c1] += rng.normal(0, 0.3, 9)  # move robots 1, 2, 3
    v = loop.inputs(y, t)
    assert np.array_equal(v[c2], u[c2])
    assert np.all(v[c1] != u[c1])
    # inside the cluster: robot 2's position enters u_1 through task 1
    y = x.copy()
    y[3] += 0.1
    v = loop.inputs(y, t)
    assert np.all(v[0:3] != u[0:3])
    # and robot 1's state enters u_2 and u_3 through task 1 (which reads p_2 and p_3)
    y = x.copy()
    y[0] += 0.1
    v = loop.inputs(y, t)
    assert np.all(v[3:9] != u[3:9])


# ----------------------------------------------------------------------------- rooms
N_ROOMS = 10
ALPHA, ALPHA_E, ALPHA_H, T_E, T_H = 0.05, 0.008, 0.12, -20.0, 55.0
DELTA = 0.05  # rooms.yaml: options.smoothing, |s| -> sqrt(s^2 + delta^2)


def sabs(s):
    return np.sqrt(s * s + DELTA * DELTA)


def room_rho(x: np.ndarray) -> dict:
    """The tasks of rooms.yaml at N = 10 (psi only), smoothed |.| and soft-min, as the funnel sees them."""
    T = {i: x[i - 1] for i in range(1, N_ROOMS + 1)}
    N = N_ROOMS
    out = {
        1: soft_min([2 - sabs(T[1] - T[N - 1]), 2 - sabs(T[1] - T[3]), 0.5 - sabs(T[1] - 23)]),
        2: soft_min([2 - sabs(T[2] - T[N]), 2 - sabs(T[2] - T[4]), 0.5 - sabs(T[2] - 29)]),
        N - 1: 0.5 - sabs(T[N - 1] - 23),
        N: 0.5 - sabs(T[N] - 29),
    }
    for i in range(3, N - 1):
        out[i] = 2 - sabs(T[i] - T[i + 2])
    return out


def room_g_of(i, x):
    return slice(i - 1, i), slice(i - 1, i), np.array([[ALPHA_H * (T_H - x[i - 1])]])


def room_rhs(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Sec. V-A: T_dot_i = a T_i + d (T_{i-1} + T_{i+1}) + alpha_h T_h nu_i + alpha_e T_e,
    a = -2 alpha - alpha_e - alpha_h nu_i, d = 0.8 alpha, T_0 = T_N, T_{N+1} = T_1."""
    out = np.empty_like(x)
    N = N_ROOMS
    for i in range(1, N + 1):
        Ti, nu = x[i - 1], u[i - 1]
        left, right = x[(i - 2) % N], x[i % N]
        a = -2 * ALPHA - ALPHA_E - ALPHA_H * nu
        out[i - 1] = a * Ti + 0.8 * ALPHA * (left + right) + ALPHA_H * T_H * nu + ALPHA_E * T_E
    return out


@pytest.fixture(scope="module")
def rooms():
    result = check(SPECS / "rooms.yaml", {"N": N_ROOMS})
    assert result.ok, result.message
    return result


def rooms_state(result, seed=2):
    rng = np.random.default_rng(seed)
    return result.plan.x0 + rng.normal(0.0, 0.3, result.plan.x0.shape)


def test_room_layout_is_what_the_hand_computation_assumes(rooms):
    L = rooms.plan.layout
    assert L.n_state == N_ROOMS and L.n_input == N_ROOMS
    np.testing.assert_array_equal(L.agent_ids(), np.arange(1, N_ROOMS + 1))
    np.testing.assert_allclose(rooms.plan.x0, [20, 25.5, 21, 27, 21, 27, 21, 27, 21, 27])


@pytest.mark.parametrize("t", [0.0, 0.3, 1.0])
def test_room_inputs_match_hand_computation(rooms, t):
    x = rooms_state(rooms)
    rho = {j: (lambda x, j=j: room_rho(x)[j]) for j in range(1, N_ROOMS + 1)}
    u_hand, e_hat = hand_inputs(rooms, rho, room_g_of, x, t)
    for j, e in e_hat.items():
        assert -1.0 < e < 0.0, f"precondition: room {j} must be inside its funnel, e_hat = {e}"
    u = ClosedLoop(rooms.plan, rooms.funnels).inputs(x, t)
    assert np.max(np.abs(u_hand)) > 1e-3
    np.testing.assert_allclose(u, u_hand, rtol=1e-7, atol=1e-8)


def test_room_input_sums_over_every_task_that_reads_the_room(rooms):
    """u_3 = -g_3 (d rho_1/dT_3 J_1 eps_1 + d rho_3/dT_3 J_3 eps_3): room 3 is read by phi_1 and phi_3."""
    x, t = rooms_state(rooms), 0.4
    # a state where phi_1's literal |T_1 - T_3| <= 2 is the binding one of its soft-min
    x[[0, 2, 4, 8]] = 23.0, 21.4, 21.0, 22.8
    u = ClosedLoop(rooms.plan, rooms.funnels).inputs(x, t)
    for j in (1, 3):
        assert -1.0 < hand_inputs(rooms, {j: lambda x, j=j: room_rho(x)[j]}, room_g_of, x, t)[1][j] < 0.0
    only3 = hand_inputs(rooms, {3: lambda x: room_rho(x)[3]}, room_g_of, x, t)[0]
    both = hand_inputs(rooms, {1: lambda x: room_rho(x)[1], 3: lambda x: room_rho(x)[3]}, room_g_of, x, t)[0]
    np.testing.assert_allclose(u[2], both[2], rtol=1e-7, atol=1e-8)
    assert abs(u[2] - only3[2]) > 1e-6


def test_room_closed_loop_rhs_matches_hand_computation(rooms):
    x, t = rooms_state(rooms, seed=5), 0.9
    rho = {j: (lambda x, j=j: room_rho(x)[j]) for j in range(1, N_ROOMS + 1)}
    u_hand, _ = hand_inputs(rooms, rho, room_g_of, x, t)
    loop = ClosedLoop(rooms.plan, rooms.funnels)
    np.testing.assert_allclose(loop(t, x), room_rhs(x, u_hand), rtol=1e-7, atol=1e-8)
    # the ring coupling alone: 0.8 alpha (T_{i-1} + T_{i+1}), wrapping at rooms 1 and N
    h = loop.coupling(x)
    ring = 0.8 * ALPHA * (np.roll(x, 1) + np.roll(x, -1))
    np.testing.assert_allclose(h, ring, rtol=1e-13, atol=1e-13)
    assert h[0] == pytest.approx(0.8 * ALPHA * (x[N_ROOMS - 1] + x[1]), rel=1e-13)
    assert h[N_ROOMS - 1] == pytest.approx(0.8 * ALPHA * (x[N_ROOMS - 2] + x[0]), rel=1e-13)


def test_room_locality(rooms):
    """Odd and even rooms are the two clusters: u_odd ignores every even room, and vice versa."""
    loop = ClosedLoop(rooms.plan, rooms.funnels)
    x, t = rooms_state(rooms, seed=4), 0.3
    u = loop.inputs(x, t)
    odd, even = np.arange(0, N_ROOMS, 2), np.arange(1, N_ROOMS, 2)  # 0-based: rooms 1,3,.. / 2,4,..
    rng = np.random.default_rng(8)
    for moved, kept in ((even, odd), (odd, even)):
        y = x.copy()
        y[moved] += rng.normal(0, 0.5, moved.size)
        v = loop.inputs(y, t)
        assert np.array_equal(v[kept], u[kept])
        assert np.all(v[moved] != u[moved])
    # inside the cluster: room 3 enters u_1 through phi_1 (|T_1 - T_3| <= 2)
    y = x.copy()
    y[2] += 0.2
    assert loop.inputs(y, t)[0] != u[0]
    # distributed, not only cluster-local: u_5 reads the tasks that read room 5, phi_3 (T_3, T_5)
    # and phi_5 (T_5, T_7); rooms 1 and 9 of the same cluster do not enter it
    y = x.copy()
    y[[0, 8]] += 0.4
    v = loop.inputs(y, t)
    assert v[4] == u[4]
    y = x.copy()
    y[6] += 0.2
    assert loop.inputs(y, t)[4] != u[4]


# ----------------------------------------------------------------------------- batches
@pytest.mark.parametrize("spec,sets", [("robots.yaml", {}), ("rooms.yaml", {"N": 20.0}), ("example1.yaml", {}),
                                       ("unicycles.yaml", {})])
def test_a_batch_of_states_is_evaluated_exactly_as_one_state_at_a_time(spec, sets):
    """The coloured Jacobian evaluates its perturbed states as one (B, n) batch; element by
    element that must be the very same arithmetic as the single-state vector field."""
    from stlagc_cli.simulation.jacobian import ColouredJacobian, sparsity

    res = check(Path(__file__).resolve().parent.parent / "specs" / spec, sets)
    loop = ClosedLoop(res.plan, res.funnels)
    rng = np.random.default_rng(1)
    X = res.plan.x0 + 1e-3 * rng.standard_normal((6, res.plan.x0.size))
    np.testing.assert_array_equal(loop(0.7, X), np.stack([loop(0.7, x) for x in X]))
    np.testing.assert_array_equal(loop.inputs(X, 0.7), np.stack([loop.inputs(x, 0.7) for x in X]))
    S = sparsity(res.plan)
    batched = ColouredJacobian.of_pattern(loop, S, batched=True)(0.7, X[0]).toarray()
    single = ColouredJacobian.of_pattern(loop, S, batched=False)(0.7, X[0]).toarray()
    np.testing.assert_array_equal(batched, single)
