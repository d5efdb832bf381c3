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

A distribution is one of ``{uniform: [lo, hi]}``, ``{normal: [mean, std]}`` (absolute
values), ``{offset: [lo, hi]}`` (uniform around the nominal value), ``{offset_normal: std}``,
``{relative: f}`` (uniform in ``nominal * [1 - f, 1 + f]``), or a plain number (fixed).
The falsifier searches the bounded box these declare (a normal is searched within three
standard deviations).
"""

from __future__ import annotations

from typing import Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


def _ordered(key: str):
    """A model validator: ``key: [lo, hi]`` needs ``lo <= hi``."""
    def check(self):
        lo, hi = getattr(self, key)
        if not lo <= hi:
            raise ValueError(f"{key}: [lo, hi] needs lo <= hi")
        return self
    return model_validator(mode="after")(check)


class Uniform(_Strict):
    uniform: tuple[float, float]
    _ordered = _ordered("uniform")


class Normal(_Strict):
    normal: tuple[float, float]

    @model_validator(mode="after")
    def _positive(self):
        if not self.normal[1] > 0:
            raise ValueError("normal: [mean, std] needs std > 0")
        return self


class Offset(_Strict):
    offset: tuple[float, float]
    _ordered = _ordered("offset")


class OffsetNormal(_Strict):
    offset_normal: float = Field(gt=0.0)


class Relative(_Strict):
    relative: float = Field(gt=0.0, lt=1.0)


Distribution = Union[float, Uniform, Normal, Offset, OffsetNormal, Relative]


class InitialRule(_Strict):
    """Initial states of the members ``for`` selects in ``family``; other keys are components."""

    model_config = ConfigDict(extra="allow", frozen=True, populate_by_name=True)
    family: str
    for_: Union[float, int, str, None] = Field(None, alias="for")


class Disturbance(_Strict):
    """``w(t)`` added to ``x_dot`` on a state component of every agent that has it."""

    state: str
    bound: float = Field(gt=0.0)
    kind: Literal["piecewise_constant", "sinusoid"] = "piecewise_constant"
    hold: float = Field(1.0, gt=0.0, description="piecewise_constant: time each value is held")
    period: float = Field(10.0, gt=0.0, description="sinusoid: period (random phase per sample)")


class SampledSaturation(_Strict):
    lower: Distribution
    upper: Distribution


class Falsify(_Strict):
    budget: int = Field(60, ge=2, description="simulations the CMA-ES search may spend")
    objective: Literal["robustness", "funnel_margin"] = "robustness"
    stop_at_violation: bool = False
    population: int | None = Field(None, ge=2, description="CMA-ES population (default: cma's 4 + 3 ln n)")
    sigma0: float = Field(0.3, gt=0.0, le=1.0, description="initial step, as a fraction of the box")


class Sweep(_Strict):
    samples: int = Field(100, ge=1, le=10_000_000)
    seed: int = Field(0, ge=0)
    batch: int | None = Field(None, ge=1)
    initial: list[InitialRule] = []
    plant: dict[str, Distribution] = {}
    resynthesise: bool = False
    disturbance: Disturbance | None = None
    saturation: tuple[float, float] | SampledSaturation | None = None
    falsify: Falsify | None = None


class DisturbanceDraw(Disturbance):
    """A disturbance as one sample drew it: the same ``w(t)`` from (seed, sample)."""

    seed: int = Field(ge=0)
    sample: int = Field(ge=0)


class Deployment(_Strict):
    """Reality differing from the model the controller is synthesised on (``stlagc simulate`` honours it).

    The controller (funnels, gains, its model of ``g``) is synthesised from the scenario as
    written; the simulated plant starts from ``initial`` (rules as under ``sweep.initial``,
    with numbers), has the parameter values ``parameters`` in its dynamics and couplings, is
    pushed by ``disturbance`` and limited by ``saturation``. All of it is outside the
    hypotheses of Theorem ``theorem``; the verdict then rests on the simulation and the monitor.
    """

    initial: list[InitialRule] = []
    parameters: dict[str, float] = {}
    disturbance: DisturbanceDraw | None = None
    saturation: tuple[float, float] | None = None
