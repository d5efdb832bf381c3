"""Assume-guarantee contracts (Sec. subsec:stl_to_agc) as data, and blame on a sampled run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from stlagc_cli.analysis.contracts import build_contracts
from stlagc_cli.monitor.blame import assign_blame, first_broken
from stlagc_cli.pipeline import check

ROOT = Path(__file__).resolve().parent.parent


def _contracts(name: str, sets=None):
    r = check(ROOT / "specs" / f"{name}.yaml", sets)
    return r, build_contracts(r.plan.layout.agent_ids(), r.graphs, r.funnels, r.theorem)


def test_example1_contracts_follow_the_coupling_2_to_3_and_compose_on_the_dag():
    r, c = _contracts("example1")
    assert c.theorem == "thm:main_dag" and c.satisfaction == "weak"
    ids = list(c.agent_ids)
    assumes = {ids[a]: [int(c.agent_ids[j]) for j in c.neighbours(a)] for a in range(c.n_agents)}
    assert assumes == {1: [], 2: [], 3: [2]}  # only agent 2's state enters h_3 (the paper's dotted arrow)
    rec = c.record(ids.index(3))
    assert rec["cluster"] == 2 and rec["assumes"] == [2]
    g = rec["guarantee"]
    # G_3 is the synthesised funnel
    a3 = ids.index(3)
    assert g["rho_max"] == r.funnels.values["rho_max"][a3] and g["gamma_0"] == r.funnels.values["gamma_0"][a3]
    assert "acyclic" in c.composition() and "condition (ii) of Theorem thm:main_dag" in c.compatibility()


def test_robots_are_a_cycle_of_clusters_needing_uniform_strong_satisfaction():
    r, c = _contracts("robots")
    assert c.theorem == "thm:main" and c.satisfaction == "uniform strong"
    ids = list(c.agent_ids)
    # the paper's couplings N2={4}, N3={4,5}, N4={2,3}, N5={3}
    assumes = {ids[a]: sorted(int(c.agent_ids[j]) for j in c.neighbours(a)) for a in range(c.n_agents)}
    assert assumes == {1: [], 2: [4], 3: [4, 5], 4: [2, 3], 5: [3]}
    # condition (i) of thm:main: every robot starts strictly inside its funnel
    assert c.starts_inside().all()
    assert "uniform strong" in c.composition() and "condition (i)" in c.composition()


def test_an_assumption_on_an_agent_without_a_task_is_vacuous():
    r, c = _contracts("example1")
    fake_active = c.guarantees.copy()
    fake_active[list(c.agent_ids).index(2)] = False
    import dataclasses

    c2 = dataclasses.replace(c, guarantees=fake_active)
    assert "2 have no task: vacuous" in c2.assumption_text(list(c.agent_ids).index(3))
    assert c2.record(list(c.agent_ids).index(2))["guarantee"] is None


def test_first_broken_is_the_first_sample_outside_and_works_in_chunks():
    t = np.array([0.0, 0.5, 1.0, 1.5])
    inside = np.array([[1, 1, 1], [1, 0, 1], [0, 0, 1], [1, 1, 1]], bool)
    whole = first_broken(t, inside)
    assert whole.tolist() == [1.0, 0.5, np.inf]
    part = first_broken(t[2:], inside[2:], first_broken(t[:2], inside[:2]))
    assert np.array_equal(part, whole)


def test_a_cascade_is_blamed_back_to_the_agent_that_broke_its_own_contract():
    # 0 -> 1 -> 2 (j -> i: j's state enters h_i); agent 3 depends on 2 but never fails
    ptr = np.array([0, 0, 1, 2, 3])
    assumes = np.array([0, 1, 2])
    broken = np.array([1.0, 2.0, 3.0, np.inf])
    b = assign_blame(broken, ptr, assumes)
    assert b.broke_own(0) and not b.broke_own(1) and not b.broke_own(2) and not b.broke_own(3)
    assert b.chain(2) == [2, 1, 0] and b.blamed[3] == -1
    assert b.assumption_broken.tolist() == [np.inf, 1.0, 2.0, 3.0]


def test_an_agent_failing_before_its_neighbours_broke_its_own_contract():
    ptr = np.array([0, 1, 1])
    assumes = np.array([1])
    b = assign_blame(np.array([1.0, 4.0]), ptr, assumes)
    assert b.broke_own(0) and b.broke_own(1) and b.chain(0) == [0]


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 12).flatmap(lambda n: st.tuples(
    st.just(n),
    st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=3 * n),
    st.lists(st.one_of(st.just(np.inf), st.integers(0, 6).map(float)), min_size=n, max_size=n))))
def test_blame_points_at_the_earliest_failing_neighbour(case):
    n, edges, times = case
    edges = sorted({(j, i) for j, i in edges if j != i}, key=lambda e: (e[1], e[0]))
    ptr = np.zeros(n + 1, np.int64)
    for _, i in edges:
        ptr[i + 1] += 1
    ptr = np.cumsum(ptr)
    assumes = np.array([j for j, _ in edges], np.int64)
    broken = np.array(times)
    b = assign_blame(broken, ptr, assumes)
    for a in range(n):
        nb = assumes[ptr[a]:ptr[a + 1]]
        earliest = min((broken[j] for j in nb), default=np.inf)
        assert b.assumption_broken[a] == earliest
        if not np.isfinite(broken[a]):
            assert b.blamed[a] == -1
        elif earliest < broken[a]:
            j = b.blamed[a]
            assert j in nb and broken[j] == earliest and j == min(k for k in nb if broken[k] == earliest)
        elif earliest == broken[a]:  # a tie (tests/test_blame_root.py): a tied neighbour ranking first, or a root
            assert b.broke_own(a) or (b.blamed[a] in nb and broken[b.blamed[a]] == broken[a])
        else:
            assert b.broke_own(a)
        chain = b.chain(a)
        assert len(chain) == len(set(chain))
        assert all(broken[x] >= broken[y] for x, y in zip(chain, chain[1:]))
        assert not np.isfinite(broken[a]) or (b.broke_own(chain[-1]) and b.root[a] == chain[-1])
