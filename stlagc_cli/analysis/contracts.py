"""The assume-guarantee contracts of Sec. ``subsec:stl_to_agc``, made explicit.

For every agent ``i`` of cluster ``I_k`` (Definition ``asg``) the paper's natural contract
``C_i = (A_i^a, G_i)`` is built from the synthesised funnels (eq. ``goalineq``)::

    G_i   :  -gamma_i(t) + rho_max_i  <  rho_i(x(t))  <  rho_max_i          for all t >= 0
    A_i^a :  G_j holds for every adversarial neighbour j in N_i^a

with ``gamma_i(t) = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf``. The adversarial
neighbours ``N_i^a`` are the agents whose states enter ``h_i`` (the coupling graph ``G^a``);
with no coupling inside a cluster (Sec. III-A) they all belong to other clusters. An agent
without a task (``true``) has no funnel and guarantees nothing; an assumption on it is
vacuous (``X_j``).

Compatibility (condition ii of Theorem ``thm:main_dag``, iii of Theorem ``thm:main``),
``prod_{j in N_i^a} Proj^j(G_j(t)) subseteq A_i^a(t)``, holds by construction, since
``A_i^a`` *is* the product of the neighbours' guarantees. What each theorem then needs is
the satisfaction notion: weak (``Sigma_i |= C_i``) along an acyclic cluster graph, uniform
strong (``|=_us``) with cycles, plus, for ``thm:main``, condition (i): every agent starts
inside its guarantee, ``x_i(0) in Proj^i(G_i(0))``, i.e. ``rho_max - gamma_0 < rho_i(x0) < rho_max``.
Theorem ``theorem`` provides uniform strong satisfaction for the controller of eq.
``controller`` when its assumptions hold, so either way the local contracts compose.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..monitor.blame import AgentCauses, Blame, assign_blame, exit_depth, first_exits
from .conditions import Theorem
from .graphs import Graphs
from .synthesis import Funnels
from ..unique import unique_rows


@dataclasses.dataclass(frozen=True, eq=False)
class Contracts:
    """Every agent's contract, vectorised: arrays of shape ``(A,)`` and a CSR of neighbours.

    Attributes
    ----------
    agent_ids : np.ndarray, shape (A,)
    cluster_of : np.ndarray, shape (A,)
        Cluster label (0-based; shown 1-based to people).
    guarantees : np.ndarray of bool, shape (A,)
        Whether the agent has a funnel, i.e. a non-trivial ``G_i``.
    rho_max, gamma_0, gamma_inf, l : np.ndarray, shape (A,)
        The funnel of ``G_i`` (NaN for agents without one).
    r : np.ndarray, shape (A,)
        The level the funnel keeps ``rho_i`` above after ``t*`` (``gamma_inf < rho_max - r``):
        what makes ``G_i`` imply the agent's task (NaN without a funnel).
    rho0 : np.ndarray, shape (A,)
        ``rho_i`` (smooth) at the initial state.
    assumes_ptr, assumes : np.ndarray
        CSR: ``assumes[assumes_ptr[a]:assumes_ptr[a+1]]`` are the agent indices ``N_a^a``.
    satisfaction : str or None
        ``"weak"`` (acyclic cluster graph, Theorem ``thm:main_dag``) or ``"uniform strong"``
        (Theorem ``thm:main``); None when the conditions fail.
    theorem : str or None
        The paper label of the compositionality theorem that applies.
    """

    agent_ids: np.ndarray
    cluster_of: np.ndarray
    guarantees: np.ndarray
    rho_max: np.ndarray
    gamma_0: np.ndarray
    gamma_inf: np.ndarray
    l: np.ndarray
    r: np.ndarray
    rho0: np.ndarray
    assumes_ptr: np.ndarray
    assumes: np.ndarray
    satisfaction: str | None
    theorem: str | None

    @property
    def n_agents(self) -> int:
        return len(self.agent_ids)

    def neighbours(self, a: int) -> np.ndarray:
        """Agent indices of ``N_a^a``: the agents whose guarantees ``A_a^a`` assumes."""
        return self.assumes[self.assumes_ptr[a]:self.assumes_ptr[a + 1]]

    def starts_inside(self) -> np.ndarray:
        """Condition (i) of Theorem ``thm:main`` per agent: ``rho_max - gamma_0 < rho(x0) < rho_max``."""
        with np.errstate(invalid="ignore"):
            inside = (self.rho_max - self.gamma_0 < self.rho0) & (self.rho0 < self.rho_max)
        return inside | ~self.guarantees

    def compatibility(self) -> str:
        """The compatibility argument the theorem makes, in words."""
        cond = "ii" if self.theorem == "thm:main_dag" else "iii"
        head = (f"condition ({cond}) of Theorem {self.theorem}" if self.theorem
                else "conditions (ii)/(iii) of Theorems thm:main_dag/thm:main")
        return (f"{head}: every assumption A_i^a is, by construction, the product of the guarantees G_j of the "
                "adversarial neighbours j in N_i^a (their funnels), so prod_j Proj^j(G_j(t)) = A_i^a(t)")

    def composition(self) -> str:
        """Why the local contracts compose into the global one, or why they do not."""
        if self.theorem == "thm:main_dag":
            return ("the cluster interconnection graph is acyclic: weak satisfaction of every local contract "
                    "(Theorem theorem) composes along the cluster DAG into the global contract (Theorem thm:main_dag)")
        if self.theorem == "thm:main":
            n_out = int((~self.starts_inside()).sum())
            start = ("every agent starts inside its guarantee: condition (i) holds" if n_out == 0
                     else f"{n_out} agent(s) do not start inside their guarantee: condition (i) fails")
            return ("the cluster interconnection graph has a cycle: uniform strong satisfaction of every local "
                    f"contract (Theorem theorem) is needed and provided; {start} (Theorem thm:main)")
        return "the paper's conditions do not hold, so no compositionality theorem applies"

    def guarantee_text(self, a: int) -> str:
        """``G_a`` in words: the funnel's bounds at t = 0 and as t -> inf, and gamma(t)."""
        if not self.guarantees[a]:
            return "none (task 'true'): the agent guarantees nothing and is not controlled"
        g0, gi, l, rm, r = (float(v[a]) for v in (self.gamma_0, self.gamma_inf, self.l, self.rho_max, self.r))
        rho = f"rho_{int(self.agent_ids[a])}"
        return (f"{rm - g0:.4g} < {rho} < {rm:.4g} at t = 0, narrowing to {rm - gi:.4g} < {rho} < {rm:.4g}: "
                f"rho_max - gamma(t) < {rho} < rho_max, gamma(t) = ({g0:.4g} - {gi:.4g}) exp(-{l:.4g} t) + {gi:.4g}, "
                f"r = {r:.4g}")

    def assumption_text(self, a: int) -> str:
        """``A_a^a`` in words: which agents' guarantees it assumes (vacuous for agents without a task)."""
        nb = self.neighbours(a)
        if len(nb) == 0:
            return "none: no other agent's state enters h_i (A_i^a is vacuous)"
        ids = self.agent_ids[nb]
        vacuous = ids[~self.guarantees[nb]]
        listed = ", ".join(str(int(j)) for j in ids[:8]) + (f", ... ({len(ids) - 8} more)" if len(ids) > 8 else "")
        text = (f"agent {listed} stays inside its funnel (G_{int(ids[0])})" if len(ids) == 1
                else f"agents {listed} stay inside their funnels (G_j)")
        if len(vacuous):
            text += "; " + ", ".join(str(int(j)) for j in vacuous[:8]) + " have no task: vacuous"
        return text

    def record(self, a: int) -> dict:
        """One agent's contract as JSON-ready data."""
        return self.records(np.array([a]))[0]

    def records(self, agents: np.ndarray | None = None) -> list[dict]:
        """The contracts of ``agents`` (default: all) as JSON-ready records, built column by
        column (10^6 agents: no per-agent numpy call)::

            {"id": 3, "cluster": 2, "assumes": [2],
             "guarantee": {"rho_max", "gamma_0", "gamma_inf", "l", "r"} or None, "starts_inside": bool}
        """
        agents = np.arange(self.n_agents) if agents is None else np.asarray(agents, np.int64)
        ids = self.agent_ids[agents].tolist()
        clusters = (self.cluster_of[agents] + 1).tolist()
        has = self.guarantees[agents].tolist()
        inside = self.starts_inside()[agents].tolist()
        cols = [_finite_list(v[agents]) for v in (self.rho_max, self.gamma_0, self.gamma_inf, self.l, self.r)]
        nb_ids = self.agent_ids[self.assumes].tolist()
        lo, hi = self.assumes_ptr[agents].tolist(), self.assumes_ptr[agents + 1].tolist()
        out = []
        for k in range(len(ids)):
            g = (dict(zip(("rho_max", "gamma_0", "gamma_inf", "l", "r"), (c[k] for c in cols))) if has[k] else None)
            out.append({"id": ids[k], "cluster": clusters[k], "assumes": nb_ids[lo[k]:hi[k]], "guarantee": g,
                        "starts_inside": inside[k]})
        return out

    def cluster_dependencies(self) -> list[list[int]]:
        """Per cluster (0-based), the sorted clusters (0-based) whose agents its assumptions name."""
        n = int(self.cluster_of.max()) + 1 if self.n_agents else 0
        owner = np.repeat(np.arange(self.n_agents), np.diff(self.assumes_ptr))
        pairs = unique_rows(np.stack([self.cluster_of[owner], self.cluster_of[self.assumes]], axis=1)) \
            if len(self.assumes) else np.zeros((0, 2), np.int64)
        out: list[list[int]] = [[] for _ in range(n)]
        for k, j in pairs.tolist():
            if k != j:
                out[k].append(j)
        return out

    def to_json(self, agents: bool = True) -> dict:
        """The contracts section of ``check --json``: what every contract says, the theorem's
        compatibility and composition argument, then one record per agent (``agents``, the
        only per-agent part: a columnar store can take it as it is; null when ``agents`` is
        false, for a check document that does not list its agents)."""
        return {"theorem": self.theorem, "satisfaction": self.satisfaction,
                "guarantee": "-gamma_i(t) + rho_max_i < rho_i(x(t)) < rho_max_i for all t >= 0 (eq. goalineq), "
                             "gamma_i(t) = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf; gamma_inf < rho_max - r "
                             "makes it imply the task",
                "assumption": "G_j holds for every adversarial neighbour j in N_i^a (agents whose states enter h_i)",
                "compatibility": self.compatibility(), "composition": self.composition(),
                "starting_outside": int((~self.starts_inside()).sum()),
                "cluster_dependencies": [[j + 1 for j in d] for d in self.cluster_dependencies()],
                "agents": self.records() if agents else None}


