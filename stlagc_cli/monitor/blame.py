"""Monitoring the assume-guarantee contracts on a sampled run, and blame with a root, always.

Agent ``i``'s guarantee ``G_i`` is its funnel (eq. ``goalineq``); its assumption ``A_i^a`` is
that every adversarial neighbour ``j`` (whose state enters ``h_i``) keeps ``G_j``
(``stlagc_cli.analysis.contracts``). On the samples ``t_k``:

* ``broken[i]`` is the first sample time at which ``G_i`` fails (``inf`` if never; an exit
  the integrator located between samples counts at its own time);
* ``assumption_broken[i] = min_{j in N_i^a} broken[j]``.

The rules (README.md, "Contracts and blame", says the same):

1. **Earlier neighbour.** When ``G_i`` fails after a neighbour's guarantee
   (``assumption_broken[i] < broken[i]``), ``i`` blames the first neighbour to fail
   (smallest time, then smallest index).
2. **Ties** (simultaneous exits: one event, or one sample, i.e. equal times). Every broken
   agent has a priority: first one whose own failed hypothesis (the ledger,
   :class:`AgentCauses`) came at or before its exit, then one with a cluster-mate's, then
   one with neither; within each, the agent farthest outside its funnel at the sample of
   its exit (smallest normalised margin ``min(e + 1, -e)``, ``e = (rho - rho_max)/gamma``,
   :func:`exit_depth`), then the smallest id. An agent whose earliest failing neighbours
   failed at its own time blames one of them, so that the fewest roots are made: blame
   among tied agents stops only at an agent with no tied neighbour (a root, or one blamed
   by rule 1) and, in every group of tied agents that can only blame each other (a cycle,
   a strongly connected component no tied blame leaves), at its agent of best priority,
   the root; every other tied agent blames, among its tied neighbours one step nearer such
   an end, the one of best priority. Two agents that leave at the same instant and assume
   each other: the one of better priority is the root, the other blames it; a ring of
   agents around which each assumes the next, all leaving at one sample, has one root. Blame
   runs to a strictly earlier time or, within a time, strictly nearer its end: it has no
   cycle, every chain ends at a root.
3. **Root.** An agent that broke its guarantee with nobody to blame by 1-2. Its cause:
   its own ledger entry if ``causes.t_first[i] <= broken[i]`` (the code, its label, the
   time); else a cluster-mate's failed hypothesis: the earliest agent ``m != i`` of
   ``i``'s cluster (then the smallest index) with a ledger entry at
   ``causes.t_first[m] <= broken[i]`` (``"cluster-mate"``, naming
   ``m``, its label and time: the task needs ``m``, whose failure pulls ``i`` out); else
   ``"unexplained"``. Theorem ``theorem`` says a root cannot exist while its hypotheses hold,
   so in a run the theorem covers an unexplained root is a counterexample or a bug.

Like the rest of ``monitor/`` this module reads arrays only, nothing of the controller.
Everything is vectorised over agents and neighbour edges (numpy; the ties, when there are
any, through ``scipy.sparse.csgraph``): 10^6 agents in 1-3 s.
"""

from __future__ import annotations

import dataclasses

import numpy as np


