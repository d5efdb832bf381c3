"""The ``check`` pipeline: an ordered tuple of typed stages, each calling the module that owns its job.

    load (language) -> compile (compiler) -> graphs -> conditions -> predicates -> synthesis
      -> assumptions (analysis) -> contracts (analysis) -> deployment

:data:`STAGES` lists them in order; :func:`check` runs them one after the other on one
:class:`Checking` value, each stage returning it with the fields it computes filled in,
and times each under its name (``CheckResult.timings``, the ``timings`` of ``check.json``).
Front-end stages (load, compile) raise :class:`StlagcError` with every diagnostic of the
stage; analysis stages collect into one :class:`Collector` so that a user sees a missing
link and an empty funnel interval in the same run.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TypeVar

import numpy as np

from .analysis import psi_robustness as robustness
from .analysis.conditions import (Condition, ConditionStatus, Theorem, check_graphs, check_inputs, check_own_gradient,
                                  check_predicates)
from .analysis.contracts import Contracts, build_contracts
from .analysis.departures import departure_notes
from .analysis.funnel_overrides import funnel_overrides
from .analysis.graphs import Graphs, build_graphs
from .analysis.input_region import check_input_region
from .analysis.predicates import GroupAnalysis, analyse_group
from .policy.initial_inputs import bounded_funnels, report_limits_at_start, report_small_headroom
from .analysis.synthesis import Funnels
from .compiler.compile import compile_scenario
from .compiler.deployment_plan import DeploymentPlan, resolve_deployment
from .compiler.plan import Plan
from .compiler.sweep_design import Design, design_of
from .diagnostics import Collector, Diagnostic, Severity, StlagcError
from .language.scenario import Scenario, apply_overrides, validate
from .language.source import Document, load_document
from .wording import plural


@dataclasses.dataclass(frozen=True, eq=False)
class CheckResult:
    """Everything ``stlagc check`` found; ``ok`` when no diagnostic is an error."""

    plan: Plan
    graphs: Graphs
    analyses: tuple[GroupAnalysis, ...]
    funnels: Funnels
    conditions: tuple[Condition, ...]
    theorem: Theorem
    diagnostics: tuple[Diagnostic, ...]
    rho0_exact: np.ndarray
    timings: dict[str, float]
    source_text: str
    deployment: DeploymentPlan | None = None  # where the plant differs from the model (``deployment:``)
    design: Design | None = None  # the campaign of the ``sweep:`` section, resolved
    contracts: Contracts | None = None  # every agent's assume-guarantee contract (Sec. subsec:stl_to_agc)
    inputs_at_start: np.ndarray | None = None  # (m,) u(x0, 0+) of eq. controller (policy/initial_inputs.py)

    @property
    def ok(self) -> bool:
        return not any(d.severity is Severity.ERROR for d in self.diagnostics)

    @property
    def message(self) -> str:
        errors = [d for d in self.diagnostics if d.severity is Severity.ERROR]
        if not errors:
            return f"scenario well-formed; funnels synthesised for {int(self.funnels.active.sum())} agents"
        return f"{len(errors)} error(s); first: {errors[0].message}"


@dataclasses.dataclass(frozen=True, eq=False)
class Checking:
    """The value that flows through :data:`STAGES`: the input, then each stage's output.

    A field is None (or empty) until the stage that computes it has run; ``diagnostics``
    collects the analysis stages' findings (the front end raises instead).
    """

    path: str | Path
    sets: Mapping[str, float] | None
    diagnostics: Collector
    text: str | None = None  # the scenario's text, when it is not read from ``path``
    x0: np.ndarray | None = None  # an initial state replacing the scenario's (after compile)
    doc: Document | None = None
    scenario: Scenario | None = None
    plan: Plan | None = None
    graphs: Graphs | None = None
    conditions: tuple[Condition, ...] = ()
    theorem: Theorem | None = None
    analyses: tuple[GroupAnalysis, ...] = ()
    rho0: np.ndarray | None = None  # (A,) smooth robustness of psi at x0, inf for agents without a task
    rho0_exact: np.ndarray | None = None  # (A,) exact robustness at x0
    rho_opt: np.ndarray | None = None  # (A,) supremum of the smooth robustness
    funnels: Funnels | None = None
    deployment: DeploymentPlan | None = None
    design: Design | None = None
    contracts: Contracts | None = None
    inputs_at_start: np.ndarray | None = None  # (m,) u(x0, 0+), unsaturated


_Value = TypeVar("_Value")


def _computed(value: _Value | None, field: str) -> _Value:
    """``value``, a field of :class:`Checking` that an earlier stage of :data:`STAGES` has filled.

    The stages run in the order of :data:`STAGES` and each fills its fields, so a later stage
    finds them set; None here means a stage was run out of that order (a programming error).
    """
    if value is None:
        raise RuntimeError(f"pipeline stage run before the stage that computes Checking.{field}")
    return value


def _load(s: Checking) -> Checking:
    doc = load_document(s.path, s.text)
    if s.sets:
        apply_overrides(doc, dict(s.sets))
    return dataclasses.replace(s, doc=doc, scenario=validate(doc))


def _compile(s: Checking) -> Checking:
    doc, scenario = _computed(s.doc, "doc"), _computed(s.scenario, "scenario")  # set by _load
    plan = compile_scenario(doc, scenario)
    s.diagnostics.extend(plan.warnings)
    if s.x0 is not None:  # another deployment's initial state: the analysis re-tunes the controller for it
        plan = dataclasses.replace(plan, x0=np.asarray(s.x0, float).copy())
    departure_notes(doc, scenario, s.diagnostics)  # where the spec departs from the paper's text
    return dataclasses.replace(s, plan=plan)


def _graphs(s: Checking) -> Checking:
    return dataclasses.replace(s, graphs=build_graphs(_computed(s.plan, "plan")))  # plan: set by _compile


def _conditions(s: Checking) -> Checking:
    plan, graphs = _computed(s.plan, "plan"), _computed(s.graphs, "graphs")  # set by _compile, _graphs
    rows, theorem = check_graphs(plan, graphs, s.diagnostics)
    rows.append(check_inputs(plan, s.diagnostics))
    return dataclasses.replace(s, conditions=tuple(rows), theorem=theorem)


def _predicates(s: Checking) -> Checking:
    plan = _computed(s.plan, "plan")  # set by _compile
    smoothing = robustness.Smoothing.of(plan.options)
    analyses = tuple(analyse_group(t, plan.x0, smoothing) for t in plan.tasks)
    rows = check_predicates(plan, list(analyses), s.diagnostics)
    A = plan.layout.n_agents
    rho0 = np.full(A, np.inf)
    rho0_exact = np.full(A, np.inf)
    rho_opt = np.full(A, np.inf)
    for t, an in zip(plan.tasks, analyses):
        rho0[t.agents] = robustness.smooth(t, plan.x0, smoothing)
        rho0_exact[t.agents] = robustness.exact(t, plan.x0)
        rho_opt[t.agents] = an.rho_opt_smooth
    return dataclasses.replace(s, analyses=analyses, conditions=s.conditions + tuple(rows), rho0=rho0,
                               rho0_exact=rho0_exact, rho_opt=rho_opt)


def _synthesis(s: Checking) -> Checking:
    # doc, scenario: set by _load; plan: _compile; theorem: _conditions; rho0, rho_opt: _predicates
    plan, col = _computed(s.plan, "plan"), s.diagnostics
    rho0, rho_opt = _computed(s.rho0, "rho0"), _computed(s.rho_opt, "rho_opt")
    overrides, spans = funnel_overrides(_computed(s.doc, "doc"), _computed(s.scenario, "scenario"), plan, col)
    funnels, u0 = bounded_funnels(plan, rho0, rho_opt, overrides, spans, col)  # options.funnel.policy
    report_small_headroom(plan, funnels, u0, col)
    report_limits_at_start(plan, u0, col)
    theorem = _computed(s.theorem, "theorem")
    n_relaxed = int(funnels.relaxed.sum())
    if n_relaxed:
        group, _ = plan.task_of_agent()
        for k in np.unique(group[funnels.relaxed]):
            t = plan.tasks[k]
            count = int(funnels.relaxed[t.agents].sum())
            m = int(np.flatnonzero(funnels.relaxed[t.agents])[0])
            a = int(t.agents[m])
            col.warning("funnel-relaxed",
                        f"{count} agent(s) of this task rule start at rho(x0) = {rho0[a]:.6g} = rho_opt: rho_max = "
                        f"{funnels.values['rho_max'][a]:.6g} is set above rho_opt (relax_rho_max), outside the "
                        "hypotheses of Theorem theorem", t.span,
                        hint="satisfaction of these tasks is then established by the simulation and the STL monitor, "
                             "not by the theorem")
        row = Condition("funnel-relaxed", "para:rhomax", "rho_max in (max(0, rho(x0)), rho_opt)",
                        ConditionStatus.RELAXED,
                        f"{n_relaxed} agents use the documented relaxation rho_max > rho_opt")
    else:
        row = Condition("funnel-relaxed", "para:rhomax", "rho_max in (max(0, rho(x0)), rho_opt)",
                        ConditionStatus.VIOLATED if funnels.failed.any() else ConditionStatus.OK,
                        "every funnel parameter lies in its interval" if not funnels.failed.any()
                        else f"{plural(int(funnels.failed.sum()), 'agent')} without a valid funnel")
    if n_relaxed and theorem.label:
        theorem = Theorem(theorem.label, theorem.satisfaction,
                          theorem.text + f"; {n_relaxed} relaxed funnels are outside Theorem theorem")
    return dataclasses.replace(s, funnels=funnels, conditions=s.conditions + (row,), theorem=theorem,
                               inputs_at_start=u0)


def _assumptions(s: Checking) -> Checking:
    """Assumptions that need the funnels: assmprho2 (ii) at x0 (moot for agents without a
    funnel) and assmp:lipschitz over each funnel's region."""
    plan, funnels = _computed(s.plan, "plan"), _computed(s.funnels, "funnels")  # set by _compile, _synthesis
    rows = (check_own_gradient(plan, s.diagnostics, funnels.failed),
            check_input_region(plan, funnels, s.diagnostics))
    return dataclasses.replace(s, conditions=s.conditions + rows)


