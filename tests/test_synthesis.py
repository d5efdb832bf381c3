"""Property tests of the funnel synthesis (eqs. funnelpara1-funnelpara2, Remark remark:funneldesign).

Random scenarios of single-integrator agents with G / F / F G tasks (random intervals,
targets, radii, optional collaborative literals, random smoothing, soft-min sharpness and
funnel policy) are written as YAML and run through ``stlagc_cli.pipeline.check``. For
each one the test knows by hand rho(x0), rho_opt and whether the paper's intervals admit
a funnel, and then checks that

* the synthesis succeeds exactly when they do (and says why when not);
* every interval the tool reports is the paper's, evaluated on the values already chosen;
* every synthesised value lies in its interval, the documented policy picked it, and the
  funnel does what Remark remark:funneldesign promises: rho(x0) inside the funnel at t = 0,
  rho_max - gamma(t*) >= r, and the STL robustness of the worst signal the funnel admits is >= r;
* overrides inside their interval are taken, outside (or on an open end) rejected with
  ``override-out-of-interval``.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tests.helpers.funnel_reference import (PARAMS, gamma, intervals, l_paper, needs_no_decay, smooth_abs, softmin,
                              stl_of_signal, t_star_interval)
from stlagc_cli.policy.initial_inputs import demand_at_start
from stlagc_cli.diagnostics import Severity
from stlagc_cli.pipeline import check

_TMPDIR = tempfile.TemporaryDirectory(prefix="stlagc-synth-")  # removed at interpreter exit
TMP = Path(_TMPDIR.name)
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def yfloat(v: float) -> str:
    """A float PyYAML reads back bit-exactly as a float (it needs a '.' in the mantissa)."""
    s = repr(float(v))
    if "e" in s:
        m, e = s.split("e")
        if "." not in m:
            m += ".0"
        if e[0] not in "+-":
            e = "+" + e
        s = f"{m}e{e}"
    elif "." not in s:
        s += ".0"
    return s


def vec(v) -> str:
    return "[" + ", ".join(yfloat(x) for x in v) + "]"


@dataclasses.dataclass
class Literal:
    kind: str  # "target" | "rel"
    radius: float
    center: np.ndarray | None = None
    other: int | None = None


@dataclasses.dataclass
class AgentSpec:
    ident: int
    kind: str  # G | F | FG
    a: float
    b: float
    c: float
    d: float
    literals: list[Literal]
    x0: np.ndarray


@dataclasses.dataclass
class Case:
    dim: int
    eta: float
    delta: float
    policy: dict
    agents: list[AgentSpec]

    # ------------------------------------------------------------------ by hand
    def literal_values(self, ag: AgentSpec, x0: dict[int, np.ndarray]) -> list[float]:
        out = []
        for lit in ag.literals:
            diff = x0[ag.ident] - (lit.center if lit.kind == "target" else x0[lit.other])
            out.append(lit.radius - smooth_abs(diff, self.delta))
        return out

    def rho0(self, ag: AgentSpec) -> float:
        return softmin(self.literal_values(ag, {a.ident: a.x0 for a in self.agents}), self.eta)

    def rho_opt(self, ag: AgentSpec) -> float:
        # every atom (x_i - c, x_i - x_j) vanishes at x_i = x_j = c: each literal at its maximum
        # radius - delta, and the soft-min is increasing in each argument
        return softmin([lit.radius - self.delta for lit in ag.literals], self.eta)

    def pol(self, name: str, default: float) -> float:
        return self.policy.get(name, default)

    def t_star_default(self, ag: AgentSpec) -> float:
        iv = t_star_interval(ag.kind, ag.a, ag.b, ag.c, ag.d)
        return iv.lo + self.pol("t_star", 0.5) * (iv.hi - iv.lo)

    # ------------------------------------------------------------------ YAML
    def yaml(self, overrides: list[tuple[int, str, float]] = ()) -> str:
        n = len(self.agents)
        fmt_x = (lambda v: yfloat(v[0])) if self.dim == 1 else vec
        lines = ["scenario: {name: random}", "options:", f"  soft_min: {yfloat(self.eta)}",
                 f"  smoothing: {yfloat(self.delta)}"]
        if self.policy:
            lines.append("  funnel: {" + ", ".join(f"{k}: {v if isinstance(v, str) else yfloat(v)}"
                                                    for k, v in self.policy.items()) + "}")
        lines += ["agents:", "  - name: a", f"    ids: 1..{n}", f"    state: {{x: {self.dim}}}",
                  "    dynamics: {model: single_integrator}", "    initial:"]
        lines += [f"      - {{for: {ag.ident}, x: {fmt_x(ag.x0)}}}" for ag in self.agents]
        lines.append("    tasks:")
        links = []
        for ag in self.agents:
            parts = []
            for lit in ag.literals:
                if lit.kind == "target":
                    ref = yfloat(lit.center[0]) if self.dim == 1 else vec(lit.center)
                else:
                    ref = f"x[{lit.other}]"
                    links.append((ag.ident, lit.other))
                parts.append(f"(norm(x[{ag.ident}] - {ref}) <= {yfloat(lit.radius)})")
            psi = " and ".join(parts)
            if ag.kind == "G":
                phi = f"G[{yfloat(ag.a)}, {yfloat(ag.b)}] {psi}"
            elif ag.kind == "F":
                phi = f"F[{yfloat(ag.a)}, {yfloat(ag.b)}] {psi}"
            else:
                phi = f"F[{yfloat(ag.a)}, {yfloat(ag.b)}] G[{yfloat(ag.c)}, {yfloat(ag.d)}] {psi}"
            lines.append(f"      - {{for: {ag.ident}, task: \"{phi}\"}}")
        if overrides:
            lines.append("    funnel:")
            lines += [f"      - {{for: {k}, {p}: {yfloat(v)}}}" for k, p, v in overrides]
        if links:
            lines.append("communication:")
            lines += [f"  - [{i}, {j}]" for i, j in sorted(set(links))]
        return "\n".join(lines) + "\n"

    def run(self, overrides=()):
        path = TMP / f"case-{abs(hash(self.yaml(overrides)))}.yaml"
        path.write_text(self.yaml(overrides), encoding="utf-8")
        return check(path)


# ---------------------------------------------------------------------- strategies
half = st.one_of(st.just(0.0), st.integers(0, 20).map(lambda k: k / 2))  # 0, 0.5, ..., 10; 0 often
length = st.integers(1, 20).map(lambda k: k / 2)  # 0.5 .. 10 (a < b, c < d)
coord = st.integers(-100, 100).map(lambda k: k / 10)


@st.composite
def cases(draw, n_max: int = 3):
    dim = draw(st.sampled_from([1, 2]))
    delta = draw(st.sampled_from([0.0, 0.0, 0.01, 0.1]))
    eta = draw(st.sampled_from([2.0, 10.0, 37.5]))
    policy = {}
    if draw(st.booleans()):
        frac = st.integers(1, 19).map(lambda k: k / 20)
        policy = draw(st.fixed_dictionaries({}, optional={
            "t_star": st.integers(0, 20).map(lambda k: k / 20), "rho_max": frac, "r": frac, "gamma_inf": frac,
            "gamma_0_min_width": st.sampled_from([0.3, 1.0, 1.5, 3.0]),
            "policy": st.sampled_from(["bounded", "fraction"]), "max_initial_input": st.sampled_from([1.0, 50.0])}))
    n = draw(st.integers(1, n_max))
    agents = []
    for ident in range(1, n + 1):
        kind = draw(st.sampled_from(["G", "F", "FG"]))
        a = draw(half)
        b = a + draw(length)
        c = d = 0.0
        if kind == "FG":
            c = draw(half)
            d = c + draw(length)
        center = np.array([draw(coord) for _ in range(dim)])
        lits = [Literal("target", draw(st.integers(2, 50)) / 10, center=center)]
        if ident > 1 and draw(st.booleans()):  # collaborative: reads an agent with a smaller id (a DAG)
            lits.append(Literal("rel", draw(st.integers(5, 60)) / 10, other=draw(st.integers(1, ident - 1))))
        if draw(st.integers(0, 3)) == 0:  # a second, concentric target (closed-form rho_opt still)
            lits.append(Literal("target", draw(st.integers(2, 50)) / 10, center=center))
        direction = np.array([draw(st.integers(-10, 10)) for _ in range(dim)], float)
        if not direction.any():
            direction[0] = 1.0
        if draw(st.booleans()):  # start inside every target disc (so tasks due at t = 0 can be feasible)
            dist = min(lit.radius for lit in lits if lit.kind == "target") * draw(st.integers(1, 9)) / 10
        else:
            dist = draw(st.integers(1, 80)) / 10
        dist = max(dist, 0.1)  # away from the optimum: rho(x0) < rho_opt
        x0 = center + dist * direction / np.linalg.norm(direction)
        agents.append(AgentSpec(ident, kind, a, b, c, d, lits, np.round(x0, 6)))
    return Case(dim, eta, delta, policy, agents)


# ---------------------------------------------------------------------- verification
def values_of(result, i) -> dict:
    return {p: float(result.funnels.values[p][i]) for p in PARAMS}


def infeasibility(case: Case, ag: AgentSpec, v: dict | None = None) -> str | None:
    """Why the paper's intervals are empty for this agent (None when a funnel exists)."""
    rho0, rho_opt = case.rho0(ag), case.rho_opt(ag)
    if rho_opt <= 0:
        return "unsatisfiable"  # Assumption assmprho2 (i)
    t_star = case.t_star_default(ag) if v is None else v["t_star"]
    if t_star == 0 and rho0 <= 0:
        return "empty-funnel-interval"  # gamma_0 in (rho_max - rho0, rho_max - r] with r > 0 >= rho0
    if v is not None:
        if t_star == 0 and v["r"] >= rho0:
            return "empty-funnel-interval"
        if not needs_no_decay(v) and v["gamma_inf"] >= (v["rho_max"] - v["r"]) * (1 - 1e-12):
            return "empty-funnel-interval"  # l of eq. funnelpara2 is infinite
    return None


