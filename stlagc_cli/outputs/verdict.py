"""The verdict of a run, built in one place from typed values that flow one way.

    SimulationResult ─► monitor (exact robustness, refined between the samples: :class:`Monitored`)
                     ─► hypotheses ledger (:class:`~stlagc_cli.outputs.ledger.Ledger`)
                     ─► contracts and blame (:class:`~stlagc_cli.outputs.contract_verdict.ContractsPart`)
                     ─► :class:`Verdict` (its :meth:`~Verdict.to_json` is ``verdict.json``) and the
                        run's columns (:data:`~stlagc_cli.outputs.columns.RUN_COLUMNS`)

:func:`build_verdict` is that walk; every step takes the values of the steps before it and
nothing above it. The verdict is independent of the funnels: each task's STL robustness is
computed from the sampled trajectory with the exact semantics of Sec. II-A
(``stlagc_cli.monitor.temporal_robustness``); satisfied means robustness > 0. The funnel
margin is reported beside it, with the one definition every output uses (README, "Funnel
margin"): in robustness units,

    margin_a = min_k min(rho_a(t_k) - (rho_max,a - gamma_a(t_k)),  rho_max,a - rho_a(t_k))

over the samples ``t_k``, ``rho`` the smooth robustness the controller tracks; equal to
``gamma_a(t_k) * min(e + 1, -e)`` with the normalised error ``e = (rho - rho_max)/gamma``
of eq. ``eq:epsilon``, whose unscaled minimum only serves the integrator as a stop event.

Everything is computed on (A,) columns; a per-agent record is built only for a listed agent
(:func:`listed_agents`), so a run of 10^6 agents builds 10,000 of them.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from ..analysis.conditions import Theorem
from ..compiler.layout import input_norms
from ..json_numbers import json_number
from ..monitor import temporal_robustness as verify
from ..monitor.refine import Refinement, refine_robustness
from ..pipeline import CheckResult
from ..simulation.integrate import SimulationResult, temporal_spec
from ..simulation.stats import SolverStats
from .columns import RUN_COLUMNS
from .contract_verdict import ContractsPart, ContractsSection, contracts_part, exit_times
from .ledger import Ledger, hypotheses_ledger
from .row_blocks import RowBlocks

__all__ = ["Monitored", "Verification", "RefinementSummary", "VerdictSummary", "Verdict", "build_verdict",
           "monitor_run", "funnel_margin", "sampled_funnel_margin", "peak_inputs", "listed_agents", "agent_records",
           "refinement_summary"]


@dataclasses.dataclass(frozen=True, eq=False)
class Monitored:
    """What the monitor says of a run: every task's exact robustness (A,).

    ``robustness`` refined between the samples, ``robustness_sampled`` on the samples only,
    ``robustness_at`` the time attaining it (all NaN where the task's window reaches past the
    end of the run), ``refinement`` the refinement's record, ``message`` the monitor's note.
    """

    robustness: np.ndarray
    robustness_sampled: np.ndarray
    robustness_at: np.ndarray
    refinement: Refinement
    message: str | None


def monitor_run(result: CheckResult, sim: SimulationResult) -> Monitored:
    """The exact robustness of every task on ``sim`` (``stlagc_cli.monitor``), refined between the
    samples on the integrator's step interpolants when the run kept them."""
    spec = temporal_spec(result.plan)
    rob = verify.temporal_robustness(sim.t, sim.rho_exact, spec)
    between = getattr(sim, "between", None)  # a SimulationResult's; a stand-in of the tests may have none
    refined = refine_robustness(sim.t, sim.rho_exact, spec, rob, between.signal if between is not None else None,
                                skipped=between.skipped if between is not None else "the run kept no interpolant",
                                source="the integrator's step interpolants")
    empty = rob.empty_window
    return Monitored(np.where(empty, np.nan, refined.robustness), np.where(empty, np.nan, rob.robustness),
                     np.where(empty, np.nan, refined.argtime), refined, rob.message)


@dataclasses.dataclass(frozen=True)
class Verification:
    """``summary.verification``: the semantics that decided (the whole sentence), the sampling
    step, the monitor's note (None: none)."""

    semantics: str
    resolution: float | None
    message: str | None

    def to_json(self) -> dict:
        return {"semantics": self.semantics, "resolution": self.resolution, "message": self.message}


