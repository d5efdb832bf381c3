"""The three graphs of Sec. II-C, the maximal dependency clusters and the cluster graph.

* task dependency graph ``G^t``: edge ``(i, j)`` when phi_i reads agent j's state;
* communication graph ``G^c``: undirected, as declared;
* coupling graph ``G^a``: edge ``(j, i)`` when agent j's state enters h_i;
* clusters: weakly connected components of ``G^t`` (Sec. III-A);
* cluster interconnection graph: edge ``(k, l)`` when a coupling edge runs from
  cluster k to cluster l (k != l); a coupling edge inside a cluster is reported apart.

Edges are integer arrays of global agent indices, built from the leaf columns the
compiler already knows, and all graph algorithms are scipy's compiled ones, so a
million-agent ring costs a few array passes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ..compiler.plan import Plan
from ..unique import unique_rows


@dataclasses.dataclass(frozen=True, eq=False)
class Graphs:
    n_agents: int
    task: np.ndarray  # (E, 2) i reads j
    communication: np.ndarray  # (E, 2) undirected, i < j
    coupling: np.ndarray  # (E, 2) j -> i
    cluster_of: np.ndarray  # (A,) cluster label 0..K-1, ordered by smallest member
    n_clusters: int
    cluster_edges: np.ndarray  # (E, 2) k -> l, k != l
    intra_cluster_coupling: np.ndarray  # (E, 2) coupling edges j -> i inside one cluster
    task_cycle: tuple[int, ...] | None  # agent indices of one directed cycle of G^t
    cluster_cycle: tuple[int, ...] | None  # cluster labels of one directed cycle

    @property
    def task_acyclic(self) -> bool:
        return self.task_cycle is None

    @property
    def cluster_graph_cyclic(self) -> bool:
        return self.cluster_cycle is not None

    def clusters(self) -> list[np.ndarray]:
        order = np.argsort(self.cluster_of, kind="stable")
        bounds = np.searchsorted(self.cluster_of[order], np.arange(self.n_clusters + 1))
        return [order[bounds[k]:bounds[k + 1]] for k in range(self.n_clusters)]


def _pairs_from_cols(owners: np.ndarray, cols: np.ndarray, col_agent: np.ndarray) -> np.ndarray:
    cols2 = cols if cols.ndim == 2 else cols[:, None]
    targets = col_agent[cols2[:, 0]]
    return np.stack([owners, targets], axis=1)


def _unique_edges(parts: list[np.ndarray]) -> np.ndarray:
    if not parts:
        return np.zeros((0, 2), np.int64)
    e = np.concatenate(parts).astype(np.int64)
    e = e[e[:, 0] != e[:, 1]]
    return unique_rows(e) if len(e) else e.reshape(0, 2)


def task_edges(plan: Plan) -> np.ndarray:
    col_agent = plan.layout.column_agents()
    return _unique_edges([_pairs_from_cols(t.agents, c, col_agent) for t in plan.tasks for c in t.cols])


def coupling_edges(plan: Plan) -> np.ndarray:
    col_agent = plan.layout.column_agents()
    parts = []
    for fam in plan.families:
        for term in fam.coupling:
            for c in term.cols:
                e = _pairs_from_cols(term.agents, c, col_agent)
                parts.append(e[:, ::-1])
    return _unique_edges(parts)


def _adjacency(n: int, edges: np.ndarray) -> sp.csr_matrix:
    return sp.csr_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))


def find_cycle(n: int, edges: np.ndarray) -> tuple[int, ...] | None:
    """One directed cycle (as a vertex sequence) or ``None`` when the graph is a DAG."""
    if len(edges) == 0:
        return None
    ncomp, labels = csgraph.connected_components(_adjacency(n, edges), directed=True, connection="strong")
    if ncomp == n:
        return None
    sizes = np.bincount(labels)
    comp = int(np.flatnonzero(sizes > 1)[0])
    members = set(np.flatnonzero(labels == comp).tolist())
    inside = edges[np.isin(edges[:, 0], list(members)) & np.isin(edges[:, 1], list(members))]
    succ: dict[int, list[int]] = {}
    for a, b in inside.tolist():
        succ.setdefault(a, []).append(b)
    start = min(members)
    # Walk successors until a vertex repeats: inside a strongly connected component this
    # always closes a cycle, found in O(size) steps.
    path: list[int] = []
    seen: dict[int, int] = {}  # vertex -> its index in path
    v = start
    while v not in seen:
        seen[v] = len(path)
        path.append(v)
        v = succ[v][0]
    return tuple(path[seen[v]:] + [v])


def build_graphs(plan: Plan) -> Graphs:
    A = plan.layout.n_agents
    task = task_edges(plan)
    coupling = coupling_edges(plan)
    comm = plan.communication
    if len(task):
        und = _adjacency(A, task)
        ncomp, raw = csgraph.connected_components(und, directed=True, connection="weak")
    else:
        ncomp, raw = A, np.arange(A)
    # Relabel clusters by their smallest member so numbering is stable and readable.
    first = np.full(ncomp, A, np.int64)
    np.minimum.at(first, raw, np.arange(A))
    order = np.argsort(first)
    relabel = np.empty(ncomp, np.int64)
    relabel[order] = np.arange(ncomp)
    labels = relabel[raw]
    if len(coupling):
        ce = np.stack([labels[coupling[:, 0]], labels[coupling[:, 1]]], axis=1)
        intra = coupling[ce[:, 0] == ce[:, 1]]
        cluster_edges = _unique_edges([ce])
    else:
        intra = np.zeros((0, 2), np.int64)
        cluster_edges = np.zeros((0, 2), np.int64)
    return Graphs(A, task, comm, coupling, labels, ncomp, cluster_edges, intra,
                  find_cycle(A, task), find_cycle(ncomp, cluster_edges))