def verify_agent(case: Case, result, ag: AgentSpec, check_policy: bool = True) -> dict:
    f = result.funnels
    i = int(result.plan.layout.agent_index(np.array([ag.ident]))[0])
    rho0, rho_opt = case.rho0(ag), case.rho_opt(ag)
    assert f.active[i] and not f.failed[i] and not f.relaxed[i]
    assert f.rho0[i] == pytest.approx(rho0, rel=1e-9, abs=1e-9)
    assert f.rho_opt[i] == pytest.approx(rho_opt, rel=1e-9, abs=1e-9)
    assert result.rho0_exact[i] >= f.rho0[i] - 1e-12  # smoothing only lowers robustness
    v = values_of(result, i)
    iv = intervals(ag.kind, ag.a, ag.b, ag.c, ag.d, float(f.rho0[i]), float(f.rho_opt[i]), v)
    for p in PARAMS:
        assert iv[p].contains(v[p]), f"agent {ag.ident}: {p} = {v[p]!r} not in {iv[p]!r}"
        lo, hi = f.lo[p][i], f.hi[p][i]
        assert lo == pytest.approx(iv[p].lo, rel=1e-9, abs=1e-12), (p, lo, iv[p])
        assert hi == pytest.approx(iv[p].hi, rel=1e-9, abs=1e-12) or hi == iv[p].hi == math.inf, (p, hi, iv[p])
        assert (bool(f.lo_closed[p][i]), bool(f.hi_closed[p][i])) == (iv[p].lo_closed, iv[p].hi_closed), p
        text = f.interval_text(p, i)
        if iv[p].lo_closed and iv[p].hi_closed and iv[p].lo == iv[p].hi:
            assert text == f"{{{iv[p].lo:.6g}}}", (p, text)  # t* of G[a,b]: the point {a}
        else:
            assert text == (("[" if iv[p].lo_closed else "(") + f"{f.lo[p][i]:.6g}, {f.hi[p][i]:.6g}"
                            + ("]" if iv[p].hi_closed else ")")), (p, text)
    # what the funnel must deliver (Sec. III-C and Remark remark:funneldesign)
    assert 0 < v["r"] < v["rho_max"] < rho_opt
    assert v["gamma_0"] >= v["gamma_inf"] > 0 and v["l"] >= 0
    assert v["rho_max"] - v["gamma_0"] < f.rho0[i] < v["rho_max"]  # eq. goalineq at t = 0
    lb = lambda t: v["rho_max"] - gamma(v, t)  # noqa: E731  worst robustness the funnel admits
    assert lb(v["t_star"]) >= v["r"] - 1e-9 * max(1.0, v["r"])
    horizon = ag.b + ag.d + 1
    t = np.union1d(np.linspace(0, horizon, 801), [ag.a, ag.b, ag.a + ag.c, ag.b + ag.c, ag.a + ag.d, ag.b + ag.d,
                                                   v["t_star"]])
    assert np.all(np.diff(lb(t)) >= -1e-12)  # gamma non-increasing
    assert stl_of_signal(ag.kind, ag.a, ag.b, ag.c, ag.d, t, lb(t)) >= v["r"] - 1e-9 * max(1.0, v["r"])
    if check_policy:  # the documented default policy (stlagc_cli.language.scenario.FunnelPolicy)
        ts = t_star_interval(ag.kind, ag.a, ag.b, ag.c, ag.d)
        assert v["t_star"] == pytest.approx(ts.lo + case.pol("t_star", 0.5) * (ts.hi - ts.lo), rel=1e-12)
        lo = max(0.0, rho0)
        assert v["rho_max"] == pytest.approx(lo + case.pol("rho_max", 0.9) * (rho_opt - lo), rel=1e-9)
        cap = v["rho_max"] if v["t_star"] > 0 else min(v["rho_max"], rho0)
        assert v["r"] == pytest.approx(case.pol("r", 0.3) * cap, rel=1e-9)
        if v["t_star"] > 0:
            headroom = v["rho_max"] - f.rho0[i]
            wide = max(2 * headroom, case.pol("gamma_0_min_width", 1.5) * (v["rho_max"] - v["r"]))
            if case.pol("policy", "bounded") == "fraction" or v["gamma_0"] == pytest.approx(wide, rel=1e-9):
                assert v["gamma_0"] == pytest.approx(wide, rel=1e-9)
            else:  # the bounded policy narrowed it, towards zero initial effort (2 headroom)
                event("bounded policy narrowed gamma_0")
                assert 2 * headroom * (1 - 1e-12) <= v["gamma_0"] < wide
                if alone(case, ag):  # its input is its own task's term alone: the bound is exact
                    sl = result.plan.layout.input_slices()[i]
                    # None when another agent failed (it still gets narrowed): its demand then
                    demand = result.inputs_at_start
                    if demand is None:
                        demand = demand_at_start(result.plan, result.funnels)
                    u0 = np.linalg.norm(demand[sl[0]:sl[1]])
                    assert u0 <= case.pol("max_initial_input", 50.0) * (1 + 1e-6), u0
        assert v["gamma_inf"] == pytest.approx(
            case.pol("gamma_inf", 0.9) * min(v["gamma_0"], v["rho_max"] - v["r"]), rel=1e-9)
        if not needs_no_decay(v):  # the policy takes the paper's l (the lower end)
            assert v["l"] == pytest.approx(l_paper(v), rel=1e-9)
            assert lb(v["t_star"]) == pytest.approx(v["r"], rel=1e-7)
    return v


