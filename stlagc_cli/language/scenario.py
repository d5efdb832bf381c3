"""The scenario file format: pydantic models that forbid unknown keys.

A scenario is data, never code: expressions are strings parsed later by our own
grammar (``stlagc_cli.language.parser``). Every validation error is mapped back to the YAML line
and column of the offending value through the :class:`~stlagc_cli.language.source.Document`.

Layout (see ``specs/*.yaml`` for complete examples)::

    scenario:    {name, description, departures: [{paper, note}, ...]}
    parameters:  {N: 1000, alpha: 0.05, ...}        # numbers; --set NAME=VALUE overrides
    options:     {soft_min, smoothing, funnel: {...}, simulation: {...}, control: {...}}
    agents:      [family, ...]                       # indexed families or single agents
    communication: [[1, 2], [2, 3], ...]             # explicit undirected links
    network:     {delay, jitter, loss, seed}         # what every communication link does
    report:      {focus: [1, 2]}
"""

from __future__ import annotations

import difflib
import math
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..diagnostics import Collector, StlagcError, UsageError, error
from .numbers import MAX_INTEGER, Count, Finite, Scalar, plain_number  # noqa: F401 - the format's types
from .solvers import DEFAULT_SOLVER, SolverName, solvers_text
from .source import Document
from .sweep import Deployment, Sweep