def _contracts(s: Checking) -> Checking:
    """Every agent's contract (its guarantee is its funnel, its assumption its adversarial
    neighbours' guarantees), in terms of the synthesised funnels and the theorem that applies."""
    # plan: set by _compile; graphs: _graphs; theorem: _conditions (then _synthesis); funnels: _synthesis
    plan, graphs = _computed(s.plan, "plan"), _computed(s.graphs, "graphs")
    funnels, theorem = _computed(s.funnels, "funnels"), _computed(s.theorem, "theorem")
    return dataclasses.replace(s, contracts=build_contracts(plan.layout.agent_ids(), graphs, funnels, theorem))


def _check_plant(doc: Document, plan: Plan, parameters: dict[str, float]) -> None:
    """Compile the plant of ``deployment.parameters`` as ``simulate`` will; its errors are
    raised at their places, each saying which deployed values led to it."""
    try:
        compile_plant(doc.text, plan.file, dict(plan.parameters) | parameters)
    except StlagcError as exc:
        values = ", ".join(f"{k} = {v:g}" for k, v in parameters.items())
        raise StlagcError([dataclasses.replace(d, message=f"with deployment.parameters {values}: {d.message}")
                           for d in exc.diagnostics]) from None


def _deployment(s: Checking) -> Checking:
    """The ``deployment:`` and ``sweep:`` sections resolved against the plan (their mistakes are
    located errors like any other; a campaign's design is checked here, not first in ``sweep``)."""
    # doc, scenario: set by _load; plan: _compile
    doc, scenario, plan = _computed(s.doc, "doc"), _computed(s.scenario, "scenario"), _computed(s.plan, "plan")
    deployment: DeploymentPlan | None = None
    design: Design | None = None
    try:
        if scenario.deployment is not None:
            deployment = resolve_deployment(doc, scenario.deployment, plan)
            if deployment.parameters:  # the plant simulate will build: its model's refusals, here
                _check_plant(doc, plan, deployment.parameters)
        if scenario.sweep is not None:
            design = design_of(doc, scenario.sweep, plan)
    except StlagcError as exc:
        s.diagnostics.extend(exc.diagnostics)
    return dataclasses.replace(s, deployment=deployment, design=design)


