"""One agent's part of the compiled controller: what ``stlagc agent --id ID`` holds.

The slice is the library's own controller (``ClosedLoop.inputs``, eq. ``controller``)
evaluated on the agent's *view*: its own block its measurement, each communication
neighbour's block that neighbour's latest message, every other block NaN (as the sampled
loop's views, :mod:`stlagc_cli.simulation.sampled`). The input of agent ``i`` sums the tasks
that read ``i``, and those read only the agents they name; a slice whose tasks read an agent
that is neither ``i`` nor a communication neighbour would read NaN, so it is refused when the
process starts (:func:`missing_link`), never read silently.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..diagnostics import StlagcError, error
from ..compiler.control import NetworkPlan
from ..simulation.controller import ClosedLoop
from ..simulation.sampled import links_of


@dataclasses.dataclass(frozen=True, eq=False)
class AgentSlice:
    """Agent ``agent_id``'s controller and what it receives.

    Attributes
    ----------
    scenario : the scenario's name (the keys' second part)
    agent_id, index : the agent's id and its index in the layout
    n_state : size of the team's state (the view's length)
    state_cols, input_cols : the agent's own state and input columns, in layout order
    neighbours : communication neighbours' ids, ascending
    neighbour_cols : id -> that neighbour's state columns
    neighbour_x0 : id -> that neighbour's initial state (what a neighbour never heard from reads as)
    in_link : id -> index of the directed link neighbour -> agent (``links_of``), for ``link_draws``
    clocks : id (the agent and its neighbours) -> (period, phase) [s]
    delay : the agent's measurement-to-actuation delay [s]
    network : the plan's ``NetworkPlan`` or None
    loop : the library's controller
    """

    scenario: str
    agent_id: int
    index: int
    n_state: int
    state_cols: np.ndarray
    input_cols: np.ndarray
    neighbours: tuple[int, ...]
    neighbour_cols: dict
    neighbour_x0: dict
    in_link: dict
    clocks: dict
    delay: float
    network: NetworkPlan | None
    loop: ClosedLoop

    @property
    def period(self) -> float:
        return self.clocks[self.agent_id][0]

    def view(self, own: np.ndarray, neighbour_states: dict) -> np.ndarray:
        """(n_state,) the view: own block, neighbours' blocks, NaN elsewhere."""
        v = np.full(self.n_state, np.nan)
        v[self.state_cols] = own
        for j, xj in neighbour_states.items():
            v[self.neighbour_cols[j]] = xj
        return v

    def input(self, t: float, own: np.ndarray, neighbour_states: dict) -> np.ndarray:
        """The agent's input (len(input_cols),) at ``t`` from its measurement and its neighbours'."""
        with np.errstate(all="ignore"):
            return np.asarray(self.loop.inputs(self.view(own, neighbour_states), t), float)[self.input_cols]


def agent_index(plan, agent_id: int) -> int:
    """The layout index of ``agent_id``, or a ``deploy-failed`` error listing the ids."""
    ids = plan.layout.agent_ids()
    where = np.flatnonzero(ids == agent_id)
    if not len(where):
        raise StlagcError(error("deploy-failed", f"the scenario has no agent {agent_id}",
                                hint=f"its agents are {int(ids.min())}..{int(ids.max())}" if len(ids) else None))
    return int(where[0])


def missing_link(plan, index: int) -> tuple[int, int] | None:
    """``(b, owner)`` agent indices: an agent ``b`` whose state agent ``index``'s input reads
    (``b`` is read by the task of ``owner``, which also reads ``index``) with no communication
    link to ``index``; None when every state the input reads can be received."""
    column_agent = plan.layout.column_agents()
    comm = np.asarray(plan.communication, np.int64).reshape(-1, 2)
    linked = set(comm[comm[:, 0] == index, 1].tolist()) | set(comm[comm[:, 1] == index, 0].tolist()) | {index}
    for t in plan.tasks:
        reads = [column_agent[c].reshape(len(t.agents), -1) for c in t.cols]
        if not reads:
            continue
        R = np.concatenate(reads, axis=1)
        rows = np.flatnonzero((R == index).any(axis=1))
        for r in rows:
            for b in np.unique(R[r]).tolist():
                if b not in linked:
                    return int(b), int(t.agents[r])
    return None


def agent_slice(result, agent_id: int, saturation=None) -> AgentSlice:
    """The :class:`AgentSlice` of ``agent_id`` in the checked scenario ``result``; a
    ``deploy-failed`` error for a continuous controller or a state it cannot receive."""
    plan = result.plan
    i = agent_index(plan, agent_id)
    refuse(result, i)
    ids = plan.layout.agent_ids()
    control = plan.control
    column_agent = plan.layout.column_agents()
    input_agent = np.concatenate([np.repeat(np.arange(f.agent_offset, f.agent_offset + f.count), f.n_input)
                                  for f in plan.layout.families])
    src, dst = links_of(plan)
    into = np.flatnonzero(dst == i)
    neighbours = sorted({int(ids[s]) for s in src[into]})
    index_of = {int(ids[k]): k for k in set(src[into].tolist())}
    cols = {j: np.flatnonzero(column_agent == index_of[j]) for j in neighbours}
    period = np.where(np.isfinite(control.period), control.period, np.inf)
    return AgentSlice(
        plan.name, int(agent_id), i, plan.layout.n_state, np.flatnonzero(column_agent == i),
        np.flatnonzero(input_agent == i), tuple(neighbours), cols, {j: plan.x0[cols[j]].copy() for j in neighbours},
        {int(ids[src[l]]): int(l) for l in into},
        {int(ids[k]): (float(period[k]), float(control.phase[k])) for k in [i, *index_of.values()]},
        float(control.delay[i]), control.network, ClosedLoop(plan, result.funnels, saturation))


def refuse(result, i: int) -> None:
    """A ``deploy-failed`` error when agent index ``i`` cannot run in its own process: a
    continuous controller, or a state its input reads that no link brings (:func:`missing_link`)."""
    plan = result.plan
    agent_id = int(plan.layout.agent_ids()[i])
    ids = plan.layout.agent_ids()
    control = plan.control
    if control is None or not np.isfinite(control.period[i]):
        raise StlagcError(error(
            "deploy-failed", f"agent {agent_id}'s controller is continuous: a deployed controller computes its input "
            "at control instants from the messages it has received and holds it, so it needs a period",
            _span(result, ("options",)), hint="give options.control.period (or the family's control: period)"))
    gap = missing_link(plan, i)
    if gap is not None:
        b, owner = gap
        raise StlagcError(error(
            "deploy-failed", f"agent {agent_id}'s controller needs agent {int(ids[b])}'s state (read by agent "
            f"{int(ids[owner])}'s task), but no communication link joins agents {agent_id} and {int(ids[b])}: "
            "its process could not receive that state", _span(result, ("communication",)),
            hint=f"add the link [{agent_id}, {int(ids[b])}] to communication: (or communicates_with:)"))


def _span(result, path):
    from ..diagnostics import UNKNOWN_SPAN
    from ..language.source import load_document

    try:
        doc = load_document(result.plan.file, result.source_text)
        return doc.key_span(path)
    except Exception:  # a span is a help; the message stands without it
        return UNKNOWN_SPAN