def _finite_list(v: np.ndarray) -> list:
    """Floats for JSON: NaN (no funnel, a failed synthesis) is None."""
    values = v.tolist()
    if np.isfinite(v).all():
        return values
    return [x if math.isfinite(x) else None for x in values]


def build_contracts(agent_ids: np.ndarray, graphs: Graphs, funnels: Funnels, theorem: Theorem) -> Contracts:
    """Every agent's contract from the graphs, the synthesised funnels and the theorem that applies.

    Parameters
    ----------
    agent_ids : np.ndarray, shape (A,)
    graphs : Graphs
        ``graphs.coupling`` edges ``(j, i)``: agent j's state enters ``h_i``.
    funnels : Funnels
    theorem : Theorem
        From the conditions stage (``label`` None when the conditions fail).
    """
    A = len(agent_ids)
    edges = graphs.coupling
    order = np.lexsort((edges[:, 0], edges[:, 1])) if len(edges) else np.zeros(0, np.int64)
    targets, sources = (edges[order, 1], edges[order, 0]) if len(edges) else (np.zeros(0, np.int64),) * 2
    ptr = np.zeros(A + 1, np.int64)
    np.add.at(ptr, targets + 1, 1)
    ptr = np.cumsum(ptr)
    v = funnels.values
    act = funnels.active
    nan = np.full(A, np.nan)

    def masked(name: str) -> np.ndarray:
        return np.where(act, v[name], nan)

    return Contracts(np.asarray(agent_ids), graphs.cluster_of, act.copy(), masked("rho_max"), masked("gamma_0"),
                     masked("gamma_inf"), masked("l"), masked("r"), funnels.rho0.copy(), ptr, sources.astype(np.int64),
                     theorem.satisfaction, theorem.label)


