"""The hypotheses ledger: which hypotheses of Theorems ``thm:main_dag``/``thm:main`` held on a run.

A verdict says "Theorem X covers this run" only when every hypothesis the theorem rests on
held, both those the check decides (a theorem applies, the funnels' parameters in their
intervals) and those only the run can decide (the input the plant received is the
controller's, ``g g^T`` stayed invertible, ...). :func:`hypotheses_ledger` is the one
function that decides it; the verdict (``guarantee``), the printed summary, the report's
theorem card, the contracts' blame and a campaign's ``inside_domain`` all read its result.

Every cause has a code registered in :mod:`stlagc_cli.codes` (stage ``run``; ``stlagc
explain CODE``). On the run's samples ``t_k`` (the verdict's grid):

============================  =====================  ==========================================
code                          paper                  failed where
============================  =====================  ==========================================
``no-theorem``                thm:main_dag/thm:main  the check found no theorem that applies
``relaxed-funnel``            para:rhomax            ``rho_max >= rho_opt`` (``relax_rho_max``)
``uncontracted-neighbour``    theorem                the agent's coupling reads an agent without
                                                     a funnel (task ``true``): no contract bounds
                                                     that state, which the proof's bound on
                                                     ``w_i`` needs
``outside-funnel-at-start``   theorem                ``rho_i(x(0))`` not inside its funnel
``input-limited``             controller             the applied input differs from the
                                                     controller's demand by more than
                                                     :data:`INPUT_TOLERANCE` (the soft clip's
                                                     blend included; the global clip too)
``plant-mismatch``            eqn:subsys             a plant parameter differs from the model
``disturbance``               eqn:subsys             a disturbance ``w(t)`` pushes the agent
``singular-input-along-run``  assmp:lipschitz        ``g``'s signed measure fell to
                                                     :data:`ILL_CONDITIONED` of its value at
                                                     ``x0`` (or changed sign)
``flat-along-run``            assmprho2              ``|d rho_i/d x_i| <= FLAT max(1, |d rho_i/d
                                                     x|)`` while ``rho_i < rho_opt``
``continued-past-exit``       controller             ``on_funnel_exit: continue`` held the error
                                                     at the edge after an exit
``ill-posed-unbounded``       assmprho1              the task is ill-posed (check) and the run's
                                                     states left :data:`BOUNDED_FACTOR`
                                                     ``(1 + max|x_phi_i(0)|)`` or were not finite
``sampled-control``           controller             the agent's controller has a period or a
                                                     delay, or the run has a network (every
                                                     agent then): outside the continuous-time
                                                     theorem from t = 0
``deployed``                  controller             a deployed agent's process stopped answering
                                                     (its status key timed out, e.g. ``launch
                                                     --kill``): its last input held from then on
============================  =====================  ==========================================

What is not a cause, and why:

- The smoothing of ``|s|`` (``sqrt(s^2 + delta^2)``) and the soft-min of conjunctions: the
  controller is eq. ``controller`` for the smooth robustness ``rho~``, which is concave when
  ``rho`` is (a concave nondecreasing soft-min of concave literals, ``-sqrt(s^2 + delta^2)``
  concave) and never above ``rho`` (``rho~ <= rho``); the theorem applied to ``rho~`` keeps
  ``rho~`` in its funnel, so the exact robustness is at least as large. The ledger checks the
  theorem's hypotheses for ``rho~``, the one the controller uses.
- An ill-posed task (Assumption ``assmprho1`` (ii), a warning of ``check``) whose run stayed
  bounded: the paper needs well-posedness only for bounded solutions (its remark after the
  assumption), so the run decides: bounded (the rule above) is recorded among ``held``;
  otherwise ``ill-posed-unbounded``. On a finite run boundedness cannot be proven, only a
  blow-up seen: the rule is a practical one, and says so.
- A funnel exit itself: it is what the theorem rules out, not a hypothesis. A run on which
  every hypothesis held and a funnel was left is a counterexample (or a bug): the contracts'
  blame calls its root ``unexplained``, loudly.
- A run the solver did not finish (step budget, a failed step): the theorem speaks of the
  exact solution; the tasks the run did not reach are unverified, which the verdict says.

``saturated_fraction`` (verdict, ``agents.parquet``) is :attr:`Ledger.limited_fraction`:
exactly the samples this ledger counts as ``input-limited``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..analysis.own_gradient import FLAT, own_columns, own_gradient_norms
from ..analysis.synthesis import Funnels
from ..compiler.control import ControlPlan
from ..compiler.dynamics import ExpressionModel
from ..compiler.plan import Plan
from ..monitor.blame import AgentCauses
from ..simulation.controller import input_limits
from ..simulation.kernel import InputLimits
from ..simulation.integrate import RunSetup, SimulationResult
from .row_blocks import RowBlocks

#: An input counts as limited where the controller's demand and the applied input differ by
#: more than this, relative to ``max(1, |bound|)`` (a soft clip's blend starts at 0 and grows
#: quadratically: ``(u - upper + w)^2 / (4 w)``).
INPUT_TOLERANCE = 1e-9
#: ``g``'s signed measure at or below this fraction of its value at ``x0``: ill-conditioned
#: (the stop event of the integrator fires at 1e-9: singular).
ILL_CONDITIONED = 1e-3
#: A state of an ill-posed task's agents beyond ``BOUNDED_FACTOR (1 + max |x_phi_i(0)|)`` is
#: unbounded on the run.
BOUNDED_FACTOR = 1e3
#: Agent ids listed per cause in ``verdict.json`` (the counts are exact).
AGENTS_LISTED = 20
#: ``rho_i < rho_opt_i - RHO_OPT_TOLERANCE (1 + |rho_opt_i|)``: below the optimum, where a zero
#: own gradient breaks Assumption ``assmprho2`` (ii) (at the optimum it is the optimum).
RHO_OPT_TOLERANCE = 1e-9

#: code -> (paper label, short phrase for people: "agent 2's <phrase>")
CAUSES: dict[str, tuple[str, str]] = {
    "no-theorem": ("thm:main", "no applicable theorem"),
    "relaxed-funnel": ("para:rhomax", "relaxed funnel"),
    "uncontracted-neighbour": ("theorem", "coupling from an agent without a contract"),
    "outside-funnel-at-start": ("theorem", "start outside its funnel"),
    "input-limited": ("controller", "input limit"),
    "plant-mismatch": ("eqn:subsys", "plant mismatch"),
    "disturbance": ("eqn:subsys", "disturbance"),
    "singular-input-along-run": ("assmp:lipschitz", "singular g g^T"),
    "flat-along-run": ("assmprho2", "vanishing own gradient"),
    "continued-past-exit": ("controller", "run continued past an exit"),
    "ill-posed-unbounded": ("assmprho1", "unbounded ill-posed task"),
    "sampled-control": ("controller", "sampled-data control"),
    "deployed": ("controller", "deployed process gone"),
}


@dataclasses.dataclass(frozen=True, eq=False)
class Failure:
    """One failed hypothesis on a run.

    Attributes
    ----------
    code : a key of :data:`CAUSES` (registered in ``stlagc_cli.codes``)
    agents : (F,) agent indices it failed at, in index order
    t_first : (F,) the first time it failed at each of them [time units of the scenario]
    count : samples x agents (per-sample causes), or agents (the others), it failed at
    detail : one sentence for people
    """

    code: str
    agents: np.ndarray
    t_first: np.ndarray
    count: int
    detail: str

    def to_json(self, agent_ids: np.ndarray) -> dict:
        paper, label = CAUSES[self.code]
        order = np.lexsort((self.agents, self.t_first))[:AGENTS_LISTED]
        return {"code": self.code, "paper": paper, "label": label,
                "agents": [int(agent_ids[a]) for a in self.agents[order]], "agents_total": int(len(self.agents)),
                "count": int(self.count), "t_first": float(self.t_first.min()) if len(self.t_first) else 0.0,
                "detail": self.detail}


@dataclasses.dataclass(frozen=True, eq=False)
class Ledger:
    """Which hypotheses of the theorem held on one run.

    ``theorem``: the label of the theorem the check found (None: none applies); ``failed``:
    every failed hypothesis (in the order of :data:`CAUSES`); ``held``: the checks that were
    made and held (codes); ``notes``: what held only by the run's own evidence (an ill-posed
    task whose states stayed bounded);
    ``limited_fraction``: per agent the fraction of samples with a limited input (NaN for
    agents without limits; None when the run has no limit at all).
    """

    theorem: str | None
    failed: tuple[Failure, ...]
    held: tuple[str, ...]
    limited_fraction: np.ndarray | None
    n_agents: int
    notes: tuple[str, ...] = ()

    @property
    def covered(self) -> bool:
        return self.theorem is not None and not self.failed

    def causes(self, limit: int = 3) -> list[str]:
        """The first ``limit`` failed hypotheses, for people (``"relaxed funnel (996 agents)"``)."""
        return [f"{CAUSES[f.code][1]} ({f.code}, {len(f.agents):,} agent{'s' if len(f.agents) != 1 else ''})"
                for f in self.failed[:limit]]

    def sentence(self) -> str:
        """The one line every output says: who covers the run, or that nothing does and why."""
        if self.covered:
            return f"Theorem {self.theorem} covers this run: every hypothesis held"
        if self.theorem is None:
            return "no theorem covers this run: the check found none that applies; the verdict rests on the STL monitor"
        more = len(self.failed) - 3
        return (f"no theorem covers this run (Theorem {self.theorem} applies to the model, but "
                + ", ".join(self.causes()) + (f", and {more} more" if more > 0 else "")
                + "): the verdict rests on the STL monitor")

    def to_json(self, agent_ids: np.ndarray) -> dict:
        return {"covered": self.covered, "theorem": self.theorem,
                "failed": [f.to_json(agent_ids) for f in self.failed], "held": list(self.held),
                "notes": list(self.notes),
                "statement": self.sentence(),
                "rules": {"input_tolerance": INPUT_TOLERANCE, "ill_conditioned": ILL_CONDITIONED,
                          "flat": FLAT, "bounded_factor": BOUNDED_FACTOR}}

    def agent_causes(self) -> AgentCauses:
        """Each agent's earliest failed hypothesis, for the contracts' blame."""
        code = np.full(self.n_agents, "", object)
        label = np.full(self.n_agents, "", object)
        first = np.full(self.n_agents, np.inf)
        for f in self.failed:
            earlier = f.t_first < first[f.agents]
            who = f.agents[earlier]
            first[who] = f.t_first[earlier]
            code[who] = f.code
            label[who] = CAUSES[f.code][1]
        return AgentCauses(code, first, label)


def hypotheses_ledger(result, sim: SimulationResult) -> Ledger:
    """The ledger of the run ``sim`` of the checked scenario ``result`` (a ``CheckResult``).

    Reads the check (theorem, relaxed funnels, ill-posed tasks) and the run (its setup and its
    samples, in blocks of about 4 M values, whatever the number of agents); see the module
    docstring for every rule.
    """
    plan, funnels = result.plan, result.funnels
    A = plan.layout.n_agents
    setup = sim.setup or RunSetup()
    failed: list[Failure] = []
    held: list[str] = []
    theorem = result.theorem.label if result.theorem is not None else None
    everyone = np.arange(A)
    zeros = np.zeros(A)
    if theorem is None:
        failed.append(Failure("no-theorem", everyone, zeros, A, "the check found no theorem that applies: "
                              + str(result.theorem.text if result.theorem is not None else "")))
    relaxed = np.flatnonzero(funnels.relaxed & funnels.active)
    _add(failed, held, "relaxed-funnel", relaxed, np.zeros(len(relaxed)), len(relaxed),
         f"rho_max is set above rho_opt for {len(relaxed):,} agent(s) (relax_rho_max): the interval of eq. "
         "para:rhomax is left")
    edges = result.graphs.coupling  # (E, 2) j -> i
    if len(edges):
        bad = edges[~funnels.active[edges[:, 0]] & funnels.active[edges[:, 1]]]
        who = np.unique(bad[:, 1])
        _add(failed, held, "uncontracted-neighbour", who, np.zeros(len(who)), len(who),
             f"{len(who):,} agent(s) are coupled to an agent without a task (first: agent "
             f"{int(plan.layout.agent_ids()[bad[0, 1]]) if len(bad) else 0} reads agent "
             f"{int(plan.layout.agent_ids()[bad[0, 0]]) if len(bad) else 0}): no contract bounds that state")
    else:
        held.append("uncontracted-neighbour")
    scan, limited_fraction = _scan_samples(plan, funnels, sim, setup, result.analyses)
    for code, (agents, first, count, detail) in scan.items():
        _add(failed, held, code, agents, first, count, detail)
    if setup.plant_parameters:
        _add(failed, held, "plant-mismatch", everyone, zeros, A,
             ("the plant's value of " if len(setup.plant_parameters) == 1 else "the plant's values of ")
             + ", ".join(setup.plant_parameters) + (" differs" if len(setup.plant_parameters) == 1 else " differ")
             + " from the controller's model")
    else:
        held.append("plant-mismatch")
    if len(setup.disturbance_columns):
        who = np.unique(plan.layout.column_agents()[setup.disturbance_columns])
        _add(failed, held, "disturbance", who, np.zeros(len(who)), len(who),
             f"a disturbance pushes {len(setup.disturbance_columns)} state column(s)")
    else:
        held.append("disturbance")
    control = setup.control
    if isinstance(control, ControlPlan) and control.changes_the_loop:
        who = everyone if control.network is not None else np.flatnonzero(control.sampled)
        _add(failed, held, "sampled-control", who, np.zeros(len(who)), len(who),
             control.describe() + ": the theorem is about the continuous loop")
    else:
        held.append("sampled-control")
    gone = (getattr(sim.stats, "deployed", None) or {}).get("gone", [])  # a deployed plant's (deploy/plant.py)
    if gone:  # stlagc plant: agents whose process stopped answering (deploy/plant.py)
        ids = plan.layout.agent_ids()
        who = np.array([int(np.flatnonzero(ids == g[0])[0]) for g in gone], np.int64)
        _add(failed, held, "deployed", who, np.array([g[1] for g in gone], float), len(who),
             "; ".join(f"agent {g[0]}'s process stopped answering at t = {g[1]:.6g} (its last input held)"
                       for g in gone[:5]))
    else:
        held.append("deployed")
    if setup.on_funnel_exit == "continue" and sim.left_funnel:
        who, when = (np.asarray(v) for v in zip(*sim.left_funnel))
        idx = plan.layout.agent_index(who)
        _add(failed, held, "continued-past-exit", idx, when.astype(float), len(idx),
             f"the run went on past {len(idx):,} funnel exit(s) with the normalised error held at the edge")
    else:
        held.append("continued-past-exit")
    order = {c: k for k, c in enumerate(CAUSES)}
    failed.sort(key=lambda f: order[f.code])
    n_ill = sum(int((~np.asarray(an.well_posed, bool)).sum()) for an, g in zip(result.analyses, plan.tasks)
                if g.literals)
    notes: tuple[str, ...] = ()
    if n_ill and "ill-posed-unbounded" in held:
        notes = (f"{n_ill:,} task(s) are ill-posed (Assumption assmprho1 (ii)); their states stayed finite and within "
                 f"{BOUNDED_FACTOR:g} (1 + max |x_phi_i(0)|) on the run, so the solution stayed bounded, which is "
                 "what the paper needs the assumption for",)
    return Ledger(theorem, tuple(failed), tuple(held), limited_fraction, A, notes)


def _add(failed: list[Failure], held: list[str], code: str, agents: np.ndarray, first: np.ndarray, count: int,
         detail: str) -> None:
    if len(agents):
        order = np.argsort(agents, kind="stable")
        failed.append(Failure(code, np.asarray(agents, np.int64)[order], np.asarray(first, float)[order], int(count),
                              detail))
    else:
        held.append(code)


class _FirstTimes:
    """Per agent: the first sample time a mask was true, and how many samples it was."""

    def __init__(self, A: int):
        self.first = np.full(A, np.inf)
        self.count = np.zeros(A, np.int64)

    def add(self, t: np.ndarray, mask: np.ndarray) -> None:
        hit = mask.any(axis=0)
        if not hit.any():
            return
        k = np.argmax(mask, axis=0)
        new = hit & ~np.isfinite(self.first)
        self.first[new] = t[k[new]]
        self.count += mask.sum(axis=0)

    def result(self) -> tuple[np.ndarray, np.ndarray, int]:
        who = np.flatnonzero(np.isfinite(self.first))
        return who, self.first[who], int(self.count.sum())


def _scan_samples(plan: Plan, funnels: Funnels, sim: SimulationResult, setup: RunSetup, analyses
                  ) -> tuple[dict[str, tuple], np.ndarray | None]:
    """``(causes, limited_fraction)``: the causes decided on the samples (start outside a
    funnel, limited inputs, singular ``g g^T``, a vanishing own gradient, an ill-posed task's
    states unbounded) as ``code -> (agents, first times, count, detail)``, and per agent the
    fraction of samples with a limited input (None without limits)."""
    A, n = plan.layout.n_agents, plan.layout.n_state
    t = np.asarray(sim.t, float)
    K = len(t)
    out: dict[str, tuple] = {}
    limited_fraction = None
    limits = input_limits(plan, setup.saturation)
    limited, singular, flat = _FirstTimes(A), _FirstTimes(A), _FirstTimes(A)
    worst_gap: list = [-1.0, -1, 0.0]  # largest demand - applied, agent (index), time
    worst_measure: list = [np.inf, -1, 0.0]
    x0 = np.asarray(sim.x[0], float) if K else np.asarray(plan.x0, float)
    measures0 = [np.asarray(f.model.input_margin(x0[f.layout.x_offset:f.layout.x_offset + f.layout.count
                                                     * f.layout.n_state].reshape(f.layout.count, -1)), float)
                 for f in plan.families]
    groups = [(g, own_columns(plan, g)) for g in plan.tasks if g.literals]
    rho_opt = funnels.rho_opt
    ill_posed = _ill_posed_members(plan, analyses, x0)
    unbounded = _FirstTimes(A)
    step = max(1, (1 << 22) // max(1, n + plan.layout.n_input + 4 * A))
    # each store chunk decompressed once, however many blocks of `step` rows it holds
    x_rows, u_rows, rho_rows = RowBlocks(sim.x), RowBlocks(sim.u), RowBlocks(sim.rho_smooth)
    for lo in range(0, K, step):
        tb = t[lo:lo + step]
        X = x_rows(lo, lo + step)
        for agents, cols, bound in ill_posed:
            with np.errstate(invalid="ignore"):
                size = np.where(np.isfinite(X[:, cols]), np.abs(X[:, cols]), np.inf).max(axis=2)  # (B, M)
            mask = np.zeros((len(tb), A), bool)
            mask[:, agents] = ~(size <= bound)
            unbounded.add(tb, mask)
        if limits is not None:
            gap = _limit_gaps(plan, limits, u_rows(lo, lo + step))  # (B, A)
            mask = gap > 0
            limited.add(tb, mask)
            if mask.any():
                k, a = np.unravel_index(np.argmax(gap), gap.shape)
                if gap[k, a] > worst_gap[0]:
                    worst_gap[:] = [float(gap[k, a]), int(a), float(tb[k])]
        for f, m0 in zip(plan.families, measures0):
            L = f.layout
            if not np.isfinite(m0).any() or L.count == 0:
                continue
            block = X[:, L.x_offset:L.x_offset + L.count * L.n_state].reshape(len(tb), L.count, L.n_state)
            if isinstance(f.model, ExpressionModel):  # reads its leaves by column of one whole block
                m = np.stack([np.asarray(f.model.input_margin(b), float) for b in block])
            else:  # the library's models act row by row: every sample's block in one call
                m = np.asarray(f.model.input_margin(block.reshape(-1, L.n_state)), float).reshape(len(tb), L.count)
            with np.errstate(invalid="ignore", divide="ignore"):
                rel = m * np.sign(m0) / np.where(m0 != 0, np.abs(m0), 1.0)
            bad = np.isfinite(m0) & (rel <= ILL_CONDITIONED)
            full = np.zeros((len(tb), A), bool)
            full[:, L.agent_offset:L.agent_offset + L.count] = bad
            singular.add(tb, full)
            if bad.any():
                k, a = np.unravel_index(np.argmin(np.where(np.isfinite(m0), rel, np.inf)), rel.shape)
                if rel[k, a] < worst_measure[0]:
                    worst_measure[:] = [float(rel[k, a]), int(L.agent_offset + a), float(tb[k])]
        for g, own in groups:
            norm, total = own_gradient_norms(plan, g, X, own)
            rho = rho_rows(lo, lo + step)[:, g.agents]
            opt = rho_opt[g.agents]
            with np.errstate(invalid="ignore"):
                below = rho < np.where(np.isfinite(opt), opt - RHO_OPT_TOLERANCE * (1.0 + np.abs(opt)), opt)
                zero = ~(norm > FLAT * np.maximum(1.0, total))
            mask = np.zeros((len(tb), A), bool)
            mask[:, g.agents] = below & zero & funnels.active[g.agents]
            flat.add(tb, mask)
    # the start: rho(x(0)) inside (rho_max - gamma_0, rho_max)
    if K:
        rho0 = np.asarray(sim.rho_smooth[0], float)
        with np.errstate(invalid="ignore"):
            inside = (np.asarray(sim.lower[0], float) < rho0) & (rho0 < np.asarray(sim.upper[0], float))
        outside = np.flatnonzero(funnels.active & ~inside)
        out["outside-funnel-at-start"] = (outside, np.full(len(outside), float(t[0])), len(outside),
                                          f"rho(x(0)) is outside the funnel of {len(outside):,} agent(s): the "
                                          "theorem's initial condition fails")
    who, first, count = limited.result()
    if limits is None:  # nothing can limit the input: the hypothesis holds
        out["input-limited"] = (who, first, 0, "")
    else:
        ids = plan.layout.agent_ids()
        biggest = ("a demand at or beyond a hard clip's bound" if worst_gap[0] == np.inf else
                   f"the largest difference at least {worst_gap[0]:.4g}")
        detail = (f"the applied input differs from the controller's demand (by more than {INPUT_TOLERANCE:g} x "
                  f"max(1, |bound|)) at {count:,} agent-sample(s); {biggest} (agent {int(ids[worst_gap[1]])} at "
                  f"t = {worst_gap[2]:.4g})" if len(who) else "")
        out["input-limited"] = (who, first, count, detail)
        limited_agents = _limited_agents(plan, limits)
        with np.errstate(invalid="ignore"):
            limited_fraction = np.where(limited_agents, limited.count / max(K, 1), np.nan) if K else \
                np.full(A, np.nan)
    who, first, count = singular.result()
    ids = plan.layout.agent_ids()
    out["singular-input-along-run"] = (who, first, count, (
        f"g's signed measure fell to {worst_measure[0]:.3g} of its value at x(0) (agent "
        f"{int(ids[worst_measure[1]])} at t = {worst_measure[2]:.4g}; ill-conditioned below {ILL_CONDITIONED:g})"
        if len(who) else ""))
    who, first, count = flat.result()
    out["flat-along-run"] = (who, first, count, f"d rho_i/d x_i vanished below rho_opt at {count:,} agent-sample(s)")
    who, first, count = unbounded.result()
    out["ill-posed-unbounded"] = (who, first, len(who), (
        f"an ill-posed task's states left {BOUNDED_FACTOR:g} (1 + max |x_phi_i(0)|) (or were not finite) for "
        f"{len(who):,} agent(s): Assumption assmprho1 (ii) is needed for bounded solutions"))
    return out, limited_fraction


def _ill_posed_members(plan: Plan, analyses, x0: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per task rule with ill-posed members (``GroupAnalysis.well_posed`` false, the check's
    ``ill-posed``): ``(agents (M',), columns (M', S) the task reads, bound (M',))``, the bound
    :data:`BOUNDED_FACTOR` ``(1 + max |x_phi_i(0)|)`` of the rule in the module docstring."""
    out = []
    for g, an in zip(plan.tasks, analyses):
        ill = ~np.asarray(an.well_posed, bool)
        if not g.literals or not ill.any():
            continue
        cols = np.concatenate([c if c.ndim == 2 else c[:, None] for c in g.cols], axis=1)[ill]
        out.append((g.agents[ill], cols, BOUNDED_FACTOR * (1.0 + np.abs(x0[cols]).max(axis=1))))
    return out


