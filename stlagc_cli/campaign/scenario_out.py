"""One campaign sample written back as a complete scenario that ``stlagc simulate`` reproduces exactly.

* ``resynthesise: false`` (the controller keeps the nominal design): the scenario as written,
  plus a ``deployment:`` section with what the sample drew (the plant's initial states and
  parameter values, its input limits, its disturbance as (seed, sample)), which
  ``stlagc simulate`` applies to the plant only;
* ``resynthesise: true``: the sampled values replace the nominal ones (parameters, initial
  states), so ``stlagc simulate`` synthesises the controller for them, as the sample did.

Floats are written with ``repr`` (PyYAML's float representer), which reads back bit for bit.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import yaml

from .sample import Context

MODELINE = "# yaml-language-server: $schema=../stlagc_cli/language/scenario.schema.json"


def _components(fam, x: np.ndarray, member: int) -> dict:
    out = {}
    for comp in fam.components:
        cols = fam.columns(comp.name, np.array([member]))[0]
        vals = [float(x[c]) for c in cols]
        out[comp.name] = vals[0] if comp.size == 1 else vals
    return out


def _clock(data: dict, design, values: np.ndarray) -> None:
    """The sample's ``control.*`` / ``network.*`` values written into the scenario, as
    ``with_control`` applies them: every agent (options.control and each family's control:),
    every link (network:, its seed kept). A NaN value (the nominal of a continuous plan) is
    left out. The funnels do not depend on the period unless ``options.funnel.sampled``."""
    for d, v in zip(design.dimensions, values):
        if d.kind not in ("control", "network") or math.isnan(float(v)):
            continue
        if d.kind == "network":
            data["network"] = {**(data.get("network") or {}), str(d.target): float(v)}
            continue
        options = data.setdefault("options", {})
        options["control"] = {**(options.get("control") or {}), str(d.target): float(v)}
        for spec in data.get("agents", []):
            if isinstance(spec.get("control"), dict):
                spec["control"][str(d.target)] = float(v)


def sample_scenario(ctx: Context, index: int, values: np.ndarray) -> str:
    """The YAML text of sample ``index`` with ``values`` (one per design dimension)."""
    design = ctx.design
    plan = ctx.result.plan
    data = copy.deepcopy(yaml.safe_load(ctx.source[1]))
    data.pop("sweep", None)
    if isinstance(data.get("parameters"), dict):
        for k in data["parameters"]:
            data["parameters"][k] = float(plan.parameters[k])  # --set overrides become part of the file
    x = plan.x0.copy()
    touched: dict[str, set[int]] = {}
    plant: dict[str, float] = {}
    saturation = list(design.saturation) if design.saturation is not None else None
    col_agent = plan.layout.column_agents()
    for d, v in zip(design.dimensions, values):
        if d.kind == "x0":
            x[int(d.target)] = float(v)
            fam = plan.layout.agent_family(int(col_agent[int(d.target)]))
            touched.setdefault(fam.name, set()).add(int(col_agent[int(d.target)]) - fam.agent_offset)
        elif d.kind == "plant":
            plant[str(d.target)] = float(v)
        elif d.kind == "saturation":
            saturation = saturation or [-math.inf, math.inf]
            saturation[int(d.target)] = float(v)
    families = {f.name: f for f in plan.layout.families}
    if design.resynthesise:
        data.setdefault("parameters", {}).update(plant)
        for spec in data["agents"]:
            fam = families[spec["name"]]
            if fam.name in touched:
                spec["initial"] = [{"for": int(fam.first_id + m), **_components(fam, x, m)} for m in range(fam.count)]
        deployment: dict[str, object] = {}  # the scenario's ``deployment:`` section
    else:
        deployment = {}
        rules = [{"family": name, "for": int(families[name].first_id + m), **_components(families[name], x, m)}
                 for name in families if name in touched for m in sorted(touched[name])]
        if rules:
            deployment["initial"] = rules
        if plant:
            deployment["parameters"] = plant
    if saturation is not None:
        deployment["saturation"] = [float(s) for s in saturation]
    if design.disturbance is not None:
        dist = design.disturbance
        deployment["disturbance"] = {"state": dist.state, "bound": dist.bound, "kind": dist.kind,
                                     "hold": dist.hold, "period": dist.period, "seed": design.seed,
                                     "sample": int(index)}
    if deployment:
        data["deployment"] = deployment
    _clock(data, design, values)
    head = [MODELINE,
            f"# Sample {index} of the campaign in {ctx.source[0]} (seed {design.seed}), written by stlagc sweep.",
            "# Reproduce it with: stlagc simulate THIS_FILE --out DIR"]
    return "\n".join(head) + "\n" + yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)