if TYPE_CHECKING:
    from pydantic_core import ErrorDetails  # what ValidationError.errors() returns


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

    ``policy: bounded`` (the default) then narrows ``gamma_0`` for the agents whose input at
    t = 0+ (eq. ``controller`` evaluated at x0 with the width above) would exceed
    ``max_initial_input`` in Euclidean norm: those sit close to the funnel's upper bound (a
    small headroom ``rho_max - rho(x0)``), and a ``gamma_0`` nearer ``2 (rho_max - rho(x0))``
    (zero initial effort) lowers the gain ``eps J`` of eqs. ``eq:epsilon``-``eq:J`` in
    proportion (``policy/initial_inputs.py``). ``policy: fraction`` keeps the width.
    """

    policy: Literal["bounded", "fraction"] = Field(
        "bounded", description="bounded (default): narrow gamma_0 where the input at t = 0+ would exceed "
        "max_initial_input; fraction: the fractions alone (the policy before issue 9)")
    max_initial_input: Finite = Field(
        50.0, gt=0.0, description="bounded policy: the largest Euclidean norm of an agent's input at t = 0+ "
        "(the input's units) that the policy lets the width gamma_0_min_width cause")

    t_star: Finite = Field(0.5, ge=0.0, le=1.0)
    rho_max: Finite = Field(0.9, gt=0.0, lt=1.0)
    r: Finite = Field(0.3, gt=0.0, lt=1.0)
    gamma_inf: Finite = Field(0.9, gt=0.0, lt=1.0)
    gamma_0_min_width: Finite = Field(1.5, gt=0.0)
    sampled: bool = Field(
        False, description="the sampled policy for the agents with a control.period: t* at the end of its "
        "interval and gamma_inf for the slowest tolerated period (README 'Funnels a sampled loop can hold')")
    sampled_margin: Finite = Field(
        0.1, gt=0.0, lt=0.5,
        description="the distance m of the normalised error from either funnel edge that a held input must "
        "keep: check predicts each sampled agent's slowest period from it, and the sampled policy maximises it")
    relax_rho_max: Finite | None = Field(
        None,
        gt=0.0,
        description="opt-in relaxation: when rho(x0) >= rho_opt, take rho_max = rho_opt + this "
        "margin (outside Theorem 'theorem'; satisfaction then rests on simulation + STL monitor)",
    )


class SimulationOptions(Strict):
    horizon: Finite | None = Field(None, gt=0.0)
    margin: Finite = Field(5.0, ge=0.0, description="added to the longest task horizon")
    solver: SolverName = DEFAULT_SOLVER
    rtol: Finite = Field(1e-6, ge=1e-13, lt=1.0, description="below 100 machine epsilons scipy would warn and raise it")
    atol: Finite = Field(1e-8, gt=0.0)
    newton_tol: Finite | None = Field(
        None, gt=0.0, lt=1.0,
        description="BDF: when Newton's iteration stops, in units of the local error tolerance; "
        "null (default) keeps scipy's min(0.03, sqrt(rtol)). 0.01-0.03 saves ~20 % of the "
        "evaluations of a smooth run, but a run leaving its funnel can then crawl along the "
        "edge (BENCHMARKS.md)")
    resolution: Finite | None = Field(None, gt=0.0, description="verdict sampling step (default horizon/400)")
    saturation: tuple[Finite, Finite] | None = None
    input_smoothing: Finite = Field(
        0.25, ge=0.0, le=0.5, description="families' input limits: the saturation is C^1, blended over "
        "this fraction of the range (upper - lower, or the norm bound) around each limit; it differs "
        "from the hard clip by at most a quarter of that (0: the hard clip)")
    jacobian: Literal["coloured", "sparse-fd", "none"] = "coloured"
    max_steps: Count = Field(
        25_000, ge=1, description="stop a run that takes more solver steps than this (one that crawls along "
        "a funnel edge, say) with a diagnostic instead of running for minutes")
    on_funnel_exit: Literal["stop", "continue"] = Field(
        "stop", description="stop: a funnel exit ends the run (the theorem's guarantee is gone); continue: run on "
        "to the horizon with the normalised error held just inside the funnel's edge, outside Theorem theorem, so "
        "that a cascade of broken contracts can be observed and blamed (only a singular g g^T then stops the run)")

    @field_validator("saturation")
    @classmethod
    def _limits_ordered(cls, v: tuple[float, float] | None) -> tuple[float, float] | None:
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"the lower limit must be below the upper one, got [{v[0]:g}, {v[1]:g}]")
        return v


def simulation_options(base: SimulationOptions, **overrides) -> SimulationOptions:
    """``base`` with command-line overrides (None = keep), validated like the scenario's own:
    a bad value is a usage error (exit 2), e.g. ``--horizon -3`` or ``--solver FOO``."""
    update = {k: v for k, v in overrides.items() if v is not None}
    try:
        return SimulationOptions.model_validate(base.model_dump() | update)
    except ValidationError as exc:
        err = exc.errors()[0]
        name = ".".join(str(p) for p in err["loc"])
        allowed = {"solver": solvers_text()}.get(
            name, "see 'stlagc simulate --help'")
        raise UsageError(error("bad-option", f"--{name} {update.get(name)!r}: {describe_error(err)[1]}",
                               hint=allowed)) from None


class ControlSpec(Strict):
    """How an agent's controller runs (README "Sampled-data control and networks").

    ``period``: the input is computed at ``phase + k period`` (k = 0, 1, ...) from the
    measurement taken then and held (zero-order hold); null: evaluated continuously (the
    paper's loop). ``phase``: an expression of the member index ``i`` and the parameters.
    ``delay``: from the measurement to the actuation. A family's entry overrides
    ``options.control`` key by key."""

    period: Finite | None = Field(None, gt=0.0, description="seconds between control instants; null: continuous")
    phase: Scalar = Field(0.0, description="the first control instant, an expression of i and the parameters, "
                          "in [0, period)")
    delay: Finite = Field(0.0, ge=0.0, description="from the measurement to the actuation [time units]")


class NetworkSpec(Strict):
    """Every communication link: a message (the sender's measurement at one of its control
    instants) arrives after ``delay`` plus a uniform jitter in ``[0, jitter]``, or is lost
    with probability ``loss``; the draws are seeded per (link, message)."""

    delay: Finite = Field(0.0, ge=0.0, description="transport delay of every message [time units]")
    jitter: Finite = Field(0.0, ge=0.0, description="added delay, uniform in [0, jitter]")
    loss: Finite = Field(0.0, ge=0.0, le=1.0, description="probability that a message is lost")
    seed: Count = Field(0, ge=0, description="the draws of a run are a function of (seed, link, message)")


class Options(Strict):
    soft_min: Finite = Field(10.0, gt=0.0, description="eta of the soft-min for conjunctions (Sec. II-A)")
    smoothing: Finite = Field(0.0, ge=0.0, description="delta: |s| -> sqrt(s^2+delta^2) in predicates")
    funnel: FunnelPolicy = FunnelPolicy()
    simulation: SimulationOptions = SimulationOptions()
    control: ControlSpec | None = Field(None, description="every family's controller clock and latency "
                                        "(a family's control: overrides it key by key)")


class TaskCase(Strict):
    for_: Scalar = Field(alias="for")
    task: str


class FunnelOverride(Strict):
    for_: Scalar | None = Field(None, alias="for")
    t_star: Finite | None = None
    rho_max: Finite | None = None
    r: Finite | None = None
    gamma_0: Finite | None = None
    gamma_inf: Finite | None = None
    l: Finite | None = None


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
    inputs: Count | None = Field(None, ge=1)


class InputLimitsSpec(Strict):
    """A family's input limits: ``lower``/``upper`` per input component (either may be
    omitted: unbounded on that side), or ``norm``, a bound on each member's Euclidean norm.
    The controller of eq. ``controller`` ignores them: ``simulate`` saturates its output
    (smoothly, ``options.simulation.input_smoothing``), outside Theorem ``theorem``."""

    lower: list[Finite] | None = None
    upper: list[Finite] | None = None
    norm: Finite | None = Field(None, gt=0.0)

    @field_validator("upper")
    @classmethod
    def _ordered(cls, v, info):
        lower = info.data.get("lower")
        if v is not None and lower is not None and len(v) == len(lower):
            bad = [k for k, (lo, hi) in enumerate(zip(lower, v)) if not lo < hi]
            if bad:
                raise ValueError(f"input component {bad[0]}: the lower limit {lower[bad[0]]:g} must be below "
                                 f"the upper one {v[bad[0]]:g}")
        return v


class Family(Strict):
    name: str
    ids: Scalar = Field(description="'1..N' for a family, or a single id such as 3")
    ring: bool = False
    chain: bool = Field(False, description="an open chain: a communicates_with rule or coupling neighbour "
                        "naming no agent (past the family's ends) is skipped for that member")
    state: dict[str, Count]
    dynamics: Dynamics
    inputs: InputLimitsSpec | None = Field(None, description="input limits of every member (saturated in simulate)")
    coupling: Coupling | list[Coupling] | None = None
    initial: dict[str, Scalar | list[Scalar]] | list[dict[str, Scalar | list[Scalar]]]
    task: str | None = None
    tasks: list[TaskCase] | None = None
    communicates_with: list[Scalar] = []
    funnel: list[FunnelOverride] | FunnelOverride | None = None
    position: str | None = Field(None, description="state component holding a planar position")
    heading: str | None = Field(None, description="state component holding a heading angle")
    control: ControlSpec | None = Field(None, description="this family's controller clock and latency")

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
    parameters: dict[str, Finite] = {}
    options: Options = Options()
    agents: list[Family] = Field(min_length=1)
    communication: list[tuple[Scalar, Scalar]] = []
    report: Report = Report()
    requires: list[str] = Field([], description="conditions on the parameters, e.g. 'N >= 5' "
                                "(stlagc_cli.compiler.requirements)")
    sweep: Sweep | None = Field(None, description="a Monte-Carlo / falsification campaign (stlagc sweep)")
    deployment: Deployment | None = Field(None, description="the plant differs from the controller's model")
    network: NetworkSpec | None = Field(None, description="delays and losses of every communication link "
                                        "(needs a sampled controller on every agent)")


# ----------------------------------------------------------------------------- loading
def data_path(loc: tuple, data: Any) -> tuple:
    """The data path of a pydantic location: pydantic inserts union-branch tags (``float``,
    ``list[...]``, ``function-after[...]``); keep only the parts that are keys or indices of
    the data itself (a user's key may look like a tag: ``"x[1]"``)."""
    out: list = []
    node = data
    for part in loc:
        key = "for" if part == "for_" else part
        if isinstance(node, dict) and key in node:
            out.append(key)
            node = node[key]
        elif isinstance(node, list) and isinstance(key, int) and 0 <= key < len(node):
            out.append(key)
            node = node[key]
    return tuple(out)


#: What each pydantic type error expected, in our words.
_EXPECTED = {
    "float_type": "a number", "float_parsing": "a number", "int_type": "an integer", "int_parsing": "an integer",
    "int_from_float": "an integer", "string_type": "a string", "dict_type": "a mapping", "model_type": "a mapping",
    "model_attributes_type": "a mapping", "list_type": "a list", "tuple_type": "a list", "bool_type": "true or false",
    "bool_parsing": "true or false", "none_required": "nothing (null)",
}
_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}


