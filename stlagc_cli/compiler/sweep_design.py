"""A campaign's design: the ``sweep:`` section resolved against the compiled plan.

Every sampled quantity is one *dimension*: an initial-state column, a plant parameter, or
an input limit, with its nominal value and its distribution. Sample ``k`` draws all of
them, in dimension order, from ``numpy.random.default_rng(SeedSequence(seed,
spawn_key=(k,)))``, so its values depend on (seed, k) alone, never on how many workers
ran or in which order. The same dimensions span the bounded box the falsifier searches.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from typing import Literal

from pydantic import TypeAdapter, ValidationError

from .deployment_plan import refuse_shaping
from .deployment_plan import state_rules
from .plan import Plan
from ..diagnostics import Collector
from ..language.source import Document
from ..language.scenario import data_path, describe_error
from ..language.sweep import (Distribution, Falsify, Find, Normal, Offset, OffsetNormal, Relative, SampledSaturation,
                              Sweep, Uniform)

FIXED, UNIFORM, NORMAL = 0, 1, 2
#: A normal distribution's falsification box: mean +- this many standard deviations.
NORMAL_BOX = 3.0


@dataclasses.dataclass(frozen=True)
class Dimension:
    """One sampled quantity.

    ``kind`` is ``"x0"`` (``target`` a state column), ``"plant"`` (a parameter name) or
    ``"saturation"`` (``0`` lower, ``1`` upper limit). Values are drawn as ``lo + (hi - lo) U``
    (uniform) or ``mean + std Z`` (normal: ``lo`` mean, ``hi`` std), absolute values.
    """

    name: str
    kind: str
    target: int | str
    nominal: float
    law: int
    lo: float
    hi: float

    def box(self) -> tuple[float, float]:
        if self.law == NORMAL:
            return self.lo - NORMAL_BOX * self.hi, self.lo + NORMAL_BOX * self.hi
        return self.lo, self.hi


@dataclasses.dataclass(frozen=True)
class DisturbanceDesign:
    state: str  # the state component it acts on, in every family that has it
    columns: np.ndarray  # (c,) state columns w(t) enters
    bound: float
    kind: Literal["piecewise_constant", "sinusoid"]
    hold: float
    period: float


@dataclasses.dataclass(frozen=True, eq=False)
class Design:
    """The resolved campaign: plain data, picklable, shipped to every worker with the plan."""

    samples: int
    seed: int
    batch: int | None
    dimensions: tuple[Dimension, ...]
    resynthesise: bool
    disturbance: DisturbanceDesign | None
    saturation: tuple[float, float] | None  # fixed limits (sampled ones are dimensions)
    falsify: Falsify | None
    find: Find | None = None  # its dimension one of ``dimensions``

    @property
    def find_index(self) -> int | None:
        """The index of ``find``'s dimension in ``dimensions`` (None without ``find:``)."""
        if self.find is None:
            return None
        return next(k for k, d in enumerate(self.dimensions) if d.name == self.find.dimension)

    def draw(self, index: int) -> np.ndarray:
        """The values of sample ``index``, shape ``(D,)``, reproducible from (seed, index)."""
        rng = sample_rng(self.seed, index)
        z = rng.random(len(self.dimensions))
        n = rng.standard_normal(len(self.dimensions))
        out = np.empty(len(self.dimensions))
        for k, d in enumerate(self.dimensions):
            out[k] = d.lo if d.law == FIXED else d.lo + (d.hi - d.lo) * z[k] if d.law == UNIFORM else d.lo + d.hi * n[k]
        return out

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` of the search box, shape ``(D,)`` each."""
        b = np.array([d.box() for d in self.dimensions], float).reshape(-1, 2)
        return b[:, 0], b[:, 1]


def sample_rng(seed: int, index: int, stream: int = 0) -> np.random.Generator:
    """Sample ``index``'s generator (``stream`` 1 draws its disturbance)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(index), int(stream))))


def _law(value, nominal: float) -> tuple[int, float, float]:
    if isinstance(value, (int, float)):
        return FIXED, float(value), float(value)
    if isinstance(value, Uniform):
        lo, hi = value.uniform
        return UNIFORM, float(lo), float(hi)
    if isinstance(value, Normal):
        mean, std = value.normal
        return NORMAL, float(mean), float(std)
    if isinstance(value, Offset):
        return UNIFORM, nominal + value.offset[0], nominal + value.offset[1]
    if isinstance(value, OffsetNormal):
        return NORMAL, nominal, float(value.offset_normal)
    if isinstance(value, Relative):
        a, b = nominal * (1 - value.relative), nominal * (1 + value.relative)
        return UNIFORM, min(a, b), max(a, b)
    raise TypeError(f"not a distribution: {value!r}")


def design_of(doc: Document, sweep: Sweep, plan: Plan) -> Design:
    """Resolve ``sweep`` against ``plan``; every mistake is a located diagnostic, all raised at once."""
    col = Collector()
    layout = plan.layout
    dims: list[Dimension] = []
    for target in state_rules(doc, sweep.initial, ("sweep", "initial"), layout, plan.parameters, col):
        law = _distribution(doc, target.path, target.value, col)
        if law is None:
            continue
        comp = target.component
        for m, agent_id in enumerate(target.ids):
            for r in range(comp.size):
                c = int(target.columns[m, r])
                kind, lo, hi = _law(law, float(plan.x0[c]))
                label = f"{comp.name}[{agent_id}]" + (f"[{r}]" if comp.size > 1 else "")
                dims.append(Dimension(f"x0:{label}", "x0", c, float(plan.x0[c]), kind, lo, hi))
    for name, value in sweep.plant.items():
        if name not in plan.parameters:
            col.error("unknown-parameter", f"sweep.plant names parameter '{name}', which the scenario does not have",
                      doc.key_span(("sweep", "plant", name)),
                      hint=f"parameters: {', '.join(plan.parameters) or 'none'}")
            continue
        if refuse_shaping(doc, plan, ("sweep", "plant", name), "sweep.plant", col):
            continue
        kind, lo, hi = _law(value, float(plan.parameters[name]))
        dims.append(Dimension(f"plant:{name}", "plant", name, float(plan.parameters[name]), kind, lo, hi))
    fixed_sat = None
    if isinstance(sweep.saturation, SampledSaturation):
        ends = []
        for end, value in ((0, sweep.saturation.lower), (1, sweep.saturation.upper)):
            kind, lo, hi = _law(value, 0.0)
            ends.append(Dimension(f"saturation:{'lower' if end == 0 else 'upper'}", "saturation", end, math.nan,
                                  kind, lo, hi))
        lower_hi, upper_lo = ends[0].box()[1], ends[1].box()[0]
        unbounded = [d.name.split(":")[1] for d in ends if d.law == NORMAL]
        if unbounded:
            col.error("bad-saturation", f"sweep.saturation.{unbounded[0]}: a normal distribution is unbounded, so some "
                      "sample would draw the lower input limit above the upper one",
                      doc.span_of(("sweep", "saturation", unbounded[0])),
                      hint="sample an input limit from a bounded law: {uniform: [lo, hi]} or {offset: [lo, hi]}")
        elif not lower_hi < upper_lo:
            col.error("bad-saturation", f"sweep.saturation: a sample may draw the lower limit {lower_hi:g} and the "
                      f"upper limit {upper_lo:g}, but every draw needs lower < upper",
                      doc.span_of(("sweep", "saturation")),
                      hint="the lower limit's largest value must be below the upper limit's smallest")
        dims.extend(ends)
    elif sweep.saturation is not None:
        lo, hi = sweep.saturation
        if not lo < hi:
            col.error("bad-saturation", f"sweep.saturation [{lo}, {hi}] needs lower < upper",
                      doc.span_of(("sweep", "saturation")))
        fixed_sat = (float(lo), float(hi))
    dist = None
    if sweep.disturbance is not None:
        dspec = sweep.disturbance
        fams = [f for f in layout.families if f.component(dspec.state) is not None]
        if not fams:
            col.error("unknown-state", f"sweep.disturbance acts on '{dspec.state}', which no family has",
                      doc.span_of(("sweep", "disturbance", "state")))
        else:
            cols = np.concatenate([f.columns(dspec.state, np.arange(f.count)).ravel() for f in fams])
            dist = DisturbanceDesign(dspec.state, np.sort(cols), dspec.bound, dspec.kind, dspec.hold, dspec.period)
    dims.extend(_deployment_dimensions(doc, sweep, plan, col, [d.name for d in dims]))
    # a refused entry is not also 'nothing to search': one mistake, one diagnostic
    if sweep.falsify is not None and not col.errors and not any(d.law != FIXED for d in dims):
        col.error("empty-search", "sweep.falsify has nothing to search: no sampled initial state, plant parameter "
                  "or input limit", doc.span_of(("sweep", "falsify")),
                  hint="declare a distribution under sweep.initial, sweep.plant or sweep.saturation")
    col.raise_if_errors()
    return Design(sweep.samples, sweep.seed, sweep.batch, tuple(dims), sweep.resynthesise, dist, fixed_sat,
                  sweep.falsify, sweep.find)


def _deployment_dimensions(doc: Document, sweep: Sweep, plan: Plan, col: Collector, declared: list[str]
                           ) -> list[Dimension]:
    """``sweep.control`` and ``sweep.network`` as dimensions named ``control.period`` ...
    (kind ``control`` / ``network``, target the field), their nominal the plan's (NaN where
    the plan has none: a continuous controller, no network); and ``find:``'s dimension, added
    at its nominal value (fixed) when it is a deployment dimension not sampled otherwise."""
    dims: list[Dimension] = []
    control = plan.control
    nominal = {"control.period": math.nan, "control.delay": math.nan}
    if control is not None and control.sampled.any():
        nominal = {"control.period": float(np.max(control.period[control.sampled])),
                   "control.delay": float(np.max(control.delay[control.sampled]))}
    net = None if control is None else control.network
    for key in ("delay", "jitter", "loss"):
        nominal["network." + key] = math.nan if net is None else float(getattr(net, key))
    for section, entry in (("control", sweep.control), ("network", sweep.network)):
        if entry is None:
            continue
        for key in entry.model_fields_set:
            value = getattr(entry, key)
            if value is None:
                continue
            name = f"{section}.{key}"
            kind, lo, hi = _law(value, 0.0 if math.isnan(nominal[name]) else nominal[name])
            low = lo if kind != NORMAL else lo - NORMAL_BOX * hi
            if kind == NORMAL or low < 0 or (key == "period" and low <= 0) or (key == "loss" and max(lo, hi) > 1):
                col.error("bad-control", f"sweep.{name}: every sample must draw a "
                          + ("period > 0" if key == "period" else "loss in [0, 1]" if key == "loss" else "value >= 0")
                          + (", but a normal distribution is unbounded" if kind == NORMAL else f", but the range "
                             f"reaches {low:g}" if low < 0 or key == "period" else f", but the range reaches {hi:g}"),
                          doc.span_of(("sweep", section, key)), hint="sample it from a bounded law inside its range: "
                          "{uniform: [lo, hi]}")
                continue
            dims.append(Dimension(name, section, key, nominal[name], kind, lo, hi))
    find = sweep.find
    if find is not None:
        names = declared + [d.name for d in dims]
        if find.dimension in nominal and find.dimension not in names:
            dims.append(Dimension(find.dimension, find.dimension.split(".")[0], find.dimension.split(".")[1],
                                  nominal[find.dimension], FIXED, nominal[find.dimension], nominal[find.dimension]))
        lo, hi = find.range
        if find.dimension not in nominal and find.dimension not in names:
            col.error("bad-find", f"sweep.find.dimension '{find.dimension}' is not a dimension of this campaign",
                      doc.span_of(("sweep", "find", "dimension")),
                      hint="one of " + ", ".join(nominal) + ", or a sampled dimension's name (plant:NAME, "
                           "x0:COMPONENT[id], saturation:lower|upper)")
        elif ((find.dimension == "control.period" and lo <= 0) or lo < 0
              or (find.dimension == "network.loss" and hi > 1)):
            col.error("bad-find", f"sweep.find.range [{lo:g}, {hi:g}] leaves the values {find.dimension} can take",
                      doc.span_of(("sweep", "find", "range")),
                      hint="a period > 0, a delay or jitter >= 0, a loss in [0, 1]")
        elif not lo < hi:
            col.error("bad-find", f"sweep.find.range [{lo:g}, {hi:g}] is a single point: nothing to search",
                      doc.span_of(("sweep", "find", "range")), hint="give lo < hi")
        if find.dimension.startswith("network.") and (control is None or not control.sampled.all()):
            col.error("bad-find", f"sweep.find searches {find.dimension}, but a network needs a sampled "
                      "controller on every agent", doc.span_of(("sweep", "find", "dimension")),
                      hint="give options.control.period (messages are sent at the sender's control instants)")
    return dims



def _distribution(doc: Document, path: tuple, value, col: Collector):
    """``value`` (a component's entry of a ``sweep.initial`` rule) as a distribution, or None
    with one located diagnostic: the error of the kind written (the union is tagged by its key)."""
    try:
        return _DISTRIBUTION.validate_python(value)
    except ValidationError as exc:
        err = exc.errors()[0]
        code, message = describe_error(err)
        at = path + data_path(err["loc"], value if isinstance(value, (dict, list)) else None)
        col.error(code, f"{'.'.join(str(p) for p in at)}: {message}", doc.span_of(at))
        return None


_DISTRIBUTION = TypeAdapter(Distribution)