def alone(case: Case, ag: AgentSpec) -> bool:
    """The agent's input reads only its own task: no relative literal, and no task reads it."""
    reads = any(lit.kind == "rel" for lit in ag.literals)
    read = any(lit.kind == "rel" and lit.other == ag.ident for other in case.agents for lit in other.literals)
    return not reads and not read


def small_headroom_expected(case: Case, result) -> bool:
    """``small-headroom`` (stlagc_cli.policy.initial_inputs): some valid funnel has
    ``rho_max - rho(x0) < 0.01 (rho_max - r)``."""
    f = result.funnels
    ok = f.active & ~f.failed
    v = f.values
    return bool((ok & (v["rho_max"] - f.rho0 < 0.01 * (v["rho_max"] - v["r"]))).any())


def bound_missed_expected(case: Case, result, why: dict) -> bool:
    """``initial-input-bound-missed`` (stlagc_cli.policy.initial_inputs): under the bounded policy, the
    input at t = 0+ of some agent (the controller at x0, whose input no failed funnel enters:
    neither its own task nor a task reading it fails) exceeds ``max_initial_input``."""
    if case.pol("policy", "bounded") != "bounded":
        return False
    demand = demand_at_start(result.plan, result.funnels)
    bound = case.pol("max_initial_input", 50.0)
    for ag in case.agents:
        readers = [other for other in case.agents
                   if other is ag or any(lit.kind == "rel" and lit.other == ag.ident for lit in other.literals)]
        if any(why[other.ident] for other in readers):
            continue
        sl = result.plan.layout.input_slices()[int(result.plan.layout.agent_index(np.array([ag.ident]))[0])]
        if np.linalg.norm(demand[sl[0]:sl[1]]) > bound * (1 + 1e-9):
            return True
    return False


