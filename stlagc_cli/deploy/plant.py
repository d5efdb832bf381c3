"""``stlagc plant SPEC --out DIR``: the physical world of a deployment.

Every agent's dynamics and couplings are the library's sampled-data run
(:func:`~stlagc_cli.simulation.sampled.simulate_sampled`), with one change: the controller is
remote. At each control instant the plant publishes the measured state of every agent due
(``stlagc/<scenario>/<id>/state``, sequence = the agent's instant ``k``; without a network, the
due agents' communication neighbours too, measured at the same instant), collects the due
agents' inputs (``/input``) and holds each as received, applied after the agent's declared
delay. ``lockstep``: the clock waits for every due agent's input (the run is ``stlagc
simulate``'s); real time: the instant ``t`` is published at wall time ``t / speed`` after the
start and an input not back before the agent's next instant is a deadline miss (the input
held is the previous one).

An agent whose status key is silent for :data:`~stlagc_cli.deploy.common.STATUS_TIMEOUT`
(killed, crashed, unplugged) is dead from that instant on: its last input is held (zero if it
never sent one), and the run's ledger records the cause ``deployed`` at that agent and time.
"""

from __future__ import annotations

import dataclasses
import json
import queue
import time

import numpy as np

from ..simulation.sampled import distance2_colours, links_of, network_of
from ..simulation.sampled_loop import link_draws
from . import wire
from .bus import deploy_error, inbox, open_session
from .common import STATUS_TIMEOUT, Heartbeat, checked

#: A lockstep instant whose inputs have not all come back after this long [s] is published again.
RESEND = 1.0