Stage = Callable[[Checking], Checking]

#: ``(name, stage)`` in the order they run; the name keys ``CheckResult.timings``.
STAGES: tuple[tuple[str, Stage], ...] = (
    ("load", _load),  # YAML with spans, --set overrides, the scenario's models
    ("compile", _compile),  # the frozen plan
    ("graphs", _graphs),  # G^t, G^c, G^a and the clusters (Sec. II-C, III-A)
    ("conditions", _conditions),  # the assumptions on the graphs and inputs; which theorem applies
    ("predicates", _predicates),  # concavity, well-posedness, rho(x0), rho_opt
    ("synthesis", _synthesis),  # the funnel parameters in their intervals (eqs. funnelpara1-2)
    ("assumptions", _assumptions),  # d rho_i/d x_i != 0 at x0; g g^T > 0 on the funnels' regions
    ("contracts", _contracts),  # the assume-guarantee contracts (Sec. subsec:stl_to_agc)
    ("deployment", _deployment),  # the plant's differences (deployment:) and the campaign (sweep:)
)


def check(path: str | Path, sets: Mapping[str, float] | None = None, *, text: str | None = None,
          x0: np.ndarray | None = None) -> CheckResult:
    """Run every stage of ``stlagc check`` on the scenario at ``path``.

    Parameters
    ----------
    path : the scenario YAML file.
    sets : parameter overrides ``{name: value}`` (``--set``); an unknown name is a
        :class:`~stlagc_cli.diagnostics.UsageError`.
    text : the scenario's text, when it does not come from the file ``path`` (``path`` then
        only names it in diagnostics): a campaign's workers check the plant this way.
    x0 : an initial state of shape ``(n,)`` replacing the scenario's, for the analysis
        stages (funnels synthesised for it, as a user re-tuning per deployment would).

    Raises
    ------
    StlagcError
        For the front end's errors (unreadable file, bad YAML, unknown keys, tasks outside
        the fragment, ...). The analysis stages' errors are in ``result.diagnostics`` instead,
        with ``result.ok`` false.
    """
    timings: dict[str, float] = {}
    s = Checking(path, sets, Collector(), text, x0)
    for name, stage in STAGES:
        t0 = time.perf_counter()
        s = stage(s)
        timings[name] = time.perf_counter() - t0
    # every stage has run, so every field it computes is set
    return CheckResult(_computed(s.plan, "plan"), _computed(s.graphs, "graphs"), s.analyses,
                       _computed(s.funnels, "funnels"), s.conditions, _computed(s.theorem, "theorem"),
                       tuple(s.diagnostics.items), _computed(s.rho0_exact, "rho0_exact"), timings,
                       _computed(s.doc, "doc").text, s.deployment, s.design, s.contracts, s.inputs_at_start)


