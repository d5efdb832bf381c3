"""The control clocks and the network of a scenario (``options.control``, a family's
``control:``, ``network:``), compiled to per-agent arrays.

A family's ``control:`` overrides ``options.control`` key by key; ``phase`` is an
expression of the member index ``i`` and the parameters, lowered by the project's own
grammar (never evaluated as text) in one pass over the family's members.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..expr.lowered import Const
from .context import Context
from .layout import Layout
from .lowering import LeafTable, Scope


@dataclasses.dataclass(frozen=True, eq=False)
class NetworkPlan:
    """Every communication link: ``delay`` + uniform jitter in ``[0, jitter]`` [time units],
    lost with probability ``loss``; draws from ``(seed, link, message)``."""

    delay: float
    jitter: float
    loss: float
    seed: int


@dataclasses.dataclass(frozen=True, eq=False)
class ControlPlan:
    """Every agent's controller clock, ``(A,)`` arrays.

    Attributes
    ----------
    period : (A,) seconds between control instants; NaN: the agent's controller is continuous
    phase : (A,) first control instant, in ``[0, period)`` (0 for a continuous agent)
    delay : (A,) measurement-to-actuation latency [time units] (0 for a continuous agent)
    network : the links' delays and losses, or None (every state is read exactly, at once)
    """

    period: np.ndarray
    phase: np.ndarray
    delay: np.ndarray
    network: NetworkPlan | None = None

    @property
    def sampled(self) -> np.ndarray:
        """(A,) bool: agents whose input is computed at instants and held."""
        return np.isfinite(self.period)

    @property
    def changes_the_loop(self) -> bool:
        """Whether a run differs from the continuous loop at all."""
        return bool(self.sampled.any()) or self.network is not None

    def describe(self) -> str:
        """One line for people: the periods, delays and the network."""
        parts = []
        s = self.sampled
        if s.any():
            p, d = np.unique(self.period[s]), np.unique(self.delay[s])
            parts.append("period " + (f"{p[0]:g}" if len(p) == 1 else f"{p.min():g}..{p.max():g}") + " s"
                         + (", delay " + (f"{d[0]:g}" if len(d) == 1 else f"{d.min():g}..{d.max():g}") + " s"
                            if d.max() > 0 else ""))
            if (~s).any():
                parts.append(f"{int((~s).sum()):,} agent(s) continuous")
        if self.network is not None:
            n = self.network
            parts.append(f"network delay {n.delay:g} s + jitter {n.jitter:g} s, loss {n.loss:g}, seed {n.seed}")
        return "sampled-data control: " + "; ".join(parts)

    def to_json(self) -> dict:
        s = self.sampled
        return {"sampled_agents": int(s.sum()),
                "period": sorted({float(v) for v in np.unique(self.period[s])}) if s.any() else [],
                "delay": sorted({float(v) for v in np.unique(self.delay[s])}) if s.any() else [],
                "network": None if self.network is None else dataclasses.asdict(self.network)}


def compile_control(ctx: Context, layout: Layout, tasks=(), communication: np.ndarray | None = None
                    ) -> ControlPlan | None:
    """The :class:`ControlPlan` of the scenario, None when it declares no ``control:`` and no
    ``network:`` (the continuous loop, bit for bit today's). Diagnostics go to ``ctx.col``.

    With a network, every two agents one task reads must be linked: agent i's input of eq.
    ``controller`` sums ``d rho_j / d x_i J_j eps_j`` over the tasks j that read i, and each
    of those needs the state of every agent task j reads (``tasks``, the plan's task groups;
    ``communication`` ``(E, 2)`` agent indices)."""
    sc = ctx.sc
    default = sc.options.control
    if default is None and sc.network is None and all(spec.control is None for spec in sc.agents):
        return None
    A = layout.n_agents
    period, phase, delay = np.full(A, np.nan), np.zeros(A), np.zeros(A)
    for k, (spec, fam) in enumerate(zip(sc.agents, layout.families)):
        merged, origin = {}, {}
        for where, entry in ((("options", "control"), default), (("agents", k, "control"), spec.control)):
            if entry is None:
                continue
            for key in entry.model_fields_set:
                merged[key], origin[key] = getattr(entry, key), where + (key,)
        p = merged.get("period")
        rows = slice(fam.agent_offset, fam.agent_offset + fam.count)
        if p is None:
            for key in ("delay", "phase"):
                value = merged.get(key)
                if value not in (None, 0, 0.0):
                    ctx.col.error("bad-control", f"family '{fam.name}': a control {key} needs a period (its "
                                  "controller is continuous)", ctx.doc.span_of(origin[key]),
                                  hint="give control.period, or remove the " + key)
            continue
        period[rows] = p
        delay[rows] = merged.get("delay", 0.0)
        if "phase" in merged:
            path = origin["phase"]
            scope = Scope.of_members(layout, ctx.params, fam, np.arange(fam.count), "a control phase",
                                     allow_state=False)
            before = len(ctx.col.errors)
            node = ctx.lowered(path, merged["phase"], scope, LeafTable())
            if len(ctx.col.errors) > before:
                continue
            if not isinstance(node, Const) or node.size != 1:
                ctx.col.error("bad-control", "a control phase must be a scalar expression of i and the parameters",
                              ctx.doc.span_of(path))
                continue
            value = np.broadcast_to(np.asarray(node.value, float), (fam.count,))
            bad = np.flatnonzero(~np.isfinite(value) | (value < 0) | (value >= p))
            if bad.size:
                ctx.col.error("bad-control", f"family '{fam.name}': the control phase of member "
                              f"{int(fam.first_id + bad[0])} is {value[bad[0]]:g}, outside [0, period = {p:g})",
                              ctx.doc.span_of(path), hint="a phase places the first control instant inside the "
                              "first period")
                continue
            phase[rows] = value
    network = None
    if sc.network is not None:
        n = sc.network
        network = NetworkPlan(float(n.delay), float(n.jitter), float(n.loss), int(n.seed))
        if np.isnan(period).any():
            first = int(np.flatnonzero(np.isnan(period))[0])
            ctx.col.error("bad-control", f"a network needs a sampled controller on every agent; agent "
                          f"{int(layout.agent_ids()[first])}'s is continuous", ctx.doc.key_span(("network",)),
                          hint="give options.control.period (messages are sent at the sender's control instants)")
        unlinked = unlinked_task_pair(layout, tasks, communication)
        if unlinked is not None:
            a, b, owner = (int(v) for v in layout.agent_ids()[list(unlinked)])
            ctx.col.error("bad-control", f"over a network, agent {a}'s controller needs agent {b}'s state (both are "
                          f"read by agent {owner}'s task), but no communication link joins them",
                          ctx.doc.key_span(("network",)), hint="link every two agents that one task reads "
                          "(communication: or communicates_with:): the network carries states only over links")
    return ControlPlan(period, phase, delay, network)


def unlinked_task_pair(layout: Layout, tasks, communication: np.ndarray | None) -> tuple[int, int, int] | None:
    """``(a, b, owner)`` agent indices: two different agents the task of ``owner`` reads with no
    communication link between them (the first found), or None. One pass per task group."""
    A = layout.n_agents
    comm = np.zeros((0, 2), np.int64) if communication is None else np.asarray(communication, np.int64)
    linked = np.unique(np.concatenate([comm[:, 0] * A + comm[:, 1], comm[:, 1] * A + comm[:, 0]]))
    column_agent = layout.column_agents()
    for t in tasks:
        reads = [column_agent[c].reshape(len(t.agents), -1) for c in t.cols]
        if not reads:
            continue
        R = np.concatenate(reads, axis=1)  # (M, s) agents each member's task reads
        for p in range(R.shape[1]):
            for q in range(p + 1, R.shape[1]):
                a, b = R[:, p], R[:, q]
                key = a * A + b
                pos = np.minimum(np.searchsorted(linked, key), max(len(linked) - 1, 0))
                bad = (a != b) & ((linked[pos] != key) if len(linked) else True)
                if np.any(bad):
                    k = int(np.flatnonzero(bad)[0])
                    return int(a[k]), int(b[k]), int(t.agents[k])
    return None


def with_control(plan, *, period: float | None = None, delay: float | None = None,
                 network: dict | None = None):
    """``plan`` with its control clocks changed (what a campaign sample sets): ``period`` and
    ``delay`` for every agent (None: keep the plan's; a plan without ``control:`` starts from
    the continuous loop, phase 0), ``network`` a mapping of :class:`NetworkPlan` fields over
    the plan's network (or over a perfect one: delay, jitter, loss 0, seed 0). The plan's
    ``communication`` must then join every two agents one task reads (as ``check`` demands)."""
    A = plan.layout.n_agents
    c = plan.control or ControlPlan(np.full(A, np.nan), np.zeros(A), np.zeros(A))
    p = c.period if period is None else np.full(A, float(period))
    d = c.delay if delay is None else np.full(A, float(delay))
    phase = np.where(np.isfinite(p), np.minimum(c.phase, np.where(np.isfinite(p), p, 0.0) * (1 - 1e-12)), 0.0)
    net = c.network
    if network is not None:
        base = dataclasses.asdict(net) if net is not None else {"delay": 0.0, "jitter": 0.0, "loss": 0.0, "seed": 0}
        net = NetworkPlan(**(base | dict(network)))
    return dataclasses.replace(plan, control=ControlPlan(p, phase, d, net))
