"""The compiled plan: a plain, picklable value that every later stage reads.

Nothing here holds a lark tree, a file handle or a closure, so a plan can be sent to
another process (the future ``stlagc sweep``) and ``simulate`` stays a pure function of
(plan, initial state, options).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..language import ast
from ..diagnostics import Diagnostic, Span
from ..expr.lowered import Node
from .control import ControlPlan
from .input_limits import FamilyLimits
from .layout import FamilyLayout, Layout
from .dynamics import Model
from ..language.scenario import Options

G_KIND, F_KIND, FG_KIND, TRUE_KIND = 0, 1, 2, 3
KIND_NAMES = {G_KIND: "G", F_KIND: "F", FG_KIND: "FG", TRUE_KIND: "true"}


@dataclasses.dataclass(frozen=True, eq=False)
class TaskGroup:
    """One task rule of a family (``for: 3..N-2``), lowered for all the members it covers.

    ``literals`` are the predicate functions ``P_l`` of the conjunction psi (negations
    already folded in: ``not mu`` is ``-P``), sharing leaf slots ``cols``.
    """

    family: str
    text: str
    span: Span
    phi: ast.Phi | None
    agents: np.ndarray  # (M,) global agent indices
    ids: np.ndarray  # (M,) agent ids
    kind: int
    a: np.ndarray  # (M,) outer interval
    b: np.ndarray
    c: np.ndarray  # (M,) inner interval (FG) or 0
    d: np.ndarray
    literals: tuple[Node, ...]
    literal_spans: tuple[Span, ...]
    literal_texts: tuple[str, ...]
    cols: tuple[np.ndarray, ...]  # per leaf slot: (M,) or (M, k) global state columns

    @property
    def size(self) -> int:
        return len(self.agents)


@dataclasses.dataclass(frozen=True, eq=False)
class AgentTasks:
    """Every agent's task shape, gathered from the task groups; arrays of shape ``(A,)``.

    ``kind`` is ``TRUE_KIND`` (and every bound 0) for an agent no task rule covers;
    ``group`` is its task group index, -1 for none.
    """

    kind: np.ndarray
    a: np.ndarray  # outer interval [a, b] (time units of the scenario)
    b: np.ndarray
    c: np.ndarray  # inner interval [c, d] of F[a,b] G[c,d]; 0 otherwise
    d: np.ndarray
    group: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class CouplingTerm:
    """``h`` contribution to component row ``rows`` (local offset) of members ``agents``."""

    agents: np.ndarray  # (M,) global agent indices the term belongs to
    rows: tuple[int, ...]
    node: Node
    cols: tuple[np.ndarray, ...]
    span: Span


@dataclasses.dataclass(frozen=True, eq=False)
class FamilyPlan:
    layout: FamilyLayout
    model: Model
    coupling: tuple[CouplingTerm, ...]
    span: Span
    dynamics_span: Span  # the family's `dynamics:` entry, where input diagnostics point
    limits: FamilyLimits | None = None  # the family's `inputs:` entry


@dataclasses.dataclass(frozen=True, eq=False)
class Plan:
    name: str
    file: str
    description: str
    parameters: dict[str, float]
    options: Options
    layout: Layout
    families: tuple[FamilyPlan, ...]
    tasks: tuple[TaskGroup, ...]
    x0: np.ndarray  # (n,)
    communication: np.ndarray  # (E, 2) agent indices, undirected, i < j
    focus: tuple[int, ...]  # agent ids the report should plot
    warnings: tuple[Diagnostic, ...] = ()
    #: parameters that shape the team (read as an agent id, a selector, a neighbour, an
    #: index), each with the span of its first such read: a deployment or a campaign may not
    #: change them (``compiler.lowering.ShapingCollector``)
    shaping: dict[str, Span] = dataclasses.field(default_factory=dict)
    #: where the file sets ``options.simulation.resolution`` and ``.horizon`` (the keys it sets)
    option_spans: dict[str, Span] = dataclasses.field(default_factory=dict)

    control: ControlPlan | None = None  # sampled-data control and the network, or None

    def samples_span(self, options) -> Span:
        """Where a refusal of the run's sample count points: the file's ``resolution`` when the
        run uses it, else its ``horizon`` when the run uses that, else the whole file (both
        defaults, or values given on the command line)."""
        written = self.options.simulation
        for key in ("resolution", "horizon"):
            value = getattr(options, key, None)
            if value is not None and value == getattr(written, key) and key in self.option_spans:
                return self.option_spans[key]
        return Span(self.file, 0, 0, 0, 0)

    def task_of_agent(self) -> tuple[np.ndarray, np.ndarray]:
        """For every agent: (task group index, position in the group); -1 for none."""
        A = self.layout.n_agents
        group = np.full(A, -1, np.int64)
        pos = np.full(A, -1, np.int64)
        for k, t in enumerate(self.tasks):
            group[t.agents] = k
            pos[t.agents] = np.arange(t.size)
        return group, pos

    def agent_tasks(self) -> AgentTasks:
        """Every agent's task kind and interval bounds (the synthesis and the monitor read these)."""
        A = self.layout.n_agents
        kind = np.full(A, TRUE_KIND)
        group = np.full(A, -1)
        a, b, c, d = (np.zeros(A) for _ in range(4))
        for k, t in enumerate(self.tasks):
            kind[t.agents], a[t.agents], b[t.agents], c[t.agents], d[t.agents] = t.kind, t.a, t.b, t.c, t.d
            group[t.agents] = k
        return AgentTasks(kind, a, b, c, d, group)
