"""The sampled-data loop: controllers at their clocks, inputs held, delays, a lossy network.

Agent ``a`` with a period computes its input at ``t_k = phase_a + k period_a`` from what it
knows then and holds it (zero-order hold); the input reaches the plant at
``t_k + delay_a``. Before an agent's first actuation its input is zero. What the agent knows:

* without ``network:``, every state exactly at ``t_k`` (one evaluation of the controller on
  the true state gives every agent due at ``t_k`` its input at once);
* with ``network:``, its own measurement at ``t_k``, and for every communication neighbour
  ``j`` the newest message received over the link ``j -> i``. A message is ``x_j(t_m)``, the
  sender's measurement at one of its own control instants ``t_m``, sent to each neighbour;
  it arrives at ``t_m + delay + U[0, jitter]`` or is lost with probability ``loss``, the
  draws a function of ``(seed, link, message)`` alone (:func:`link_draws`). "Newest" is by
  measurement time (a late message older than the held one is dropped). A neighbour never
  heard from reads as its initial state ``x_j(0)``.

The states of agents that are not neighbours are NaN in the agent's view: the controller of
eq. ``controller`` reads only the agents of the tasks agent ``i`` takes part in, which the
communication graph must join, so a non-finite input is a locality violation (the run
stops and says so). Views are built per instant only for the agents due: agents of one
colour of a distance-2 colouring of the communication graph share no neighbour, so one
view row serves them all and one batched ``inputs`` call of ``colours`` rows gives every
due agent its input.

Between events (a control instant, an actuation, a message arrival) the plant runs with the
inputs held, ``x' = f(x) + g(x) u + h(x) (+ w(t))`` (``ClosedLoop.open_loop``, the plant of a
deployment when there is one): no longer the stiff closed loop, so an explicit Runge-Kutta
pair (:data:`PIECE_SOLVER`) integrates each piece; an agent without a period (continuous,
beside sampled ones, no network) keeps its live controller, and the pieces then use LSODA.
The funnel-exit events, the verdict's samples, the streamed store and
``on_funnel_exit`` behave as in :func:`~stlagc_cli.simulation.integrate.simulate`; the
stored ``u`` is the input the plant receives (constant between actuations).

The event loop itself, the network's buffers and draws are
:mod:`stlagc_cli.simulation.sampled_loop` (plain data, copied by ``stlagc compile --emit``);
this module builds their inputs from a plan and a loop, samples and stores the run.
A campaign sample changes the clocks with :func:`stlagc_cli.compiler.control.with_control`
and calls ``simulate`` as usual.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.integrate import LSODA, RK45

from ..analysis import psi_robustness as robustness
from ..compiler.plan import Plan
from . import kernel
from .funnel_bounds import FunnelBound, funnel_bounds
from .jacobian import colour_columns
from .stats import SampledCounts, SolverStats
from .sampled_loop import Network, _Status, event_loop, link_draws  # noqa: F401  (link_draws: the tests)

#: The solver of a piece between two events when every controller is sampled (measured on
#: the rooms and robots: BENCHMARKS.md "Sampled-data control").
PIECE_SOLVER = RK45


def simulate_sampled(plan: Plan, funnels, loop, x0: np.ndarray, options, horizon: float, resolution: float,
                     t_eval: np.ndarray, stream=None):
    """The sampled-data run of ``loop`` (a ``ClosedLoop`` or ``DeployedLoop``) from ``x0``: a
    :class:`~stlagc_cli.simulation.integrate.SimulationResult` like ``simulate``'s, sampled on
    ``t_eval``. ``plan.control`` holds the clocks and the network (module docstring)."""
    from .integrate import SimulationResult, sampled_exits

    control = plan.control
    assert control is not None  # simulate comes here only for a plan with control: (changes_the_loop)
    layout = plan.layout
    A, n, m = layout.n_agents, layout.n_state, layout.n_input
    state_agent = layout.column_agents()
    input_agent = np.concatenate([np.repeat(np.arange(f.agent_offset, f.agent_offset + f.count), f.n_input)
                                  for f in layout.families]) if m else np.zeros(0, np.int64)
    sampled = control.sampled
    period = np.where(sampled, control.period, np.inf)
    phase, delay = control.phase, control.delay
    live_cols = np.flatnonzero(~sampled[input_agent])  # continuous agents' inputs: the live controller
    controller = getattr(loop, "controller", loop)
    plant = getattr(loop, "plant", None) or controller
    disturbance = getattr(loop, "disturbance", None)
    network = network_of(plan, x0)
    phases = {"inputs": 0.0, "pieces": 0.0, "samples": 0.0, "writing": 0.0, "network": 0.0}

    floats = plant.float_loop if getattr(plant, "float_loop", None) is not None and not len(live_cols) else None
    split_u: np.ndarray | None = None  # the held input last split, and its lists
    split_lists: list[list[list[float]]] = []

    def per_member(u):
        """``u`` (m,) as the float loop's lists per family, member (cached per held input)."""
        nonlocal split_u, split_lists
        if split_u is not u:
            split_u, split_lists = u, [
                [u[off + mb * k_in:off + (mb + 1) * k_in].tolist() for mb in range(cnt)]
                for (_, off, cnt, _, k_in) in [(None, f.layout.u_offset, f.layout.count, None, f.layout.n_input)
                                               for f in plan.families]]
        return split_lists

    def plant_rhs(t, x, u):
        if floats is not None and x.ndim == 1:
            try:  # kernel.drift + add_input on floats, bit for bit open_loop (float_loop.py)
                xs = x.tolist()
                out, blocks = floats.drift(xs)
                xs = floats.add_input(out, blocks, per_member(u))
                if disturbance is not None:
                    for c, w in zip(disturbance[0].tolist(), disturbance[1](t).tolist()):
                        xs[c] += w
                return np.array(xs)
            except ArithmeticError:
                pass
        if len(live_cols):
            u = u.copy()
            u[live_cols] = controller.inputs(x, t)[live_cols]
        xdot = plant.open_loop(x, u)
        if disturbance is not None:
            cols, w = disturbance
            xdot = np.array(xdot, copy=True)
            xdot[..., cols] += w(t)
        return xdot

    continuing = options.on_funnel_exit == "continue"
    margin = kernel.stop_margin(loop.input_measures, loop.funnel_margin, x0, not continuing)
    events = kernel.initial_events(loop.funnel_margin, x0)

    # ---------------------------------------------------------------- the samples
    chunk = stream.time_chunk if stream is not None else 128
    buf_t, buf_x, buf_u = (np.empty(chunk), np.empty((chunk, n)), np.empty((chunk, m))) if stream is not None \
        else (None, None, None)  # a streamed run's chunk of samples (a held run writes in place)
    filled = 0
    # a held run's arrays, allocated once (the grid plus an exit sample), as simulate's
    held = None if stream is not None else [np.empty(len(t_eval) + 1), np.empty((len(t_eval) + 1, n)),
                                            np.empty((len(t_eval) + 1, m)), np.empty((len(t_eval) + 1, A)),
                                            np.empty((len(t_eval) + 1, A))]
    times: list[np.ndarray] = []
    total = 0

    def flush():
        nonlocal filled
        if not filled:
            return
        start = time.perf_counter()
        if held is not None:  # the rows are in place: their robustness goes next to them
            rows = slice(total - filled, total)
            _robustness(plan, controller, held[1][rows], held[3][rows], held[4][rows])
            phases["samples"] += time.perf_counter() - start
            filled = 0
            return
        # a streamed run (held is None): its chunk buffers and its store
        assert buf_t is not None and buf_x is not None and buf_u is not None and stream is not None
        t_rows, x_rows, u_rows = buf_t[:filled].copy(), buf_x[:filled].copy(), buf_u[:filled].copy()
        times.append(t_rows)
        rho_e, rho_s = np.empty((filled, A)), np.empty((filled, A))
        _robustness(plan, controller, x_rows, rho_e, rho_s)
        phases["samples"] += time.perf_counter() - start
        start = time.perf_counter()
        stream.write(t_rows, x_rows, u_rows, rho_e, rho_s)
        phases["writing"] += time.perf_counter() - start
        filled = 0

    last = [-np.inf]
    if held is None:  # a streamed run writes into its chunk
        assert buf_t is not None and buf_x is not None and buf_u is not None  # allocated with the stream
        row_t, row_x, row_u = buf_t, buf_x, buf_u
    else:
        row_t, row_x, row_u = held[:3]

    def put(tk, xk, u):
        nonlocal filled, total
        if total and tk <= last[0]:  # an exit at the last sample's time adds no sample
            return
        last[0] = tk
        r = filled if held is None else total
        row_t[r], row_x[r] = tk, xk
        if len(live_cols):
            u = u.copy()
            u[live_cols] = controller.inputs(np.asarray(xk, float), tk)[live_cols]
        row_u[r] = u
        filled += 1
        total += 1
        if filled == chunk:
            flush()

    solver_class = PIECE_SOLVER if not len(live_cols) else LSODA
    t0 = time.perf_counter()
    t, stop, status, steps, locality, counts = event_loop(
        controller.inputs, plant_rhs, margin, x0, horizon, t_eval, period, phase, delay, input_agent, state_agent,
        layout.agent_ids(), put, solver_class, options.rtol, options.atol, options.max_steps, network, phases)
    if locality is not None:
        events.append(locality)
    flush()
    wall = time.perf_counter() - t0
    outcome = _Status(status, t)  # what run_outcome reads of a solver
    success, message, left = kernel.run_outcome(outcome, stop, events, loop.families, loop.groups, loop.agent_ids,
                                                x0, steps)
    if locality is not None:
        message = f"stopped at t = {t:.6g}: " + locality
    lower: np.ndarray | FunnelBound
    upper: np.ndarray | FunnelBound
    if held is not None:  # (stream is None)
        T, X, U, rho_e, rho_s = (array[:total] for array in held)
        upper = np.broadcast_to(funnels.values["rho_max"], (len(T), A))
        lower = funnel_bounds(funnels.values, T)[0][:, :]
    else:
        arrays = stream.finish(total)
        X, U, rho_e, rho_s = (arrays[key] for key in ("x", "u", "rho_psi", "rho_smooth"))
        T = np.concatenate(times) if times else np.zeros(0)
        lower, upper = funnel_bounds(funnels.values, T)
    if continuing:
        left = sampled_exits(T, rho_s, lower, upper, funnels.active, loop.agent_ids, events)
        if left and success:
            message += f"; {len(left)} agent(s) left their funnels (on_funnel_exit: continue, outside Theorem theorem)"
    stats = SolverStats(
        method=f"sampled-data ({solver_class.__name__} between events)", rhs_evaluations=counts["rhs"],
        jacobian_evaluations=0, colours=int(network.colour.max() + 1) if network is not None else None,
        lu_decompositions=0, steps=steps, wall_time_s=wall,
        phases_s=dict(phases, other=max(0.0, wall - sum(phases.values()))), sampling="inline",
        status="ok" if success else "stopped", message=message, rtol=options.rtol,
        atol=options.atol, samples=int(len(T)), resolution=resolution,
        saturation=list(options.saturation) if options.saturation is not None else None,
        on_funnel_exit=options.on_funnel_exit,
        sampled=SampledCounts(control=control.to_json(), instants=counts["instants"], input_rows=counts["input_rows"],
                              actuations=counts["actuations"],
                              messages_sent=network.sent if network is not None else 0,
                              messages_lost=network.lost if network is not None else 0))
    # A streamed run's bounds are FunnelBound (computed when read, indexed like the array),
    # which SimulationResult's np.ndarray fields do not declare; widening them reaches
    # outputs/ and run.py (the report of issue 23 item 2 lists the change).
    return SimulationResult(T, X, U, rho_e, rho_s,
                            lower, upper,  # type: ignore[arg-type]
                            horizon, success, message, tuple(events), stats, tuple(left), None)


