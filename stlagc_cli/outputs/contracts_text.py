"""What ``stlagc check --contracts`` prints: every cluster's assume-guarantee contracts, readable
and bounded (the first clusters and the first agents of each, then how many more).

The contracts themselves are :class:`stlagc_cli.analysis.contracts.Contracts`; this module
only words them.
"""

from __future__ import annotations

import numpy as np

from ..analysis.contracts import Contracts
from ..wording import plural

MAX_CLUSTERS = 6  # clusters listed; the rest are counted
MAX_AGENTS = 4  # agents listed per cluster


def cluster_members(contracts: Contracts) -> tuple[np.ndarray, np.ndarray]:
    """``(order, ptr)``: agent indices sorted by cluster (stable), and where each cluster starts."""
    n = int(contracts.cluster_of.max()) + 1 if contracts.n_agents else 0
    order = np.argsort(contracts.cluster_of, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(contracts.cluster_of, minlength=n))])
    return order, ptr


def contracts_text(contracts: Contracts, max_clusters: int = MAX_CLUSTERS, max_agents: int = MAX_AGENTS) -> str:
    """The contracts section of the text output, per cluster (``I_k`` numbered from 1)."""
    head = (f"Theorem {contracts.theorem}: {contracts.satisfaction} satisfaction of every local contract"
            if contracts.theorem else "no compositionality theorem applies")
    lines = [f"contracts ({head}):",
             "  G_i: -gamma_i(t) + rho_max_i < rho_i(x(t)) < rho_max_i (the funnel, eq. goalineq); "
             "A_i: G_j for every j whose state enters h_i",
             f"  compatibility: {contracts.compatibility()}",
             f"  composition: {contracts.composition()}"]
    order, ptr = cluster_members(contracts)
    deps = contracts.cluster_dependencies()
    ids = contracts.agent_ids
    n_clusters = len(ptr) - 1
    inside_all = contracts.starts_inside()
    for k in range(min(n_clusters, max_clusters)):
        members = order[ptr[k]:ptr[k + 1]]
        on = (", ".join(f"I_{j + 1}" for j in deps[k][:8])
              + (f", ... ({len(deps[k]) - 8} more)" if len(deps[k]) > 8 else ""))
        lines.append(f"  cluster I_{k + 1} ({plural(len(members), 'agent')}; "
                     + (f"assumes guarantees of {on})" if deps[k] else "assumes nothing of other clusters)") + ":")
        for a in members[:max_agents].tolist():
            inside = "" if inside_all[a] else "  [starts OUTSIDE its guarantee]"
            lines.append(f"    agent {int(ids[a])}: G: {contracts.guarantee_text(a)}{inside}")
            lines.append(f"      A: {contracts.assumption_text(a)}")
        if len(members) > max_agents:
            lines.append(f"    ... {plural(len(members) - max_agents, 'more agent')}")
    if n_clusters > max_clusters:
        lines.append(f"  ... {plural(n_clusters - max_clusters, 'more cluster')} (--json lists every contract)")
    return "\n".join(lines)