def monitor_contracts(contracts: Contracts, t: np.ndarray, rho_smooth: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray, exits: np.ndarray | None = None,
                      causes: AgentCauses | None = None) -> Blame:
    """Monitor every guarantee on a sampled run and blame each first failure, down to a root.

    Parameters
    ----------
    contracts : Contracts
    t : np.ndarray, shape (K,)
    rho_smooth, lower, upper : np.ndarray, shape (K, A)
        The smooth robustness the funnel constrains and the funnel's bounds.
    exits : np.ndarray, shape (A,), optional
        Exit times the integrator located between samples (``inf``: none); the earlier of
        those and the first sample outside counts.
    causes : AgentCauses, optional
        The ledger's failed hypotheses per agent (default none: every root is unexplained).

    Returns
    -------
    Blame
        ``broken`` (first time each guarantee failed), ``blamed`` (the neighbour blamed, or
        -1 for a root), ``root`` and its ``causes`` (the rules of
        :mod:`stlagc_cli.monitor.blame`: ties by ledger cause, cluster-mate cause, depth
        outside the funnel at the exit's sample, id), ``chain(a)``.
    """
    broken = first_exits(t, rho_smooth, lower, upper, contracts.guarantees)
    if exits is not None:
        broken = np.minimum(broken, exits)
    depth = exit_depth(t, rho_smooth, lower, upper, broken)
    return assign_blame(broken, contracts.assumes_ptr, contracts.assumes, causes, contracts.cluster_of, depth,
                        contracts.agent_ids)