def _limited_agents(plan: Plan, limits) -> np.ndarray:
    """(A,) bool: the agents whose input a limit (a family's or the global clip) can change."""
    A = plan.layout.n_agents
    if not isinstance(limits, InputLimits) or limits.clip is not None:
        out = np.zeros(A, bool)
        for f in plan.layout.families:
            if f.n_input:
                out[f.agent_offset:f.agent_offset + f.count] = True
        return out
    out = np.zeros(A, bool)
    for fam in plan.families:
        if fam.limits is not None:
            out[fam.layout.agent_offset:fam.layout.agent_offset + fam.layout.count] = True
    return out


def _soft_gap(y: np.ndarray, lower: np.ndarray | float, upper: np.ndarray | float, width: np.ndarray | float
              ) -> np.ndarray:
    """``demand - applied`` in absolute value for the soft clip (``kernel.soft_clip``), from the
    applied ``y`` alone: the clip is the identity on ``[lower + w, upper - w]`` and strictly
    increasing up to the bound, so the blend inverts exactly (``z = 2 w (1 - sqrt(1 - q/w))``,
    ``gap = z^2 / (4 w)``); at the bound the demand is at least ``w`` beyond (the gap is ``>= w``,
    reported as ``w``). A hard clip (``w = 0``): at the bound, the gap is unknown and reported as
    ``inf`` (the samples cannot tell a demand exactly at the bound from one beyond it)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.broadcast_to(width, y.shape)
        q_up = y - (upper - w)
        q_lo = (lower + w) - y
        q = np.maximum(q_up, q_lo)
        soft = w > 0
        ratio = np.clip(np.where(soft, q / np.where(soft, w, 1.0), 0.0), 0.0, 1.0)
        z = 2.0 * w * (1.0 - np.sqrt(1.0 - ratio))
        gap = np.where(q > 0, z * z / (4.0 * np.where(soft, w, 1.0)), 0.0)
        hard_at = ~soft & ((y >= upper) | (y <= lower))
        return np.where(soft, gap, np.where(hard_at, np.inf, 0.0))


def _limit_gaps(plan: Plan, limits: InputLimits | tuple[float, float], U: np.ndarray) -> np.ndarray:
    """Per sample and agent, how far beyond :data:`INPUT_TOLERANCE` the demand exceeded what
    was applied (0: not limited), ``(B, A)``, from the applied inputs ``U`` ``(B, m)``."""
    B, A = U.shape[0], plan.layout.n_agents
    clip: tuple[float, float] | None
    if isinstance(limits, InputLimits):
        lower, upper, width, norms = limits.lower, limits.upper, limits.width, limits.norms
        clip = None if limits.clip is None else (float(limits.clip[0]), float(limits.clip[1]))
    else:  # the global clip alone: hard, on every component
        m = plan.layout.n_input
        lower, upper, width, norms, clip = np.full(m, limits[0]), np.full(m, limits[1]), np.zeros(m), (), None
    y = U
    gaps = np.zeros_like(U)
    scale = np.maximum(1.0, np.maximum(np.where(np.isfinite(lower), np.abs(lower), 0.0),
                                       np.where(np.isfinite(upper), np.abs(upper), 0.0)))
    for off, count, k, bound, w in norms:  # the norm bounds were applied last: undone first
        block = y[:, off:off + count * k].reshape(B, count, k)
        r = np.sqrt(np.sum(block * block, axis=-1))
        g = _soft_gap(r, -np.inf, bound, w)
        gaps[:, off:off + count * k] = np.repeat(np.where(g > INPUT_TOLERANCE * max(1.0, bound), g, 0.0), k, axis=1)
    comp = _soft_gap(y, lower, upper, width)
    comp = np.where(comp > INPUT_TOLERANCE * scale, comp, 0.0)
    if clip is not None:  # the hard global clip came first: a component at its bound was clipped
        cs = INPUT_TOLERANCE * np.maximum(1.0, np.abs(np.asarray(clip, float)))
        at = (y >= clip[1] - cs[1]) | (y <= clip[0] + cs[0])
        comp = np.where(at & (comp == 0), np.inf, comp)
    gaps = np.maximum(gaps, comp)
    out = np.zeros((B, A))
    for f in plan.layout.families:
        if f.n_input == 0:
            continue
        g = gaps[:, f.u_offset:f.u_offset + f.count * f.n_input].reshape(B, f.count, f.n_input)
        out[:, f.agent_offset:f.agent_offset + f.count] = g.max(axis=2)
    return out