def first_broken(t: np.ndarray, inside: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """First sample time of every column of ``inside`` that is False; ``inf`` where none is.

    Parameters
    ----------
    t : np.ndarray, shape (K,)
        Sample times.
    inside : np.ndarray of bool, shape (K, A)
        Whether agent a's guarantee holds at sample k.
    start : np.ndarray, shape (A,), optional
        A running result from earlier chunks (for a run processed in chunks of samples).
    """
    out = np.full(inside.shape[1], np.inf) if start is None else start.copy()
    bad = ~inside
    any_bad = bad.any(axis=0)
    first = np.argmax(bad, axis=0)
    hit = any_bad & ~np.isfinite(out)
    out[hit] = t[first[hit]]
    return out


def first_exits(t: np.ndarray, rho: np.ndarray, lower: np.ndarray, upper: np.ndarray, watched: np.ndarray,
                start: np.ndarray | None = None) -> np.ndarray:
    """First sample time at which each watched agent is outside its funnel, ``(A,)`` (``inf``: never).

    Parameters
    ----------
    t : np.ndarray, shape (K,)
    rho, lower, upper : np.ndarray, shape (K, A)
        The smooth robustness and the funnel's bounds; the guarantee holds while
        ``lower < rho < upper`` (eq. ``goalineq``).
    watched : np.ndarray of bool, shape (A,)
        Agents with a funnel (the others never fail).
    start : np.ndarray, shape (A,), optional
        Exit times already known (e.g. located by the integrator); kept where finite.

    Processed in blocks of samples, about 4 M booleans at a time, whatever ``A`` is.
    """
    out = np.full(rho.shape[1], np.inf) if start is None else np.asarray(start, float).copy()
    step = max(1, (1 << 22) // max(1, rho.shape[1]))
    for lo in range(0, len(t), step):
        s = slice(lo, lo + step)
        with np.errstate(invalid="ignore"):
            inside = (lower[s] < rho[s]) & (rho[s] < upper[s])
        inside |= ~watched
        out = first_broken(t[s], inside, out)
    return out



def exit_depth(t: np.ndarray, rho: np.ndarray, lower: np.ndarray, upper: np.ndarray,
               broken: np.ndarray) -> np.ndarray:
    """How far outside its funnel each broken agent is at the sample of its exit, ``(A,)``.

    The normalised margin ``min(e + 1, -e)``, ``e = (rho - upper) / (upper - lower)``
    (``upper = rho_max``, ``upper - lower = gamma``), at the first sample ``t_k >= broken[a]``
    (the last sample for an exit after it, as when the run stopped there): negative outside,
    the smaller the farther out. NaN for agents never broken (and where rho is NaN).

    Parameters
    ----------
    t : np.ndarray, shape (K,)
    rho, lower, upper : np.ndarray, shape (K, A)
        The smooth robustness and the funnel's bounds (any array indexable by ``[k, a]``).
    broken : np.ndarray, shape (A,)
    """
    out = np.full(len(broken), np.nan)
    who = np.flatnonzero(np.isfinite(broken))
    if not len(who) or not len(t):
        return out
    k = np.minimum(np.searchsorted(t, broken[who], side="left"), len(t) - 1)
    # Read in blocks of rows, the broken agents' columns only (zarr and FunnelBound index
    # orthogonally, like numpy's slice-and-array): ~4 M values at a time, whatever A is.
    step = max(1, (1 << 22) // max(1, len(who)))
    for lo_row in np.unique(k // step * step).tolist():
        sel = np.flatnonzero((k >= lo_row) & (k < lo_row + step))
        cols, rows = who[sel], k[sel] - lo_row
        hi_row = int(k[sel].max()) + 1
        r, lo, up = (np.asarray(v[lo_row:hi_row, cols], float)[rows, np.arange(len(sel))]
                     for v in (rho, lower, upper))
        with np.errstate(invalid="ignore", divide="ignore"):
            e = (r - up) / (up - lo)
            out[cols] = np.minimum(e + 1.0, -e)
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class AgentCauses:
    """Each agent's earliest failed hypothesis on the run (from the ledger).

    Attributes
    ----------
    code : np.ndarray of object (str), shape (A,)
        The ledger code (``"input-limited"``, ``"disturbance"``, ...), ``""`` where none.
    t_first : np.ndarray, shape (A,)
        When it first failed, ``inf`` where none.
    label : np.ndarray of object (str), shape (A,)
        A short human phrase for the code (``"input limit"``, ``"disturbance"``, ...),
        ``""`` where none.
    """

    code: np.ndarray
    t_first: np.ndarray
    label: np.ndarray

    @classmethod
    def none(cls, n_agents: int) -> AgentCauses:
        """No failed hypothesis for any of ``n_agents`` agents: every root is ``unexplained``."""
        return cls(np.full(n_agents, "", object), np.full(n_agents, np.inf), np.full(n_agents, "", object))

    def recorded(self) -> np.ndarray:
        """``(A,)`` bool: the agent has a ledger entry (a code and a finite time)."""
        return (self.code != "") & np.isfinite(self.t_first)


UNEXPLAINED = "unexplained"
CLUSTER_MATE = "cluster-mate"


@dataclasses.dataclass(frozen=True, eq=False)
class RootCauses:
    """What explains each broken agent's exit were it a root (meaningful for roots).

    Attributes
    ----------
    code : np.ndarray of object (str), shape (A,)
        Its own ledger code, ``"cluster-mate"`` or ``"unexplained"``; ``""`` for agents never broken.
    label : np.ndarray of object (str), shape (A,)
        The ledger label (the mate's for ``"cluster-mate"``); ``""`` for ``"unexplained"``.
    mate : np.ndarray of int, shape (A,)
        The cluster-mate (agent index) for ``"cluster-mate"``, else -1.
    at : np.ndarray, shape (A,)
        When the hypothesis failed (the mate's time for ``"cluster-mate"``), NaN otherwise.
    rank : np.ndarray of int, shape (A,)
        0 own ledger cause, 1 a cluster-mate's, 2 unexplained (the first key of the tie rule).
    """

    code: np.ndarray
    label: np.ndarray
    mate: np.ndarray
    at: np.ndarray
    rank: np.ndarray


def explain(broken: np.ndarray, causes: AgentCauses, cluster_of: np.ndarray | None = None) -> RootCauses:
    """Rule 3 for every broken agent: its own ledger entry, else a cluster-mate's, else unexplained.

    Parameters
    ----------
    broken : np.ndarray, shape (A,)
    causes : AgentCauses
    cluster_of : np.ndarray of int, shape (A,), optional
        Cluster label per agent (0..K-1); without it no cluster-mate is named.
    """
    A = len(broken)
    recorded = causes.recorded()
    failed = np.isfinite(broken)
    own = failed & recorded & (causes.t_first <= broken)
    mate = np.full(A, -1, np.int64)
    if cluster_of is not None and A:
        # per cluster, the earliest and second earliest recorded agents (time, then index):
        # an agent's mate is the earliest one other than itself
        t_key = np.where(recorded, causes.t_first, np.inf)
        order = np.lexsort((np.arange(A), t_key, cluster_of))
        c_sorted = cluster_of[order]
        starts = np.flatnonzero(np.r_[True, c_sorted[1:] != c_sorted[:-1]])
        n = int(cluster_of.max()) + 1
        first, second = np.full(n, -1, np.int64), np.full(n, -1, np.int64)
        first[c_sorted[starts]] = order[starts]
        nxt = starts + 1
        ok = nxt < A
        ok[ok] = c_sorted[nxt[ok]] == c_sorted[starts[ok]]
        second[c_sorted[starts[ok]]] = order[nxt[ok]]
        cand = np.where(first[cluster_of] == np.arange(A), second[cluster_of], first[cluster_of])
        safe = np.maximum(cand, 0)
        use = failed & ~own & (cand >= 0) & recorded[safe] & (causes.t_first[safe] <= broken)
        mate[use] = cand[use]
    by_mate = mate >= 0
    safe = np.maximum(mate, 0)
    code = np.full(A, "", object)
    code[failed] = UNEXPLAINED
    code[by_mate] = CLUSTER_MATE
    code[own] = causes.code[own]
    label = np.full(A, "", object)
    label[by_mate] = causes.label[safe[by_mate]]
    label[own] = causes.label[own]
    at = np.full(A, np.nan)
    at[by_mate] = causes.t_first[safe[by_mate]]
    at[own] = causes.t_first[own]
    rank = np.where(own, 0, np.where(by_mate, 1, 2)).astype(np.int64)
    return RootCauses(code, label, mate, at, rank)


@dataclasses.dataclass(frozen=True, eq=False)
class Blame:
    """Who broke which contract first, and the root every chain ends at.

    Attributes
    ----------
    broken : np.ndarray, shape (A,)
        First time agent a's guarantee failed (``inf``: never).
    assumption_broken : np.ndarray, shape (A,)
        First time one of a's adversarial neighbours failed (``inf``: never).
    blamed : np.ndarray of int, shape (A,)
        For an agent whose guarantee failed: the neighbour (agent index) it blames (rules 1-2
        of the module), or -1 when it is a root; -1 also for agents that never failed.
    root : np.ndarray of int, shape (A,)
        The root (agent index) of a's chain (``a`` itself for a root); -1 for agents never broken.
    causes : RootCauses
        Per broken agent, its cause as a root (rule 3); read it at ``root[a]``.
    """

    broken: np.ndarray
    assumption_broken: np.ndarray
    blamed: np.ndarray
    root: np.ndarray
    causes: RootCauses

    def broke_own(self, a: int) -> bool:
        """Whether ``a`` is a root: it broke its guarantee with nobody to blame."""
        return bool(np.isfinite(self.broken[a]) and self.blamed[a] < 0)

    def roots(self) -> np.ndarray:
        """``(A,)`` bool: the roots."""
        return np.isfinite(self.broken) & (self.blamed < 0)

    def chain(self, a: int) -> list[int]:
        """Agent indices from ``a`` back along the blamed neighbours to its root."""
        path = [a]
        while self.blamed[path[-1]] >= 0:
            path.append(int(self.blamed[path[-1]]))
            if len(path) > len(self.blamed):  # impossible by construction (rule 2): a bug
                raise RuntimeError(f"blame has a cycle through agent index {a}")
        return path


def _roots(blamed: np.ndarray, failed: np.ndarray) -> np.ndarray:
    """The end of every blame chain by pointer jumping (log2 of the longest chain passes)."""
    A = len(blamed)
    root = np.where(blamed >= 0, blamed, np.arange(A))
    for _ in range(max(1, A).bit_length() + 1):
        nxt = root[root]
        if np.array_equal(nxt, root):
            break
        root = nxt
    else:
        raise RuntimeError("blame has a cycle")  # impossible by construction (rule 2): a bug
    return np.where(failed, root, -1)


def assign_blame(broken: np.ndarray, assumes_ptr: np.ndarray, assumes: np.ndarray,
                 causes: AgentCauses | None = None, cluster_of: np.ndarray | None = None,
                 depth: np.ndarray | None = None, agent_ids: np.ndarray | None = None) -> Blame:
    """Blame every broken guarantee on its first failing neighbour, or make it a root (module rules).

    Parameters
    ----------
    broken : np.ndarray, shape (A,)
        From :func:`first_broken` / :func:`first_exits`.
    assumes_ptr, assumes : np.ndarray
        CSR of the adversarial neighbours: ``assumes[assumes_ptr[a]:assumes_ptr[a+1]]``.
    causes : AgentCauses, optional
        The ledger's failed hypotheses (default none: every root is unexplained).
    cluster_of : np.ndarray of int, shape (A,), optional
        Cluster label per agent, for cluster-mate causes.
    depth : np.ndarray, shape (A,), optional
        :func:`exit_depth` (smaller: farther outside; NaN ranks last), a key of the tie rule.
    agent_ids : np.ndarray, shape (A,), optional
        The last key of the tie rule (default: the index).
    """
    A = len(broken)
    causes = AgentCauses.none(A) if causes is None else causes
    if not (len(causes.code) == len(causes.t_first) == len(causes.label) == A):
        raise ValueError(f"AgentCauses has {len(causes.code)} agents, the run {A}")
    why = explain(broken, causes, cluster_of)
    ids = np.arange(A) if agent_ids is None else np.asarray(agent_ids)
    depth_key = np.full(A, np.inf) if depth is None else np.where(np.isnan(depth), np.inf, depth)
    priority = np.lexsort((ids, depth_key, why.rank))  # best first
    position = np.empty(A, np.int64)
    position[priority] = np.arange(A)
    counts = np.diff(assumes_ptr)
    owner = np.repeat(np.arange(A), counts)
    times = broken[assumes]
    assumption = np.full(A, np.inf)
    np.minimum.at(assumption, owner, times)
    failed = np.isfinite(broken)
    blamed = np.full(A, -1, np.int64)
    if len(assumes):
        # rule 1: the neighbour that failed first (smallest time, then smallest index)
        order = np.lexsort((assumes, times, owner))
        firsts = order[np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]]
        candidate = np.full(A, -1, np.int64)
        candidate[owner[firsts]] = assumes[firsts]
        earlier = failed & (assumption < broken)
        blamed[earlier] = candidate[earlier]
        # rule 2: agents with no earlier neighbour and tied ones
        tied = np.isfinite(times) & (times == broken[owner]) & (assumption[owner] == broken[owner])
        if tied.any():
            _resolve_ties(owner[tied], assumes[tied], position, priority, blamed)
    return Blame(broken, assumption, blamed, _roots(blamed, failed), why)


def _resolve_ties(src: np.ndarray, dst: np.ndarray, position: np.ndarray, priority: np.ndarray,
                  blamed: np.ndarray) -> None:
    """Rule 2 on the tie graph (edges ``src -> dst``: ``dst`` is a neighbour of ``src`` that
    failed at ``src``'s time, ``src`` having no earlier one), filling ``blamed`` in place.

    The targets, where blame within the tie stops, are the agents with no tied neighbour to
    blame (out-degree 0: a root, or blamed by rule 1 on an earlier agent) and, in every
    strongly connected component that no tie edge leaves (agents that can only blame each
    other), its member of best priority (the root). Every other agent blames, among its
    tied neighbours one step nearer a target (breadth-first distance), the one of best
    priority. ``position[a]``: a's rank in the priority order, ``priority`` its inverse.
    """
    from scipy import sparse
    from scipy.sparse import csgraph

    nodes = np.unique(np.concatenate([src, dst]))
    m = len(nodes)
    s, d = np.searchsorted(nodes, src), np.searchsorted(nodes, dst)
    graph = sparse.csr_matrix((np.ones(len(s)), (s, d)), shape=(m, m))
    n_comp, label = csgraph.connected_components(graph, directed=True, connection="strong")
    sink = np.ones(n_comp, bool)
    sink[label[s[label[s] != label[d]]]] = False
    size = np.bincount(label, minlength=n_comp)
    best = np.full(n_comp, len(position), np.int64)
    np.minimum.at(best, label, position[nodes])
    target = (np.bincount(s, minlength=m) == 0) | (sink[label] & (size[label] > 1) & (position[nodes] == best[label]))
    # hops to the nearest target along the tie edges: one search from a node ahead of all targets
    ahead = np.flatnonzero(target)
    reverse = sparse.csr_matrix((np.ones(len(s) + len(ahead)), (np.r_[d, np.full(len(ahead), m)], np.r_[s, ahead])),
                                shape=(m + 1, m + 1))
    hops = csgraph.dijkstra(reverse, indices=m, unweighted=True)[:m] - 1
    if not np.isfinite(hops).all():  # impossible: every node reaches a sink component
        raise RuntimeError("blame: a tied agent reaches no root")
    nearer = ~target[s] & (hops[d] == hops[s] - 1)
    pick = np.full(m, len(position), np.int64)
    np.minimum.at(pick, s[nearer], position[nodes[d[nearer]]])
    blamed[nodes[~target]] = priority[pick[~target]]
