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
"""

from __future__ import annotations

import heapq
import time

import numpy as np
import scipy.sparse as sp
from scipy.integrate import LSODA, RK45

from ..analysis import psi_robustness as robustness
from ..compiler.plan import Plan
from . import kernel
from .funnel_bounds import funnel_bounds
from .jacobian import colour_columns

#: The solver of a piece between two events when every controller is sampled (measured on
#: the rooms and robots: BENCHMARKS.md "Sampled-data control").
PIECE_SOLVER = RK45


def link_draws(seed: int, link: np.ndarray, message: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u_loss, u_jitter)``, two uniform numbers in [0, 1) per (link, message) pair, from a
    counter-based hash (SplitMix64's finaliser of ``(seed, link, message, stream)``): the
    same triple always gives the same draws, in any order and batch, on every path."""
    mask = np.uint64(0xFFFFFFFFFFFFFFFF)

    def mix(z):
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))

    with np.errstate(over="ignore"):
        base = mix(np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(1))
        key = mix(base ^ (np.asarray(link, np.uint64) * np.uint64(0xD1B54A32D192ED03)))
        key = mix(key ^ (np.asarray(message, np.uint64) * np.uint64(0x8CB92BA72F3D8DD7)))
        draws = [mix(key + np.uint64(s) * np.uint64(0x9E3779B97F4A7C15)) & mask for s in (1, 2)]
    return tuple((d >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0) for d in draws)


class Network:
    """The links' buffers: per directed link ``l`` (``src[l] -> dst[l]``) the newest message
    received (measurement time and the sender's block, padded to ``width``), and the
    messages in flight."""

    def __init__(self, plan: Plan, x0: np.ndarray):
        net = plan.control.network
        self.delay, self.jitter, self.loss, self.seed = net.delay, net.jitter, net.loss, net.seed
        comm = np.asarray(plan.communication, np.int64).reshape(-1, 2)
        self.src = np.concatenate([comm[:, 0], comm[:, 1]])
        self.dst = np.concatenate([comm[:, 1], comm[:, 0]])
        L = plan.layout
        self.start = np.concatenate([f.x_offset + f.n_state * np.arange(f.count) for f in L.families])
        self.size = np.concatenate([np.full(f.count, f.n_state) for f in L.families])
        self.width = int(self.size.max()) if len(self.size) else 1
        lane = np.arange(self.width)
        self.valid = lane[None, :] < self.size[self.src][:, None]  # (links, width)
        self.cols = np.where(self.valid, self.start[self.src][:, None] + lane[None, :], 0)
        self.held_time = np.full(len(self.src), -np.inf)
        self.held = np.where(self.valid, x0[self.cols], np.nan)  # never heard from: x_j(0)
        self.out_links = np.argsort(self.src, kind="stable")  # the links of each sender, grouped
        self.out_start = np.searchsorted(self.src[self.out_links], np.arange(plan.layout.n_agents + 1))
        self.flight: list[tuple] = []  # (arrival (P,), link (P,), measured at (P,), values (P, width))
        self.sent = self.lost = 0
        A = plan.layout.n_agents
        adjacency = sp.csr_matrix((np.ones(len(self.src) + A), (np.concatenate([self.src, np.arange(A)]),
                                                                 np.concatenate([self.dst, np.arange(A)]))),
                                  shape=(A, A))
        self.colour = colour_columns(adjacency)  # distance 2: no two of a colour share a neighbour

    def next_arrival(self) -> float:
        return min((float(f[0].min()) for f in self.flight), default=np.inf)

    def send(self, t: float, due: np.ndarray, message: np.ndarray, x: np.ndarray) -> None:
        """The due senders' measurements ``x`` at ``t`` (their ``message``-th instant) onto
        every outgoing link."""
        senders = np.flatnonzero(due)
        counts = self.out_start[senders + 1] - self.out_start[senders]
        if not counts.sum():
            return
        first = np.repeat(self.out_start[senders], counts)
        offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        links = self.out_links[first + offset]
        u_loss, u_jitter = link_draws(self.seed, links, message[self.src[links]])
        kept = u_loss >= self.loss
        self.sent += len(links)
        self.lost += int((~kept).sum())
        links = links[kept]
        if len(links):
            arrival = t + self.delay + self.jitter * u_jitter[kept]
            values = np.where(self.valid[links], x[self.cols[links]], np.nan)
            self.flight.append((arrival, links, np.full(len(links), t), values))

    def deliver(self, t: float) -> None:
        """Every message arrived by ``t``: the newest (by measurement time) per link is kept."""
        keep = []
        for arrival, links, measured, values in self.flight:
            here = arrival <= t
            if here.any():
                order = np.lexsort((measured[here], links[here]))
                lk, mt, vals = links[here][order], measured[here][order], values[here][order]
                last = np.r_[lk[1:] != lk[:-1], True]
                lk, mt, vals = lk[last], mt[last], vals[last]
                newer = mt > self.held_time[lk]
                self.held_time[lk[newer]] = mt[newer]
                self.held[lk[newer]] = vals[newer]
            if not here.all():
                keep.append((arrival[~here], links[~here], measured[~here], values[~here]))
        self.flight = keep

    def views(self, due: np.ndarray, x: np.ndarray, state_agent: np.ndarray):
        """``(rows (B, n), row of each agent (A,))``: one view per colour of the due agents;
        own blocks the measurement, neighbours' the held messages, every other block NaN."""
        colours = np.unique(self.colour[due])
        row = np.full(len(due), -1, np.int64)
        row[due] = np.searchsorted(colours, self.colour[due])
        V = np.full((len(colours), len(x)), np.nan)
        own = np.flatnonzero(due[state_agent])
        V[row[state_agent[own]], own] = x[own]
        links = np.flatnonzero(due[self.dst])
        r = np.broadcast_to(row[self.dst[links]][:, None], self.cols[links].shape)
        ok = self.valid[links]
        V[r[ok], self.cols[links][ok]] = self.held[links][ok]
        return V, row


