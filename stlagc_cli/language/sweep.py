"""The ``sweep:`` section of a scenario: a Monte-Carlo campaign and its falsification search.

::

    sweep:
      samples: 200                  # Monte-Carlo samples
      seed: 7                       # sample k's randomness is SeedSequence(seed, spawn_key=(k,))
      batch: null                   # samples per Dask task (default: ~25 tasks per worker)
      initial:                      # initial states, per family and selector, per component
        - {family: robot, for: "1..5", p: {offset: [-0.3, 0.3]}}
      plant:                        # scenario parameters of the plant only (model mismatch)
        R: {relative: 0.1}          # uniform within +-10 % of the nominal value
      resynthesise: false           # false: the controller keeps the nominal funnels and gains
      disturbance: {state: p, bound: 0.02, kind: piecewise_constant, hold: 1.0}
      saturation: [0, 1]            # input limits (fixed), or {lower: {uniform: [..]}, upper: ...}
      falsify: {budget: 100, objective: robustness, stop_at_violation: true}
      control: {period: {uniform: [0.01, 0.05]}, delay: 0.005}   # every agent's controller clock
      network: {delay: {uniform: [0, 0.05]}, loss: {uniform: [0, 0.2]}, jitter: 0.005}
      find: {dimension: control.period, range: [0.001, 0.5], samples: 8, tolerance: 0.005}

A distribution is one of ``{uniform: [lo, hi]}``, ``{normal: [mean, std]}`` (absolute
values), ``{offset: [lo, hi]}`` (uniform around the nominal value), ``{offset_normal: std}``,
``{relative: f}`` (uniform in ``nominal * [1 - f, 1 + f]``), or a plain number (fixed).
The falsifier searches the bounded box these declare (a normal is searched within three
standard deviations).

The numbers are the format's own (``Finite``, ``Count`` of :mod:`.numbers`: no inf, nan or
``true``), and a distribution is a union tagged by the key written, so a mistake is reported
once, for the kind meant (``{uniform: [2, 1]}`` is a reversed uniform). What needs the plan
(the families, which parameters shape the team, sampled input limits that could cross) is
checked in :mod:`stlagc_cli.compiler.sweep_design` and :mod:`stlagc_cli.compiler.deployment_plan`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_validator

from .numbers import Count, Finite, Scalar, out_of_range


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


def _ordered(key: str):
    """A model validator: ``key: [lo, hi]`` needs ``lo <= hi``."""
    def check(self):
        lo, hi = getattr(self, key)
        if not lo <= hi:
            raise out_of_range(f"[lo, hi] needs lo <= hi: the lower limit {lo:g} is above the upper limit {hi:g}")
        return self
    return model_validator(mode="after")(check)


class Uniform(_Strict):
    uniform: tuple[Finite, Finite]
    _ordered = _ordered("uniform")


class Normal(_Strict):
    normal: tuple[Finite, Finite]

    @model_validator(mode="after")
    def _positive(self):
        if not self.normal[1] > 0:
            raise out_of_range(f"[mean, std] needs std > 0, got std = {self.normal[1]:g}")
        return self


class Offset(_Strict):
    offset: tuple[Finite, Finite]
    _ordered = _ordered("offset")


class OffsetNormal(_Strict):
    offset_normal: Finite = Field(gt=0.0)


class Relative(_Strict):
    relative: Finite = Field(gt=0.0, lt=1.0)


#: The kinds of distribution, by the key that names each (a plain number is ``fixed``).
KINDS = {"uniform": Uniform, "normal": Normal, "offset": Offset, "offset_normal": OffsetNormal,
         "relative": Relative}
DISTRIBUTIONS = ("a number, {uniform: [lo, hi]}, {normal: [mean, std]}, {offset: [lo, hi]}, "
                 "{offset_normal: std} or {relative: f}")


def _kind(value: Any) -> str | None:
    """The tag of a distribution as written: ``fixed`` for a number, else its kind's key (the
    first key that names a kind, so a misspelt second key is reported as unknown there)."""
    if isinstance(value, BaseModel):
        return next((k for k, model in KINDS.items() if isinstance(value, model)), None)
    if isinstance(value, (int, float)):  # bool too: Finite refuses it with its own message
        return "fixed"
    if isinstance(value, dict):
        return next((k for k in value if k in KINDS), None)
    return None


#: A distribution, a union tagged by the key the user wrote: a mistake is reported for the
#: kind meant (``uniform: [2, 1]`` is a reversed uniform, not also a missing ``offset``).
Distribution = Annotated[
    Annotated[Finite, Tag("fixed")] | Annotated[Uniform, Tag("uniform")] | Annotated[Normal, Tag("normal")]
    | Annotated[Offset, Tag("offset")] | Annotated[OffsetNormal, Tag("offset_normal")]
    | Annotated[Relative, Tag("relative")],
    Discriminator(_kind, custom_error_type="not_a_distribution",
                  custom_error_message="expected a distribution: " + DISTRIBUTIONS)]


class InitialRule(_Strict):
    """Initial states of the members ``for`` selects in ``family``; other keys are components."""

    model_config = ConfigDict(extra="allow", frozen=True, populate_by_name=True)
    family: str
    for_: Scalar | None = Field(None, alias="for")


class Disturbance(_Strict):
    """``w(t)`` added to ``x_dot`` on a state component of every agent that has it."""

    state: str
    bound: Finite = Field(gt=0.0)
    kind: Literal["piecewise_constant", "sinusoid"] = "piecewise_constant"
    hold: Finite = Field(1.0, gt=0.0, description="piecewise_constant: time each value is held")
    period: Finite = Field(10.0, gt=0.0, description="sinusoid: period (random phase per sample)")


class SampledSaturation(_Strict):
    """Input limits drawn per sample; every draw must keep ``lower < upper`` (checked on the
    declared boxes in :func:`stlagc_cli.compiler.sweep_design.design_of`)."""

    lower: Distribution
    upper: Distribution


class Falsify(_Strict):
    budget: Count = Field(60, ge=2, description="simulations the CMA-ES search may spend")
    objective: Literal["robustness", "funnel_margin"] = "robustness"
    stop_at_violation: bool = False
    population: Count | None = Field(None, ge=2, description="CMA-ES population (default: cma's 4 + 3 ln n)")
    sigma0: Finite = Field(0.3, gt=0.0, le=1.0, description="initial step, as a fraction of the box")


class ControlSweep(_Strict):
    """The deployment's controller clock, sampled like a plant parameter (every agent)."""

    period: Distribution | None = None
    delay: Distribution | None = None


