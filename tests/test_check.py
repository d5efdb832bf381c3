"""Known answers for ``stlagc check``: graphs, clusters, theorem, rho_opt and funnel parameters.

Every expected number is derived here by hand from the paper (``\\label{eg2}``, Sec. V-A,
Sec. V-B, eqs. ``funnelpara1``-``funnelpara2``, the soft-min of Sec. II-A), never read back
from the library.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.funnel_reference import PARAMS, intervals, l_paper, needs_no_decay, softmin, t_star_interval
from stlagc_cli.analysis import predicates
from stlagc_cli.diagnostics import Severity, StlagcError
from stlagc_cli.pipeline import check

SPECS = Path(__file__).resolve().parent.parent / "specs"
EXAMPLE1, ROBOTS, ROOMS = SPECS / "example1.yaml", SPECS / "robots.yaml", SPECS / "rooms.yaml"

# documented default policy (stlagc_cli.language.scenario.FunnelPolicy) and options
POLICY = dict(t_star=0.5, rho_max=0.9, r=0.3, gamma_inf=0.9, gamma_0_min_width=1.5)
ETA = 10.0  # default soft-min sharpness; robots.yaml also sets 10


@pytest.fixture(scope="module")
def example1():
    return check(EXAMPLE1)


@pytest.fixture(scope="module")
def robots():
    return check(ROBOTS)


@pytest.fixture(scope="module")
def rooms10():
    return check(ROOMS, {"N": 10})


# ----------------------------------------------------------------------------- helpers
def ids_of(result, agents) -> list[int]:
    return [int(x) for x in result.plan.layout.agent_ids()[np.asarray(agents, int)]]


def edge_set(result, edges) -> set[tuple[int, int]]:
    ids = result.plan.layout.agent_ids()
    return {(int(ids[i]), int(ids[j])) for i, j in np.asarray(edges).reshape(-1, 2)}


def undirected(pairs) -> set[frozenset]:
    return {frozenset(p) for p in pairs}


def clusters(result) -> list[set[int]]:
    return sorted((set(ids_of(result, c)) for c in result.graphs.clusters()), key=min)


def codes(result, severity=None) -> list[str]:
    return [d.code for d in result.diagnostics if severity is None or d.severity is severity]


def agent(result, ident: int) -> int:
    return int(result.plan.layout.agent_index(np.array([ident]))[0])


def condition(result, code):
    (row,) = [c for c in result.conditions if c.code == code]
    return row


def expected_funnel(kind, a, b, c, d, rho0, rho_opt, relax=None):
    """The documented default policy applied to the paper's intervals, computed from scratch."""
    v = {}
    ts = t_star_interval(kind, a, b, c, d)
    v["t_star"] = ts.lo + POLICY["t_star"] * (ts.hi - ts.lo)
    relaxed = relax is not None and rho0 >= rho_opt
    if relaxed:
        v["rho_max"] = rho_opt + relax
        cap = rho_opt
    else:
        lo = max(0.0, rho0)
        v["rho_max"] = lo + POLICY["rho_max"] * (rho_opt - lo)
        cap = v["rho_max"]
    v["r"] = POLICY["r"] * (min(cap, max(rho0, 0.0)) if v["t_star"] == 0 else cap)
    if v["t_star"] > 0:  # rho(x0) in the middle of the funnel, at least 1.5 (rho_max - r) wide
        v["gamma_0"] = max(2 * (v["rho_max"] - rho0), POLICY["gamma_0_min_width"] * (v["rho_max"] - v["r"]))
    else:  # the widest admissible funnel: (rho_max - rho0, rho_max - r]
        v["gamma_0"] = v["rho_max"] - v["r"]
    v["gamma_inf"] = POLICY["gamma_inf"] * min(v["gamma_0"], v["rho_max"] - v["r"])
    v["l"] = None if needs_no_decay(v) else l_paper(v)
    return v, intervals(kind, a, b, c, d, rho0, rho_opt, v, relaxed=relaxed), relaxed


