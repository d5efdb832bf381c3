"""Blame with a root, always (issue 22, item 3): ties resolved by the stated rule, every chain
ends at a root whose cause is a ledger entry, a cluster-mate's, or ``unexplained`` (loud in a
run the theorem covers). The rules are in stlagc_cli/monitor/blame.py's docstring."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stlagc_cli.analysis.contracts import Contracts
from stlagc_cli.monitor.blame import CLUSTER_MATE, UNEXPLAINED, AgentCauses, assign_blame, exit_depth
from stlagc_cli.outputs.contract_verdict import blame_lines, contract_verdict
from tests.helpers.contracts import with_contracts
from stlagc_cli.report.contracts_view import _blame_block, _broken_cell
from stlagc_cli.simulation.funnel_bounds import funnel_bounds

T = np.array([0.0, 0.25, 0.5, 0.75])
INSIDE = -0.5  # the test funnels are -1 < rho < 0 (rho_max = 0, gamma = 1)


def _contracts(clusters, assumes: dict[int, list[int]], theorem="thm:main") -> Contracts:
    """Hand-built contracts: agent ids 1..A, ``assumes`` maps an agent index to neighbour indices."""
    A = len(clusters)
    ptr = np.cumsum([0] + [len(assumes.get(a, [])) for a in range(A)])
    nb = np.array([j for a in range(A) for j in assumes.get(a, [])], np.int64)
    one = np.ones(A)
    return Contracts(np.arange(1, A + 1), np.asarray(clusters, np.int64), np.ones(A, bool), 0 * one, one,
                     0.5 * one, one, 0.1 * one, INSIDE * one, ptr, nb, "uniform strong", theorem)


def _sim(rho: np.ndarray, t=T, left=()):
    K, A = rho.shape
    return SimpleNamespace(t=t, rho_smooth=rho, lower=np.full((K, A), -1.0), upper=np.zeros((K, A)),
                           left_funnel=tuple(left), stats=SimpleNamespace(on_funnel_exit="continue"))


def _causes(A: int, entries: dict[int, tuple[str, float, str]]) -> AgentCauses:
    c = AgentCauses.none(A)
    for a, (code, t, label) in entries.items():
        c.code[a], c.t_first[a], c.label[a] = code, t, label
    return c


def _section(*args) -> dict:
    """The contracts section of ``contract_verdict(*args)`` as ``verdict.json`` holds it."""
    return contract_verdict(*args).to_json()


def _by_agent(section: dict) -> dict[int, dict]:
    return {v["agent"]: v for v in section["violations"]}


def test_two_agents_leaving_at_the_same_sample_and_blaming_each_other_have_one_root():
    c = _contracts([0, 1], {0: [1], 1: [0]})
    rho = np.full((4, 2), INSIDE)
    rho[2:, 0], rho[2:, 1] = 0.2, 0.5  # both out at t = 0.5; agent 2 farther (normalised margin -0.5 < -0.2)
    s = _section(c, _sim(rho), np.array([-1.0, -1.0]), "continue")
    v = _by_agent(s)
    assert [x["agent"] for x in v[1]["chain"]] == [1, 2] and [x["agent"] for x in v[2]["chain"]] == [2]
    assert v[1]["root"]["agent"] == v[2]["root"]["agent"] == 2 and v[1]["cause"] == "assumption"
    assert v[1]["chain"][-1]["cause"] == "own" and v[1]["chain"][0]["root_cause"] == UNEXPLAINED
    assert s["broke_own"] == 1 and s["first_broken"]["agent"] == 2  # the first listed is the root
    # equally far out: the smallest id is the root
    rho[2:, :] = 0.2
    v = _by_agent(_section(c, _sim(rho), np.array([-1.0, -1.0]), "continue"))
    assert v[2]["root"]["agent"] == v[1]["root"]["agent"] == 1
    # a ledger cause at or before the exit outranks depth: agent 2 (less far out) is the root
    rho[2:, 0], rho[2:, 1] = 0.5, 0.2
    causes = _causes(2, {1: ("disturbance", 0.4, "disturbance")})
    s = _section(c, _sim(rho), np.array([-1.0, -1.0]), "continue", causes)
    v = _by_agent(s)
    assert [x["agent"] for x in v[1]["chain"]] == [1, 2]
    assert v[1]["root"] == {"agent": 2, "broken_at": 0.5, "cause": "disturbance", "label": "disturbance",
                            "mate": None, "cause_at": 0.4}
    assert "blame: agent 2 (disturbance at t = 0.4)" in "\n".join(blame_lines(s))
    json.dumps(s, allow_nan=False)


def test_two_exits_at_one_event_between_samples_have_one_root():
    # the run stopped at the event t = 0.37 (its last sample), both agents located there
    t = np.array([0.0, 0.25, 0.37])
    rho = np.full((3, 2), INSIDE)
    rho[2] = [-1e-9, 0.0]  # at the edge; agent 2 on it (normalised margin 0 < 1e-9)
    c = _contracts([0, 1], {0: [1], 1: [0]})
    s = _section(c, _sim(rho, t, [(1, 0.37), (2, 0.37)]), np.array([-1.0, -1.0]), "stop")
    v = _by_agent(s)
    assert v[1]["guarantee_broken_at"] == v[2]["guarantee_broken_at"] == 0.37
    assert [x["agent"] for x in v[1]["chain"]] == [1, 2] and v[2]["root"]["agent"] == 2


def test_a_tied_cycle_of_three_has_one_root_and_every_chain_ends_there():
    broken = np.array([1.0, 1.0, 1.0])
    ptr, nb = np.array([0, 1, 2, 3]), np.array([1, 2, 0])  # 0 assumes 1, 1 assumes 2, 2 assumes 0
    b = assign_blame(broken, ptr, nb, depth=np.array([-0.1, -0.3, -0.2]))
    assert b.roots().tolist() == [False, True, False]
    assert b.chain(0) == [0, 1] and b.chain(2) == [2, 0, 1] and b.root.tolist() == [1, 1, 1]


def test_a_cluster_mates_input_limit_before_the_exit_is_named_not_own():
    # agents 1, 2, 4 form cluster I_1 (their tasks read each other), agent 3 is I_2
    c = _contracts([0, 0, 1, 0], {0: [2]})
    rho = np.full((4, 4), INSIDE)
    rho[2:, 0] = 0.2  # agent 1 leaves at t = 0.5, its neighbour 3 never does
    limit = ("input-limited", 0.31, "input limit")
    causes = _causes(4, {1: limit, 3: ("input-limited", 0.6, "input limit")})  # agent 4's only after the exit
    s = _section(c, _sim(rho), np.array([-1.0, 0.5, 0.5, 0.5]), "continue", causes)
    root = _by_agent(s)[1]["root"]
    assert root == {"agent": 1, "broken_at": 0.5, "cause": CLUSTER_MATE, "label": "input limit", "mate": 2,
                    "cause_at": 0.31}
    assert _by_agent(s)[1]["chain"][0]["root_cause"] == CLUSTER_MATE and s["unexplained_roots"] == 0
    assert "blame: agent 1 <- cluster-mate 2's input limit at t = 0.31" in "\n".join(blame_lines(s))
    # two mates before the exit: the earliest is named
    causes = _causes(4, {1: limit, 3: ("disturbance", 0.2, "disturbance")})
    root = _by_agent(_section(c, _sim(rho), np.array([-1.0, 0.5, 0.5, 0.5]), "continue", causes))[1]["root"]
    assert root["mate"] == 4 and root["cause"] == CLUSTER_MATE and root["label"] == "disturbance"
    # agent 3 is in another cluster: its cause does not explain agent 1
    causes = _causes(4, {2: limit})
    root = _by_agent(_section(c, _sim(rho), np.array([-1.0, 0.5, 0.5, 0.5]), "continue", causes))[1]["root"]
    assert root["cause"] == UNEXPLAINED and root["mate"] is None
    html = _blame_block(s)
    assert "cluster-mate 2&#39;s input limit at t = 0.31" in html


def test_an_own_ledger_cause_at_or_before_the_exit_is_the_roots_cause():
    c = _contracts([0, 1, 2], {1: [0], 2: [1]})  # 1 -> 2 -> 3
    rho = np.full((4, 3), INSIDE)
    rho[1:, 0], rho[2:, 1], rho[3:, 2] = 0.2, 0.2, 0.2
    causes = _causes(3, {0: ("input-limited", 0.25, "input limit")})  # exactly at its exit (t = 0.25)
    s = _section(c, _sim(rho), np.array([-1.0, -1.0, -1.0]), "continue", causes)
    v = _by_agent(s)
    assert [x["agent"] for x in v[3]["chain"]] == [3, 2, 1]
    assert v[3]["root"]["cause"] == "input-limited" and v[3]["root"]["cause_at"] == 0.25
    assert s["roots_by_cause"] == {"input-limited": 1} and s["unexplained_roots"] == 0
    text = "\n".join(blame_lines(s))
    assert "blame: agent 1 (input limit at t = 0.25)" in text and "UNEXPLAINED" not in text
    assert "broke its own contract (input-limited)" in _broken_cell(s["guarantees_broken"][0])
    # the same cause after the exit does not explain it
    causes = _causes(3, {0: ("input-limited", 0.3, "input limit")})
    s = _section(c, _sim(rho), np.array([-1.0, -1.0, -1.0]), "continue", causes)
    assert _by_agent(s)[3]["root"]["cause"] == UNEXPLAINED and s["unexplained_roots"] == 1


def _verdict():
    return {"summary": {}, "warnings": []}



def test_an_unexplained_root_in_a_covered_run_is_said_loudly():
    c = _contracts([0, 1, 2], {})
    rho = np.full((4, 3), INSIDE)
    rho[3:, 2] = 0.2  # agent 3 leaves at t = 0.75 with no failed hypothesis
    result = SimpleNamespace(contracts=c, theorem=SimpleNamespace(label="thm:main"))
    sim = _sim(rho)
    v = with_contracts(_verdict(), result, sim, np.array([1.0, 1.0, -1.0]), covered=True)
    loud = [w for w in v["warnings"] if w.startswith("UNEXPLAINED")]
    assert loud == ["UNEXPLAINED funnel exit of agent 3 at t = 0.75 in a run Theorem thm:main covers: this is a "
                    "counterexample to the theorem or a bug in stlagc; please report it with the scenario"]
    assert v["summary"]["unexplained_roots"] == 1 and v["contracts"]["unexplained"][0]["agent"] == 3
    text = "\n".join(blame_lines(v["contracts"]))
    assert loud[0] in text and "UNEXPLAINED: blame: agent 3" in text
    assert "contracts-unexplained" in _blame_block(v["contracts"])
    # not covered (the default call): said, but not as a counterexample
    v = with_contracts(_verdict(), result, sim, np.array([1.0, 1.0, -1.0]))
    assert not any("UNEXPLAINED" in w for w in v["warnings"]) and v["summary"]["unexplained_roots"] == 1
    assert "UNEXPLAINED" not in "\n".join(blame_lines(v["contracts"]))
    assert "blame: agent 3 (unexplained" in "\n".join(blame_lines(v["contracts"]))
    # covered, explained: no warning
    causes = _causes(3, {2: ("plant-mismatch", 0.1, "plant mismatch")})
    v = with_contracts(_verdict(), result, sim, np.array([1.0, 1.0, -1.0]), causes, covered=True)
    assert not any("UNEXPLAINED" in w for w in v["warnings"]) and v["summary"]["unexplained_roots"] == 0


def test_exit_depth_reads_the_sample_of_the_exit_from_lazy_bounds():
    t = np.array([0.0, 0.5, 1.0])
    values = {"rho_max": np.array([1.0, 2.0, 1.0]), "gamma_0": np.array([2.0, 3.0, 2.0]),
              "gamma_inf": np.array([0.5, 0.5, 0.5]), "l": np.array([1.0, 2.0, 1.0])}
    lower, upper = funnel_bounds(values, t)
    rho = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [0.0, 3.0, 0.0]])
    broken = np.array([0.5, 0.7, np.inf])  # agent 2's exit between samples: the next sample (t = 1) is read
    got = exit_depth(t, rho, lower, upper, broken)
    lo, up = np.asarray(lower), np.asarray(upper)
    for a, k in ((0, 1), (1, 2)):
        e = (rho[k, a] - up[k, a]) / (up[k, a] - lo[k, a])
        assert got[a] == min(e + 1, -e)
    assert np.isnan(got[2]) and got[0] < 0 and got[1] < 0


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 10).flatmap(lambda n: st.tuples(
    st.just(n),
    st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=3 * n),
    st.lists(st.one_of(st.just(np.inf), st.integers(0, 3).map(float)), min_size=n, max_size=n),
    st.lists(st.tuples(st.sampled_from(["", "input-limited", "disturbance"]),
                       st.one_of(st.just(np.inf), st.integers(0, 3).map(float))), min_size=n, max_size=n),
    st.lists(st.integers(0, 2), min_size=n, max_size=n),
    st.lists(st.one_of(st.just(np.nan), st.integers(-2, 0).map(float)), min_size=n, max_size=n))))
def test_every_chain_ends_at_a_root_with_a_stated_cause(case):
    n, edges, times, entries, clusters, depths = case
    edges = sorted({(j, i) for j, i in edges if j != i}, key=lambda e: (e[1], e[0]))
    ptr = np.cumsum([0] + [sum(1 for _, i in edges if i == a) for a in range(n)])
    nb = np.array([j for j, _ in edges], np.int64)
    broken = np.array(times)
    causes = AgentCauses(np.array([c if np.isfinite(t) else "" for c, t in entries], object),
                         np.array([t if c else np.inf for c, t in entries]),
                         np.array([c.replace("-", " ") for c, _ in entries], object))
    cluster_of, depth = np.array(clusters, np.int64), np.array(depths)
    b = assign_blame(broken, ptr, nb, causes, cluster_of, depth)
    recorded = (causes.code != "") & np.isfinite(causes.t_first)
    rank = np.where(recorded & (causes.t_first <= broken), 0, 2)
    for a in range(n):
        mates = [m for m in range(n) if m != a and cluster_of[m] == cluster_of[a] and recorded[m]
                 and causes.t_first[m] <= broken[a]]
        if rank[a] == 2 and mates:
            rank[a] = 1
    key = lambda a: (rank[a], np.inf if np.isnan(depth[a]) else depth[a], a)  # noqa: E731 (the priority)
    # the tie graph (x -> y: y a neighbour of x failing at x's time, x with no earlier one) and its closure
    tie = np.zeros((n, n), bool)
    for x in range(n):
        mine = nb[ptr[x]:ptr[x + 1]]
        if np.isfinite(broken[x]) and not any(broken[j] < broken[x] for j in mine):
            tie[x, [j for j in mine if broken[j] == broken[x]]] = True
    reach = tie.copy()
    for k in range(n):
        reach |= reach[:, [k]] & reach[[k], :]
    for a in range(n):
        if not np.isfinite(broken[a]):
            assert b.blamed[a] == -1 and b.root[a] == -1 and b.causes.code[a] == ""
            continue
        chain = b.chain(a)
        assert len(chain) == len(set(chain)) and b.root[a] == chain[-1] and b.broke_own(chain[-1])
        for x, y in zip(chain, chain[1:]):
            assert y in nb[ptr[x]:ptr[x + 1]] and broken[y] <= broken[x]
        mine = nb[ptr[a]:ptr[a + 1]]
        earlier = [j for j in mine if broken[j] < broken[a]]
        if earlier:
            first = min(earlier, key=lambda j: (broken[j], j))
            assert b.blamed[a] == first
        elif tie[a].any():
            # a root only as the best of a group that can only blame each other (the fewest roots)
            group = [a] + [x for x in range(n) if reach[a, x] and reach[x, a]]
            closed = all(not tie[x, y] or y in group for x in group for y in range(n))
            assert b.broke_own(a) == (closed and key(a) == min(key(x) for x in group))
            if not b.broke_own(a):
                assert tie[a, b.blamed[a]]
        else:
            assert b.broke_own(a)
        code = b.causes.code[a]
        if rank[a] == 0:
            assert code == causes.code[a] and b.causes.at[a] == causes.t_first[a] and b.causes.mate[a] == -1
        elif rank[a] == 1:
            m = b.causes.mate[a]
            mates = [x for x in range(n) if x != a and cluster_of[x] == cluster_of[a] and recorded[x]
                     and causes.t_first[x] <= broken[a]]
            assert code == CLUSTER_MATE and m == min(mates, key=lambda x: (causes.t_first[x], x))
            assert b.causes.label[a] == causes.label[m] and b.causes.at[a] == causes.t_first[m]
        else:
            assert code == UNEXPLAINED and b.causes.mate[a] == -1 and np.isnan(b.causes.at[a])