def describe_error(err: ErrorDetails) -> tuple[str, str]:
    """``(code, message)`` for one pydantic error, without pydantic's jargon."""
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind in _BOUNDS:
        bound = next(iter(ctx.values()), "?")
        return "out-of-range", f"must be {_BOUNDS[kind]} {bound}, got {err.get('input')!r}"
    if kind == "out_of_range":
        return "out-of-range", err["msg"]
    if kind == "finite_number":
        return "non-finite", f"must be a finite number, not {err.get('input')!r}"
    if kind == "value_error":
        message = str(ctx.get("error", err["msg"]))
        code = "non-finite" if "finite number" in message else "out-of-range" if "too large" in message or \
            "lower limit" in message else "wrong-type"
        return code, message
    if kind in ("too_long", "too_short"):
        if err.get("loc", ("",))[0] == "communication":
            return "wrong-type", f"a link is a pair of agent ids [a, b], got {len(err.get('input') or [])} items"
        if kind == "too_short" and ctx.get("min_length") == 1:
            return "wrong-type", "needs at least one entry"
        n = len(err.get("input") or [])
        return "wrong-type", f"expected exactly {ctx.get('max_length', ctx.get('min_length'))} items, got {n}"
    if kind == "literal_error":
        return "wrong-type", f"must be one of {ctx.get('expected', '?')}, got {err.get('input')!r}"
    if kind in _EXPECTED:
        return "wrong-type", f"expected {_EXPECTED[kind]}"
    return "wrong-type", err["msg"]  # pragma: no cover - a pydantic error kind the models do not produce


