"""The contracts part of ``verdict.json``: every guarantee monitored on the run, and blame.

After a run, the sampled smooth robustness and funnel bounds are checked against every
agent's guarantee (:func:`stlagc_cli.analysis.contracts.monitor_contracts`); an exit the
integrator located between samples (a run that stopped there) counts at its own time. For
every violated task the verdict gives the chain back to its root: the agent's own guarantee
(when it broke), the neighbour whose earlier failure broke its assumption, that neighbour's,
... down to a root, an agent with nobody to blame (simultaneous exits resolved by the rule
of :mod:`stlagc_cli.monitor.blame`). A root's cause is its own failed hypothesis from the
ledger (:class:`~stlagc_cli.monitor.blame.AgentCauses`), a cluster-mate's, or
``unexplained``: in a run the theorem covers, a counterexample to it or a bug, said loudly.

Lists are bounded (:data:`MAX_LISTED`), so 10^6 agents keep a small verdict; the counts are
exact.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..analysis.contracts import Contracts, monitor_contracts
from ..monitor.blame import UNEXPLAINED, AgentCauses, Blame
from ..json_numbers import NonFinite, json_number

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


def _root(contracts: Contracts, blame: Blame, r: int) -> dict:
    """The root ``r`` of a chain and its cause (ledger code, ``cluster-mate`` or ``unexplained``)."""
    why = blame.causes
    mate = int(why.mate[r])
    return {"agent": int(contracts.agent_ids[r]), "broken_at": float(blame.broken[r]), "cause": str(why.code[r]),
            "label": str(why.label[r]), "mate": None if mate < 0 else int(contracts.agent_ids[mate]),
            "cause_at": json_number(why.at[r], NonFinite.NULL)}


def _link(contracts: Contracts, blame: Blame, a: int) -> dict:
    r = int(blame.root[a])
    return {"agent": int(contracts.agent_ids[a]), "broken_at": float(blame.broken[a]),
            "cause": "own" if blame.broke_own(a) else "assumption",
            "root": int(contracts.agent_ids[r]), "root_cause": str(blame.causes.code[r])}


def contract_verdict(contracts: Contracts, sim, robustness: np.ndarray, on_funnel_exit: str,
                     causes: AgentCauses | None = None, covered: bool = False) -> ContractsSection:
    """The ``contracts`` section of ``verdict.json`` (its :meth:`~ContractsSection.to_json`).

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
    causes : AgentCauses, optional
        Every agent's earliest failed hypothesis (the ledger); None: none, every root is
        ``unexplained``.
    covered : bool
        Whether Theorem ``contracts.theorem`` covers the run (its hypotheses were checked and
        held): an unexplained root is then a counterexample or a bug (``unexplained`` lists them).
    """
    ids = contracts.agent_ids
    blame = monitor_contracts(contracts, sim.t, sim.rho_smooth, sim.lower, sim.upper,
                              exit_times(ids, sim.left_funnel), causes)
    broken = np.flatnonzero(np.isfinite(blame.broken))
    # by time, then roots first among ties (a root ranks before every tied agent that blames it)
    broken = broken[np.lexsort((broken, ~blame.roots()[broken], blame.broken[broken]))]
    roots = broken[blame.roots()[broken]]
    unexplained = roots[blame.causes.code[roots] == UNEXPLAINED]
    with np.errstate(invalid="ignore"):
        violated = np.flatnonzero(robustness <= 0)
    violations = []
    for a in violated[:MAX_LISTED].tolist():
        rec: dict[str, object] = {"agent": int(ids[a]), "robustness": json_number(robustness[a])}
        if np.isfinite(blame.broken[a]):
            chain = blame.chain(a)
            rec |= {"guarantee_broken_at": float(blame.broken[a]),
                    "cause": "own" if blame.broke_own(a) else "assumption",
                    "neighbour": None if blame.blamed[a] < 0 else int(ids[blame.blamed[a]]),
                    "chain": [_link(contracts, blame, c) for c in chain],
                    "first_broken": _link(contracts, blame, chain[-1]),
                    "root": _root(contracts, blame, chain[-1])}
        else:  # the task failed while the funnel held: the funnel does not imply the task (a relaxed funnel, say)
            rec |= {"guarantee_broken_at": None, "cause": "guarantee held", "neighbour": None, "chain": [],
                    "first_broken": None, "root": None}
        violations.append(rec)
    first = _link(contracts, blame, int(broken[0])) if len(broken) else None
    codes, counts = np.unique(blame.causes.code[roots].astype(str), return_counts=True)
    return ContractsSection(
        monitored="G_i: rho_max_i - gamma_i(t) < rho_i(x(t)) < rho_max_i on the samples (smooth robustness)",
        on_funnel_exit=on_funnel_exit, broken=int(len(broken)), broke_own=int(len(roots)),
        first_broken=first, first_root=_root(contracts, blame, int(broken[0])) if len(broken) else None,
        roots_by_cause=dict(zip(codes.tolist(), counts.tolist())),
        theorem=contracts.theorem, covered=bool(covered), unexplained_roots=int(len(unexplained)),
        unexplained=tuple(_root(contracts, blame, r) for r in unexplained[:MAX_LISTED].tolist()),
        violations=tuple(violations), violations_total=int(len(violated)),
        guarantees_broken=tuple(_link(contracts, blame, a) | {
            "neighbour": None if blame.blamed[a] < 0 else int(ids[blame.blamed[a]])}
            for a in broken[:MAX_LISTED].tolist()))


@dataclasses.dataclass(frozen=True)
class ContractsSection:
    """``verdict.json``'s ``contracts`` (README, "Contracts and blame"); :meth:`to_json` is the
    section, in this order.

    ``on_funnel_exit`` the run's option; ``broken`` the agents whose guarantee broke,
    ``broke_own`` the roots among them (broken with every assumption held), ``first_broken`` /
    ``first_root`` the earliest of each (a link record, None: none), ``roots_by_cause`` the
    roots counted by the ledger's cause; ``theorem`` and ``covered`` as the check and the
    ledger say; ``unexplained_roots`` the roots no failed hypothesis explains (the first
    :data:`MAX_LISTED` in ``unexplained``); ``violations`` the violated tasks with their
    blame chain (the first :data:`MAX_LISTED` of ``violations_total``);
    ``guarantees_broken`` the first broken guarantees. The records are JSON already.
    """

    monitored: str
    on_funnel_exit: str
    broken: int
    broke_own: int
    first_broken: dict | None
    first_root: dict | None
    roots_by_cause: dict[str, int]
    theorem: str | None
    covered: bool
    unexplained_roots: int
    unexplained: tuple[dict, ...]
    violations: tuple[dict, ...]
    violations_total: int
    guarantees_broken: tuple[dict, ...]

    def to_json(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for key in ("unexplained", "violations", "guarantees_broken"):
            out[key] = list(out[key])
        out["roots_by_cause"] = dict(self.roots_by_cause)
        return out


def _g(v) -> str:
    return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)


def root_phrase(root: dict) -> str:
    """A root's cause for people: ``"input limit at t = 0.31"``, ``"cluster-mate 2's input limit at
    t = 0.31"`` or ``"unexplained: no failed hypothesis recorded"``."""
    cause = root.get("cause")
    if cause == UNEXPLAINED or not cause:
        return "unexplained: no failed hypothesis recorded before its exit"
    what = root.get("label") or cause
    at = root.get("cause_at")
    when = f" at t = {_g(at)}" if at is not None else ""
    if cause == "cluster-mate":
        return f"cluster-mate {root.get('mate')}'s {what}{when}"
    return f"{what}{when}"