def some_agent_starts_stationary(result, h: float = 1e-7) -> bool:
    """Whether the smooth robustness of some agent's task has a zero slope in the agent's own
    state at x0, by central differences (the warning ``flat-at-start`` says so exactly)."""
    from stlagc_cli.analysis import psi_robustness

    plan = result.plan
    smoothing = psi_robustness.Smoothing.of(plan.options)
    slices = plan.layout.agent_slices()
    for task in plan.tasks:
        for m, a in enumerate(task.agents):
            slope = []
            for c in range(*slices[a]):
                up, down = plan.x0.copy(), plan.x0.copy()
                up[c] += h
                down[c] -= h
                slope.append((psi_robustness.smooth(task, up, smoothing)[m] -
                              psi_robustness.smooth(task, down, smoothing)[m]) / (2 * h))
            if np.linalg.norm(slope) <= 1e-6:
                return True
    return False


def error_codes(result) -> list[str]:
    return [d.code for d in result.diagnostics if d.severity is Severity.ERROR]


# ---------------------------------------------------------------------- tests
@settings(max_examples=120, **SETTINGS)
@given(cases())
def test_random_tasks_synthesise_inside_the_papers_intervals(case):
    result = case.run()
    why = {ag.ident: infeasibility(case, ag) for ag in case.agents}
    expected_errors = {w for w in why.values() if w}
    assert set(error_codes(result)) == expected_errors, [d.message for d in result.diagnostics]
    warnings = {d.code for d in result.diagnostics if d.severity is not Severity.ERROR}
    if "flat-at-start" in warnings:  # e.g. two tied literals whose own-state slopes cancel exactly
        assert some_agent_starts_stationary(result)
    expected = ({"small-headroom"} if small_headroom_expected(case, result) else set()) | (
        {"initial-input-bound-missed"} if bound_missed_expected(case, result, why) else set())
    if "initial-input-bound-missed" in expected:
        event("the bound is missed")
    assert warnings - {"flat-at-start"} == expected
    assert result.theorem.label == "thm:main_dag"  # no couplings: the cluster graph has no edge
    for ag in case.agents:
        i = int(result.plan.layout.agent_index(np.array([ag.ident]))[0])
        event(f"{ag.kind} task, t* {'= 0' if case.t_star_default(ag) == 0 else '> 0'}, "
              f"{len(ag.literals)} literal(s): {why[ag.ident] or 'feasible'}")
        if why[ag.ident] is None:
            verify_agent(case, result, ag)
        elif why[ag.ident] == "empty-funnel-interval":
            assert result.funnels.failed[i]
    assert result.ok == (not expected_errors)