def assert_funnel(result, ident, kind, a, b, c, d, rho0, rho_opt, relax=None):
    f = result.funnels
    i = agent(result, ident)
    assert f.active[i] and not f.failed[i]
    assert f.rho0[i] == pytest.approx(rho0, rel=1e-9, abs=1e-12)
    assert f.rho_opt[i] == pytest.approx(rho_opt, rel=1e-9, abs=1e-12)
    v, iv, relaxed = expected_funnel(kind, a, b, c, d, rho0, rho_opt, relax)
    assert bool(f.relaxed[i]) == relaxed
    for p in PARAMS:
        got = float(f.values[p][i])
        assert iv[p].contains(got), f"agent {ident}: {p} = {got} outside the paper's interval {iv[p]}"
        assert f.lo[p][i] == pytest.approx(iv[p].lo, rel=1e-9, abs=1e-12), p
        assert f.hi[p][i] == pytest.approx(iv[p].hi, rel=1e-9, abs=1e-12) or f.hi[p][i] == iv[p].hi == math.inf, p
        assert bool(f.lo_closed[p][i]) == iv[p].lo_closed, p
        assert bool(f.hi_closed[p][i]) == iv[p].hi_closed, p
        if v[p] is not None:
            assert got == pytest.approx(v[p], rel=1e-9), f"agent {ident}: {p}"
    # the guarantee of Remark remark:funneldesign: rho_max - gamma(t*) >= r
    g = lambda t: (f.values["gamma_0"][i] - f.values["gamma_inf"][i]) * math.exp(-f.values["l"][i] * t) \
        + f.values["gamma_inf"][i]  # noqa: E731
    assert f.values["rho_max"][i] - g(f.values["t_star"][i]) >= f.values["r"][i] * (1 - 1e-9)
    assert f.values["rho_max"][i] - g(0.0) < rho0 < f.values["rho_max"][i]
    return v


