"""The ``check`` pipeline: an ordered tuple of typed stages, each owning one module.

    load (source) -> validate (scenario) -> compile (compiler) -> graphs -> conditions
      -> predicates -> synthesis

Front-end stages (load, validate, compile) raise :class:`StlagcError` with every
diagnostic of the stage; analysis stages collect into one :class:`Collector` so that a
user sees a missing link and an empty funnel interval in the same run.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .analysis import psi_robustness as robustness
from .compiler.compile import compile_scenario, members_only
from .analysis.departures import departure_notes
from .analysis.input_region import check_input_region
from .analysis.conditions import Condition, Theorem, check_graphs, check_inputs, check_own_gradient, check_predicates
from .diagnostics import Collector, Diagnostic, Severity, StlagcError
from .analysis.graphs import Graphs, build_graphs
from .compiler.plan import Plan
from .analysis.predicates import GroupAnalysis, analyse_group
from .language.scenario import Scenario, apply_overrides, validate
from .compiler.selectors import parse_ids
from .compiler.lowering import Scope
from .language.source import Document, load_document
from .analysis.synthesis import PARAMS, Funnels, synthesise


@dataclasses.dataclass(frozen=True, eq=False)
class CheckResult:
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

    @property
    def ok(self) -> bool:
        return not any(d.severity is Severity.ERROR for d in self.diagnostics)

    @property
    def success(self) -> bool:
        return self.ok

    @property
    def message(self) -> str:
        errors = [d for d in self.diagnostics if d.severity is Severity.ERROR]
        if not errors:
            return f"scenario well-formed; funnels synthesised for {int(self.funnels.active.sum())} agents"
        return f"{len(errors)} error(s); first: {errors[0].message}"


def parse_sets(items: list[str]) -> dict[str, float]:
    """``["N=100", "alpha=0.1"]`` -> ``{"N": 100.0, ...}``; a malformed item is a usage error."""
    from .diagnostics import UsageError, error

    out = {}
    for item in items:
        name, eq, value = item.partition("=")
        try:
            if not eq or not name.strip():
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise UsageError(error("bad-set", f"--set expects NAME=NUMBER, got '{item}'",
                                   hint="for example --set N=100000"))
    return out


def load(path: str | Path, sets: dict[str, float] | None = None) -> tuple[Document, Scenario]:
    doc = load_document(path)
    if sets:
        apply_overrides(doc, sets)
    return doc, validate(doc)


def _overrides(doc: Document, scenario: Scenario, plan: Plan, col: Collector):
    A = plan.layout.n_agents
    arrays: dict[str, np.ndarray] = {}
    spans: dict = {}
    for k, (spec, fam) in enumerate(zip(scenario.agents, plan.layout.families)):
        if spec.funnel is None:
            continue
        items = spec.funnel if isinstance(spec.funnel, list) else [spec.funnel]
        for n, ov in enumerate(items):
            base = ("agents", k, "funnel") + ((n,) if isinstance(spec.funnel, list) else ())
            if ov.for_ is None:
                ids = fam.ids
            else:
                scope = Scope(plan.layout, plan.parameters, None, np.zeros(1, np.int64), {}, False, "a selector")
                value = ov.for_
                origin = doc.origin_of(base + ("for",)) if isinstance(value, str) else None
                if origin is None:
                    from .language.source import TextOrigin
                    span = doc.span_of(base + ("for",))
                    origin = TextOrigin(span.file, ((span.line, span.column),), str(value))
                ids = parse_ids(origin, scope, col)
                if ids is None:
                    continue
                if not members_only(col, ids, fam, "funnel override", doc.span_of(base + ("for",))):
                    continue
            agents = plan.layout.agent_index(ids)
            for name in PARAMS:
                v = getattr(ov, name)
                if v is None:
                    continue
                arr = arrays.setdefault(name, np.full(A, np.nan))
                arr[agents[agents >= 0]] = float(v)
                spans[name] = doc.span_of(base + (name,))
    return arrays, spans


def _stage(timings: dict, name: str, fn: Callable, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    timings[name] = time.perf_counter() - t0
    return out


def check(path: str | Path, sets: dict[str, float] | None = None) -> CheckResult:
    """Run every stage of ``stlagc check``; front-end errors raise, analysis errors are collected."""
    timings: dict[str, float] = {}
    doc, scenario = _stage(timings, "load", load, path, sets)
    plan = _stage(timings, "compile", compile_scenario, doc, scenario)
    return analyse(plan, doc, scenario, timings)


def analyse(plan: Plan, doc: Document, scenario: Scenario, timings: dict | None = None) -> CheckResult:
    timings = {} if timings is None else timings
    col = Collector()
    col.extend(plan.warnings)
    departure_notes(doc, scenario, col)
    graphs = _stage(timings, "graphs", build_graphs, plan)
    t0 = time.perf_counter()
    rows, theorem = check_graphs(plan, graphs, col)
    rows.append(check_inputs(plan, col))
    timings["conditions"] = time.perf_counter() - t0
    opts = plan.options
    t0 = time.perf_counter()
    analyses = tuple(analyse_group(t, plan.x0, opts.soft_min, opts.smoothing) for t in plan.tasks)
    rows.extend(check_predicates(plan, list(analyses), col))
    timings["predicates"] = time.perf_counter() - t0
    A = plan.layout.n_agents
    rho0 = np.full(A, np.inf)
    rho0_exact = np.full(A, np.inf)
    rho_opt = np.full(A, np.inf)
    for t, an in zip(plan.tasks, analyses):
        rho0[t.agents] = robustness.smooth(t, plan.x0, opts.soft_min, opts.smoothing)
        rho0_exact[t.agents] = robustness.exact(t, plan.x0)
        rho_opt[t.agents] = an.rho_opt_smooth
    t0 = time.perf_counter()
    overrides, spans = _overrides(doc, scenario, plan, col)
    funnels = synthesise(plan, rho0, rho_opt, overrides, spans, col)
    timings["synthesis"] = time.perf_counter() - t0
    rows.append(check_own_gradient(plan, col, funnels.failed))  # both need the funnels: after synthesis
    rows.append(check_input_region(plan, funnels, col))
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
        rows.append(Condition("funnel-relaxed", "para:rhomax", "rho_max in (max(0, rho(x0)), rho_opt)", "relaxed",
                              f"{n_relaxed} agents use the documented relaxation rho_max > rho_opt"))
    else:
        rows.append(Condition("funnel-relaxed", "para:rhomax", "rho_max in (max(0, rho(x0)), rho_opt)",
                              "violated" if funnels.failed.any() else "ok",
                              "every funnel parameter lies in its interval" if not funnels.failed.any()
                              else f"{int(funnels.failed.sum())} agents without a valid funnel"))
    if n_relaxed and theorem.label:
        theorem = Theorem(theorem.label, theorem.satisfaction,
                          theorem.text + f"; {n_relaxed} relaxed funnels are outside Theorem theorem")
    return CheckResult(plan, graphs, analyses, funnels, tuple(rows), theorem, tuple(col.items), rho0_exact,
                       timings, doc.text)


def source_texts(result_or_doc) -> dict[str, str]:
    if isinstance(result_or_doc, CheckResult):
        return {result_or_doc.plan.file: result_or_doc.source_text}
    return {}


def load_error_sources(path: str | Path) -> dict[str, str]:
    try:
        return {str(path): Path(path).read_text(encoding="utf-8")}
    except (OSError, UnicodeDecodeError):
        return {}


__all__ = ["CheckResult", "check", "analyse", "load", "parse_sets", "StlagcError"]