@st.composite
def override_cases(draw):
    case = draw(cases(n_max=2))
    case.policy = {}  # defaults: every task below is feasible by construction
    for ag in case.agents:
        if case.rho_opt(ag) <= 0:
            for lit in ag.literals:
                lit.radius += 3.0
        if case.t_star_default(ag) == 0 and case.rho0(ag) <= 0:
            ag.x0 = ag.literals[0].center + 0.1  # start inside: rho(x0) > 0 for a task due at t = 0
            ag.literals = [lit for lit in ag.literals if lit.kind == "target"]
            for lit in ag.literals:
                lit.radius = max(lit.radius, 2.0)
    target = draw(st.sampled_from(case.agents))
    return case, target


def modes(hi: float) -> list[str]:
    """Where an override may be put: inside, outside, on the lower end, on a finite upper end."""
    return ["inside", "outside", "lo"] + (["hi"] if math.isfinite(hi) else [])


def pick(lo, hi, lo_closed, hi_closed, mode, frac):
    """A value and whether eqs. funnelpara1-funnelpara2 accept it."""
    span = (hi - lo) if math.isfinite(hi) else max(1.0, abs(lo))
    if mode == "inside":
        return (lo if lo == hi else lo + frac * span), True
    if mode == "outside":
        return (hi + frac * span + 0.1) if math.isfinite(hi) and frac > 0.5 else (lo - frac * span - 0.1), False
    if mode == "lo":
        return lo, lo_closed
    assert mode == "hi" and math.isfinite(hi), (mode, hi)
    return hi, hi_closed


def test_an_l_inside_the_capped_funnels_interval_is_accepted(tmp_path):
    """Found by the property test below: under the bounded policy the second pass narrows
    gamma_0 (the input at t = 0+ is too large), which lowers l's interval; an l override in
    the final interval was judged against the first pass's and refused."""
    text = textwrap.dedent("""\
        scenario: {name: capped}
        options: {soft_min: 2.0, smoothing: 0.1}
        agents:
          - name: a
            ids: 1..1
            state: {x: 1}
            dynamics: {model: single_integrator}
            initial: [{for: 1, x: 0.1}]
            task: "F[0.0, 0.5] (norm(x[1] - 0.0) <= 0.6)"
        """)
    (tmp_path / "base.yaml").write_text(text, encoding="utf-8")
    base = check(tmp_path / "base.yaml")
    f = base.funnels
    lo = float(f.lo["l"][0])
    width = 1.5 * (f.values["rho_max"][0] - f.values["r"][0])  # the first pass's gamma_0 (gamma_0_min_width)
    assert f.values["gamma_0"][0] < width  # capped by the second pass: the case of the bug
    value = lo * 1.1
    (tmp_path / "l.yaml").write_text(text + f"    funnel: {{l: {value!r}}}\n", encoding="utf-8")
    result = check(tmp_path / "l.yaml")
    assert "override-out-of-interval" not in error_codes(result), [d.message for d in result.diagnostics]
    assert result.funnels.values["l"][0] == value
    for p in PARAMS[:-1]:
        assert result.funnels.values[p][0] == f.values[p][0], p