def write(tmp_path, text: str, name="s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# ----------------------------------------------------------------------------- Example eg2
def test_example1_graphs_match_example_eg2(example1):
    r = example1
    assert r.ok
    assert ids_of(r, range(3)) == [1, 2, 3]
    # phi_1 = G[0,10](||x_1 - x_2|| <= 3) reads agent 2; phi_2, phi_3 are non-collaborative
    assert edge_set(r, r.graphs.task) == {(1, 2)}
    assert undirected(edge_set(r, r.graphs.communication)) == undirected({(1, 2)})
    # the spec's (declared) coupling: agent 2's state enters h_3 (edge j -> i = 2 -> 3)
    assert edge_set(r, r.graphs.coupling) == {(2, 3)}
    assert clusters(r) == [{1, 2}, {3}]
    assert r.graphs.task_acyclic
    assert r.graphs.cluster_edges.tolist() == [[0, 1]]  # I_1 -> I_2
    assert not r.graphs.cluster_graph_cyclic
    assert r.theorem.label == "thm:main_dag" and r.theorem.satisfaction == "weak"
    assert condition(r, "cluster-graph").status == "ok"
    assert condition(r, "missing-link").status == "ok"
    assert condition(r, "coupling-in-cluster").status == "ok"
    # phi_1 is relative (shift-invariant): Assumption assmprho1 (ii) fails and must be said
    assert codes(r, Severity.WARNING) == ["ill-posed"]
    assert "agent 1" in [d for d in r.diagnostics if d.code == "ill-posed"][0].message


def test_example1_rho_opt_closed_form(example1):
    # rho_opt = sup (c - ||.||) = c for each single-literal task
    expected = {1: 3.0, 2: 5.0, 3: 10.0}
    for t, an in zip(example1.plan.tasks, example1.analyses):
        (ident,) = t.ids.tolist()
        assert an.rho_opt_method == "closed form"
        assert an.rho_opt_exact.tolist() == pytest.approx([expected[ident]], abs=1e-12)
        assert an.rho_opt_smooth.tolist() == pytest.approx([expected[ident]], abs=1e-12)


def test_example1_funnels_by_hand(example1):
    x1, x2 = np.array([40.0, 10.0]), np.array([41.0, 11.0])
    # agent 1: G[0,10], t* = 0 -> gamma_0 in (rho_max - rho0, rho_max - r]
    v1 = assert_funnel(example1, 1, "G", 0, 10, 0, 0, 3 - np.linalg.norm(x1 - x2), 3.0)
    assert v1["t_star"] == 0.0
    # agent 2: F[5,10] from outside its target (rho0 = 5 - 9 sqrt 2 < 0): t* in [5, 10], l from eq. funnelpara2
    v2 = assert_funnel(example1, 2, "F", 5, 10, 0, 0, 5 - np.linalg.norm(x2 - [50, 20]), 5.0)
    assert v2["rho_max"] == pytest.approx(4.5) and v2["t_star"] == 7.5
    assert example1.funnels.values["l"][1] == pytest.approx(v2["l"], rel=1e-12)
    # agent 3: G[0,10], starts inside ||x3 - [20,80]|| = sqrt(20) <= 10
    assert_funnel(example1, 3, "G", 0, 10, 0, 0, 10 - math.sqrt(20), 10.0)


# ----------------------------------------------------------------------------- robots, Sec. V-B
def test_robots_graphs_match_section_vb(robots):
    r = robots
    assert r.ok
    # phi_1 reads 2, 3; phi_2 reads 3; phi_3, phi_4 own states only; phi_5 reads 4
    assert edge_set(r, r.graphs.task) == {(1, 2), (1, 3), (2, 3), (5, 4)}
    # N_2^a = {4}, N_3^a = {4, 5}, N_4^a = {2, 3}, N_5^a = {3}; an edge j -> i for j in N_i^a
    neighbours = {2: [4], 3: [4, 5], 4: [2, 3], 5: [3]}
    assert edge_set(r, r.graphs.coupling) == {(j, i) for i, js in neighbours.items() for j in js}
    assert clusters(r) == [{1, 2, 3}, {4, 5}]
    assert {tuple(e) for e in r.graphs.cluster_edges.tolist()} == {(0, 1), (1, 0)}
    assert r.graphs.cluster_graph_cyclic and r.graphs.task_acyclic
    assert r.theorem.label == "thm:main" and r.theorem.satisfaction == "uniform strong"
    assert undirected(edge_set(r, r.graphs.communication)) == undirected({(1, 2), (1, 3), (2, 3), (4, 5)})
    assert condition(r, "coupling-in-cluster").status == "ok"
    assert condition(r, "singular-input").status == "ok"


def test_robots_rho_opt_soft_min(robots):
    # phi_1: two literals with optimum 1 each, reached together -> soft-min(1, 1) = 1 - ln 2 / eta
    # phi_2: min(1, 7.5); phi_3: min(0.1, 7.5); phi_4: min(0.1, 7.5); phi_5: 1
    lits = {1: [1.0, 1.0], 2: [1.0, 7.5], 3: [0.1, 7.5], 4: [0.1, 7.5], 5: [1.0]}
    for t, an in zip(robots.plan.tasks, robots.analyses):
        (ident,) = t.ids.tolist()
        assert an.rho_opt_method == "closed form"
        assert an.rho_opt_exact[0] == pytest.approx(min(lits[ident]), abs=1e-12)
        assert an.rho_opt_smooth[0] == pytest.approx(softmin(lits[ident], ETA), rel=1e-12)
    assert robots.analyses[0].rho_opt_smooth[0] == pytest.approx(1 - math.log(2) / 10, rel=1e-12)


def test_robots_funnels_by_hand(robots):
    p = {1: np.array([2.0, 2.0]), 2: np.array([4.0, 0.0]), 3: np.array([6.0, 2.0]), 4: np.array([8.0, 0.0]),
         5: np.array([10.0, 2.0])}
    th = {1: -math.pi / 4, 2: 0.0, 3: math.pi / 4, 4: 0.0, 5: -math.pi / 4}
    deg = 180 / math.pi
    rho0 = {
        1: softmin([1 - np.linalg.norm(p[1] - p[2]), 1 - np.linalg.norm(p[1] - p[3])], ETA),
        2: softmin([1 - np.linalg.norm(p[2] - p[3]), 7.5 - abs(deg * th[2] - deg * th[3])], ETA),
        3: softmin([0.1 - np.linalg.norm(p[3] - [14, 7]), 7.5 - abs(deg * th[3])], ETA),
        4: softmin([0.1 - np.linalg.norm(p[4] - [14, 7.5]), 7.5 - abs(deg * th[4])], ETA),
        5: 1 - np.linalg.norm(p[5] - p[4]),
    }
    rho_opt = {1: softmin([1, 1], ETA), 2: softmin([1, 7.5], ETA), 3: softmin([0.1, 7.5], ETA),
               4: softmin([0.1, 7.5], ETA), 5: 1.0}
    for ident in range(1, 6):
        # F[0,40] G[0,20]: t* in [0 + 0, 40 + 0]
        v = assert_funnel(robots, ident, "FG", 0, 40, 0, 20, rho0[ident], rho_opt[ident])
        assert v["t_star"] == 20.0
        assert robots.rho0_exact[agent(robots, ident)] >= robots.funnels.rho0[agent(robots, ident)] - 1e-12


# ----------------------------------------------------------------------------- rooms, Sec. V-A
def room_structure(N: int):
    """Task dependencies, couplings and links of Sec. V-A for N rooms (ids 1..N, ring)."""
    wrap = lambda k: (k - 1) % N + 1  # noqa: E731
    task = {(1, N - 1), (1, 3), (2, N), (2, 4)} | {(i, i + 2) for i in range(3, N - 1)}
    coupling = {(wrap(i - 1), i) for i in range(1, N + 1)} | {(wrap(i + 1), i) for i in range(1, N + 1)}
    links = undirected({(i, wrap(i + 2)) for i in range(1, N + 1)})
    return task, coupling, links


@pytest.mark.parametrize("N", [10, 12, 40])
def test_rooms_graphs_ring_even_n(N):
    r = check(ROOMS, {"N": N})
    task, coupling, links = room_structure(N)
    assert r.plan.layout.n_agents == N
    assert edge_set(r, r.graphs.task) == task
    assert edge_set(r, r.graphs.coupling) == coupling  # T_0 = T_N and T_{N+1} = T_1
    assert (1, N) in coupling and (N, 1) in coupling
    assert undirected(edge_set(r, r.graphs.communication)) == links
    assert clusters(r) == [set(range(1, N + 1, 2)), set(range(2, N + 1, 2))]
    assert {tuple(e) for e in r.graphs.cluster_edges.tolist()} == {(0, 1), (1, 0)}
    assert r.graphs.cluster_graph_cyclic and r.theorem.label == "thm:main"
    assert r.ok
    assert condition(r, "coupling-in-cluster").status == "ok"


def test_rooms_odd_n_merges_the_clusters_and_is_rejected():
    # With N odd, phi_1 reads T_{N-1} (even) and room N-2 (odd) reads T_N: the odd/even
    # split of Sec. V-A disappears, one cluster holds all rooms, the ring couplings run
    # inside it and no theorem of the paper applies.
    N = 11
    r = check(ROOMS, {"N": N})
    task, coupling, links = room_structure(N)
    assert edge_set(r, r.graphs.task) == task
    assert edge_set(r, r.graphs.coupling) == coupling
    assert clusters(r) == [set(range(1, N + 1))]
    assert not r.ok
    assert set(codes(r, Severity.ERROR)) == {"coupling-in-cluster"}
    assert condition(r, "coupling-in-cluster").status == "violated"
    assert f"{2 * N} couplings inside clusters" in condition(r, "coupling-in-cluster").details
    assert r.theorem.label is None


def test_rooms_relaxation_warning_is_present_and_counted(rooms10):
    r = rooms10
    N = 10
    relaxed_ids = ids_of(r, np.flatnonzero(r.funnels.relaxed))
    assert relaxed_ids == list(range(3, N - 1))  # phi_i, i = 3..N-2: rho(x0) = rho_opt
    warn = [d for d in r.diagnostics if d.code == "funnel-relaxed"]
    assert len(warn) == 1 and warn[0].severity is Severity.WARNING
    assert warn[0].message.startswith(f"{N - 4} agent(s) of this task rule")
    assert "outside the hypotheses of Theorem theorem" in warn[0].message
    assert condition(r, "funnel-relaxed").status == "relaxed"
    assert f"{N - 4} agents" in condition(r, "funnel-relaxed").details
    assert f"{N - 4} relaxed funnels" in r.theorem.text
    assert r.ok  # a warning, not an error: the scenario opted in


def test_rooms_rho_opt_closed_form(rooms10):
    delta = 0.05  # options.smoothing of rooms.yaml
    tasks = {t.text: (t, an) for t, an in zip(rooms10.plan.tasks, rooms10.analyses)}
    # |T[i] - T[i+2]| <= 2 -> rho_opt = 2 exactly, 2 - delta smoothed (sqrt(0 + delta^2))
    t, an = tasks["F[0,5] G[10,20] (|T[i] - T[i+2]| <= 2)"]
    assert an.rho_opt_method == "closed form"
    assert np.allclose(an.rho_opt_exact, 2.0, atol=1e-12) and np.allclose(an.rho_opt_smooth, 2 - delta, atol=1e-12)
    # phi_1: all three atoms vanish at T_1 = T_3 = T_{N-1} = 23 -> min(2, 2, 0.5), soft-min of the smoothed ones
    t, an = next(v for k, v in tasks.items() if "- 23| <= 0.5" in k and "T[3]" in k)
    assert an.rho_opt_exact[0] == pytest.approx(0.5, abs=1e-12)
    assert an.rho_opt_smooth[0] == pytest.approx(softmin([2 - delta, 2 - delta, 0.5 - delta], ETA), rel=1e-12)


def test_rooms_funnels_by_hand(rooms10):
    N, delta = 10, 0.05
    T = {1: 20.0, 2: 25.5, **{i: 21.0 for i in range(3, N + 1, 2)}, **{i: 27.0 for i in range(4, N + 1, 2)}}
    sa = lambda s: math.sqrt(s * s + delta * delta)  # noqa: E731
    # phi_1 = F[0,5] G[10,20] ...: t* in [0 + 10, 5 + 10]
    rho0 = softmin([2 - sa(T[1] - T[N - 1]), 2 - sa(T[1] - T[3]), 0.5 - sa(T[1] - 23)], ETA)
    rho_opt = softmin([2 - delta, 2 - delta, 0.5 - delta], ETA)
    v = assert_funnel(rooms10, 1, "FG", 0, 5, 10, 20, rho0, rho_opt)
    assert v["t_star"] == 12.5
    # phi_2
    rho0 = softmin([2 - sa(T[2] - T[N]), 2 - sa(T[2] - T[4]), 0.5 - sa(T[2] - 29)], ETA)
    assert_funnel(rooms10, 2, "FG", 0, 5, 10, 20, rho0, rho_opt)
    # phi_5 = F[0,5] G[10,20] (|T_5 - T_7| <= 2): rho(x0) = 2 - delta = rho_opt -> relaxed, rho_max = rho_opt + 0.05
    v = assert_funnel(rooms10, 5, "FG", 0, 5, 10, 20, 2 - delta, 2 - delta, relax=0.05)
    assert v["rho_max"] == pytest.approx(2.0)
    # phi_{N-1} = F[0,25] (|T_{N-1} - 23| <= 0.5), phi_N = F[0,25] (|T_N - 29| <= 0.5)
    assert_funnel(rooms10, N - 1, "F", 0, 25, 0, 0, 0.5 - sa(T[N - 1] - 23), 0.5 - delta)
    assert_funnel(rooms10, N, "F", 0, 25, 0, 0, 0.5 - sa(T[N] - 29), 0.5 - delta)


def test_rooms_without_smoothing_rho0_equals_rho_opt_exactly(tmp_path):
    # The pitfall of DESIGN.md in the paper's own numbers: rho(x0) = 2 = rho_opt for phi_i.
    text = ROOMS.read_text().replace("smoothing: 0.05", "smoothing: 0.0")
    r = check(write(tmp_path, text), {"N": 10})
    i = agent(r, 4)
    assert r.funnels.rho0[i] == 2.0 and r.funnels.rho_opt[i] == 2.0
    assert r.funnels.relaxed[i] and r.funnels.values["rho_max"][i] == pytest.approx(2.05)
    assert int(r.funnels.relaxed.sum()) == 6


def test_rooms_without_relaxation_reports_the_empty_interval(tmp_path):
    text = ROOMS.read_text().replace("funnel: {relax_rho_max: 0.05}", "funnel: {}")
    assert text != ROOMS.read_text()
    r = check(write(tmp_path, text), {"N": 10})
    assert not r.ok
    errs = [d for d in r.diagnostics if d.severity is Severity.ERROR]
    assert [d.code for d in errs] == ["empty-funnel-interval"]  # one diagnostic per task rule
    msg = errs[0].message
    assert "agent 3" in msg and "equals rho_opt" in msg and "(6 of 6 agents of this task rule)" in msg
    assert "relax_rho_max" in errs[0].hint
    assert ids_of(r, np.flatnonzero(r.funnels.failed)) == list(range(3, 9))
    assert condition(r, "funnel-relaxed").status == "violated"


@pytest.mark.parametrize("N", [1000, 2000])
def test_rooms_large_n_is_compiled_once_per_template(N, monkeypatch):
    made = []
    real = predicates.MemberProblem.__init__

    def counting(self, group, m):
        made.append((group.text, m))
        real(self, group, m)

    monkeypatch.setattr(predicates.MemberProblem, "__init__", counting)
    r = check(ROOMS, {"N": N})
    assert r.plan.layout.n_agents == N
    assert len(r.plan.tasks) == 5  # one lowered group per task rule, whatever N
    assert sorted(t.size for t in r.plan.tasks) == [1, 1, 1, 1, N - 4]
    assert len(made) == 5  # one rho_opt problem per template, not per room
    assert all(len(predicates.member_classes(t)[0]) == 1 for t in r.plan.tasks)
    assert r.graphs.n_clusters == 2 and sorted(len(c) for c in r.graphs.clusters()) == [N // 2, N // 2]
    assert len(r.graphs.task) == N and len(r.graphs.coupling) == 2 * N and len(r.graphs.communication) == N
    assert r.theorem.label == "thm:main"
    assert int(r.funnels.relaxed.sum()) == N - 4
    (warn,) = [d for d in r.diagnostics if d.code == "funnel-relaxed"]
    assert warn.message.startswith(f"{N - 4} agent(s)")
    assert r.ok and not r.funnels.failed.any()
    assert sum(r.timings.values()) < 5.0


# ----------------------------------------------------------------------------- small scenarios
def scenario(task: str, state: str = "{x: 2}", initial: str = "{x: [0.5, -1]}", extra: str = "",
             options: str = "") -> str:
    return f"""
scenario: {{name: t}}
{options}
agents:
  - name: a
    ids: 1
    state: {state}
    dynamics: {{model: single_integrator}}
    initial: {initial}
    task: "{task}"
{extra}
"""


@pytest.mark.parametrize("task, state, initial, exact, smooth, method", [
    ("F[0,5] (norm(x[1] - [14, 7]) <= 3)", "{x: 2}", "{x: [0, 0]}", 3.0, 3.0, "closed form"),
    ("G[2,5] (|T[1] - 4| <= 2)", "{T: 1}", "{T: 0}", 2.0, 2.0, "closed form"),
    # both atoms vanish at x = [1, 2]: soft-min(3, 1)
    ("F[0,5] (norm(x[1] - [1, 2]) <= 3) and (norm(x[1] - [1, 2]) <= 1)", "{x: 2}", "{x: [0, 0]}",
     1.0, softmin([3, 1], ETA), "closed form"),
    # two discs of radius 2 centred 2 apart: both literals equal 1 at the midpoint (symmetry)
    ("F[0,5] (norm(x[1] - [0, 0]) <= 2) and (norm(x[1] - [2, 0]) <= 2)", "{x: 2}", "{x: [5, 5]}",
     1.0, softmin([1, 1], ETA), "concave maximisation"),
    # a slab 1 <= T <= 3: min(T - 1, 3 - T) is maximal (= 1) at T = 2
    ("F[0,5] (T[1] >= 1) and (T[1] <= 3)", "{T: 1}", "{T: 7}", 1.0, softmin([1, 1], ETA), "concave maximisation"),
    # a goal disc inside a safe disc, started far away: the optimum x = [-0.8, 0] sits on the kink of
    # the inner norm (regression: BFGS stalled at x0 and the task was reported unsatisfiable, rho_opt = -10.2)
    ("F[0,5] (norm(x[1] - [0, 0]) <= 2.9) and (norm(x[1] - [-0.8, 0]) <= 0.3)", "{x: 2}", "{x: [7.5, -6.5]}",
     0.3, softmin([2.1, 0.3], ETA), "concave maximisation"),
    # min(2 - |T|, T - 1): slopes -1 and +1 meet at T = 1.5 (exact 0.5; the soft-min is also maximal there)
    ("F[0,5] (|T[1]| <= 2) and (T[1] >= 1)", "{T: 1}", "{T: -4}", 0.5, softmin([0.5, 0.5], ETA),
     "concave maximisation"),
])
def test_rho_opt_known_values(tmp_path, task, state, initial, exact, smooth, method):
    r = check(write(tmp_path, scenario(task, state, initial)))
    (an,) = r.analyses
    assert an.rho_opt_method == method
    assert an.rho_opt_exact[0] == pytest.approx(exact, abs=1e-6)
    assert an.rho_opt_smooth[0] == pytest.approx(smooth, abs=1e-6)
    assert r.ok, [d.message for d in r.diagnostics]


def test_rho_opt_soft_min_sharpness_option(tmp_path):
    # eta of options.soft_min enters rho_opt: soft-min(1, 1) = 1 - ln 2 / eta
    for eta in (1.0, 4.0, 50.0):
        r = check(write(tmp_path, scenario("F[0,5] (norm(x[1] - [1, 2]) <= 1) and (norm(x[1] - [1, 2]) <= 1)",
                                           options=f"options: {{soft_min: {eta}}}")))
        assert r.analyses[0].rho_opt_smooth[0] == pytest.approx(1 - math.log(2) / eta, rel=1e-12)


def test_unsatisfiable_and_unbounded_tasks(tmp_path):
    r = check(write(tmp_path, scenario("F[0,5] (T[1] >= 3) and (T[1] <= 1)", "{T: 1}", "{T: 0}")))
    assert r.analyses[0].rho_opt_exact[0] == pytest.approx(-1.0, abs=1e-6)  # max of min(T - 3, 1 - T)
    assert "unsatisfiable" in codes(r, Severity.ERROR) and not r.ok
    r = check(write(tmp_path, scenario("F[0,5] (T[1] >= 1)", "{T: 1}", "{T: 0}")))
    assert r.analyses[0].rho_opt_method == "unbounded"
    assert "ill-posed" in codes(r, Severity.WARNING)


def test_negated_disc_is_not_concave(tmp_path):
    r = check(write(tmp_path, scenario("G[0,5] not (norm(x[1] - [0, 0]) <= 1)", initial="{x: [3, 0]}")))
    assert "non-concave" in codes(r, Severity.ERROR)
    assert condition(r, "non-concave").status == "violated"


TWO = """
scenario: {{name: two}}
agents:
  - name: a
    ids: 1..2
    state: {{x: 2}}
    dynamics: {{model: single_integrator}}
    initial:
      - {{for: 1, x: [0, 0]}}
      - {{for: 2, x: [1, 0]}}
    tasks:
      - {{for: 1, task: "G[0,5] (norm(x[1] - x[2]) <= 3)"}}
      - {{for: 2, task: "{task2}"}}
{comm}
"""


def test_missing_communication_link_is_reported(tmp_path):
    r = check(write(tmp_path, TWO.format(task2="F[0,5] (norm(x[2] - [4, 4]) <= 1)", comm="")))
    assert codes(r, Severity.ERROR) == ["missing-link"]
    d = next(d for d in r.diagnostics if d.code == "missing-link")
    assert "agent 1's task reads agent 2" in d.message and "[1, 2]" in d.hint
    r = check(write(tmp_path, TWO.format(task2="F[0,5] (norm(x[2] - [4, 4]) <= 1)", comm="communication: [[1, 2]]")))
    assert r.ok and r.theorem.label == "thm:main_dag"  # no coupling at all: the empty cluster graph is acyclic


def test_task_cycle_is_reported(tmp_path):
    r = check(write(tmp_path, TWO.format(task2="F[0,5] (norm(x[2] - x[1]) <= 1)", comm="communication: [[1, 2]]")))
    assert "task-cycle" in codes(r, Severity.ERROR)
    assert clusters(r) == [{1, 2}]
    assert re.search(r"cycle: (1 -> 2 -> 1|2 -> 1 -> 2)", next(d.message for d in r.diagnostics
                                                               if d.code == "task-cycle"))
    assert r.theorem.label is None


# ----------------------------------------------------------------------------- random graphs
from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _components(n, edges):
    parent = list(range(n + 1))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for i, j in edges:
        parent[find(i)] = find(j)
    groups = {}
    for a in range(1, n + 1):
        groups.setdefault(find(a), set()).add(a)
    return sorted(groups.values(), key=min)


def _acyclic(nodes, edges) -> bool:
    indeg = {v: 0 for v in nodes}
    for _, j in edges:
        indeg[j] += 1
    queue = [v for v in nodes if indeg[v] == 0]
    seen = 0
    while queue:
        v = queue.pop()
        seen += 1
        for a, b in edges:
            if a == v:
                indeg[b] -= 1
                if indeg[b] == 0:
                    queue.append(b)
    return seen == len(nodes)


@st.composite
def graph_cases(draw):
    n = draw(st.integers(2, 7))
    pairs = [(i, j) for i in range(1, n + 1) for j in range(1, n + 1) if i != j]
    task = set(draw(st.lists(st.sampled_from(pairs), max_size=2 * n)))
    coupling = set(draw(st.lists(st.sampled_from(pairs), max_size=2 * n)))  # (j, i): j enters h_i
    dropped = set(draw(st.lists(st.sampled_from(sorted(task)), max_size=1))) if task and draw(st.booleans()) else set()
    links = {frozenset(e) for e in task} - {frozenset(e) for e in dropped}
    return n, task, coupling, links


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(graph_cases())
def test_random_graphs_clusters_cycles_and_theorem(tmp_path_factory, case):
    n, task, coupling, links = case
    lines = ["scenario: {name: g}", "agents:", "  - name: a", f"    ids: 1..{n}", "    state: {x: 1}",
             "    dynamics: {model: single_integrator}", "    initial: {x: 0.5}", "    tasks:"]
    for i in range(1, n + 1):
        lits = [f"(|x[{i}] - {i}| <= 1)"] + [f"(|x[{i}] - x[{j}]| <= 3)" for (a, j) in sorted(task) if a == i]
        lines.append(f"      - {{for: {i}, task: \"F[1,5] {' and '.join(lits)}\"}}")
    terms = [(i, sorted(j for (j, b) in coupling if b == i)) for i in range(1, n + 1)]
    terms = [(i, js) for i, js in terms if js]
    if terms:
        lines.append("    coupling:")
        lines += [f"      - {{for: {i}, neighbours: {js}, terms: {{x: \"0.01*(x[j] - x)\"}}}}" for i, js in terms]
    if links:
        lines.append("communication:")
        lines += [f"  - {sorted(e)}" for e in sorted(links, key=sorted)]
    path = tmp_path_factory.mktemp("g") / "g.yaml"
    path.write_text("\n".join(lines) + "\n")
    r = check(path)
    assert edge_set(r, r.graphs.task) == task
    assert edge_set(r, r.graphs.coupling) == coupling
    comps = _components(n, task)
    assert clusters(r) == comps
    label = {a: k for k, c in enumerate(comps) for a in c}
    dag = _acyclic(range(1, n + 1), task)
    assert r.graphs.task_acyclic == dag
    if not dag:  # the cycle printed to the user is a real closed walk of G^t
        cyc = ids_of(r, r.graphs.task_cycle)
        assert cyc[0] == cyc[-1] and len(cyc) >= 3
        assert all((a, b) in task for a, b in zip(cyc, cyc[1:]))
    inter = {(label[j], label[i]) for j, i in coupling if label[i] != label[j]}
    intra = {(j, i) for j, i in coupling if label[i] == label[j]}
    assert {tuple(e) for e in r.graphs.cluster_edges.tolist()} == inter
    assert edge_set(r, r.graphs.intra_cluster_coupling) == intra
    cyclic = not _acyclic(range(len(comps)), inter)
    assert r.graphs.cluster_graph_cyclic == cyclic
    missing = {e for e in task if frozenset(e) not in links}
    expected_errors = set()
    if not dag:
        expected_errors.add("task-cycle")
    if missing:
        expected_errors.add("missing-link")
    if intra:
        expected_errors.add("coupling-in-cluster")
    assert set(codes(r, Severity.ERROR)) == expected_errors, [d.message for d in r.diagnostics]
    event(f"{'DAG' if dag else 'cyclic G^t'}, cluster graph {'cyclic' if cyclic else 'acyclic'}, "
          f"errors: {sorted(expected_errors) or 'none'}")
    if expected_errors:
        assert r.theorem.label is None
    else:
        assert r.theorem.label == ("thm:main" if cyclic else "thm:main_dag")


def _two_disc_opt(c1, r1, c2, r2) -> float:
    """max_x min(r1 - ||x - c1||, r2 - ||x - c2||), by hand: on the segment c1-c2 the two
    literals are equal at distance s = (r1 - r2 + D)/2 from c1; if that leaves the segment,
    one disc's centre is the optimum."""
    D = float(np.linalg.norm(np.subtract(c2, c1)))
    if r1 - r2 >= D:
        return min(r2, r1 - D)  # x = c2
    if r2 - r1 >= D:
        return min(r1, r2 - D)  # x = c1
    return (r1 + r2 - D) / 2


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.integers(-30, 30), min_size=4, max_size=4), st.integers(3, 40), st.integers(3, 40),
       st.sampled_from([2.0, 10.0]))
