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

import numpy as np

from ..monitor.blame import Blame, assign_blame, first_broken
from .conditions import Theorem
from .graphs import Graphs
from .synthesis import Funnels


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
        if not self.guarantees[a]:
            return "none (task 'true'): the agent guarantees nothing and is not controlled"
        g0, gi, l, rm = (float(v[a]) for v in (self.gamma_0, self.gamma_inf, self.l, self.rho_max))
        return (f"{rm - g0:.6g} -> {rm - gi:.6g} (rate {l:.6g}) < rho_{int(self.agent_ids[a])}(x(t)) < {rm:.6g}: "
                f"-gamma(t) + {rm:.6g} < rho < {rm:.6g}, gamma(t) = ({g0:.6g} - {gi:.6g}) exp(-{l:.6g} t) + {gi:.6g}")

    def assumption_text(self, a: int) -> str:
        nb = self.neighbours(a)
        if len(nb) == 0:
            return "none: no other agent's state enters h_i (A_i^a is vacuous)"
        ids = self.agent_ids[nb]
        vacuous = ids[~self.guarantees[nb]]
        text = "agents " + ", ".join(str(int(j)) for j in ids) + " stay inside their funnels (G_j)"
        if len(vacuous):
            text += "; " + ", ".join(str(int(j)) for j in vacuous) + " have no task: vacuous"
        return text

    def record(self, a: int) -> dict:
        """One agent's contract as JSON-ready data."""
        nb = self.neighbours(a)
        out: dict = {"id": int(self.agent_ids[a]), "cluster": int(self.cluster_of[a]) + 1,
                     "assumes": [int(j) for j in self.agent_ids[nb]]}
        if self.guarantees[a]:
            out["guarantee"] = {"rho_max": float(self.rho_max[a]), "gamma_0": float(self.gamma_0[a]),
                                "gamma_inf": float(self.gamma_inf[a]), "l": float(self.l[a]),
                                "starts_inside": bool(self.starts_inside()[a])}
        else:
            out["guarantee"] = None
        return out

    def to_json(self) -> dict:
        """The contracts section of ``check --json``."""
        return {"theorem": self.theorem, "satisfaction": self.satisfaction,
                "guarantee": "-gamma_i(t) + rho_max_i < rho_i(x(t)) < rho_max_i for all t >= 0 (eq. goalineq)",
                "assumption": "G_j holds for every adversarial neighbour j in N_i^a (agents whose states enter h_i)",
                "compatibility": self.compatibility(), "composition": self.composition(),
                "agents": [self.record(a) for a in range(self.n_agents)]}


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
                     masked("gamma_inf"), masked("l"), funnels.rho0.copy(), ptr, sources.astype(np.int64),
                     theorem.satisfaction, theorem.label)


def monitor_contracts(contracts: Contracts, t: np.ndarray, rho_smooth: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray) -> Blame:
    """Monitor every guarantee on a sampled run and blame each first failure.

    Parameters
    ----------
    contracts : Contracts
    t : np.ndarray, shape (K,)
    rho_smooth, lower, upper : np.ndarray, shape (K, A)
        The smooth robustness the funnel constrains and the funnel's bounds.

    Returns
    -------
    Blame
        ``broken`` (first time each guarantee failed), ``blamed`` (the neighbour whose
        earlier failure broke the agent's assumption, or -1), ``chain(a)``.
    """
    broken = np.full(contracts.n_agents, np.inf)
    step = max(1, (1 << 22) // max(1, contracts.n_agents))  # about 4 M booleans at a time
    for lo in range(0, len(t), step):
        s = slice(lo, lo + step)
        with np.errstate(invalid="ignore"):
            inside = (lower[s] < rho_smooth[s]) & (rho_smooth[s] < upper[s])
        inside |= ~contracts.guarantees
        broken = first_broken(t[s], inside, broken)
    return assign_blame(broken, contracts.assumes_ptr, contracts.assumes)


def blame_records(contracts: Contracts, blame) -> list[dict]:
    """Per broken guarantee: the agent, when, whether it broke its own contract, and the chain back."""
    out = []
    ids = contracts.agent_ids
    for a in np.flatnonzero(np.isfinite(blame.broken)).tolist():
        chain = blame.chain(a)
        out.append({"agent": int(ids[a]), "broken_at": float(blame.broken[a]),
                    "cause": "own" if blame.broke_own(a) else "assumption",
                    "neighbour": None if blame.blamed[a] < 0 else int(ids[blame.blamed[a]]),
                    "chain": [{"agent": int(ids[c]), "broken_at": float(blame.broken[c])} for c in chain],
                    "first_broken": int(ids[chain[-1]])})
    return sorted(out, key=lambda r: (r["broken_at"], r["agent"]))