def test_another_agents_error_does_not_withhold_the_cap(tmp_path):
    """Agent 1's empty rho_max interval is its own error; agent 2, the capped case above,
    still gets the bounded policy's second pass, so its l is not refused as well."""
    (tmp_path / "two.yaml").write_text(textwrap.dedent("""\
        scenario: {name: two}
        options: {soft_min: 2.0, smoothing: 0.1}
        agents:
          - name: a
            ids: 1..2
            state: {x: 1}
            dynamics: {model: single_integrator}
            initial: [{for: 1, x: 0.0}, {for: 2, x: 0.1}]
            task: "F[0.0, 0.5] (norm(x[i] - 0.0) <= 0.6)"
            funnel: [{for: 2, l: 6.276506637631326}]
        """), encoding="utf-8")
    result = check(tmp_path / "two.yaml")
    errors = [d for d in result.diagnostics if d.severity == Severity.ERROR]
    assert [d.code for d in errors] == ["empty-funnel-interval"], [d.message for d in errors]
    assert "agent 1" in errors[0].message
    assert result.funnels.values["l"][1] == 6.276506637631326 and not result.funnels.failed[1]


@pytest.mark.parametrize("name", PARAMS)
@settings(max_examples=25, **SETTINGS)
@given(data=st.data())
def test_overrides_inside_accepted_outside_rejected(name, data):
    case, target = data.draw(override_cases())
    base = case.run()
    assert base.ok, [d.message for d in base.diagnostics]
    i = int(base.plan.layout.agent_index(np.array([target.ident]))[0])
    f = base.funnels
    lo, hi = float(f.lo[name][i]), float(f.hi[name][i])
    # drawn once the interval is known, so that no example is thrown away (an infinite
    # upper end has no value to put there)
    mode = data.draw(st.sampled_from(modes(hi)), label="mode")
    frac = data.draw(st.integers(1, 9), label="frac") / 10
    value, accepted = pick(lo, hi, bool(f.lo_closed[name][i]), bool(f.hi_closed[name][i]), mode, frac)
    event(f"{name} {mode}: {'accept' if accepted else 'reject'}")
    result = case.run([(target.ident, name, value)])
    codes = error_codes(result)
    if not accepted:
        assert "override-out-of-interval" in codes
        d = next(d for d in result.diagnostics if d.code == "override-out-of-interval")
        assert f"override {name} =" in d.message and f"agent {target.ident}" in d.message
        assert result.funnels.failed[i] and not result.ok
    else:
        assert "override-out-of-interval" not in codes, [d.message for d in result.diagnostics]
        got = values_of(result, i)
        assert got[name] == value  # taken as given
        for p in PARAMS[:PARAMS.index(name)]:  # parameters fixed before it are unchanged
            assert got[p] == values_of(base, i)[p]
        why = infeasibility(case, target, got)
        event(f"accepted {name}: {why or 'feasible'}")
        if why is not None:  # a later interval is empty given this value: said so, not ignored
            assert codes == [why] and result.funnels.failed[i]
        else:
            assert result.ok, [d.message for d in result.diagnostics]
            verify_agent(case, result, target, check_policy=False)
            for ag in case.agents:  # other agents are untouched
                if ag is not target:
                    j = int(result.plan.layout.agent_index(np.array([ag.ident]))[0])
                    assert values_of(result, j) == values_of(base, j)