def test_rho_opt_of_two_discs_by_concave_maximisation(tmp_path_factory, xy, k1, k2, eta):
    c1, c2 = np.array(xy[:2]) / 10, np.array(xy[2:]) / 10
    assume_distinct = not np.allclose(c1, c2)
    r1, r2 = k1 / 10, k2 / 10
    task = (f"F[0,5] (norm(x[1] - [{c1[0]}, {c1[1]}]) <= {r1}) and (norm(x[1] - [{c2[0]}, {c2[1]}]) <= {r2})")
    path = tmp_path_factory.mktemp("d") / "d.yaml"
    path.write_text(scenario(task, initial="{x: [7.5, -6.5]}", options=f"options: {{soft_min: {eta}}}"))
    r = check(path)
    (an,) = r.analyses
    expected = _two_disc_opt(c1, r1, c2, r2)
    assert an.rho_opt_method == ("concave maximisation" if assume_distinct else "closed form")
    assert an.rho_opt_exact[0] == pytest.approx(expected, abs=1e-5)
    # soft-min: below the exact optimum, by at most ln 2 / eta, and a supremum (>= any sampled value)
    assert expected - math.log(2) / eta - 1e-7 <= an.rho_opt_smooth[0] <= expected + 1e-7
    pts = np.random.default_rng(0).normal(scale=3.0, size=(200, 2))
    sampled = [softmin([r1 - np.linalg.norm(p - c1), r2 - np.linalg.norm(p - c2)], eta) for p in pts]
    assert max(sampled) <= an.rho_opt_smooth[0] + 1e-7
    assert an.well_posed.all()