def _restart(solver, fun, t_a, x_a, t_b):
    """``solver`` (an explicit Runge-Kutta pair of scipy) moved to ``(t_a, x_a)`` with the new
    bound ``t_b`` and the derivative of the new held input, keeping its step size: what a new
    instance would be, without its two evaluations to choose a first step (per piece, on a
    small team, most of the cost)."""
    solver.t, solver.y, solver.t_bound = t_a, np.array(x_a, float), t_b
    solver.t_old = None
    solver.f = solver.fun(t_a, solver.y)
    solver.h_abs = min(solver.h_abs, t_b - t_a)
    solver.status = "running"
    return solver


def _piece(fun, margin, t_a, x_a, t_b, t_eval, k, put, solver_class, rtol, atol, final, reuse=None, budget=None):
    """Integrate ``fun`` from ``(t_a, x_a)`` to ``t_b``, ``put`` every sample ``t_a <= t_eval[k] <
    t_b`` (``<= t_b`` when ``final``), stop at the first ``margin <= 0``. Returns ``(x_b, k,
    stop, steps, solver)`` with ``stop = (t_exit, x_exit)`` or None. ``reuse``: the previous
    piece's solver, restarted (:func:`_restart`) when it is an explicit pair; after ``budget``
    steps (None: no limit) the solver's status becomes ``"step budget"``."""
    while k < len(t_eval) and t_eval[k] <= t_a:
        put(t_eval[k], x_a); k += 1
    if reuse is not None and hasattr(reuse, "h_abs") and reuse.status == "finished" and reuse.h_abs > 0:
        solver = _restart(reuse, fun, t_a, x_a, t_b)
    else:
        solver = solver_class(fun, t_a, x_a, t_b, rtol=rtol, atol=atol)
    steps = 0
    while solver.status == "running":
        if budget is not None and steps >= budget:
            solver.status = "step budget"
            break
        t_old = solver.t
        solver.step()
        steps += 1
        if solver.status == "failed":
            return solver.y, k, None, steps, solver
        t_new = solver.t
        if margin(t_new, solver.y) <= 0.0:
            dense = solver.dense_output()
            te = kernel_root(lambda s: margin(s, dense(s)), t_old, t_new)
            while k < len(t_eval) and t_eval[k] < te:
                put(t_eval[k], dense(t_eval[k])); k += 1
            xe = dense(te)
            put(te, xe)
            return xe, k, (te, xe.copy()), steps, solver
        dense = None
        while k < len(t_eval) and (t_eval[k] < t_new or (final and t_eval[k] <= t_new)):
            if dense is None:
                dense = solver.dense_output()
            put(t_eval[k], dense(t_eval[k]) if t_eval[k] != t_new else solver.y); k += 1
    return solver.y, k, None, steps, solver


def kernel_root(fun, a, b):
    from .integrate import _root
    return _root(fun, a, b)


class _Status:
    """What :func:`kernel.run_outcome` reads of a solver."""

    def __init__(self, status: str, t: float):
        self.status, self.t = status, t


