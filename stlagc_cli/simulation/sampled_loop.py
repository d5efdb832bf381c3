"""The sampled-data event loop on plain data: control instants, held inputs, delays, a
seeded lossy network (the semantics: :mod:`stlagc_cli.simulation.sampled`).

Nothing here imports from the package: ``stlagc compile --emit`` copies the very source of
:data:`COPIED` into the standalone program, so the library and the program run one text.
"""

from __future__ import annotations

import heapq
import time

import numpy as np

from .integrate import _root  # (copied into the program with the integrator; not in COPIED)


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

    def __init__(self, src, dst, start, size, x0, colour, delay, jitter, loss, seed):
        """``src``, ``dst`` (links,) agent indices of every directed link; ``start``, ``size``
        (A,) each agent's first state column and count; ``colour`` (A,) a distance-2 colouring
        of the communication graph; the network's ``delay``, ``jitter``, ``loss``, ``seed``."""
        self.delay, self.jitter, self.loss, self.seed = float(delay), float(jitter), float(loss), int(seed)
        self.src, self.dst = np.asarray(src, np.int64), np.asarray(dst, np.int64)
        self.start, self.size = np.asarray(start, np.int64), np.asarray(size, np.int64)
        self.width = int(self.size.max()) if len(self.size) else 1
        lane = np.arange(self.width)
        self.valid = lane[None, :] < self.size[self.src][:, None]  # (links, width)
        self.cols = np.where(self.valid, self.start[self.src][:, None] + lane[None, :], 0)
        self.held_time = np.full(len(self.src), -np.inf)
        self.held = np.where(self.valid, np.asarray(x0, float)[self.cols], np.nan)  # never heard from: x_j(0)
        self.out_links = np.argsort(self.src, kind="stable")  # the links of each sender, grouped
        self.out_start = np.searchsorted(self.src[self.out_links], np.arange(len(self.start) + 1))
        self.flight = []  # (arrival (P,), link (P,), measured at (P,), values (P, width))
        self.sent = self.lost = 0
        self.colour = np.asarray(colour, np.int64)  # no two agents of a colour share a neighbour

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
        put(t_eval[k], x_a)
        k += 1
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
            te = _root(lambda s, dense=dense: margin(s, dense(s)), t_old, t_new)
            while k < len(t_eval) and t_eval[k] < te:
                put(t_eval[k], dense(t_eval[k]))
                k += 1
            xe = dense(te)
            put(te, xe)
            return xe, k, (te, xe.copy()), steps, solver
        dense = None
        while k < len(t_eval) and (t_eval[k] < t_new or (final and t_eval[k] <= t_new)):
            if dense is None:
                dense = solver.dense_output()
            put(t_eval[k], dense(t_eval[k]) if t_eval[k] != t_new else solver.y)
            k += 1
    return solver.y, k, None, steps, solver


class _Status:
    """What :func:`kernel.run_outcome` reads of a solver."""

    def __init__(self, status: str, t: float):
        self.status, self.t = status, t