#: The front end: what a deployment's plant needs (its model compiled with other parameters).
FRONT_END = STAGES[:2]


def compile_plant(text: str, file: str, sets: Mapping[str, float]) -> Plan:
    """The plan of the scenario ``text`` with the parameters ``sets``, through the front end only.

    A deployment's plant (``deployment:`` parameters, a campaign's ``plant:`` samples with
    ``resynthesise: false``) is driven by the nominal controller, so the analysis stages, which
    judge a controller synthesised for a model, have nothing to say about it: ``stlagc simulate``
    and ``stlagc sweep`` both build the plant here, so a campaign's sample and its scenario
    (``worst.yaml``) are run alike.

    Raises
    ------
    StlagcError
        The front end's errors for those values (e.g. a wheel radius sampled below zero).
    """
    s = Checking(file, sets, Collector(), text)
    for _, stage in FRONT_END:
        s = stage(s)
    return _computed(s.plan, "plan")  # the front end ends with _compile


def check_text(text: str, file: str, sets: Mapping[str, float] | None = None) -> CheckResult:
    """:func:`check` of a scenario given as text (``file`` names it in diagnostics)."""
    return check(file, sets, text=text)


def reanalyse(result: CheckResult, x0: np.ndarray) -> CheckResult:
    """``result``'s scenario checked again from the initial state ``x0`` (same parameters)."""
    return check(result.plan.file, result.plan.parameters, text=result.source_text, x0=x0)


__all__ = ["CheckResult", "Checking", "FRONT_END", "STAGES", "check", "check_text", "compile_plant", "reanalyse",
           "StlagcError"]
