"""The contracts part of ``verdict.json``: every guarantee monitored on the run, and blame.

After a run, the sampled smooth robustness and funnel bounds are checked against every
agent's guarantee (:func:`stlagc_cli.analysis.contracts.monitor_contracts`); an exit the
integrator located between samples (a run that stopped there) counts at its own time. For
every violated task the verdict gives the chain back to the first contract broken: the
agent's own guarantee (when it broke), the neighbour whose earlier failure broke its
assumption, that neighbour's, ... down to an agent that broke its contract itself (an input
limit, a disturbance, a model error: one of Theorem ``theorem``'s hypotheses failed there).

Lists are bounded (:data:`MAX_LISTED`), so 10^6 agents keep a small verdict; the counts are
exact.
"""

from __future__ import annotations

import numpy as np

from ..analysis.contracts import Contracts, monitor_contracts
from ..monitor.blame import Blame
from .check_output import _num

MAX_LISTED = 1000  # violations and broken guarantees written out; the counts cover all
LINES_SHOWN = 3  # violations shown in the text summary


def exit_times(agent_ids: np.ndarray, left_funnel) -> np.ndarray:
    """``(A,)`` exit times from ``SimulationResult.left_funnel`` (``(agent id, t)`` pairs), ``inf`` elsewhere."""
    out = np.full(len(agent_ids), np.inf)
    if not len(left_funnel):
        return out
    left = np.asarray(left_funnel, float)
    sorter = np.argsort(agent_ids, kind="stable")
    idx = sorter[np.searchsorted(agent_ids, left[:, 0].astype(np.int64), sorter=sorter)]
    np.minimum.at(out, idx, left[:, 1])
    return out


def _link(contracts: Contracts, blame: Blame, a: int) -> dict:
    return {"agent": int(contracts.agent_ids[a]), "broken_at": float(blame.broken[a]),
            "cause": "own" if blame.broke_own(a) else "assumption"}


def contract_verdict(contracts: Contracts, sim, robustness: np.ndarray, on_funnel_exit: str) -> dict:
    """The ``contracts`` section of ``verdict.json``.

    Parameters
    ----------
    contracts : Contracts
    sim : SimulationResult
        ``t`` (K,), ``rho_smooth``/``lower``/``upper`` (K, A), ``left_funnel``.
    robustness : np.ndarray, shape (A,)
        Exact STL robustness of every task on the run (NaN: not verified); a task is violated
        when it is ``<= 0``.
    on_funnel_exit : str
        ``"stop"`` or ``"continue"`` (the run's option): with stop, nothing after the first
        exit is observed, so a cascade cannot show.
    """
    ids = contracts.agent_ids
    blame = monitor_contracts(contracts, sim.t, sim.rho_smooth, sim.lower, sim.upper,
                              exit_times(ids, sim.left_funnel))
    broken = np.flatnonzero(np.isfinite(blame.broken))
    broken = broken[np.lexsort((broken, blame.broken[broken]))]
    with np.errstate(invalid="ignore"):
        violated = np.flatnonzero(robustness <= 0)
    violations = []
    for a in violated[:MAX_LISTED].tolist():
        rec = {"agent": int(ids[a]), "robustness": _num(robustness[a])}
        if np.isfinite(blame.broken[a]):
            chain = blame.chain(a)
            rec |= {"guarantee_broken_at": float(blame.broken[a]),
                    "cause": "own" if blame.broke_own(a) else "assumption",
                    "neighbour": None if blame.blamed[a] < 0 else int(ids[blame.blamed[a]]),
                    "chain": [_link(contracts, blame, c) for c in chain],
                    "first_broken": _link(contracts, blame, chain[-1])}
        else:  # the task failed while the funnel held: the funnel does not imply the task (a relaxed funnel, say)
            rec |= {"guarantee_broken_at": None, "cause": "guarantee held", "neighbour": None, "chain": [],
                    "first_broken": None}
        violations.append(rec)
    first = _link(contracts, blame, int(broken[0])) if len(broken) else None
    return {"monitored": "G_i: rho_max_i - gamma_i(t) < rho_i(x(t)) < rho_max_i on the samples (smooth robustness)",
            "on_funnel_exit": on_funnel_exit,
            "broken": int(len(broken)), "broke_own": int(np.count_nonzero(np.isfinite(blame.broken) & (blame.blamed < 0))),
            "first_broken": first,
            "violations": violations, "violations_total": int(len(violated)),
            "guarantees_broken": [_link(contracts, blame, a) | {
                "neighbour": None if blame.blamed[a] < 0 else int(ids[blame.blamed[a]])}
                for a in broken[:MAX_LISTED].tolist()]}


def blame_summary(section: dict) -> dict:
    """The few fields of the contracts section that go into the verdict's ``summary``."""
    return {"contracts_broken": section["broken"], "first_broken_contract": section["first_broken"]}


def _g(v) -> str:
    return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)


def blame_lines(section: dict | None) -> list[str]:
    """What ``stlagc simulate`` prints about the contracts: how many broke, the first, and the
    chain of the first violated tasks."""
    if not section:
        return []
    n = section["broken"]
    if not n:
        return ["contracts: every guarantee held on the samples"]
    f = section["first_broken"]
    lines = [f"contracts: {n} guarantee(s) broken; the first: agent {f['agent']} at t = {f['broken_at']:.4g} "
             f"({'it broke its own contract' if f['cause'] == 'own' else 'its assumption had failed'})"]
    for v in section["violations"][:LINES_SHOWN]:
        if not v["chain"]:
            lines.append(f"  task of agent {v['agent']} violated (robustness {_g(v['robustness'])}) with its "
                         "guarantee held")
            continue
        steps = " <- ".join(f"agent {c['agent']} (t = {c['broken_at']:.4g})" for c in v["chain"])
        lines.append(f"  task of agent {v['agent']} violated (robustness {_g(v['robustness'])}): {steps}; "
                     f"blame: agent {v['first_broken']['agent']}")
    more = section["violations_total"] - min(LINES_SHOWN, len(section["violations"]))
    if more > 0:
        lines.append(f"  ... {more} more violated task(s) in verdict.json (contracts.violations)")
    if section["on_funnel_exit"] == "stop":
        lines.append("  (the run stopped at the first funnel exit: rerun with --continue-past-exits to see a cascade)")
    return lines


def add_contracts(verdict: dict, result, sim, robustness: np.ndarray) -> dict:
    """``verdict`` with its ``contracts`` section and the summary's blame fields (returned)."""
    contracts = result.contracts
    if contracts is None:
        from ..analysis.contracts import build_contracts

        contracts = build_contracts(result.plan.layout.agent_ids(), result.graphs, result.funnels, result.theorem)
    section = contract_verdict(contracts, sim, robustness, sim.stats.get("on_funnel_exit", "stop"))
    verdict["contracts"] = section
    if section["on_funnel_exit"] == "continue":
        verdict["warnings"].append("on_funnel_exit: continue: the run went on past funnel exits with the normalised "
                                   "error held just inside the edge, outside Theorem theorem")
    verdict["summary"].update(blame_summary(section))
    return verdict