class _Remote:
    """The controller of the plant's run: every instant's inputs over Zenoh.

    One process per agent: a deployment has tens of agents, not 10^6, so the per-instant
    loops over the due agents (publishing, collecting) are Python loops by design."""

    def __init__(self, plan, session, lockstep: bool, speed: float, kills: dict, status: list, x0: np.ndarray):
        L = plan.layout
        c = plan.control
        self.plan, self.lockstep, self.speed, self.kills, self.status = plan, lockstep, speed, dict(kills), status
        self.ids = L.agent_ids()
        self.A, self.m = L.n_agents, L.n_input
        self.period = np.where(c.sampled, c.period, np.inf)
        self.phase = c.phase
        self.count = np.zeros(self.A, np.int64)
        self.column_agent = L.column_agents()
        self.state_cols = [np.flatnonzero(self.column_agent == a) for a in range(self.A)]
        input_agent = np.concatenate([np.repeat(np.arange(f.agent_offset, f.agent_offset + f.count), f.n_input)
                                      for f in L.families])
        self.input_cols = [np.flatnonzero(input_agent == a) for a in range(self.A)]
        self.last = np.zeros(self.m)  # each agent's last input (held when it is gone)
        self.src, self.dst = links_of(plan)
        self.network = c.network
        self.colour = distance2_colours(self.A, self.src, self.dst) if c.network is not None else None
        self.mirror = network_of(plan, x0)  # the declared network's buffers, for the message log
        self.link_sent = np.zeros(len(self.src), np.int64)
        self.link_lost = np.zeros(len(self.src), np.int64)
        self.link_ages: list[list[float]] = [[] for _ in self.src]
        self.neighbours = [np.unique(np.concatenate([self.src[self.dst == a], self.dst[self.src == a]]))
                           for a in range(self.A)]
        sc = plan.name
        self.pub_state = [session.declare_publisher(wire.key(sc, int(i), "state")) for i in self.ids]
        self.box = inbox(session, [f"stlagc/{sc}/*/input", f"stlagc/{sc}/*/status"])
        self.index = {int(i): a for a, i in enumerate(self.ids)}
        self.inputs_in: dict[tuple[int, float], tuple[np.ndarray, float]] = {}  # (values, wall time received)
        self.heard = np.full(self.A, -np.inf)  # wall time of each agent's last status
        self.dead_at = np.full(self.A, np.nan)  # scenario time each agent was taken as gone
        self.timed_out = np.zeros(self.A, bool)
        self.misses = np.zeros(self.A, np.int64)
        self.latency: list[list[float]] = [[] for _ in range(self.A)]
        self.lag: list[float] = []  # real time: how late each instant was published [s, wall]
        self.t0_wall: float | None = None
        self.instants = 0

    # ------------------------------------------------------------------ messages
    def drain(self, wait: float) -> None:
        try:
            item = self.box.get(timeout=wait) if wait > 0 else self.box.get_nowait()
        except queue.Empty:
            return
        while item is not None:
            k, payload = item
            m = wire.decode(payload)
            a = self.index.get(m.agent)
            if a is not None:
                if k.endswith("/status"):
                    self.heard[a] = time.monotonic()
                else:
                    self.inputs_in[(a, m.t)] = (m.values, time.monotonic())
            try:
                item = self.box.get_nowait()
            except queue.Empty:
                item = None

    def wait_for_agents(self, seconds: float) -> None:
        """Until every agent's status key has spoken (a late agent is waited for)."""
        end = time.monotonic() + seconds
        while not np.isfinite(self.heard).all():
            if time.monotonic() > end:
                missing = [int(i) for i in self.ids[~np.isfinite(self.heard)]]
                raise deploy_error(f"the plant waited {seconds:g} s for agent(s) {', '.join(map(str, missing[:10]))}"
                                   f"{' ...' if len(missing) > 10 else ''}, which never answered",
                                   "start 'stlagc agent SPEC --id ID --connect ENDPOINT' for every agent")
            self.drain(0.05)
        time.sleep(0.2)  # every agent's subscriptions reach the plant before the first state

    def _alive(self, a: int) -> bool:
        return np.isnan(self.dead_at[a])

    def _gone(self, a: int, t: float) -> bool:
        if self._alive(a) and time.monotonic() - self.heard[a] > STATUS_TIMEOUT:
            self.dead_at[a], self.timed_out[a] = t, True
        return not self._alive(a)

    # ------------------------------------------------------------------ one instant
    def inputs(self, V, t):
        due = np.isfinite(self.period) & (self.phase + self.count * self.period <= t)
        seq = self.count.copy()
        self.count[due] += 1
        self.instants += 1
        agents = [int(a) for a in np.flatnonzero(due)]
        if self.network is None:
            x = np.asarray(V, float)
            published = np.unique(np.concatenate([agents, *[self.neighbours[a] for a in agents]]))
            self.link_sent[due[self.dst]] += 1  # a perfect network: every state of the instant arrives, age 0
        else:
            colour = self.colour
            assert colour is not None  # built with the network
            colours = np.unique(colour[due])
            row = np.full(self.A, -1, np.int64)
            row[due] = np.searchsorted(colours, colour[due])
            rows = np.atleast_2d(V)
            x = np.full(self.plan.layout.n_state, np.nan)
            for a in agents:
                x[self.state_cols[a]] = rows[row[a], self.state_cols[a]]
            published = np.asarray(agents, np.int64)
            self._log_links(t, due, seq, x)
        for a, when in list(self.kills.items()):
            if t >= when and due[a]:
                self._kill(a, t)
        if not self.lockstep:
            self._pace(t)
        sent = time.monotonic()
        self._publish(t, seq, x, published)
        waiting = [a for a in agents if self._alive(a)]
        limit = None if self.lockstep else sent + float(np.min(self.period[agents])) / self.speed
        last_send = sent
        while waiting:
            self.drain(0.01)
            now = time.monotonic()
            still = []
            for a in waiting:
                got = self.inputs_in.pop((a, t), None)
                if got is not None:
                    self.last[self.input_cols[a]] = got[0]
                    self.latency[a].append(got[1] - sent)
                elif not self._gone(a, t):
                    still.append(a)
            waiting = still
            if limit is not None and now > limit:
                self.misses[waiting] += 1
                break
            if waiting and self.lockstep and now - last_send > RESEND:
                self._publish(t, seq, x, published)
                last_send = now
        self.inputs_in = {k: v for k, v in self.inputs_in.items() if k[1] > t}
        self.status[1] = wire.LOCKSTEP if self.lockstep else wire.REALTIME
        if self.network is None:
            return self.last.copy()
        U = np.tile(self.last, (len(colours), 1))
        return U if np.ndim(V) == 2 else U[0]

    def _publish(self, t, seq, x, agents) -> None:
        for a in agents:
            self.pub_state[a].put(wire.encode(int(self.ids[a]), t, int(seq[a]), x[self.state_cols[a]]))

    def _pace(self, t: float) -> None:
        if self.t0_wall is None:
            self.t0_wall = time.monotonic() - t / self.speed
        ahead = self.t0_wall + t / self.speed - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
        self.lag.append(max(0.0, -ahead))

    def _kill(self, a: int, t: float) -> None:
        """Ask for agent ``a``'s process to be killed (the launcher does it) and take it as gone
        once its status key times out (or after 10 s)."""
        del self.kills[a]
        self.status[2] = float(self.ids[a])
        end = time.monotonic() + 10.0
        while time.monotonic() < end and time.monotonic() - self.heard[a] <= STATUS_TIMEOUT:
            self.drain(0.05)
        self.timed_out[a] = time.monotonic() - self.heard[a] > STATUS_TIMEOUT
        self.dead_at[a] = t
        self.status[2] = -1.0

    def _log_links(self, t, due, seq, x) -> None:
        net, mirror = self.network, self.mirror
        assert net is not None and mirror is not None  # called for a declared network only
        senders = np.flatnonzero(due[self.src])
        if len(senders):
            u_loss, _ = link_draws(net.seed, senders, seq[self.src[senders]])
            self.link_sent[senders] += 1
            self.link_lost[senders] += u_loss < net.loss
        mirror.deliver(t)
        mirror.send(t, due, seq, np.where(np.isnan(x), 0.0, x))
        mirror.deliver(t)
        into = np.flatnonzero(due[self.dst])
        for link in into:
            if np.isfinite(mirror.held_time[link]):  # the age of the message the view holds
                self.link_ages[link].append(t - mirror.held_time[link])

    # ------------------------------------------------------------------ the log
    def messages(self, mode: str) -> dict:
        def pct(values):
            v = np.asarray(values, float)
            return {f"p{q}": float(np.percentile(v, q)) for q in (50, 90, 99)} if len(v) else None

        ids = self.ids
        links = [{"from": int(ids[s]), "to": int(ids[d]), "sent": int(self.link_sent[k]),
                  "received": int(self.link_sent[k] - self.link_lost[k]), "lost": int(self.link_lost[k]),
                  "age_s": pct(self.link_ages[k])} for k, (s, d) in enumerate(zip(self.src, self.dst))]
        agents = [{"id": int(ids[a]), "deadline_misses": int(self.misses[a]),
                   "input_latency_s": pct(self.latency[a]),
                   "gone_at": None if self._alive(a) else float(self.dead_at[a]),
                   "status_timed_out": bool(self.timed_out[a])} for a in range(self.A)]
        return {"format": "stlagc messages 1", "mode": mode, "instants": self.instants,
                "network": None if self.network is None else dataclasses.asdict(self.network),
                "links": links, "agents": agents,
                "publish_lag_s": pct(self.lag) if mode == "realtime" else None}