def links_of(plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """``(src, dst)`` of every directed link: each undirected link ``(a, b)`` of
    ``plan.communication`` twice, ``a -> b`` as link ``e`` and ``b -> a`` as link ``E + e``."""
    comm = np.asarray(plan.communication, np.int64).reshape(-1, 2)
    return np.concatenate([comm[:, 0], comm[:, 1]]), np.concatenate([comm[:, 1], comm[:, 0]])


def distance2_colours(A: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``(A,)`` a greedy colouring in which no two agents of a colour are linked or share a
    neighbour (the columns of ``I + adjacency`` coloured as the Jacobian's are)."""
    adjacency = sp.csr_matrix((np.ones(len(src) + A), (np.concatenate([src, np.arange(A)]),
                                                         np.concatenate([dst, np.arange(A)]))), shape=(A, A))
    return colour_columns(adjacency)


def network_of(plan: Plan, x0: np.ndarray) -> Network | None:
    """The :class:`~stlagc_cli.simulation.sampled_loop.Network` of ``plan`` from ``x0``, None without ``network:``."""
    assert plan.control is not None  # a sampled-data run's plan (simulate_sampled)
    net = plan.control.network
    if net is None:
        return None
    L = plan.layout
    src, dst = links_of(plan)
    start = np.concatenate([f.x_offset + f.n_state * np.arange(f.count) for f in L.families])
    size = np.concatenate([np.full(f.count, f.n_state) for f in L.families])
    return Network(src, dst, start, size, x0, distance2_colours(L.n_agents, src, dst), net.delay, net.jitter,
                   net.loss, net.seed)


def _robustness(plan: Plan, loop, X: np.ndarray, rho_e: np.ndarray, rho_s: np.ndarray) -> None:
    """``rho_exact``, ``rho_smooth`` ``(K, A)`` of the sample rows ``X`` written into ``rho_e``,
    ``rho_s`` (inf for ``true`` tasks), as ``sample_signals`` computes them."""
    rho_e[...] = np.inf
    rho_s[...] = np.inf
    for task in plan.tasks:
        rho_e[:, task.agents] = robustness.exact(task, X)
        rho_s[:, task.agents] = robustness.smooth(task, X, loop.smoothing)
