"""One campaign sample: a pure function of (campaign context, sample index, sampled values).

The context is built once from the checked scenario and shipped to every worker; a
sample only substitutes what it draws (initial states, plant parameters, input limits,
a disturbance) and runs the same closed loop ``stlagc simulate`` runs. A row records the
outcome, the values drawn and whether the sample lies inside the guarantee's domain.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from ..language.scenario import SimulationOptions
from ..outputs.verdict import build_verdict
from ..diagnostics import StlagcError
from ..pipeline import CheckResult, check_text, compile_plant, reanalyse
from ..compiler.deployment_plan import DeploymentPlan
from ..language.sweep import DisturbanceDraw
from ..compiler.sweep_design import Design


@dataclasses.dataclass(frozen=True, eq=False)
class Context:
    """What every worker needs, computed once on the client (picklable).

    Attributes
    ----------
    result : CheckResult
        The nominal scenario, checked: the controller's plan and funnels.
    design : Design
    options : SimulationOptions
    source : tuple[str, str]
        ``(file name, text)`` of the scenario, to compile the plant with sampled parameters.
    """

    result: CheckResult
    design: Design
    options: SimulationOptions
    source: tuple[str, str]


def run_sample(ctx: Context, index: int, values: np.ndarray | None = None) -> dict:
    """Simulate sample ``index`` (its values drawn from (seed, index) unless given) and verify it."""
    from ..simulation.integrate import simulate

    t0 = time.perf_counter()
    design = ctx.design
    values = design.draw(index) if values is None else np.asarray(values, float)
    nominal = ctx.result
    # a "plant" dimension's target is its parameter's name (compiler.sweep_design.Dimension)
    plant_params = {str(d.target): float(v) for d, v in zip(design.dimensions, values) if d.kind == "plant"}
    sat = list(design.saturation) if design.saturation is not None else None
    for d, v in zip(design.dimensions, values):
        if d.kind == "saturation":
            sat = sat or [-math.inf, math.inf]
            sat[int(d.target)] = float(v)
    controller = nominal
    plant = None
    row: dict = {"sample": int(index)}
    try:
        if plant_params:
            # on top of the parameters the nominal check resolved (``--set`` included: the plant
            # of ``sweep --set N=20`` has 20 rooms, as its controller does)
            params = {**{k: float(v) for k, v in nominal.plan.parameters.items()}, **plant_params}
            try:
                if design.resynthesise:  # re-tuned for this deployment: controller and plant agree
                    controller = check_text(ctx.source[1], ctx.source[0], params)
                else:  # the controller keeps the nominal funnels and gains; the plant is only compiled
                    plant = compile_plant(ctx.source[1], ctx.source[0], params)
            except StlagcError as exc:  # a sampled value the model refuses: this sample's row says so
                raise _Refused(str(exc)) from None
        x0 = controller.plan.x0.copy()
        for d, v in zip(design.dimensions, values):
            if d.kind == "x0":
                x0[int(d.target)] = float(v)
        if design.resynthesise and any(d.kind == "x0" for d in design.dimensions):
            controller = reanalyse(controller, x0)  # funnels re-synthesised for this start
        options = ctx.options if sat is None else ctx.options.model_copy(update={"saturation": tuple(sat)})
        if not controller.ok:
            raise _Refused(controller.message)
        deployment = _deployment(design, index, x0, plant_params if plant is not None else {}, sat)
        sim = simulate(_with_deployment_clock(controller.plan, design, values), controller.funnels, x0=x0,
                       options=options, deployment=deployment, plant=plant)
        if not sim.t[-1] > sim.t[0]:  # stopped at t = 0: rho(x0) outside a funnel, the feedback is undefined there
            raise _Refused(f"the simulation could not start: {sim.message}")
        verdict = build_verdict(controller, sim)[0]
        s = verdict.summary
        exits = sorted(sim.left_funnel, key=lambda e: e[1])
        row.update({
            "satisfied": s.satisfied, "total": s.total, "all_satisfied": s.all_satisfied,
            "min_robustness": _f(s.min_robustness), "min_robustness_agent": _i(s.min_robustness_agent),
            "min_funnel_margin": _f(s.min_funnel_margin),
            "first_exit_time": exits[0][1] if exits else math.nan,
            "first_exit_agent": int(exits[0][0]) if exits else -1,
            "peak_input": _f(s.max_peak_input),  # the verdict's largest |u_i| over the samples
            "steps": int(sim.stats.steps), "rhs_evaluations": int(sim.stats.rhs_evaluations),
            "status": "ok" if sim.success else "stopped", "message": sim.message,
            # inside the guarantee's domain: the hypotheses ledger's verdict on this sample's run
            # (outputs/ledger.py), the one stlagc simulate writes as guarantee.covered
            "inside_domain": bool(verdict.ledger.covered),
            "failed_hypotheses": ",".join(f.code for f in verdict.ledger.failed),
        })
    except _Refused as exc:
        text = str(exc)
        row.update(_failed_row(nominal, text if text.startswith("the simulation") else
                               f"the perturbed scenario fails check: {text}"))
    row["violation_inside_domain"] = bool(row.get("inside_domain") and not row.get("all_satisfied"))
    row["wall_time_s"] = time.perf_counter() - t0
    for d, v in zip(design.dimensions, values):
        row[d.name] = float(v)
    return row


class _Refused(Exception):
    pass


def _with_deployment_clock(plan, design: Design, values: np.ndarray):
    """``plan`` with the sample's ``control.*`` and ``network.*`` dimensions (``with_control``;
    a NaN value, the nominal of a plan without a period or a network, changes nothing)."""
    control: dict[str, float] = {}
    network: dict[str, float] = {}
    for d, v in zip(design.dimensions, values):
        if d.kind in ("control", "network") and not math.isnan(v):
            (control if d.kind == "control" else network)[str(d.target)] = float(v)
    if not control and not network:
        return plan
    from ..compiler.control import with_control

    return with_control(plan, period=control.get("period"), delay=control.get("delay"), network=network or None)


def _deployment(design: Design, index: int, x0: np.ndarray, parameters: dict, sat) -> DeploymentPlan | None:
    """What sample ``index`` changes about the plant, as ``stlagc simulate`` reads a ``deployment:``."""
    dist = None
    cols = np.zeros(0, np.int64)
    if design.disturbance is not None:
        d = design.disturbance
        dist = DisturbanceDraw(state=d.state, bound=d.bound, kind=d.kind, hold=d.hold, period=d.period,
                               seed=design.seed, sample=int(index))
        cols = d.columns
    if not parameters and dist is None:
        return None
    return DeploymentPlan(x0, parameters, dist, cols, None if sat is None else tuple(sat))


def _failed_row(result: CheckResult, message: str) -> dict:
    return {"satisfied": 0, "total": int(result.plan.layout.n_agents), "all_satisfied": False,
            "min_robustness": math.nan, "min_robustness_agent": -1, "min_funnel_margin": math.nan,
            "first_exit_time": math.nan, "first_exit_agent": -1, "peak_input": math.nan, "steps": 0,
            "rhs_evaluations": 0, "status": "refused", "message": message, "inside_domain": False,
            "failed_hypotheses": ""}


def _f(v) -> float:
    """A number of the sample's row: NaN where the verdict has none or only an infinite one."""
    return math.nan if v is None or not math.isfinite(v) else float(v)


def _i(v) -> int:
    return -1 if v is None else int(v)