def test_open_and_closed_ends_by_hand(tmp_path):
    """One scenario, every end of every interval: the brackets of eqs. funnelpara1-funnelpara2."""
    # agent 1: G[0,4] from inside (t* = 0); agent 2: F[2,6] from outside (t* > 0)
    case = Case(2, 10.0, 0.0, {}, [
        AgentSpec(1, "G", 0, 4, 0, 0, [Literal("target", 2.0, center=np.array([0.0, 0.0]))], np.array([1.0, 0.0])),
        AgentSpec(2, "F", 2, 6, 0, 0, [Literal("target", 1.0, center=np.array([3.0, 4.0]))], np.array([0.0, 0.0])),
    ])
    base = case.run()
    assert base.ok
    v1, v2 = values_of(base, 0), values_of(base, 1)
    rho01, rho02 = 1.0, 1.0 - 5.0
    # t* = a exactly for G; any other value is rejected
    assert "override-out-of-interval" not in error_codes(case.run([(1, "t_star", 0.0)]))
    (d,) = [d for d in case.run([(1, "t_star", 0.5)]).diagnostics if d.code == "override-out-of-interval"]
    assert d.message.endswith("lies outside its interval {0}"), d.message  # the point {a}, as in eq. funnelpara1
    # t* in [a, b] for F: both ends closed
    for t in (2.0, 6.0):
        assert case.run([(2, "t_star", t)]).ok
    for t in (1.999, 6.001):
        assert "override-out-of-interval" in error_codes(case.run([(2, "t_star", t)]))
    # rho_max in (max(0, rho0), rho_opt): both ends open
    for rm in (rho01, 2.0):
        assert "override-out-of-interval" in error_codes(case.run([(1, "rho_max", rm)]))
    for rm in (0.0, 1.0):
        assert "override-out-of-interval" in error_codes(case.run([(2, "rho_max", rm)]))
    assert case.run([(2, "rho_max", 1e-3)]).ok
    # r in (0, rho_max)
    assert "override-out-of-interval" in error_codes(case.run([(2, "r", 0.0)]))
    assert "override-out-of-interval" in error_codes(case.run([(2, "r", v2["rho_max"])]))
    # gamma_0 at t* = 0: (rho_max - rho0, rho_max - r]
    assert "override-out-of-interval" in error_codes(case.run([(1, "gamma_0", v1["rho_max"] - rho01)]))
    assert case.run([(1, "gamma_0", v1["rho_max"] - v1["r"])]).ok
    assert "override-out-of-interval" in error_codes(case.run([(1, "gamma_0", v1["rho_max"] - v1["r"] + 1e-6)]))
    # gamma_0 for t* > 0: (rho_max - rho0, inf)
    assert "override-out-of-interval" in error_codes(case.run([(2, "gamma_0", v2["rho_max"] - rho02)]))
    assert case.run([(2, "gamma_0", 1e6)]).ok
    # gamma_inf in (0, min(gamma_0, rho_max - r)]
    assert "override-out-of-interval" in error_codes(case.run([(2, "gamma_inf", 0.0)]))
    assert "override-out-of-interval" in error_codes(case.run([(1, "gamma_inf", v1["gamma_0"] * 1.001)]))
    assert case.run([(1, "gamma_inf", v1["gamma_0"])]).ok  # t* = 0: gamma_0 <= rho_max - r, no decay needed
    # ... but gamma_inf = rho_max - r with gamma_0 above it makes l infinite: reported, not accepted silently
    r = case.run([(2, "gamma_inf", v2["rho_max"] - v2["r"])])
    assert error_codes(r) == ["empty-funnel-interval"] and "infinite" in r.diagnostics[0].message
    # l in [l_paper, inf) for agent 2, [0, inf) for agent 1
    assert case.run([(2, "l", l_paper(v2))]).ok
    assert "override-out-of-interval" in error_codes(case.run([(2, "l", l_paper(v2) * 0.99)]))
    assert case.run([(1, "l", 0.0)]).ok
    assert "override-out-of-interval" in error_codes(case.run([(1, "l", -0.01)]))


def test_task_due_at_time_zero_from_outside_is_rejected():
    case = Case(1, 10.0, 0.0, {}, [
        AgentSpec(1, "G", 0, 4, 0, 0, [Literal("target", 1.0, center=np.array([0.0]))], np.array([3.0]))])
    r = case.run()
    assert error_codes(r) == ["empty-funnel-interval"]
    assert "t* = 0" in r.diagnostics[0].message and "rho(x0)" in r.diagnostics[0].message
    # ... while the same target as F[0,4] is fine: t* moves to the middle of [0, 4]
    case.agents[0].kind = "F"
    assert case.run().ok


def test_gamma_inf_at_rho_max_minus_r_is_never_a_finite_l():
    """Regression: with gamma_0 > rho_max - r, gamma_inf = rho_max - r (the closed end of its
    interval) makes the l of eq. funnelpara2 infinite; r + gamma_inf - rho_max used to round
    to ~1e-17 here and the tool accepted l = 146.7 (a funnel closing in ~0.01 s)."""
    case = Case(1, 10.0, 0.0, {}, [
        AgentSpec(1, "F", 0, 0.5, 0, 0, [Literal("target", 0.2, center=np.array([0.0]))], np.array([0.2]))])
    base = case.run()
    v = values_of(base, 0)
    assert v["rho_max"] == pytest.approx(0.18) and v["r"] == pytest.approx(0.054)
    cap = float(base.funnels.hi["gamma_inf"][0])
    assert cap == v["rho_max"] - v["r"]
    for value in (cap, 0.126):
        r = case.run([(1, "gamma_inf", value)])
        assert error_codes(r) == ["empty-funnel-interval"], values_of(r, 0)
        assert "infinite" in r.diagnostics[0].message and r.funnels.failed[0]
    # just below the cap, l is large but finite and the funnel reaches r exactly at t*
    r = case.run([(1, "gamma_inf", cap * (1 - 1e-6))])
    assert r.ok
    got = values_of(r, 0)
    assert math.isfinite(got["l"]) and got["l"] == pytest.approx(l_paper(got), rel=1e-9)