def _blame(root: dict) -> str:
    """``blame: agent 2 (input limit at t = 0.31)`` or ``blame: agent 1 <- cluster-mate 2's input limit at
    t = 0.31``."""
    if root.get("cause") == "cluster-mate":
        return f"blame: agent {root['agent']} <- {root_phrase(root)}"
    return f"blame: agent {root['agent']} ({root_phrase(root)})"


def unexplained_warning(section: Mapping[str, Any]) -> str | None:
    """The loud warning of a run the theorem covers with an unexplained root (None otherwise);
    ``section`` as ``verdict.json`` holds it (:meth:`ContractsSection.to_json`)."""
    if not section.get("covered") or not section.get("unexplained_roots"):
        return None
    u = section["unexplained"][0]
    more = section["unexplained_roots"] - 1
    others = f" (and {more} more agent(s): contracts.unexplained)" if more > 0 else ""
    return (f"UNEXPLAINED funnel exit of agent {u['agent']} at t = {_g(u['broken_at'])}{others} in a run Theorem "
            f"{section.get('theorem') or 'theorem'} covers: this is a counterexample to the theorem or a bug in "
            "stlagc; please report it with the scenario")


def blame_lines(section: Mapping[str, Any] | None) -> list[str]:
    """What ``stlagc simulate`` prints about the contracts: how many broke, the first root and its
    cause, the chain of the first violated tasks ending at the root's cause, and, in a run the
    theorem covers, an unexplained root as loudly as it deserves."""
    if not section:
        return []
    n = section["broken"]
    if not n:
        return ["contracts: every guarantee held on the samples"]
    f = section["first_broken"]
    root = section.get("first_root")
    why = root_phrase(root) if root else ("it broke its own contract" if f["cause"] == "own"
                                          else "its assumption had failed")
    lines = [f"contracts: {n} guarantee(s) broken; the first: agent {f['agent']} at t = {f['broken_at']:.4g} "
             f"({why})"]
    loud = unexplained_warning(section)
    if loud:
        lines.append(f"  {loud}")
    for v in section["violations"][:LINES_SHOWN]:
        if not v["chain"]:
            lines.append(f"  task of agent {v['agent']} violated (robustness {_g(v['robustness'])}) with its "
                         "guarantee held")
            continue
        steps = " <- ".join(f"agent {c['agent']} (t = {c['broken_at']:.4g})" for c in v["chain"])
        blame = _blame(v["root"]) if v.get("root") else f"blame: agent {v['first_broken']['agent']}"
        if loud and (v.get("root") or {}).get("cause") == UNEXPLAINED:
            blame = f"UNEXPLAINED: {blame}"
        lines.append(f"  task of agent {v['agent']} violated (robustness {_g(v['robustness'])}): {steps}; {blame}")
    more = section["violations_total"] - min(LINES_SHOWN, len(section["violations"]))
    if more > 0:
        lines.append(f"  ... {more} more violated task(s) in verdict.json (contracts.violations)")
    if section["on_funnel_exit"] == "stop":
        lines.append("  (the run stopped at the first funnel exit: rerun with --continue-past-exits to see a cascade)")
    return lines


