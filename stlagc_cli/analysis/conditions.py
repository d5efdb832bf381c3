"""The paper's conditions, each a :class:`Condition` row plus diagnostics with stable codes.

=====================  ==========================  =====================================
code                   paper                       what is checked
=====================  ==========================  =====================================
task-cycle             Assumption assmp:task       G^t is a DAG (the cycle is printed)
missing-link           Assumption assump:comm.     G^t is covered by G^c
coupling-in-cluster    Sec. III-A                  no coupling between agents of a cluster
cluster-graph          Thms. thm:main_dag/thm:main acyclic -> weak satisfaction suffices,
                                                   cyclic -> uniform strong satisfaction
singular-input         Assumption assmp:lipschitz  g g^T positive definite (at x0)
non-concave            Assumption assmprho1 (i)    every predicate concave
ill-posed              Assumption assmprho1 (ii)   bounded super-level sets
unsatisfiable          Assumption assmprho2 (i)    rho_opt > 0
own-state-unused       Assumption assmprho2 (ii)   every task reads its own agent's state
flat-at-start          Assumption assmprho2 (ii)   d rho_i/d x_i != 0 at x0 (a warning)
=====================  ==========================  =====================================
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from ..diagnostics import Collector
from ..expr.lowered import AFFINE, CONCAVE, CONST, Leaf
from .graphs import Graphs
from ..compiler.dynamics import ExpressionModel
from ..compiler.plan import Plan
from .own_gradient import analyse_own_gradient
from ..wording import all_counted, counted, plural
from ..unique import is_in
from .predicates import GroupAnalysis

MAX_LISTED = 10


class ConditionStatus(enum.StrEnum):
    """What a condition of the paper came to (a ``str``: ``check.json`` writes the value)."""

    OK = "ok"                          # it holds
    VIOLATED = "violated"              # it fails: an error of the check
    RELAXED = "relaxed"                # it fails by the scenario's documented relaxation (relax_rho_max)
    WARNING = "warning"                # it may fail: the check says where
    NOT_APPLICABLE = "not-applicable"  # nothing to check


@dataclasses.dataclass(frozen=True)
class Condition:
    code: str
    label: str
    title: str
    status: ConditionStatus
    details: str

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Theorem:
    label: str | None
    satisfaction: str | None
    text: str

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _ids(plan: Plan) -> np.ndarray:
    return plan.layout.agent_ids()


def check_graphs(plan: Plan, g: Graphs, col: Collector) -> tuple[list[Condition], Theorem]:
    ids = _ids(plan)
    rows: list[Condition] = []
    # Assumption assmp:task -------------------------------------------------------------
    if g.task_cycle is None:
        rows.append(Condition("task-cycle", "assmp:task", "Task dependency graph is acyclic", ConditionStatus.OK,
                              f"{plural(len(g.task), 'dependency edge')}, no directed cycle"))
    else:
        cyc = " -> ".join(str(ids[a]) for a in g.task_cycle)
        first = g.task_cycle[0]
        group, _ = plan.task_of_agent()
        span = plan.tasks[group[first]].span if group[first] >= 0 else plan.families[0].span
        col.error("task-cycle", f"the task dependency graph has a cycle: {cyc}", span,
                  hint="Assumption assmp:task needs a DAG: agent i's task may read agent j only if j's task does "
                       "not (transitively) read i; rewrite one task of the cycle")
        rows.append(Condition("task-cycle", "assmp:task", "Task dependency graph is acyclic", ConditionStatus.VIOLATED,
                              f"cycle {cyc}"))
    # Assumption assump:communication ----------------------------------------------------
    A = plan.layout.n_agents
    comm = g.communication
    key = lambda e: np.minimum(e[:, 0], e[:, 1]) * A + np.maximum(e[:, 0], e[:, 1])  # noqa: E731
    missing = g.task[~is_in(key(g.task), key(comm))] if len(g.task) else g.task
    if len(missing) == 0:
        rows.append(Condition("missing-link", "assump:communication", "Communication covers task dependencies",
                              ConditionStatus.OK, f"{all_counted(len(g.task), 'dependency', 'has', 'have')} a link "
                                    f"({plural(len(comm), 'link')})"))
    else:
        group, _ = plan.task_of_agent()
        for i, j in missing[:MAX_LISTED].tolist():
            t = plan.tasks[group[i]]
            which = _literal_reading(plan, t, i, j)
            col.error("missing-link", f"agent {ids[i]}'s task reads agent {ids[j]}, but they cannot communicate",
                      t.span, hint=f"predicate '{which}' needs the link; add [{ids[i]}, {ids[j]}] under "
                                   "'communication' (Assumption assump:communication)")
        more = len(missing) - MAX_LISTED
        rows.append(Condition("missing-link", "assump:communication", "Communication covers task dependencies",
                              ConditionStatus.VIOLATED,
                              f"{counted(len(missing), 'dependency', 'has', 'have')} no link" +
                              (f" (first {MAX_LISTED} listed)" if more > 0 else "")))
    # Sec. III-A: no coupling inside a cluster --------------------------------------------
    if len(g.intra_cluster_coupling) == 0:
        rows.append(Condition("coupling-in-cluster", "subsec:task", "No dynamical coupling inside a cluster",
                              ConditionStatus.OK,
                              f"{plural(g.n_clusters, 'cluster')}; "
                              f"{all_counted(len(g.coupling), 'coupling', 'runs', 'run')} between clusters"))
    else:
        for j, i in g.intra_cluster_coupling[:MAX_LISTED].tolist():
            fam = plan.families[[f.layout.name for f in plan.families].index(plan.layout.agent_family(i).name)]
            col.error("coupling-in-cluster", f"agent {ids[j]} is coupled into agent {ids[i]}'s dynamics, but both are "
                      f"in cluster {g.cluster_of[i] + 1}", _coupling_span(plan, fam, i, j),
                      hint="the paper assumes N_i^a and N_i^c disjoint (Sec. III-A); couple agents of different "
                           "clusters only, or change the tasks so the clusters split")
        rows.append(Condition("coupling-in-cluster", "subsec:task", "No dynamical coupling inside a cluster",
                              ConditionStatus.VIOLATED,
                              f"{plural(len(g.intra_cluster_coupling), 'coupling')} inside clusters"))
    # Cluster interconnection graph: which theorem ------------------------------------------
    if g.cluster_cycle is None:
        th = Theorem("thm:main_dag", "weak",
                     "the cluster interconnection graph is acyclic: Theorem thm:main_dag applies and weak "
                     "satisfaction of the local contracts suffices")
        rows.append(Condition("cluster-graph", "thm:main_dag", "Cluster interconnection graph", ConditionStatus.OK,
                              f"acyclic ({plural(len(g.cluster_edges), 'edge')} between "
                              f"{plural(g.n_clusters, 'cluster')})"))
    else:
        cyc = " -> ".join(str(k + 1) for k in g.cluster_cycle)
        th = Theorem("thm:main", "uniform strong",
                     f"the cluster interconnection graph is cyclic ({cyc}): Theorem thm:main applies and needs "
                     "uniform strong satisfaction, which the controller of Theorem theorem provides")
        rows.append(Condition("cluster-graph", "thm:main", "Cluster interconnection graph", ConditionStatus.OK,
                              f"cyclic: {cyc}; uniform strong satisfaction required"))
    if any(r.status == ConditionStatus.VIOLATED for r in rows):
        th = Theorem(None, None, "the scenario violates a graph condition; no theorem of the paper applies")
    return rows, th


def _coupling_span(plan: Plan, fam, i: int, j: int):
    """The span of the coupling rule through which agent ``j``'s state enters agent ``i``'s dynamics."""
    lo, hi = plan.layout.agent_slices()[j]
    for term in fam.coupling:
        m = np.flatnonzero(term.agents == i)
        if not m.size:
            continue
        for c in term.cols:
            cc = np.atleast_1d(c[int(m[0])])
            if np.any((cc >= lo) & (cc < hi)):
                return term.span
    return fam.span


def _literal_reading(plan: Plan, t, i: int, j: int) -> str:
    cols_of_j = plan.layout.agent_slices()[j]
    m = int(np.flatnonzero(t.agents == i)[0])
    for lit, text in zip(t.literals, t.literal_texts):
        def leaves(n):
            if isinstance(n, Leaf):
                yield n
            for a in getattr(n, "args", ()):
                yield from leaves(a)
        for leaf in leaves(lit):
            c = np.atleast_1d(t.cols[leaf.slot][m])
            if np.any((c >= cols_of_j[0]) & (c < cols_of_j[1])):
                return text
    return t.text


def check_inputs(plan: Plan, col: Collector) -> Condition:
    """Assumption assmp:lipschitz: g g^T positive definite, checked at every initial state."""
    worst = []
    for fam in plan.families:
        L = fam.layout
        if fam.model is None:
            continue
        X = plan.x0[L.x_offset:L.x_offset + L.count * L.n_state].reshape(L.count, L.n_state)
        G = fam.model.g(X)
        rows = getattr(fam.model, "steered_rows", None)
        if rows is not None:  # a unicycle: g g^T on the states tasks may read (compile refuses the others)
            G = G[:, list(rows), :]
        GG = np.einsum("mij,mkj->mik", G, G)
        lam = np.linalg.eigvalsh(GG)[:, 0] if GG.shape[1] > 1 else GG[:, 0, 0]
        scale = np.maximum(1.0, np.abs(GG).max(axis=(1, 2)))
        bad = np.flatnonzero(lam <= 1e-10 * scale)
        if bad.size:
            m = int(bad[0])
            n_rows, n_in = G.shape[1], G.shape[2]
            short = (f"; with {n_in} input{'s' * (n_in != 1)} for {n_rows} states it is singular everywhere (a "
                     "unicycle: use 'model: unicycle', steered through a point ahead of its axle)"
                     ) if n_in < n_rows and isinstance(fam.model, ExpressionModel) else ""
            col.error("singular-input", f"g g^T is singular for agent {L.first_id + m} of '{L.name}' at its initial "
                      f"state (smallest eigenvalue {lam[m]:.3g})", fam.dynamics_span,
                      hint=f"Assumption assmp:lipschitz needs g(x) g(x)^T > 0 (full row rank, m >= n); for this "
                           f"model it fails {fam.model.singular_where()}" + short)
        worst.append(float(lam.min()) if lam.size else np.inf)
    status = ConditionStatus.VIOLATED if any(w <= 1e-10 for w in worst) else ConditionStatus.OK
    return Condition("singular-input", "assmp:lipschitz", "g g^T positive definite", status,
                     f"smallest eigenvalue of g g^T at x0: {min(worst) if worst else float('nan'):.4g}")


NONCONCAVE_WHY = ("the controller of eq. controller climbs the gradient of rho^psi; a non-concave predicate can "
                  "trap it in a local optimum or saddle point (Assumption assmprho1 (i))")


def check_predicates(plan: Plan, analyses: list[GroupAnalysis], col: Collector) -> list[Condition]:
    ids = _ids(plan)
    rows = []
    n_bad = n_ill = n_unsat = 0
    for t, an in zip(plan.tasks, analyses):
        for shape, span, text in zip(an.curvatures, t.literal_spans, t.literal_texts):
            if shape.curvature not in (CONCAVE, AFFINE, CONST):
                n_bad += 1
                extra = ""
                if text.startswith("not ") and shape.curvature == "convex":
                    extra = ": 'not (norm(..) <= r)' (stay out of a disc) is convex, not concave"
                elif shape.curvature == "convex" and (">=" in text or ">" in text):
                    extra = " (a 'stay out of a region' constraint such as norm(..) >= r)"
                col.error("non-concave", f"predicate '{text}' is {shape.curvature}, not concave{extra}", span,
                          hint=NONCONCAVE_WHY + "; keep norms and abs on the smaller side of '<=' and "
                               "never negate them")
        unsat = np.flatnonzero(~(an.rho_opt_smooth > 0))
        if unsat.size and all(s.curvature in (CONCAVE, AFFINE, CONST) for s in an.curvatures):
            n_unsat += unsat.size
            m = int(unsat[0])
            col.error("unsatisfiable", f"task of agent {ids[t.agents[m]]} can never be satisfied: rho_opt = "
                      f"{an.rho_opt_smooth[m]:.6g} <= 0 ({an.rho_opt_method})" +
                      (f" ({unsat.size} agents of this rule)" if unsat.size > 1 else ""), t.span,
                      hint="Assumption assmprho2 (i) needs sup rho^psi > 0: the conjuncts contradict each other, "
                           "or a smoothing/soft-min option lowers rho_opt below 0")
        ill = np.flatnonzero(~an.well_posed)
        if ill.size:
            n_ill += ill.size
            m = int(ill[0])
            col.warning("ill-posed", f"task of agent {ids[t.agents[m]]} has unbounded super-level sets"
                        + (f" ({ill.size} of {t.size} agents of this rule)" if ill.size > 1 else ""), t.span,
                        hint="Assumption assmprho1 (ii): a relative task such as |T_i - T_j| <= c is invariant when "
                             "both states shift together; boundedness then relies on the cluster's other tasks, "
                             "or conjoin norm(...) <= C as the paper's remark suggests")
    rows.append(Condition("non-concave", "assmprho1", "Predicates are concave (i)",
                          ConditionStatus.VIOLATED if n_bad else ConditionStatus.OK,
                          f"{plural(n_bad, 'non-concave predicate')}"))
    rows.append(Condition("ill-posed", "assmprho1", "Predicates are well posed (ii)",
                          ConditionStatus.WARNING if n_ill else ConditionStatus.OK,
                          f"{plural(n_ill, 'task')} with unbounded super-level sets" if n_ill
                          else "all super-level sets bounded"))
    rows.append(Condition("unsatisfiable", "assmprho2", "rho_opt > 0",
                          ConditionStatus.VIOLATED if n_unsat else ConditionStatus.OK,
                          f"{plural(n_unsat, 'unsatisfiable task')}" if n_unsat else "every task is satisfiable"))
    return rows


OWN_UNUSED_WHY = ("Assumption assmprho2 (ii) needs d rho_i/d x_i != 0: agent i's input u_i = -g_i^T (...) of eq. "
                  "controller moves its robustness only through its own state, so with a task that does not read "
                  "x_i nothing agent i does can move rho_i")


def check_own_gradient(plan: Plan, col: Collector, failed: np.ndarray | None = None) -> Condition:
    """Assumption assmprho2 (ii): every task reads its agent's state, and its gradient there is not 0 at x0.

    ``failed`` (``(A,)`` bool, from the synthesis): agents without a funnel, whose flatness at
    x0 is moot (``empty-funnel-interval`` already says they start at the optimum).
    """
    ids = _ids(plan)
    n_unused = n_flat = n_kink = 0
    for t in plan.tasks:
        own = analyse_own_gradient(plan, t)
        unused = np.flatnonzero(~own.reads_own)
        if unused.size:
            n_unused += unused.size
            a = ids[t.agents[unused[0]]]
            col.error("own-state-unused", f"the task of agent {a} does not read agent {a}'s own state" +
                      (f" ({unused.size} of {t.size} agents of this rule)" if t.size > 1 else ""), t.span,
                      hint=OWN_UNUSED_WHY + "; give the task to an agent whose state it reads, or make it read "
                           "the agent's own state (e.g. x[i])")
        flat_mask = own.flat if failed is None else own.flat & ~failed[t.agents]
        flat = np.flatnonzero(flat_mask)
        if flat.size:
            n_flat += flat.size
            kink = np.flatnonzero(own.on_kink & flat_mask)
            n_kink += kink.size
            a = ids[t.agents[flat[0]]]
            who = (f"{flat.size} of {t.size} agents of this rule (first: agent {a}) start" if t.size > 1
                   else f"agent {a} starts")
            if kink.size:
                lit = t.literal_texts[int(own.kink_literal[kink[0]])]
                why = (f"the initial state sits on the kink of '{lit}' (the argument of its |.| or norm is 0), "
                       "where the smoothed gradient is exactly 0 and the exact one does not exist")
            else:
                why = "the initial state is a stationary point of the robustness"
            col.warning("flat-at-start", f"{who} with d rho_i/d x_i = 0 (Assumption assmprho2 (ii) fails at x0): "
                        + why, t.span,
                        hint="their own input is 0 at t = 0 and which way each leaves the kink is decided by "
                             "round-off: the verdict does not hinge on it, but the trajectory is not converged at "
                             "the default tolerance; simulate with --rtol 1e-8 (or less) to converge it, or start "
                             "the agents off the kink")
    title = "Each task's robustness moves with its own state (ii)"
    if n_unused:
        return Condition("own-state-unused", "assmprho2", title, ConditionStatus.VIOLATED,
                         f"{n_unused} tasks do not read their agent's state")
    if n_flat:
        return Condition("flat-at-start", "assmprho2", title, ConditionStatus.WARNING,
                         f"d rho_i/d x_i = 0 at x0 for {n_flat} agents ({n_kink} on a kink)")
    return Condition("own-state-unused", "assmprho2", title, ConditionStatus.OK,
                     "every task reads its agent's state, with a nonzero gradient at x0")
