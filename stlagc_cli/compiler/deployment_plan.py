"""The ``deployment:`` section resolved against the plan: where the plant differs from the model.

``stlagc simulate`` synthesises the controller from the scenario as written and runs the
plant as ``deployment`` says (its initial states, parameter values, disturbance, input
limits). ``stlagc sweep`` draws deployments; :func:`state_rules` resolves the
``{family, for, component: ...}`` rules both sections share.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np

from ..diagnostics import Collector
from ..language.numbers import plain_number
from ..language.source import Document, TextOrigin
from ..language.sweep import Deployment, DisturbanceDraw, InitialRule
from .layout import Component, FamilyLayout, Layout
from .lowering import Scope
from .plan import Plan
from .selectors import parse_ids


@dataclasses.dataclass(frozen=True)
class RuleTarget:
    """One component of one rule: the members it selects and their state columns."""

    rule: int
    family: FamilyLayout
    component: Component
    ids: np.ndarray  # (M,)
    columns: np.ndarray  # (M, size)
    value: object  # the raw value written for the component
    path: tuple


def state_rules(doc: Document, rules: list[InitialRule], base: tuple, layout: Layout, parameters: dict,
                col: Collector) -> Iterator[RuleTarget]:
    """Resolve ``[{family, for, component: value, ...}]`` rules; mistakes are located in ``col``."""
    names = {f.name: f for f in layout.families}
    for k, rule in enumerate(rules):
        at = base + (k,)
        fam = names.get(rule.family)
        if fam is None:
            col.error("unknown-family", f"'{rule.family}' is not a family of this scenario",
                      doc.span_of(at + ("family",)), hint=f"families: {', '.join(names)}")
            continue
        if rule.for_ is None:
            ids = fam.ids
        else:
            value = rule.for_
            origin = doc.origin_of(at + ("for",)) if isinstance(value, str) else None
            if origin is None:
                span = doc.span_of(at + ("for",))
                origin = TextOrigin(span.file, ((span.line, span.column),), str(value))
            scope = Scope(layout, parameters, None, np.zeros(1, np.int64), {}, False, "a selector")
            selected = parse_ids(origin, scope, col)
            if selected is None:
                continue
            ids = selected
            outside = ids[(ids < fam.first_id) | (ids > fam.last_id)]
            if outside.size:
                col.error("index-out-of-range", f"the rule selects id {outside[0]}, which is not in '{fam.name}' "
                          f"({fam.first_id}..{fam.last_id})", doc.span_of(at + ("for",)))
                continue
        pos = ids - fam.first_id
        for name, value in (rule.model_extra or {}).items():
            comp = fam.component(name)
            if comp is None:
                col.error("unknown-state", f"'{name}' is not a state component of '{fam.name}'",
                          doc.key_span(at + (name,)), hint=f"components: {', '.join(c.name for c in fam.components)}")
                continue
            yield RuleTarget(k, fam, comp, ids, fam.columns(name, pos), value, at + (name,))


def refuse_shaping(doc: Document, plan: Plan, path: tuple, section: str, col: Collector) -> bool:
    """Whether the parameter named last in ``path`` shapes the team (then one located error).

    The controller is synthesised for the nominal team, and a plant whose agents, ids,
    neighbours or links differ has other state columns: such a parameter cannot be deployed
    or sampled (``Plan.shaping`` records where each is read as an id or an index)."""
    name = path[-1]
    read = plan.shaping.get(name)
    if read is None:
        return False
    where = f" (line {read.line}, column {read.column})" if read.line >= 1 else ""
    col.error("shaping-parameter", f"{section} changes '{name}', which shapes the team: it is read as an agent id, "
              f"a selector or an index{where}, so the plant would have other agents than the controller",
              doc.key_span(path),
              hint="a deployment or a campaign may change parameters of the dynamics and couplings only; to run "
                   f"another team, set it with --set {name}=VALUE")
    return True


@dataclasses.dataclass(frozen=True, eq=False)
class DeploymentPlan:
    """The plant's side of a run (plain data).

    Attributes
    ----------
    x0 : np.ndarray, shape (n,)
        The plant's initial state (the scenario's where the deployment says nothing).
    parameters : dict[str, float]
        Parameter values of the plant's dynamics and couplings (empty: the nominal ones).
    disturbance : language.sweep.DisturbanceDraw or None
    disturbance_columns : np.ndarray, shape (c,)
        The state columns ``w(t)`` enters.
    saturation : (lo, hi) or None
    """

    x0: np.ndarray
    parameters: dict[str, float]
    disturbance: DisturbanceDraw | None
    disturbance_columns: np.ndarray
    saturation: tuple[float, float] | None


def resolve_deployment(doc: Document, deployment: Deployment, plan: Plan) -> DeploymentPlan:
    """The ``deployment:`` section against ``plan``; every mistake located, all raised at once."""
    col = Collector()
    x0 = plan.x0.copy()
    for target in state_rules(doc, deployment.initial, ("deployment", "initial"), plan.layout, plan.parameters, col):
        size = target.component.size
        vals = target.value if isinstance(target.value, list) else [target.value]
        if len(vals) != size or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            col.error("wrong-type", f"expected {size} number(s) for '{target.component.name}'",
                      doc.span_of(target.path))
            continue
        try:  # the format's Finite: no inf or nan, no magnitude beyond MAX_MAGNITUDE
            numbers = np.asarray([plain_number(v) for v in vals], float)
        except ValueError as exc:
            col.error("out-of-range" if "too large" in str(exc) else "non-finite",
                      f"deployment.initial '{target.component.name}': {exc}", doc.span_of(target.path))
            continue
        x0[target.columns] = numbers[None, :]
    for name in deployment.parameters:
        if name not in plan.parameters:
            col.error("unknown-parameter", f"deployment.parameters names '{name}', which the scenario does not have",
                      doc.key_span(("deployment", "parameters", name)),
                      hint=f"parameters: {', '.join(plan.parameters) or 'none'}")
        else:
            refuse_shaping(doc, plan, ("deployment", "parameters", name), "deployment.parameters", col)
    cols = np.zeros(0, np.int64)
    dist = deployment.disturbance
    if dist is not None:
        fams = [f for f in plan.layout.families if f.component(dist.state) is not None]
        if not fams:
            col.error("unknown-state", f"the disturbance acts on '{dist.state}', which no family has",
                      doc.span_of(("deployment", "disturbance", "state")))
        else:
            cols = np.sort(np.concatenate([f.columns(dist.state, np.arange(f.count)).ravel() for f in fams]))
    sat = deployment.saturation
    if sat is not None and not sat[0] < sat[1]:
        col.error("bad-saturation", f"deployment.saturation [{sat[0]}, {sat[1]}] needs lower < upper",
                  doc.span_of(("deployment", "saturation")))
    col.raise_if_errors()
    return DeploymentPlan(x0, {k: float(v) for k, v in deployment.parameters.items()}, dist, cols,
                          None if sat is None else (float(sat[0]), float(sat[1])))