def apply_overrides(doc: Document, overrides: dict[str, float]) -> None:
    """Apply ``--set NAME=VALUE``; an unknown parameter or a non-finite value is a usage error."""
    params = doc.data.get("parameters") if isinstance(doc.data, dict) else None
    col = Collector()
    for name, value in overrides.items():
        if not isinstance(params, dict) or name not in params:
            known = ", ".join(sorted(params)) if isinstance(params, dict) and params else "none"
            col.error("unknown-parameter", f"--set {name}: the scenario has no parameter '{name}'",
                      doc.key_span(("parameters",)), hint=f"parameters of this scenario: {known}")
        elif not math.isfinite(value):
            col.error("bad-set", f"--set {name}={value}: a parameter must be a finite number",
                      hint="for example --set N=100000")
        else:
            params[name] = value
    col.raise_if_errors(UsageError)


def validate(doc: Document) -> Scenario:
    """Validate the composed YAML against :class:`Scenario`, all errors at once.

    Codes: ``unknown-key`` (with the nearest allowed key as a hint), ``missing-key``,
    ``wrong-type``, ``out-of-range`` (a bound of the field) and ``non-finite`` (inf, nan).
    """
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
        errors = exc.errors()
    col = Collector()
    seen: set[tuple] = set()
    extra = {(data_path(e["loc"], doc.data)) for e in errors if e["type"] == "extra_forbidden"}
    near_missing: set[tuple] = set()  # a missing key explained by a misspelt one next to it ('fro' for 'for')
    for e in errors:
        if e["type"] != "missing":
            continue
        missing = data_path(e["loc"][:-1], doc.data) + ("for" if e["loc"][-1] == "for_" else e["loc"][-1],)
        if any(p[:-1] == missing[:-1] and isinstance(p[-1], str) and
               difflib.get_close_matches(p[-1], [str(missing[-1])], n=1, cutoff=0.6) for p in extra if p):
            near_missing.add(missing)
    by_path: dict[tuple, list[tuple[str, str, Any, bool]]] = {}  # (code, message, input, a kind mismatch)
    for err in errors:
        kind = err["type"]
        if kind == "extra_forbidden":
            path = data_path(err["loc"], doc.data)
            if ("extra",) + path in seen or not path:
                continue
            seen.add(("extra",) + path)
            key = path[-1]
            allowed = _allowed_names(path[:-1])
            close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
            hint = (f"did you mean '{close[0]}'? " if close else "") + \
                (f"allowed here: {', '.join(allowed)}" if allowed else "")
            col.error("unknown-key", f"unknown key '{key}'", doc.key_span(path), hint=hint or None)
        elif kind == "missing":
            parent = data_path(err["loc"][:-1], doc.data)
            name = "for" if err["loc"][-1] == "for_" else err["loc"][-1]
            if ("missing",) + parent + (name,) in seen or parent + (name,) in near_missing:
                continue
            seen.add(("missing",) + parent + (name,))
            col.error("missing-key", f"missing required key '{name}'", doc.span_of(parent))
        else:
            by_path.setdefault(data_path(err["loc"], doc.data), []).append(
                (*describe_error(err), err.get("input"), kind in _EXPECTED))
    for path, found in by_path.items():
        # Several errors at one path, or at a path and below it, come from the branches of a
        # union: a branch that got further (a model's field) explains the mistake; if none did,
        # one message names every kind the union accepts ("a number or a string").
        kinds = [f for f in found if f[3]]
        if len(kinds) == len(found) and any(p[:len(path)] == path and len(p) > len(path) for p in by_path):
            continue
        code, message, value, _ = found[0]
        if len(found) > 1 and len(kinds) == len(found):
            names = list(dict.fromkeys(m[len("expected "):] for _, m, _, _ in kinds))
            if "a number" in names and "an integer" in names:  # Union[float, int]: one kind to a user
                names.remove("an integer")
            message = "expected " + " or ".join(names)
        elif len(found) > 1:
            code, message, value, _ = next(f for f in found if not f[3])
        where = ".".join(str(p) for p in path) or "scenario"
        shown = value if not isinstance(value, (dict, list)) else None
        col.error(code, f"{where}: {message}", doc.span_of(path),
                  hint=f"got {shown!r}" if shown is not None and repr(shown) not in message else None)
    raise StlagcError(col.items)


def _allowed_names(parent: tuple) -> list[str]:
    text = _allowed_keys(parent)
    return [k for k in text.split(", ") if k]


def _allowed_keys(parent: tuple) -> str:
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