@dataclasses.dataclass(frozen=True)
class ContractsPart:
    """What the contracts add to a verdict: the ``contracts`` section, the warnings it raises
    (a run past funnel exits, an unexplained root of a covered run) and the summary's blame
    fields (``contracts_broken``, ``first_broken_contract``, ``unexplained_roots``)."""

    section: ContractsSection
    warnings: tuple[str, ...]

    @property
    def broken(self) -> int:
        return self.section.broken

    @property
    def first_broken(self) -> dict | None:
        return self.section.first_broken

    @property
    def unexplained_roots(self) -> int:
        return self.section.unexplained_roots


def contracts_part(result, sim, robustness: np.ndarray, causes: AgentCauses | None = None,
                   covered: bool = False) -> ContractsPart:
    """The contracts of the run ``sim`` of the check ``result``, monitored, with blame.

    ``causes`` (the ledger's failed hypotheses per agent; None: none) and ``covered`` (Theorem
    ``result.theorem`` covers the run) as in :func:`contract_verdict`; an unexplained root of a
    covered run raises the loud warning of :func:`unexplained_warning`.
    """
    contracts = result.contracts
    if contracts is None:
        from ..analysis.contracts import build_contracts

        contracts = build_contracts(result.plan.layout.agent_ids(), result.graphs, result.funnels, result.theorem)
    section = contract_verdict(contracts, sim, robustness, sim.stats.on_funnel_exit, causes, covered)
    theorem = getattr(result.theorem, "label", None)
    if theorem:
        section = dataclasses.replace(section, theorem=theorem)
    warnings = []
    if section.on_funnel_exit == "continue":
        warnings.append("on_funnel_exit: continue: the run went on past funnel exits with the normalised "
                        "error held just inside the edge, outside Theorem theorem")
    loud = unexplained_warning(section.to_json())
    if loud:
        warnings.append(loud)
    return ContractsPart(section, tuple(warnings))