# ----------------------------------------------------------------------------- for: selectors
TWO_FAMILIES = """
scenario: {{name: t}}
agents:
  - name: a
    ids: 1..2
    state: {{x: 1}}
    dynamics: {{model: single_integrator}}
    initial: {initial}
    tasks: {tasks}
    coupling: {coupling}
  - name: b
    ids: 3
    state: {{x: 1}}
    dynamics: {{model: single_integrator}}
    initial: {{x: 0}}
    task: "F[0,5] (x[3] >= 1)"
"""
GOOD = dict(initial="[{for: 1, x: 0}, {for: 2, x: 0}]",
            tasks='[{for: "1..2", task: "F[0,5] (x >= 1)"}]',
            coupling='{for: 2, neighbours: [1], terms: {x: "0.1*(x[j] - x)"}}')


def _compile_errors(path, code: str) -> list:
    with pytest.raises(StlagcError) as exc:
        check(path)
    return [d for d in exc.value.diagnostics if d.code == code]


@pytest.mark.parametrize("rule, value, what", [
    ("initial", "[{for: 1, x: 0}, {for: 3, x: 0}]", "initial state"),
    ("tasks", '[{for: "1..3", task: "F[0,5] (x >= 1)"}]', "task"),
    ("coupling", '{for: "2, 3", neighbours: [1], terms: {x: "0.1*(x[j] - x)"}}', "coupling"),
])
def test_a_for_selector_never_reaches_another_family(tmp_path, rule, value, what):
    assert check(write(tmp_path, TWO_FAMILIES.format(**GOOD))).ok
    text = TWO_FAMILIES.format(**(GOOD | {rule: value}))
    (d,) = _compile_errors(write(tmp_path, text), "index-out-of-range")
    assert d.message == f"{what} for id 3, which is not in 'a' (1..2)"
    assert d.span.line == next(n for n, line in enumerate(text.splitlines(), 1) if line.startswith(f"    {rule}:"))
    assert d.hint == "write the rule under the family the agent belongs to"


def test_an_unknown_component_in_a_coupling_term_lists_the_components(tmp_path):
    (d,) = _compile_errors(write(tmp_path, TWO_FAMILIES.format(**(GOOD | {"coupling": '{terms: {y: "0.1"}}'}))),
                           "unknown-state")
    assert d.message == "coupling: 'y' is not a state component of 'a'" and d.hint == "components: x"
