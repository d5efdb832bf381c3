"""The scenario file format: pydantic models that forbid unknown keys.

A scenario is data, never code: expressions are strings parsed later by our own
grammar (``stlagc_cli.language.parser``). Every validation error is mapped back to the YAML line
and column of the offending value through the :class:`~stlagc_cli.language.source.Document`.

Layout (see ``specs/*.yaml`` for complete examples)::

    scenario:    {name, description, departures: [{paper, note}, ...]}
    parameters:  {N: 1000, alpha: 0.05, ...}        # numbers; --set NAME=VALUE overrides
    options:     {soft_min, smoothing, funnel: {...}, simulation: {...}}
    agents:      [family, ...]                       # indexed families or single agents
    communication: [[1, 2], [2, 3], ...]             # explicit undirected links
    report:      {focus: [1, 2]}
"""

from __future__ import annotations

from typing import Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..diagnostics import Collector, StlagcError, UsageError, error
from .source import Document

Scalar = Union[float, int, str]  # a number or an expression string


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class Departure(Strict):
    """Where the scenario departs from the paper's text: ``check`` prints it as a note."""

    paper: str = Field(description="the paper's \\label (or section) the scenario departs from")
    note: str = Field(min_length=1, description="what differs, and why")


class Meta(Strict):
    name: str
    description: str = ""
    departures: list[Departure] = Field([], description="where the scenario departs from the paper's text")


class FunnelPolicy(Strict):
    """How the synthesis picks each value inside its interval (Remark ``remark:funneldesign``).

    Fractions place the value inside its interval: ``t_star = lo + t_star*(hi - lo)``,
    ``rho_max = lo + rho_max*(rho_opt - lo)``, ``r = r*rho_max`` (capped below rho(x0) when
    t* = 0), ``gamma_inf = gamma_inf*min(gamma_0, rho_max - r)``. ``gamma_0`` puts rho(x0)
    in the middle of the funnel at t = 0 (zero initial effort) and at least
    ``gamma_0_min_width*(rho_max - r)`` wide.
    """

    t_star: float = Field(0.5, ge=0.0, le=1.0)
    rho_max: float = Field(0.9, gt=0.0, lt=1.0)
    r: float = Field(0.3, gt=0.0, lt=1.0)
    gamma_inf: float = Field(0.9, gt=0.0, lt=1.0)
    gamma_0_min_width: float = Field(1.5, gt=0.0)
    relax_rho_max: float | None = Field(
        None,
        gt=0.0,
        description="opt-in relaxation: when rho(x0) >= rho_opt, take rho_max = rho_opt + this "
        "margin (outside Theorem 'theorem'; satisfaction then rests on simulation + STL monitor)",
    )


class SimulationOptions(Strict):
    horizon: float | None = Field(None, gt=0.0)
    margin: float = Field(5.0, ge=0.0, description="added to the longest task horizon")
    solver: Literal["BDF", "Radau", "LSODA", "RK45", "DOP853"] = "BDF"
    rtol: float = Field(1e-6, gt=0.0)
    atol: float = Field(1e-8, gt=0.0)
    newton_tol: float | None = Field(
        None, gt=0.0, lt=1.0,
        description="BDF: when Newton's iteration stops, in units of the local error tolerance; "
        "null (default) keeps scipy's min(0.03, sqrt(rtol)). 0.01-0.03 saves ~20 % of the "
        "evaluations of a smooth run, but a run leaving its funnel can then crawl along the "
        "edge (BENCHMARKS.md)")
    resolution: float | None = Field(None, gt=0.0, description="verdict sampling step (default horizon/400)")
    saturation: tuple[float, float] | None = None
    jacobian: Literal["coloured", "sparse-fd", "none"] = "coloured"


def simulation_options(base: SimulationOptions, **overrides) -> SimulationOptions:
    """``base`` with command-line overrides (None = keep), validated like the scenario's own:
    a bad value is a usage error (exit 2), e.g. ``--horizon -3`` or ``--solver FOO``."""
    update = {k: v for k, v in overrides.items() if v is not None}
    try:
        return SimulationOptions.model_validate(base.model_dump() | update)
    except ValidationError as exc:
        err = exc.errors()[0]
        name = ".".join(str(p) for p in err["loc"])
        allowed = {"solver": "BDF, Radau, LSODA, RK45 or DOP853"}.get(name, "see 'stlagc simulate --help'")
        raise UsageError(error("bad-option", f"--{name} {update.get(name)!r}: {err['msg']}", hint=allowed)) from None


class Options(Strict):
    soft_min: float = Field(10.0, gt=0.0, description="eta of the soft-min for conjunctions (Sec. II-A)")
    smoothing: float = Field(0.0, ge=0.0, description="delta: |s| -> sqrt(s^2+delta^2) in predicates")
    funnel: FunnelPolicy = FunnelPolicy()
    simulation: SimulationOptions = SimulationOptions()


class TaskCase(Strict):
    for_: Scalar = Field(alias="for")
    task: str


class FunnelOverride(Strict):
    for_: Scalar | None = Field(None, alias="for")
    t_star: float | None = None
    rho_max: float | None = None
    r: float | None = None
    gamma_0: float | None = None
    gamma_inf: float | None = None
    l: float | None = None


class Coupling(Strict):
    """``h_i``: per-component expressions; with ``neighbours`` each is summed over ``j``.

    A list of couplings applies each to the members its ``for`` selects (all by default).
    """

    for_: Scalar | None = Field(None, alias="for")
    neighbours: list[Scalar] | None = None
    terms: dict[str, Scalar | list[Scalar]]


