"""``stlagc agent SPEC --id ID``: one agent's controller in its own process.

It holds its :class:`~stlagc_cli.deploy.slice.AgentSlice`, subscribes to its own measured
state and its communication neighbours' states (``stlagc/<scenario>/<id>/state``), and at each
of its control instants (a state message of its own, time ``t_k``, sequence ``k``) publishes
its input on ``stlagc/<scenario>/<id>/input`` (time ``t_k``, sequence ``k``).

With a ``network:``, each neighbour's message goes through the declared link as the sampled
loop's (:class:`~stlagc_cli.simulation.sampled_loop.Network`): lost when
``link_draws(seed, link, k)``'s first draw is below ``loss``, else usable from
``t_m + delay + jitter u``; the view holds the newest usable message by measurement time, and
a neighbour never heard from reads as its initial state. Without one, the neighbour's state at
``t_k`` itself. In lockstep (the plant's status says so) the agent waits, before computing
``t_k``'s input, for every neighbour message of an instant ``<= t_k``; in real time it uses
what it has.
"""

from __future__ import annotations

import queue
import time

import numpy as np

from ..simulation.sampled_loop import link_draws
from . import wire
from .bus import deploy_error, inbox, open_session
from .common import STATUS_TIMEOUT, Heartbeat, checked
from .slice import AgentSlice, agent_slice


class _Link:
    """The messages of one neighbour toward this agent, as the sampled loop's link holds them."""

    def __init__(self, sl: AgentSlice, j: int):
        self.sl, self.j = sl, j
        self.link = sl.in_link[j]
        self.period, self.phase = sl.clocks[j]
        self.held_time, self.held = -np.inf, sl.neighbour_x0[j]
        self.flight: list[tuple[float, float, np.ndarray]] = []  # (usable from, measured at, state)
        self.received: set[int] = set()  # sequence numbers seen
        self.at: dict[float, np.ndarray] = {}  # without a network: state by time
        self.expected = 0  # messages of instants <= the agent's current instant

    def receive(self, m: wire.Message) -> None:
        if m.seq in self.received and self.sl.network is not None:
            return  # a repeat (the plant sends an instant again when an input is slow)
        self.received.add(m.seq)
        net = self.sl.network
        if net is None:
            self.at[m.t] = m.values
            return
        u_loss, u_jitter = link_draws(net.seed, np.array([self.link]), np.array([m.seq]))
        if u_loss[0] >= net.loss:
            self.flight.append((m.t + net.delay + net.jitter * u_jitter[0], m.t, m.values))

    def ready(self, t: float) -> bool:
        """Whether every message of an instant ``<= t`` is here (lockstep)."""
        if self.sl.network is None:
            return t in self.at
        while self.phase + self.expected * self.period <= t:
            self.expected += 1
        return all(k in self.received for k in range(self.expected))

    def state(self, t: float) -> np.ndarray:
        """The neighbour's block of the view at ``t``."""
        if self.sl.network is None:
            older = [s for s in self.at if s <= t]
            if not older:
                return self.held
            s = max(older)
            for old in [s2 for s2 in self.at if s2 < s]:
                del self.at[old]
            return self.at[s]
        keep = []
        for usable, measured, values in self.flight:
            if usable <= t:
                if measured > self.held_time:
                    self.held_time, self.held = measured, values
            else:
                keep.append((usable, measured, values))
        self.flight = keep
        return self.held


def run_agent(spec, agent_id: int, sets=None, connect=(), listen=(), timeout: float = 10.0, log=None) -> int:
    """Run agent ``agent_id``'s controller until the plant says the run is over; returns the
    number of inputs published. ``deploy-failed`` errors: a continuous controller, a state it
    cannot receive, a bad endpoint, no plant within ``timeout`` seconds (or a silent one)."""
    from ..run import resolve_simulation_options

    result = checked(spec, sets)
    sl = agent_slice(result, int(agent_id), resolve_simulation_options(result).saturation)
    sc = sl.scenario
    session = open_session(listen, connect)
    beat = None
    try:
        states = inbox(session, [wire.key(sc, sl.agent_id, "state"), wire.key(sc, wire.PLANT_ID, "status")]
                       + [wire.key(sc, j, "state") for j in sl.neighbours])
        inputs = session.declare_publisher(wire.key(sc, sl.agent_id, "input"))
        status = [wire.READY, wire.LOCKSTEP, -1.0]
        beat = Heartbeat(session.declare_publisher(wire.key(sc, sl.agent_id, "status")), sl.agent_id, status)
        links = {j: _Link(sl, j) for j in sl.neighbours}
        own_key = wire.key(sc, sl.agent_id, "state")
        plant_key = wire.key(sc, wire.PLANT_ID, "status")
        prefix = f"stlagc/{sc}/"
        pending: list[wire.Message] = []
        done: dict[float, np.ndarray] = {}
        plant_seen, lockstep, published = None, True, 0
        start = time.monotonic()
        while True:
            try:
                k, payload = states.get(timeout=0.2)
            except queue.Empty:
                k = None
            now = time.monotonic()
            if k is not None:
                m = wire.decode(payload)
                if k == plant_key:
                    plant_seen = now
                    lockstep = m.values[1] == wire.LOCKSTEP
                    if m.values[0] == wire.DONE:
                        return published
                    continue
                if k == own_key:
                    if m.t in done:  # the plant asks again: the input was sent, maybe lost
                        inputs.put(wire.encode(sl.agent_id, m.t, m.seq, done[m.t]))
                    else:
                        pending.append(m)
                else:
                    links[int(k[len(prefix):].split("/")[0])].receive(m)
            if plant_seen is None and now - start > timeout:
                raise deploy_error(f"agent {sl.agent_id}: no plant answered within {timeout:g} s on "
                                   f"{', '.join((*connect, *listen)) or 'no endpoint'}",
                                   "start 'stlagc plant' first and give its --listen endpoint to --connect")
            if plant_seen is not None and now - plant_seen > max(timeout, STATUS_TIMEOUT):
                raise deploy_error(f"agent {sl.agent_id}: the plant's status key has been silent for "
                                   f"{now - plant_seen:.1f} s: it stopped without saying the run was over")
            while pending and (not lockstep or all(link.ready(pending[0].t) for link in links.values())):
                m = pending.pop(0)
                u = sl.input(m.t, m.values, {j: link.state(m.t) for j, link in links.items()})
                if not np.all(np.isfinite(u)):
                    raise deploy_error(f"agent {sl.agent_id}'s input at t = {m.t:.6g} is not finite")
                done = {m.t: u}
                inputs.put(wire.encode(sl.agent_id, m.t, m.seq, u))
                published += 1
                status[0] = wire.RUNNING
    finally:
        if beat is not None:
            beat.close()
        session.close()