def simulate_sampled(plan: Plan, funnels, loop, x0: np.ndarray, options, horizon: float, resolution: float,
                     t_eval: np.ndarray, stream=None):
    """The sampled-data run of ``loop`` (a ``ClosedLoop`` or ``DeployedLoop``) from ``x0``: a
    :class:`~stlagc_cli.simulation.integrate.SimulationResult` like ``simulate``'s, sampled on
    ``t_eval``. ``plan.control`` holds the clocks and the network (module docstring)."""
    from .integrate import SimulationResult, run_setup, _sampled_exits, sample_rows

    control = plan.control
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
    network = Network(plan, x0) if control.network is not None else None
    phases = {"inputs": 0.0, "pieces": 0.0, "samples": 0.0, "writing": 0.0, "network": 0.0}
    counters = {"rhs": 0, "input_evaluations": 0, "input_rows": 0, "instants": 0, "actuations": 0}

    floats = plant.float_loop if getattr(plant, "float_loop", None) is not None and not len(live_cols) else None
    split = {"u": None, "lists": None}

    def per_member(u):
        """``u`` (m,) as the float loop's lists per family, member (cached per held input)."""
        if split["u"] is not u:
            split["u"], split["lists"] = u, [
                [u[off + mb * k_in:off + (mb + 1) * k_in].tolist() for mb in range(cnt)]
                for (_, off, cnt, _, k_in) in [(None, f.layout.u_offset, f.layout.count, None, f.layout.n_input)
                                               for f in plan.families]]
        return split["lists"]

    def plant_rhs(t, x, u):
        counters["rhs"] += 1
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
    buf_t, buf_x, buf_u = np.empty(chunk), np.empty((chunk, n)), np.empty((chunk, m))
    filled = 0
    held_parts: list[tuple] = []
    times: list[np.ndarray] = []
    total = 0

    def flush():
        nonlocal filled
        if not filled:
            return
        t_rows, x_rows, u_rows = buf_t[:filled].copy(), buf_x[:filled].copy(), buf_u[:filled].copy()
        times.append(t_rows)
        start = time.perf_counter()
        rho_e, rho_s = _robustness(plan, controller, x_rows)
        phases["samples"] += time.perf_counter() - start
        if stream is not None:
            start = time.perf_counter()
            stream.write(t_rows, x_rows, u_rows, rho_e, rho_s)
            phases["writing"] += time.perf_counter() - start
        else:
            held_parts.append((t_rows, x_rows, u_rows, rho_e, rho_s))
        filled = 0

    u_applied = np.zeros(m)  # before an agent's first actuation its input is zero
    last = [-np.inf]

    def put(tk, xk):
        nonlocal filled, total
        if total and tk <= last[0]:  # an exit at the last sample's time adds no sample
            return
        last[0] = tk
        buf_t[filled], buf_x[filled] = tk, xk
        u = u_applied
        if len(live_cols):
            u = u.copy()
            u[live_cols] = controller.inputs(np.asarray(xk, float), tk)[live_cols]
        buf_u[filled] = u
        filled += 1
        total += 1
        if filled == chunk:
            flush()

    # ---------------------------------------------------------------- the event loop
    solver_class = PIECE_SOLVER if not len(live_cols) else LSODA
    held = None
    count = np.zeros(A, np.int64)  # each agent's next instant: phase + count * period
    actuations: list[tuple] = []  # heap of (time, order, input columns, values)
    order = 0
    t, x, k, steps = 0.0, np.array(x0, float), 0, 0
    solver = None

    def fun(s, y):  # the plant under the input held in this piece (read when called)
        return plant_rhs(s, y, held)
    stop, status, locality = None, "finished", None
    t0 = time.perf_counter()
    while True:
        start = time.perf_counter()
        if network is not None:
            network.deliver(t)
        next_time = phase + count * period
        due = next_time <= t
        if due.any():
            counters["instants"] += 1
            if network is not None:
                network.send(t, due, count, x)
                network.deliver(t)
            phases["network"] += time.perf_counter() - start
            start = time.perf_counter()
            cols = np.flatnonzero(due[input_agent])
            if network is None:
                values = controller.inputs(x, t)[cols]
                counters["input_rows"] += 1
            else:
                V, row = network.views(due, x, state_agent)
                with np.errstate(all="ignore"):
                    U = controller.inputs(V if len(V) > 1 else V[0], t)
                U = U.reshape(len(V), m)
                values = U[row[input_agent[cols]], cols]
                counters["input_rows"] += len(V)
                bad = ~np.isfinite(values)
                if bad.any():
                    who = int(layout.agent_ids()[input_agent[cols[bad][0]]])
                    locality = (f"agent {who}'s controller read the state of an agent that is not its communication "
                                f"neighbour at t = {t:.6g} (the network delivers no such state): every task's agents "
                                "must be joined by communication links")
                    events.append(locality)
                    status = "failed"
                    phases["inputs"] += time.perf_counter() - start
                    break
            counters["input_evaluations"] += 1
            d = delay[input_agent[cols]]
            for dv in np.unique(d):
                pick = d == dv
                heapq.heappush(actuations, (t + float(dv), order, cols[pick], values[pick]))
                order += 1
            count[due] += 1
            phases["inputs"] += time.perf_counter() - start
        while actuations and actuations[0][0] <= t:
            _, _, c, v = heapq.heappop(actuations)
            u_applied = u_applied.copy()
            u_applied[c] = v
            counters["actuations"] += 1
        t_next = min(float(np.min(phase + count * period)) if sampled.any() else np.inf,
                     actuations[0][0] if actuations else np.inf,
                     network.next_arrival() if network is not None else np.inf, horizon)
        final = t_next >= horizon
        start = time.perf_counter()
        held = u_applied
        x, k, stop, n_steps, solver = _piece(fun, margin, t, x, t_next, t_eval, k, put, solver_class, options.rtol,
                                             options.atol, final, solver,
                                             None if options.max_steps is None else max(0, options.max_steps - steps))
        phases["pieces"] += time.perf_counter() - start
        steps += n_steps
        if solver.status in ("failed", "step budget"):
            status = solver.status
            t = solver.t
            break
        if stop is not None:
            t = stop[0]
            break
        t = t_next
        if final:
            break
    flush()
    wall = time.perf_counter() - t0
    outcome = _Status(status, t)
    success, message, left = kernel.run_outcome(outcome, stop, events, loop.families, loop.groups, loop.agent_ids,
                                                x0, steps)
    if locality is not None:
        message = f"stopped at t = {t:.6g}: " + locality
    if stream is None:
        parts = [np.concatenate(p) for p in zip(*held_parts)] if held_parts else \
            [np.zeros(0), np.zeros((0, n)), np.zeros((0, m)), np.zeros((0, A)), np.zeros((0, A))]
        T, X, U, rho_e, rho_s = parts
        upper = np.broadcast_to(funnels.values["rho_max"], (len(T), A))
        lower = funnel_bounds(funnels.values, T)[0][:, :]
    else:
        arrays = stream.finish(total)
        X, U, rho_e, rho_s = (arrays[key] for key in ("x", "u", "rho_psi", "rho_smooth"))
        T = np.concatenate(times) if times else np.zeros(0)
        lower, upper = funnel_bounds(funnels.values, T)
    if continuing:
        left = _sampled_exits(T, rho_s, lower, upper, funnels.active, loop.agent_ids, events)
        if left and success:
            message += f"; {len(left)} agent(s) left their funnels (on_funnel_exit: continue, outside Theorem theorem)"
    stats = {"method": f"sampled-data ({solver_class.__name__} between events)", "rhs_evaluations": counters["rhs"],
             "jacobian_evaluations": 0, "colours": int(network.colour.max() + 1) if network is not None else None,
             "lu_decompositions": 0, "steps": steps, "wall_time_s": wall,
             "phases_s": dict(phases, other=max(0.0, wall - sum(phases.values()))), "sampling": "inline",
             "status": "ok" if success else "stopped", "message": message, "rtol": options.rtol,
             "atol": options.atol, "samples": int(len(T)), "resolution": resolution,
             "saturation": list(options.saturation) if options.saturation is not None else None,
             "on_funnel_exit": options.on_funnel_exit, "control": control.to_json(),
             "instants": counters["instants"], "input_evaluations": counters["input_evaluations"],
             "input_rows": counters["input_rows"], "actuations": counters["actuations"],
             "messages_sent": network.sent if network is not None else 0,
             "messages_lost": network.lost if network is not None else 0}
    return SimulationResult(T, X, U, rho_e, rho_s, lower, upper, horizon, success, message, tuple(events), stats,
                            tuple(left), None)


def _robustness(plan: Plan, loop, X: np.ndarray):
    """``(rho_exact, rho_smooth)`` ``(K, A)`` of the sample rows ``X`` (as ``sample_signals``)."""
    A = plan.layout.n_agents
    rho_e = np.full((len(X), A), np.inf)
    rho_s = np.full((len(X), A), np.inf)
    for task in plan.tasks:
        rho_e[:, task.agents] = robustness.exact(task, X)
        rho_s[:, task.agents] = robustness.smooth(task, X, loop.smoothing)
    return rho_e, rho_s