# ---------------------------------------------------------------------- each equation by name
def test_each_interval_function_by_hand():
    """Known answers of the per-equation functions (three agents: G, F, F G)."""
    from stlagc_cli.analysis import synthesis as syn
    from stlagc_cli.compiler.plan import F_KIND, FG_KIND, G_KIND

    kind = np.array([G_KIND, F_KIND, FG_KIND])
    a, b, c = np.array([1.0, 2.0, 5.0]), np.array([4.0, 6.0, 10.0]), np.array([0.0, 0.0, 10.0])
    iv = syn.t_star_interval(kind, a, b, c)  # eq. funnelpara1: {a}, [a, b], [a+c, b+c]
    np.testing.assert_array_equal(iv.lo, [1.0, 2.0, 15.0])
    np.testing.assert_array_equal(iv.hi, [1.0, 6.0, 20.0])
    assert iv.lo_closed.all() and iv.hi_closed.all()
    assert [syn.format_interval(*(getattr(iv, f)[k] for f in ("lo", "hi", "lo_closed", "hi_closed")))
            for k in range(3)] == ["{1}", "[2, 6]", "[15, 20]"]
    rho0, rho_opt = np.array([-1.0, 0.5, 2.0]), np.array([1.0, 1.0, 2.0])
    np.testing.assert_array_equal(syn.rho_max_is_empty(rho0, rho_opt), [False, False, True])
    iv = syn.rho_max_interval(rho0, rho_opt, relaxed=np.array([False, False, True]))  # eq. para:rhomax
    np.testing.assert_array_equal(iv.lo, [0.0, 0.5, 2.0])
    np.testing.assert_array_equal(iv.hi, [1.0, 1.0, np.inf])
    assert not iv.lo_closed.any() and not iv.hi_closed.any()
    rho_max, r = np.array([0.8, 0.9, 2.1]), np.array([0.2, 0.3, 0.5])
    np.testing.assert_array_equal(syn.r_interval(rho_max, rho_opt, np.array([False, False, True])).hi, [0.8, 0.9, 2.0])
    iv = syn.gamma_0_interval(rho0, rho_max, r, due_at_zero=np.array([True, False, False]))
    np.testing.assert_array_equal(iv.lo, rho_max - rho0)
    np.testing.assert_array_equal(iv.hi, [0.8 - 0.2, np.inf, np.inf])
    np.testing.assert_array_equal(iv.hi_closed, [True, False, False])
    gamma_0 = np.array([0.6, 1.2, 3.0])
    iv = syn.gamma_inf_interval(gamma_0, rho_max, r)
    np.testing.assert_array_equal(iv.hi, np.minimum(gamma_0, rho_max - r))
    assert not iv.lo_closed.any() and iv.hi_closed.all()
    # eq. funnelpara2: agent 0 needs no decay (rho_max - gamma_0 = 0.2 >= r); agent 1 does, and
    # its l makes rho_max - gamma(t*) = r; agent 2 has gamma_inf = rho_max - r: l infinite
    t_star, gamma_inf = np.array([1.0, 4.0, 15.0]), np.array([0.3, 0.5, 1.6])
    np.testing.assert_array_equal(syn.needs_decay(rho_max, gamma_0, r), [False, True, True])
    iv = syn.l_interval(t_star, rho_max, r, gamma_0, gamma_inf)
    assert iv.lo[0] == 0.0 and iv.lo[2] == np.inf and np.all(iv.hi == np.inf)
    gamma_at_t_star = (gamma_0[1] - gamma_inf[1]) * np.exp(-iv.lo[1] * t_star[1]) + gamma_inf[1]
    assert rho_max[1] - gamma_at_t_star == pytest.approx(r[1], rel=1e-12)
    assert iv.lo_closed.all() and not iv.hi_closed.any()


def test_interval_contains_honours_open_and_closed_ends():
    from stlagc_cli.analysis.synthesis import ParameterInterval

    iv = ParameterInterval.of(np.array([0.0, 0.0]), 1.0, np.array([True, False]), np.array([False, True]))
    assert iv.contains(np.array([0.0, 0.0])).tolist() == [True, False]  # [0, 1) vs (0, 1]
    assert iv.contains(np.array([1.0, 1.0])).tolist() == [False, True]
    assert iv.contains(np.array([np.nan, np.inf])).tolist() == [False, False]