class Dynamics(Strict):
    """A library model (``model: thermal_room``) or expressions ``f``/``g`` of the own state."""

    model: Literal["thermal_room", "omni_robot", "unicycle", "single_integrator", "linear", "expression"]
    params: dict[str, Scalar] = {}
    A: list[list[Scalar]] | None = None
    B: list[list[Scalar]] | None = None
    f: dict[str, Scalar | list[Scalar]] | None = None
    g: list[list[Scalar]] | None = None
    inputs: int | None = Field(None, ge=1)


class Family(Strict):
    name: str
    ids: Scalar = Field(description="'1..N' for a family, or a single id such as 3")
    ring: bool = False
    chain: bool = Field(False, description="an open chain: a communicates_with rule or coupling neighbour "
                        "naming no agent (past the family's ends) is skipped for that member")
    state: dict[str, int]
    dynamics: Dynamics
    coupling: Coupling | list[Coupling] | None = None
    initial: dict[str, Scalar | list[Scalar]] | list[dict[str, Any]]
    task: str | None = None
    tasks: list[TaskCase] | None = None
    communicates_with: list[Scalar] = []
    funnel: list[FunnelOverride] | FunnelOverride | None = None
    position: str | None = Field(None, description="state component holding a planar position")
    heading: str | None = Field(None, description="state component holding a heading angle")

    @field_validator("state")
    @classmethod
    def _sizes(cls, v: dict[str, int]) -> dict[str, int]:
        for name, size in v.items():
            if size < 1:
                raise ValueError(f"state component '{name}' must have size >= 1")
        return v


class Report(Strict):
    focus: list[Scalar] = Field([], description="agent ids (expressions of the parameters) to plot")


class Scenario(Strict):
    scenario: Meta
    parameters: dict[str, float] = {}
    options: Options = Options()
    agents: list[Family] = Field(min_length=1)
    communication: list[tuple[Scalar, Scalar]] = []
    report: Report = Report()


# ----------------------------------------------------------------------------- loading
def _loc_path(loc: tuple) -> tuple:
    """pydantic locations include union-branch tags; keep only real keys and indices."""
    out = []
    for part in loc:
        if isinstance(part, int) or (isinstance(part, str) and not any(c in part for c in "[]()") and part not in _UNION_TAGS):
            out.append(part)
    return tuple("for" if p == "for_" else p for p in out)


_UNION_TAGS = {"float", "int", "str", "list", "dict", "FunnelOverride", "function-after", "tuple"}


def apply_overrides(doc: Document, overrides: dict[str, float]) -> None:
    """Apply ``--set NAME=VALUE``; an unknown parameter is a usage error."""
    params = doc.data.get("parameters") if isinstance(doc.data, dict) else None
    col = Collector()
    for name, value in overrides.items():
        if not isinstance(params, dict) or name not in params:
            known = ", ".join(sorted(params)) if isinstance(params, dict) and params else "none"
            col.error("unknown-parameter", f"--set {name}: the scenario has no parameter '{name}'",
                      doc.key_span(("parameters",)), hint=f"parameters of this scenario: {known}")
        else:
            params[name] = value
    col.raise_if_errors(UsageError)


def validate(doc: Document) -> Scenario:
    """Validate the composed YAML against :class:`Scenario`, all errors at once."""
    if not isinstance(doc.data, dict):
        got = type(doc.data).__name__ if doc.data is not None else "nothing"
        col = Collector()
        col.error("wrong-type", f"a scenario must be a mapping of keys to values, not a {got}", doc.span_of(()),
                  hint="the top level holds scenario:, agents: and optionally parameters:, options:, "
                       "communication:, report: (see specs/example1.yaml)")
        raise StlagcError(col.items)
    try:
        return Scenario.model_validate(doc.data)
    except ValidationError as exc:
        col = Collector()
        seen: set[tuple] = set()
        for err in exc.errors():
            path = _loc_path(err["loc"])
            kind = err["type"]
            if kind == "extra_forbidden":
                key = path[-1]
                parent = path[:-1]
                allowed = _allowed_keys(parent, doc)
                dedupe = ("extra",) + path
                if dedupe in seen:
                    continue
                seen.add(dedupe)
                col.error("unknown-key", f"unknown key '{key}'", doc.key_span(path),
                          hint=f"allowed here: {allowed}" if allowed else None)
            elif kind == "missing":
                if ("missing",) + path in seen:
                    continue
                seen.add(("missing",) + path)
                col.error("missing-key", f"missing required key '{path[-1]}'", doc.span_of(path[:-1]))
            else:
                if ("type",) + path in seen:
                    continue
                seen.add(("type",) + path)
                where = ".".join(str(p) for p in path) or "scenario"
                col.error("wrong-type", f"{where}: {err['msg']}", doc.span_of(path),
                          hint=f"got {err.get('input')!r}" if not isinstance(err.get("input"), (dict, list)) else None)
        raise StlagcError(col.items)


def _allowed_keys(parent: tuple, doc: Document) -> str:
    model: Any = Scenario
    for part in parent:
        if isinstance(part, int):
            continue
        field = getattr(model, "model_fields", {}).get("for_" if part == "for" else part)
        if field is None:
            return ""
        model = _model_of(field.annotation)
        if model is None:
            return ""
    fields = getattr(model, "model_fields", None)
    if not fields:
        return ""
    return ", ".join((f.alias or n) for n, f in fields.items())


def _model_of(annotation: Any):
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        m = _model_of(arg)
        if m is not None:
            return m
    return None