@dataclasses.dataclass(frozen=True)
class RefinementSummary:
    """``summary.robustness_refinement`` (``stlagc_cli.monitor.refine``): the tolerance, the
    largest ``|robustness - robustness_sampled|`` and its agent (id; None when nothing
    changed), the agents refined, the points added and the rounds, whether it converged, and
    whether the verdict is in continuous time (some task was refined)."""

    tolerance: float
    largest_difference: float
    agent: int | None
    agents_refined: int
    points_added: int
    rounds: int
    converged: bool
    continuous: bool

    def to_json(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["largest_difference"] = json_number(self.largest_difference)
        return out


@dataclasses.dataclass(frozen=True)
class VerdictSummary:
    """``verdict.json``'s ``summary`` (README, "Results of simulate"); numbers as computed,
    written by :func:`~stlagc_cli.json_numbers.json_number` in :meth:`to_json`.

    ``saturated_agents`` is there only with input limits, ``agents_listed`` only when the
    verdict lists fewer agents than the run has (``agents_table`` then names the table).
    """

    satisfied: int
    total: int
    all_satisfied: bool
    min_robustness: float | None
    min_robustness_agent: int | None
    unverified: int
    min_funnel_margin: float | None
    solver: SolverStats
    horizon: float
    samples: int
    end_time: float | None
    verification: Verification
    robustness_refinement: RefinementSummary
    simulation_complete: bool
    guarantee_covered: bool
    contracts_broken: int
    first_broken_contract: Mapping[str, object] | None
    unexplained_roots: int
    max_peak_input: float | None
    max_peak_input_agent: int | None
    saturated_agents: int | None = None
    agents_listed: int | None = None
    agents_table: str | None = None

    def to_json(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for key in ("min_robustness", "min_funnel_margin", "end_time", "max_peak_input"):
            out[key] = json_number(out[key])
        out["solver"] = self.solver.to_json()
        out["verification"] = self.verification.to_json()
        out["robustness_refinement"] = self.robustness_refinement.to_json()
        for key in ("saturated_agents", "agents_listed", "agents_table"):
            if out[key] is None:
                del out[key]
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class Verdict(Mapping[str, Any]):
    """The verdict of a run: :meth:`to_json` is the document ``verdict.json`` holds.

    ``agents`` are the listed agents' records (JSON already: :func:`agent_records`),
    ``contracts`` the contracts section (``outputs/contract_verdict.ContractsSection``). Read the typed
    fields (``verdict.summary.min_robustness``, ``verdict.ledger.covered``); the verdict is
    also a read-only mapping of its document (``verdict["summary"]["min_robustness"]``, as
    :class:`~stlagc_cli.simulation.stats.SolverStats` is of its own), built once when first
    read, so a reader of ``verdict.json``'s dict reads a run's verdict unchanged.
    """

    scenario: Mapping[str, object]
    theorem: Theorem
    ledger: Ledger
    agent_ids: np.ndarray
    summary: VerdictSummary
    agents: tuple[dict, ...]
    warnings: tuple[str, ...]
    events: tuple[str, ...]
    contracts: ContractsSection

    def to_json(self) -> dict:
        return {"scenario": dict(self.scenario), "theorem": self.theorem.to_json(),
                "guarantee": self.ledger.to_json(self.agent_ids), "summary": self.summary.to_json(),
                "agents": list(self.agents), "warnings": list(self.warnings), "events": list(self.events),
                "contracts": self.contracts.to_json()}

    @functools.cached_property
    def _document(self) -> dict:
        return self.to_json()

    def __getitem__(self, key: str) -> Any:
        return self._document[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._document)

    def __len__(self) -> int:
        return len(self._document)


def build_verdict(result: CheckResult, sim: SimulationResult, limit: int | None = None, table: str | None = None
                  ) -> tuple[Verdict, dict[str, np.ndarray]]:
    """``(verdict, columns)``: the verdict of the run and every agent's run columns (A,).

    The verdict lists every agent up to ``limit`` (None: no limit), else the ``limit`` of
    smallest robustness (unverified first) in id order; then ``summary.agents_listed`` says
    how many and ``summary.agents_table`` (``table``) where all are. ``columns``: the
    :data:`~stlagc_cli.outputs.columns.RUN_COLUMNS` the run has (NaN where a value does not
    exist).
    """
    plan, f = result.plan, result.funnels
    L = plan.layout
    ids = L.agent_ids()
    seen = monitor_run(result, sim)
    ledger = hypotheses_ledger(result, sim)
    robustness = seen.robustness
    margin = np.where(f.active, funnel_margin(sim), np.nan)
    satisfied = np.where(np.isnan(robustness), False, robustness > 0)
    left = exit_times(ids, sim.left_funnel)  # inf: never left (one exit per agent: its first)
    left[np.isinf(left)] = np.nan
    peak = peak_inputs(plan, sim.u)
    columns = {"robustness": robustness, "robustness_sampled": seen.robustness_sampled,
               "robustness_at": seen.robustness_at, "funnel_margin": margin, "satisfied": satisfied,
               "left_funnel_at": left, "peak_input": peak}
    frac = ledger.limited_fraction  # exactly the samples the ledger counts as input-limited
    if frac is not None:
        columns["saturated_fraction"] = frac
    contracts: ContractsPart = contracts_part(result, sim, robustness, ledger.agent_causes(), ledger.covered)
    warnings = [d.message for d in result.diagnostics if d.severity.value == "warning"]
    # every failed hypothesis, from the one ledger (outputs/ledger.py)
    warnings += [f"{x.code}: {x.detail}: outside Theorem {ledger.theorem or 'theorem'}; the verdict rests on the "
                 "STL monitor" for x in ledger.failed if x.code != "no-theorem"]
    warnings += contracts.warnings
    listed = listed_agents(robustness, limit)
    summary = _summary(result, sim, seen, ledger, contracts, margin, peak, satisfied, frac,
                       len(listed) if len(listed) < L.n_agents else None, table)
    verdict = Verdict({"name": plan.name, "file": plan.file}, result.theorem, ledger, ids, summary,
                      tuple(agent_records(result, columns, listed)), tuple(warnings), tuple(sim.events),
                      contracts.section)
    return verdict, columns


def _summary(result: CheckResult, sim: SimulationResult, seen: Monitored, ledger: Ledger, contracts: ContractsPart,
             margin: np.ndarray, peak: np.ndarray, satisfied: np.ndarray, frac: np.ndarray | None,
             listed: int | None, table: str | None) -> VerdictSummary:
    ids = result.plan.layout.agent_ids()
    robustness = seen.robustness
    unverified = np.isnan(robustness)  # the task's window reaches past the end of the run
    finite = np.where(unverified, np.inf, robustness)
    worst = int(np.argmin(finite)) if len(finite) and not unverified.all() else None
    has_peak = np.isfinite(peak)
    top = int(np.argmax(np.where(has_peak, peak, -np.inf))) if has_peak.any() else None
    return VerdictSummary(
        satisfied=int(satisfied.sum()), total=int(len(ids)), all_satisfied=bool(satisfied.all()),
        min_robustness=float(finite[worst]) if worst is not None else None,
        min_robustness_agent=int(ids[worst]) if worst is not None else None,
        unverified=int(unverified.sum()),
        min_funnel_margin=float(np.nanmin(margin)) if np.isfinite(margin).any() else None,
        solver=sim.stats, horizon=sim.horizon, samples=int(len(sim.t)),
        end_time=float(sim.t[-1]) if len(sim.t) else None,
        verification=Verification(seen.refinement.semantics, sim.stats.resolution, seen.message),
        robustness_refinement=refinement_summary(seen.refinement, ids),
        simulation_complete=bool(sim.success), guarantee_covered=ledger.covered,
        contracts_broken=contracts.broken, first_broken_contract=contracts.first_broken,
        unexplained_roots=contracts.unexplained_roots,
        max_peak_input=float(peak[top]) if top is not None else None,
        max_peak_input_agent=int(ids[top]) if top is not None else None,
        saturated_agents=None if frac is None else int((np.nan_to_num(frac) > 0).sum()),
        agents_listed=listed, agents_table=table if listed is not None else None)


def refinement_summary(refined: Refinement, ids: np.ndarray) -> RefinementSummary:
    """``summary.robustness_refinement``: the tolerance, the largest ``|robustness -
    robustness_sampled|`` and its agent (id), the agents refined, the points added and the
    rounds (``stlagc_cli.monitor.refine``)."""
    diff = refined.difference
    top = int(np.argmax(diff)) if diff.size else None
    return RefinementSummary(
        tolerance=refined.tolerance, largest_difference=float(diff[top]) if top is not None else 0.0,
        agent=int(ids[top]) if top is not None and diff[top] > 0 else None,
        agents_refined=int(refined.refined.sum()), points_added=int(refined.points_added),
        rounds=int(refined.rounds), converged=bool(refined.converged), continuous=bool(refined.refined.any()))


def listed_agents(robustness: np.ndarray, limit: int | None) -> np.ndarray:
    """The indices of the agents a verdict lists: all up to ``limit`` (None: all), else the
    ``limit`` of smallest robustness (NaN, unverified, first), in index order."""
    A = len(robustness)
    if limit is None or A <= limit:
        return np.arange(A)
    order = np.argsort(np.where(np.isnan(robustness), -np.inf, robustness), kind="stable")[:limit]
    return np.sort(order)


def agent_records(result: CheckResult, columns: Mapping[str, np.ndarray], listed: np.ndarray) -> list[dict]:
    """The verdict's entry of each agent ``listed`` (indices, in order): who it is, then every
    :data:`~stlagc_cli.outputs.columns.RUN_COLUMNS` the run has, each by its column's JSON
    rule, with the agent's level ``r``, funnel and relaxation after ``funnel_margin`` (the
    layout of the format)."""
    plan, f = result.plan, result.funnels
    L = plan.layout
    ids, slices = L.agent_ids(), L.agent_slices()
    group, _ = plan.task_of_agent()
    family_of = np.repeat(np.arange(len(L.families)), [fam.count for fam in L.families])
    names = [fam.state_names() for fam in L.families]
    present = [(c.name, c.encoder(), columns[c.name]) for c in RUN_COLUMNS if c.name in columns]
    out = []
    for a in listed.tolist():
        rec = {"id": int(ids[a]), "task": plan.tasks[group[a]].text if group[a] >= 0 else None,
               "state": names[family_of[a]], "slice": [int(slices[a, 0]), int(slices[a, 1])]}
        for name, encode, values in present:
            rec[name] = encode(values[a])
            if name == "funnel_margin":
                rec |= {"r": json_number(f.values["r"][a]), "funnel": f.record(a) if f.active[a] else None,
                        "relaxed": bool(f.relaxed[a])}
        out.append(rec)
    return out


def peak_inputs(plan, u: np.ndarray) -> np.ndarray:
    """Per agent ``peak_input``, the largest Euclidean norm of ``u_i`` over the samples ``u``
    ``(K, m)``, ``(A,)`` (NaN without samples; 0 for an agent without input). ``u`` may be
    a streamed store: it is read a block of samples at a time (~4 M values)."""
    peak = np.full(plan.layout.n_agents, np.nan)
    step = max(1, (1 << 22) // max(1, plan.layout.n_input))
    rows = RowBlocks(u)  # each store chunk decompressed once
    with np.errstate(invalid="ignore"):
        for lo in range(0, u.shape[0], step):
            block = np.max(input_norms(plan.layout, rows(lo, lo + step)), axis=0)
            peak = block if lo == 0 else np.fmax(peak, block)
    return peak


def funnel_margin(sim: SimulationResult, chunk: int = 4096) -> np.ndarray:
    """Per agent, the funnel margin of the run (module docstring), ``(A,)``."""
    return sampled_funnel_margin(sim.rho_smooth, sim.lower, sim.upper, chunk)


def sampled_funnel_margin(rho: np.ndarray, lower: np.ndarray, upper: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """The funnel margin of each agent, in robustness units: ``min_k min(rho - lower, upper - rho)``.

    Parameters
    ----------
    rho : (K, A) smooth robustness of each agent's psi at the samples
    lower, upper : (K, A) the funnel bounds ``rho_max - gamma(t)`` and ``rho_max``
    chunk : agents per block (memory stays flat for 10^6 agents)

    Returns
    -------
    (A,) the smallest distance to either bound over the samples; NaN when ``K == 0``.
    Self-contained (numpy only), so that an emitted program can copy it.
    """
    K, A = rho.shape
    if not K:
        return np.full(A, np.nan)
    out = np.empty(A)
    for lo in range(0, A, chunk):
        s = slice(lo, lo + chunk)
        r = rho[:, s]
        out[s] = np.minimum(r - lower[:, s], upper[:, s] - r).min(axis=0)
    return out