class NetworkSweep(_Strict):
    """Every communication link's delay, jitter and loss, sampled (the network's seed is kept)."""

    delay: Distribution | None = None
    jitter: Distribution | None = None
    loss: Distribution | None = None


#: The deployment dimensions a campaign can sample or ``find:`` can search, by name.
DEPLOYMENT_DIMENSIONS = ("control.period", "control.delay", "network.delay", "network.jitter", "network.loss")


class Find(_Strict):
    """Bisection for the largest value of one dimension at which every task holds in
    ``samples`` samples per point (the other dimensions drawn as samples 0..K-1 at every
    point). It assumes the outcome is monotone in the value: one break below a holding
    value is missed."""

    dimension: str = Field(description="control.period, control.delay, network.delay, network.jitter, "
                           "network.loss, or a declared dimension's name (plant:R, x0:p[1][0], ...)")
    range: tuple[Finite, Finite]
    samples: Count = Field(8, ge=1, le=10_000)
    tolerance: Finite = Field(gt=0.0, description="stop when the bracket [holds, breaks] is this narrow")
    _ordered = _ordered("range")


class Sweep(_Strict):
    samples: Count = Field(100, ge=1, le=10_000_000)
    seed: Count = Field(0, ge=0)
    batch: Count | None = Field(None, ge=1)
    initial: list[InitialRule] = []
    plant: dict[str, Distribution] = {}
    resynthesise: bool = False
    disturbance: Disturbance | None = None
    saturation: tuple[Finite, Finite] | SampledSaturation | None = None
    falsify: Falsify | None = None
    control: ControlSweep | None = None
    network: NetworkSweep | None = None
    find: Find | None = None


class DisturbanceDraw(Disturbance):
    """A disturbance as one sample drew it: the same ``w(t)`` from (seed, sample)."""

    seed: Count = Field(ge=0)
    sample: Count = Field(ge=0)


class Deployment(_Strict):
    """Reality differing from the model the controller is synthesised on (``stlagc simulate`` honours it).

    The controller (funnels, gains, its model of ``g``) is synthesised from the scenario as
    written; the simulated plant starts from ``initial`` (rules as under ``sweep.initial``,
    with numbers), has the parameter values ``parameters`` in its dynamics and couplings, is
    pushed by ``disturbance`` and limited by ``saturation``. All of it is outside the
    hypotheses of Theorem ``theorem``; the verdict then rests on the simulation and the monitor.
    """

    initial: list[InitialRule] = []
    parameters: dict[str, Finite] = {}
    disturbance: DisturbanceDraw | None = None
    saturation: tuple[Finite, Finite] | None = None