class _RemoteController:
    """What ``simulate_sampled`` reads of a controller: ``inputs`` (remote) and ``smoothing``."""

    def __init__(self, remote: _Remote, smoothing):
        self.inputs, self.smoothing = remote.inputs, smoothing


class _Loop:
    """The run's loop for ``simulate_sampled``: the model's plant, the remote controller."""

    def __init__(self, base, remote: _Remote):
        self.plant, self.disturbance = base, None
        self.controller = _RemoteController(remote, base.smoothing)
        self.input_measures, self.funnel_margin = base.input_measures, base.funnel_margin
        self.families, self.groups, self.agent_ids = base.families, base.groups, base.agent_ids


def run_plant(spec, out, sets=None, listen=(), connect=(), lockstep: bool = True, speed: float = 1.0,
              kills: dict | None = None, wait: float = 60.0):
    """Run the plant of ``spec`` against the agents' processes and write the results directory
    ``out`` (plus ``messages.json``). ``kills``: agent id -> scenario time at which the plant
    asks its status key's ``kill_request`` (``stlagc launch --kill``). Returns ``(verdict, messages)``."""
    from ..outputs.results_dir import prepare_directory, write_results
    from ..atomic import write_text_atomic
    from ..run import resolve_simulation_options
    from ..simulation.controller import ClosedLoop
    from ..simulation.integrate import run_setup, sample_grid
    from ..simulation.sampled import simulate_sampled
    from .slice import agent_index, refuse

    result = checked(spec, sets)
    plan = result.plan
    ids = plan.layout.agent_ids()
    for i in range(len(ids)):  # every agent must be deployable: the same refusal as its process
        refuse(result, i)
    options = resolve_simulation_options(result)
    if speed <= 0:
        raise deploy_error(f"--speed {speed:g}: a speed must be positive", "e.g. --speed 1 (wall time = scenario time)")
    out = prepare_directory(out)
    session = open_session(listen, connect)
    beat = None
    try:
        status = [wire.READY, wire.LOCKSTEP if lockstep else wire.REALTIME, -1.0]
        beat = Heartbeat(session.declare_publisher(wire.key(plan.name, wire.PLANT_ID, "status")), wire.PLANT_ID,
                         status)
        x0 = plan.x0.copy()
        remote = _Remote(plan, session, lockstep, speed, {agent_index(plan, int(k)): float(v)
                                                          for k, v in (kills or {}).items()}, status, x0)
        remote.wait_for_agents(wait)
        status[0] = wire.RUNNING
        base = ClosedLoop(plan, result.funnels, options.saturation)
        horizon, resolution, t_eval = sample_grid(plan, options)
        wall = time.perf_counter()
        sim = simulate_sampled(plan, result.funnels, _Loop(base, remote), x0, options, horizon, resolution, t_eval)
        wall = time.perf_counter() - wall
        status[0] = wire.DONE
        for _ in range(3):
            beat.beat()
            time.sleep(0.05)
        gone = [(int(ids[a]), float(remote.dead_at[a])) for a in range(len(ids)) if not remote._alive(a)]
        mode = "lockstep" if lockstep else "realtime"
        sim = dataclasses.replace(sim, setup=run_setup(plan, options, None, None),
                                  stats=dataclasses.replace(sim.stats, deployed={"mode": mode, "speed": speed,
                                                                                 "gone": gone, "wall_time_s": wall}))
        messages = remote.messages(mode)
        write_text_atomic(out / "messages.json", json.dumps(messages, indent=1) + "\n")
        verdict = write_results(out, result, sim)
        return verdict, messages
    finally:
        if beat is not None:
            beat.close()
        session.close()