def event_loop(inputs, plant_rhs, margin, x0, horizon, t_eval, period, phase, delay, input_agent, state_agent,
               agent_ids, put, solver_class, rtol, atol, max_steps=None, network=None, phases=None):
    """The sampled-data run from ``x0`` to ``horizon``: the control instants, the actuations
    and the messages in time order, the plant integrated between them with the inputs held.

    ``inputs(x, t)`` is eq. ``controller`` on a state ``(n,)`` or a batch of views ``(B, n)``;
    ``plant_rhs(t, x, u)`` the plant under the input ``u`` ``(m,)``; ``margin(t, x)`` the stop
    rule (``kernel.stop_margin``); ``period``, ``phase``, ``delay`` ``(A,)`` (``inf`` period: a
    continuous agent, whose input ``plant_rhs`` computes itself); ``input_agent``
    ``(m,)`` and ``state_agent`` ``(n,)`` the owner of every input and state column;
    ``put(t, x, u)`` receives every sample of ``t_eval`` the run passes, with the input the
    plant received then (zero before an agent's first actuation); ``network`` a
    :class:`Network` or None. Self-contained (numpy, scipy, heapq): ``stlagc compile --emit``
    copies it. Returns ``(t_end, stop, status, steps, locality, counts)``: ``stop = (t_exit,
    x_exit)`` or None, ``status`` "finished", "failed" or "step budget", ``locality`` the
    message of a controller that read a state the network does not deliver (or None)."""
    A = len(period)
    m = len(input_agent)
    sampled = np.isfinite(period)
    counts = {"rhs": 0, "instants": 0, "input_rows": 0, "actuations": 0}
    clock = time.perf_counter
    if phases is None:
        phases = {"inputs": 0.0, "pieces": 0.0, "network": 0.0}
    state = {"u": np.zeros(m)}  # the input the plant receives, replaced (never changed in place) at actuations

    def fun(s, y):  # the plant under the input held in this piece (read when called)
        counts["rhs"] += 1
        return plant_rhs(s, y, state["u"])

    def sample(tk, xk):
        put(tk, xk, state["u"])

    count = np.zeros(A, np.int64)  # each agent's next instant: phase + count * period
    actuations: list[tuple[float, int, np.ndarray, np.ndarray]] = []  # heap of (time, order, input columns, values)
    order = 0
    t, x, k, steps = 0.0, np.array(x0, float), 0, 0
    solver = None
    stop, status, locality = None, "finished", None
    while True:
        start = clock()
        if network is not None:
            network.deliver(t)
        due = sampled & (phase + count * period <= t)
        if due.any():
            counts["instants"] += 1
            if network is not None:
                network.send(t, due, count, x)
                network.deliver(t)
            phases["network"] += clock() - start
            start = clock()
            cols = np.flatnonzero(due[input_agent])
            if network is None:
                values = inputs(x, t)[cols]
                counts["input_rows"] += 1
            else:
                V, row = network.views(due, x, state_agent)
                with np.errstate(all="ignore"):
                    U = inputs(V if len(V) > 1 else V[0], t)
                values = U.reshape(len(V), m)[row[input_agent[cols]], cols]
                counts["input_rows"] += len(V)
                bad = ~np.isfinite(values)
                if bad.any():
                    who = int(agent_ids[input_agent[cols[bad][0]]])
                    locality = (f"agent {who}'s controller read the state of an agent that is not its communication "
                                f"neighbour at t = {t:.6g} (the network delivers no such state): every task's agents "
                                "must be joined by communication links")
                    status = "failed"
                    phases["inputs"] += clock() - start
                    break
            d = delay[input_agent[cols]]
            for dv in np.unique(d):
                pick = d == dv
                heapq.heappush(actuations, (t + float(dv), order, cols[pick], values[pick]))
                order += 1
            count[due] += 1
            phases["inputs"] += clock() - start
        while actuations and actuations[0][0] <= t:
            _, _, c, v = heapq.heappop(actuations)
            u = state["u"].copy()
            u[c] = v
            state["u"] = u
            counts["actuations"] += 1
        t_next = min(float(np.min(phase + count * period)) if sampled.any() else np.inf,
                     actuations[0][0] if actuations else np.inf,
                     network.next_arrival() if network is not None else np.inf, horizon)
        final = t_next >= horizon
        start = clock()
        x, k, stop, n_steps, solver = _piece(fun, margin, t, x, t_next, t_eval, k, sample, solver_class, rtol, atol,
                                             final, solver, None if max_steps is None else max(0, max_steps - steps))
        phases["pieces"] += clock() - start
        steps += n_steps
        if solver.status in ("failed", "step budget"):
            status, t = solver.status, solver.t
            break
        if stop is not None:
            t = stop[0]
            break
        t = t_next
        if final:
            break
    return t, stop, status, steps, locality, counts


#: What ``stlagc compile --emit`` copies into the standalone program, in this order.
COPIED = (link_draws, Network, _restart, _piece, _Status, event_loop)
