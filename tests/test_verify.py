"""Tests of the independent STL verdict (``stlagc_cli.monitor.temporal_robustness``), including agreement with rtamt."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlagc_cli.monitor.temporal_robustness import (
    KIND_F,
    KIND_FG,
    KIND_G,
    TemporalSpec,
    horizon,
    sample_times,
    task_endpoints,
    temporal_robustness,
)


@pytest.fixture(scope="module")
def rtamt_mod():
    return pytest.importorskip("rtamt")


def one(kind, a, b, c=0.0, d=0.0):
    return TemporalSpec.uniform(1, kind, a, b, c, d)


def col(*v):
    return np.asarray(v, dtype=np.float64)[:, None]


# ---------------------------------------------------------------------------------------
# Known answers

T6 = np.arange(6.0)  # 0..5
X6 = col(2.0, -1.0, 3.0, 0.5, 4.0, 1.0)


@pytest.mark.parametrize(
    "spec, rob, at",
    [
        (one(KIND_G, 0, 5), -1.0, 1.0),
        (one(KIND_G, 2, 4), 0.5, 3.0),  # both edges exactly on samples
        (one(KIND_G, 2, 2), 3.0, 2.0),  # a point window
        (one(KIND_G, 1.5, 3.5), 0.5, 3.0),  # edges between samples: samples 2, 3
        (one(KIND_F, 0, 5), 4.0, 4.0),
        (one(KIND_F, 0, 3), 3.0, 2.0),
        (one(KIND_F, 4, 4), 4.0, 4.0),
        (one(KIND_F, 0, 1), 2.0, 0.0),
        # F[0,2] G[1,2]: t1=0 -> min(x1,x2)=-1; t1=1 -> min(x2,x3)=0.5; t1=2 -> min(x3,x4)=0.5
        (one(KIND_FG, 0, 2, 1, 2), 0.5, 3.0),
        # F[0,3] G[0,1]: t1=0:-1, 1:-1, 2:0.5, 3:0.5 -> 0.5 attained first at t1=2 by t2=3
        (one(KIND_FG, 0, 3, 0, 1), 0.5, 3.0),
        # F[0,1] G[4,4] = F[4,5] on a unit grid: max(x4, x5) = 4
        (one(KIND_FG, 0, 1, 4, 4), 4.0, 4.0),
        # F[1,1] G[0,4] = G[1,5]
        (one(KIND_FG, 1, 1, 0, 4), -1.0, 1.0),
    ],
)
def test_known_answers(spec, rob, at):
    r = temporal_robustness(T6, X6, spec)
    assert r.success, r.message
    assert r.robustness[0] == rob
    assert r.argtime[0] == at
    assert not r.empty_window[0]


def test_fg_matches_paper_formula_on_nonuniform_grid():
    t = np.array([0.0, 0.4, 1.0, 1.3, 2.0, 2.2, 3.0, 4.0])
    x = np.array([1.0, 0.2, 3.0, 2.5, -1.0, 4.0, 2.0, 0.1])
    r = temporal_robustness(t, x[:, None], one(KIND_FG, 0, 1, 1, 2))
    # t1 in {0, 0.4, 1}; windows [1,2] -> {3,2.5,-1} ; [1.4,2.4] -> {-1,4} ; [2,3] -> {-1,4,2}
    assert r.success and r.robustness[0] == -1.0 and r.argtime[0] == 2.0
    r = temporal_robustness(t, x[:, None], one(KIND_FG, 0, 0.4, 0.6, 0.9))
    # t1=0: [0.6,0.9] holds no sample -> error, not +inf
    assert not r.success and r.empty_window[0] and np.isnan(r.robustness[0])
    assert "inner window" in r.message


def test_window_tolerance():
    t = np.arange(11) * 0.1  # 0, 0.1, 0.2, 0.30000000000000004, ...
    x = np.linspace(1, 2, 11)[:, None]
    # 0.1 + 0.2 != 0.3 in binary; the 1e-9 relative tolerance still catches the sample
    r = temporal_robustness(t, x, one(KIND_G, 0.1 + 0.2, 0.7))
    assert r.success and r.argtime[0] == t[3]
    r = temporal_robustness(t, x, one(KIND_G, 0.3, 0.7))
    assert r.success and r.argtime[0] == t[3]
    # a bound 1e-7 away from a sample is outside the tolerance
    r = temporal_robustness(t, x, one(KIND_G, 0.3 + 1e-7, 0.7))
    assert r.success and r.argtime[0] == t[4]
    r = temporal_robustness(t, x, one(KIND_F, 0.3, 0.7 - 1e-7))
    assert r.success and r.argtime[0] == t[6]
    r = temporal_robustness(t, x, one(KIND_F, 0.3, 0.7 - 1e-11))
    assert r.success and r.argtime[0] == t[7]


# ---------------------------------------------------------------------------------------
# Error cases


def test_empty_window_errors_are_reported_per_agent():
    t = np.arange(4.0)  # 0..3
    spec = TemporalSpec(
        kind=np.array([KIND_G, KIND_G, KIND_F, KIND_FG, KIND_FG, KIND_F]),
        a=np.array([0, 0, 1.2, 0, 0, 1.0]),
        b=np.array([3, 5, 1.8, 1, 1, 2.0]),
        c=np.array([0, 0, 0, 1, 1.5, 0]),
        d=np.array([0, 0, 0, 2, 2.5, 0]),
    )
    x = np.tile(np.arange(4.0)[:, None], (1, 6))
    r = temporal_robustness(t, x, spec)
    assert not r.success
    np.testing.assert_array_equal(r.empty_window, [False, True, True, False, True, False])
    assert np.isnan(r.robustness[r.empty_window]).all()
    assert np.isnan(r.argtime[r.empty_window]).all()
    np.testing.assert_array_equal(r.robustness[~r.empty_window], [0.0, 2.0, 2.0])
    assert "not covered" in r.message  # G[0,5] on a run ending at 3
    assert "holds no sample" in r.message  # F[1.2,1.8] between samples 1 and 2


def test_window_before_first_sample_is_an_error():
    t = np.array([0.5, 1.0, 2.0])
    r = temporal_robustness(t, col(1, 2, 3), one(KIND_G, 0, 2))
    assert not r.success and r.empty_window[0]


def test_nan_in_window_is_an_error_but_nan_elsewhere_is_not():
    t = np.arange(5.0)
    x = np.array([[1.0, 1.0], [np.nan, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, np.nan]])
    spec = TemporalSpec.uniform(2, KIND_G, 0, 3)
    r = temporal_robustness(t, x, spec)
    assert not r.success and "nan" in r.message
    assert np.isnan(r.robustness[0]) and r.robustness[1] == 1.0
    assert not r.empty_window.any()


def test_infinite_values_are_allowed():
    r = temporal_robustness(np.arange(3.0), col(np.inf, np.inf, 2.0), one(KIND_G, 0, 1))
    assert r.success and r.robustness[0] == np.inf


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(kind=[3], a=[0], b=[1], c=[0], d=[0]), "unknown task kind"),
        (dict(kind=[0], a=[2], b=[1], c=[0], d=[0]), "b < a"),
        (dict(kind=[2], a=[0], b=[1], c=[2], d=[1]), "d < c"),
        (dict(kind=[0], a=[-1], b=[1], c=[0], d=[0]), "a < 0"),
        (dict(kind=[0], a=[0], b=[np.nan], c=[0], d=[0]), "not finite"),
        (dict(kind=[0, 1], a=[0], b=[1], c=[0], d=[0]), "shape"),
    ],
)
def test_spec_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        TemporalSpec(**{k: np.asarray(v) for k, v in kw.items()})


def test_input_validation():
    spec = one(KIND_G, 0, 1)
    with pytest.raises(ValueError, match="strictly increasing"):
        temporal_robustness(np.array([0.0, 1.0, 1.0]), col(1, 2, 3), spec)
    with pytest.raises(ValueError, match="shape"):
        temporal_robustness(np.arange(3.0), np.ones((3, 2)), spec)


# ---------------------------------------------------------------------------------------
# Grids and horizon


def test_horizon():
    spec = TemporalSpec(
        kind=np.array([KIND_G, KIND_F, KIND_FG]),
        a=np.array([0.0, 1.0, 0.0]),
        b=np.array([7.0, 3.0, 5.0]),
        c=np.array([9.0, 9.0, 10.0]),  # c, d ignored for G and F
        d=np.array([99.0, 99.0, 20.0]),
    )
    assert horizon(spec) == 25.0
    assert horizon(TemporalSpec.uniform(0, KIND_G, 0, 1)) == 0.0
    assert set(task_endpoints(spec)) == {0.0, 1.0, 3.0, 7.0, 5.0, 10.0, 20.0, 15.0, 25.0}


def test_sample_times_basic():
    t = sample_times(10.0, 0.3, extra=[0.25, 5.0, 10.0])
    assert t[0] == 0.0 and t[-1] == 10.0
    assert np.all(np.diff(t) > 0)
    assert np.diff(t).max() <= 0.3 + 1e-12
    assert 0.25 in t and 5.0 in t
    assert sample_times(0.0, 1.0).tolist() == [0.0]
    # extras within the tolerance of a grid point replace it (no near-duplicates)
    t = sample_times(1.0, 0.5, extra=[0.5 + 1e-12])
    assert t.tolist() == [0.0, 0.5 + 1e-12, 1.0]
    with pytest.raises(ValueError):
        sample_times(1.0, 0.5, extra=[2.0])
    with pytest.raises(ValueError):
        sample_times(1.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_sample_times_never_leave_windows_empty(data):
    n = data.draw(st.integers(1, 6))
    pos = st.floats(0.0, 10.0, allow_nan=False)
    kinds, a, b, c, d = [], [], [], [], []
    for _ in range(n):
        k = data.draw(st.sampled_from([KIND_G, KIND_F, KIND_FG]))
        lo, hi = sorted((data.draw(pos), data.draw(pos)))
        ilo = data.draw(pos)
        ihi = ilo + data.draw(st.floats(0.05, 5.0))
        kinds.append(k), a.append(lo), b.append(hi), c.append(ilo if k == KIND_FG else 0.0)
        d.append(ihi if k == KIND_FG else 0.0)
    spec = TemporalSpec(np.array(kinds), np.array(a), np.array(b), np.array(c), np.array(d))
    fg = spec.kind == KIND_FG
    res = 0.5 if not fg.any() else min(0.5, float(np.min(spec.d[fg] - spec.c[fg])))
    t = sample_times(horizon(spec), res, task_endpoints(spec))
    r = temporal_robustness(t, np.zeros((t.size, n)), spec)
    assert r.success, r.message


# ---------------------------------------------------------------------------------------
# Vectorisation: A agents at once == the per-agent loop


def _random_specs(rng, A, t):
    K = t.size
    kinds = rng.integers(0, 3, A)
    a, b, c, d = (np.zeros(A) for _ in range(4))
    for i in range(A):
        if kinds[i] == KIND_FG:
            j = np.sort(rng.integers(0, K // 2, 2))
            m = np.sort(rng.integers(0, K // 2, 2))
            a[i], b[i] = t[j]
            c[i], d[i] = t[m] - t[0]
        else:
            j = np.sort(rng.integers(0, K, 2))
            a[i], b[i] = t[j]
    return TemporalSpec(kinds, a, b, c, d)


@pytest.mark.parametrize("uniform", [True, False])
@pytest.mark.parametrize("chunk_elems", [1, 37, 1 << 22])
def test_vectorised_equals_per_agent_loop(uniform, chunk_elems):
    rng = np.random.default_rng(7)
    K, A = 30, 120
    t = np.arange(K) * 0.25 if uniform else np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.5, K - 1))])
    # few distinct shapes shared by many agents, plus some singletons; ties included
    base = _random_specs(rng, 5, t)
    pick = rng.integers(0, 5, A - 10)
    spec = TemporalSpec.concat(
        [
            TemporalSpec(base.kind[pick], base.a[pick], base.b[pick], base.c[pick], base.d[pick]),
            _random_specs(rng, 10, t),
        ]
    )
    x = np.round(rng.standard_normal((K, A)), 1)
    r = temporal_robustness(t, x, spec, chunk_elems=chunk_elems)
    for i in range(A):
        s = TemporalSpec(spec.kind[i : i + 1], spec.a[i : i + 1], spec.b[i : i + 1], spec.c[i : i + 1],
                         spec.d[i : i + 1])
        ri = temporal_robustness(t, x[:, i : i + 1], s)
        assert ri.empty_window[0] == r.empty_window[i]
        np.testing.assert_array_equal(ri.robustness, r.robustness[i : i + 1])
        np.testing.assert_array_equal(ri.argtime, r.argtime[i : i + 1])


def test_many_distinct_shapes_use_the_factorised_grouping():
    rng = np.random.default_rng(3)
    t = np.arange(40.0)
    spec = _random_specs(rng, 300, t)  # far more than the peeling limit
    x = rng.standard_normal((40, 300))
    r = temporal_robustness(t, x, spec)
    for i in rng.choice(300, 25, replace=False):
        s = TemporalSpec(*(getattr(spec, f)[i : i + 1] for f in ("kind", "a", "b", "c", "d")))
        ri = temporal_robustness(t, x[:, i : i + 1], s)
        np.testing.assert_array_equal(ri.robustness, r.robustness[i : i + 1])


def test_argtime_attains_robustness():
    rng = np.random.default_rng(11)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.0, 49))])
    spec = _random_specs(rng, 200, t)
    x = rng.standard_normal((50, 200))
    r = temporal_robustness(t, x, spec)
    ok = ~r.empty_window
    k = np.searchsorted(t, r.argtime[ok])
    np.testing.assert_array_equal(x[k, np.flatnonzero(ok)], r.robustness[ok])


# ---------------------------------------------------------------------------------------
# Range minima and a brute-force reference of the definition (any grid, including F G on
# non-uniform grids, which rtamt cannot check)


def _brute(t, x, kind, a, b, c, d):
    """The definition, sample by sample, in plain Python; None for an empty window."""
    tol = lambda v: 1e-9 * max(1.0, abs(v))  # noqa: E731
    win = lambda lo, hi: [k for k in range(len(t)) if lo - tol(lo) <= t[k] <= hi + tol(hi)]  # noqa: E731
    J = win(a, b)
    if not J or a < t[0] - tol(a) or b > t[-1] + tol(b):
        return None
    if kind == KIND_G:
        return min(x[k] for k in J)
    if kind == KIND_F:
        return max(x[k] for k in J)
    inner = []
    for j in J:
        lo, hi = t[j] + c, t[j] + d
        W = win(lo, hi)
        if not W or hi > t[-1] + tol(hi):
            return None
        inner.append(min(x[k] for k in W))
    return max(inner)


@pytest.mark.parametrize("seed", range(6))
def test_range_min_kernels_equal_brute_force(seed):
    from stlagc_cli.monitor.range_minima import choose_range_min, range_min_sparse, range_min_split, split_points

    rng = np.random.default_rng(seed)
    R, m, Q = int(rng.integers(1, 90)), 7, int(rng.integers(1, 30))
    x = rng.standard_normal((R, m))
    lo = np.sort(rng.integers(0, R, Q))
    length = rng.integers(1, R + 1, Q) if seed % 2 else np.full(Q, int(rng.integers(1, R + 1)))
    hi = np.maximum.accumulate(np.minimum(lo + length, R))  # monotone, as [t1+c, t1+d] is
    lo = np.minimum(lo, hi - 1)
    level = np.floor(np.log2(hi - lo)).astype(np.intp)
    ref = np.array([x[lo[q] : hi[q]].min(axis=0) for q in range(Q)])
    np.testing.assert_array_equal(range_min_split(x, lo, hi, split_points(lo, hi)), ref)
    np.testing.assert_array_equal(range_min_sparse(x, lo, hi, level), ref)
    method, _ = choose_range_min(lo, hi, level, R)
    assert method in ("split", "sparse")


def test_range_min_scheme_choice():
    from stlagc_cli.monitor.temporal_robustness import plan_windows

    t = np.linspace(0, 30, 201)
    assert plan_windows(t, KIND_FG, 0.0, 20.0, 0.0, 0.0).method == "sparse"  # 1-sample windows
    assert plan_windows(t, KIND_FG, 0.0, 20.0, 0.0, 10.0).method == "split"
    t = np.concatenate([np.linspace(0, 1, 150), np.linspace(1.5, 30, 20)])  # dense, then sparse
    assert plan_windows(t, KIND_FG, 0.0, 20.0, 0.0, 10.0).method == "split"


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_equals_brute_force_on_nonuniform_grids(data):
    K = data.draw(st.integers(1, 25))
    steps = data.draw(st.lists(st.sampled_from([0.1, 0.25, 0.3, 0.5, 1.0, 2.0]), min_size=K - 1, max_size=K - 1))
    t = np.concatenate([[0.0], np.cumsum(steps)]) if K > 1 else np.zeros(1)
    bound = st.floats(0.0, float(t[-1]) + 1.0, allow_nan=False)
    A = data.draw(st.integers(1, 6))
    kinds, iv = [], []
    for _ in range(A):
        kind = data.draw(st.sampled_from([KIND_G, KIND_F, KIND_FG]))
        on_grid = st.sampled_from(list(t))
        a, b = sorted((data.draw(st.one_of(on_grid, bound)), data.draw(st.one_of(on_grid, bound))))
        c, d = sorted((data.draw(st.one_of(on_grid, bound)), data.draw(st.one_of(on_grid, bound))))
        if kind != KIND_FG:
            c = d = 0.0
        kinds.append(kind)
        iv.append((a, b, c, d))
    iv = np.array(iv)
    spec = TemporalSpec(np.array(kinds), iv[:, 0], iv[:, 1], iv[:, 2], iv[:, 3])
    x = np.array(data.draw(st.lists(SIGNAL_VALUES, min_size=K * A, max_size=K * A))).reshape(K, A)
    r = temporal_robustness(t, x, spec)
    for i in range(A):
        ref = _brute(t, x[:, i], kinds[i], *iv[i])
        if ref is None:
            assert r.empty_window[i] and np.isnan(r.robustness[i])
        else:
            assert not r.empty_window[i] and r.robustness[i] == ref
            assert x[np.searchsorted(t, r.argtime[i]), i] == ref
    assert r.success == (not r.empty_window.any())


# ---------------------------------------------------------------------------------------
# Agreement with rtamt


def _fmt(x: float) -> str:
    return repr(round(float(x), 9))


PSI = {
    # name: (rtamt formula over the raw columns, number of columns, our psi from the columns)
    "one": ("(x1 >= 0.5)", 1, lambda X: X[0] - 0.5),
    "and2": ("((x1 >= 0.5) and (x2 <= 1.0))", 2, lambda X: np.minimum(X[0] - 0.5, 1.0 - X[1])),
    "and3": (
        "((x1 >= -0.25) and (x2 <= 1.0) and (x3 >= 0.0))",
        3,
        lambda X: np.minimum(np.minimum(X[0] + 0.25, 1.0 - X[1]), X[2]),
    ),
    "not": ("(not (x1 >= 2.0))", 1, lambda X: 2.0 - X[0]),
}


def _temporal_formula(kind, a, b, c, d, psi):
    if kind == KIND_G:
        return f"always[{_fmt(a)},{_fmt(b)}]{psi}"
    if kind == KIND_F:
        return f"eventually[{_fmt(a)},{_fmt(b)}]{psi}"
    return f"eventually[{_fmt(a)},{_fmt(b)}](always[{_fmt(c)},{_fmt(d)}]{psi})"


# Signal values: tenths in [-5, 5] (ties happen, and every value is exact in rtamt too), or
# occasionally arbitrary floats.
SIGNAL_VALUES = st.one_of(
    st.integers(-50, 50).map(lambda n: n / 10),
    st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False),
)


@st.composite
def _interval_indices(draw, K, kind):
    """Sample indices (ia, ib, ic, id) of a task on a K-sample grid with b + d <= t[K-1]."""
    ia = draw(st.integers(0, K - 1))
    ib = draw(st.integers(ia, K - 1))
    if kind != KIND_FG:
        return ia, ib, 0, 0
    ic = draw(st.integers(0, K - 1 - ib))
    idd = draw(st.integers(ic, K - 1 - ib))
    return ia, ib, ic, idd


@st.composite
def uniform_case(draw):
    """A uniform grid, raw signal columns, and one G, one F and one F G task on the grid."""
    h = draw(st.sampled_from([1.0, 0.5, 0.25, 0.1, 0.2, 0.05]))
    K = draw(st.integers(2, 40))
    tasks = [(kind, draw(_interval_indices(K, kind))) for kind in (KIND_G, KIND_F, KIND_FG)]
    name = draw(st.sampled_from(sorted(PSI)))
    X = np.array([draw(st.lists(SIGNAL_VALUES, min_size=K, max_size=K)) for _ in range(PSI[name][1])])
    return h, K, tasks, name, X


def _check_against_rtamt(t, tasks, name, X, semantics):
    from tests.helpers.rtamt_oracle import rtamt_robustness

    psi_formula, _, psi = PSI[name]
    cols = {f"x{j + 1}": X[j] for j in range(X.shape[0])}
    spec = TemporalSpec(
        kind=np.array([k for k, _ in tasks]),
        a=np.array([iv[0] for _, iv in tasks]),
        b=np.array([iv[1] for _, iv in tasks]),
        c=np.array([iv[2] for _, iv in tasks]),
        d=np.array([iv[3] for _, iv in tasks]),
    )
    values = np.repeat(psi(X)[:, None], len(tasks), axis=1)
    ours = temporal_robustness(t, values, spec)  # all tasks at once, as agents
    assert ours.success, ours.message
    for i, (kind, (a, b, c, d)) in enumerate(tasks):
        formula = _temporal_formula(kind, a, b, c, d, psi_formula)
        theirs = rtamt_robustness(t, cols, formula, semantics=semantics)
        assert abs(ours.robustness[i] - theirs) <= 1e-6, (formula, ours.robustness[i], theirs)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(uniform_case())
def test_agrees_with_rtamt_discrete_time(rtamt_mod, case):
    h, K, tasks, name, X = case
    t = np.arange(K) * h  # as a simulator would produce it: k*h, not decimal-exact
    # bounds as k*h too: e.g. 3*0.1 = 0.30000000000000004 is caught by the window tolerance
    tasks = [(kind, tuple(i * h for i in idx)) for kind, idx in tasks]
    _check_against_rtamt(t, tasks, name, X, "discrete")


@st.composite
def dense_case(draw):
    K = draw(st.integers(2, 30))
    uniform = draw(st.booleans())
    if uniform:
        t = np.arange(K) * draw(st.sampled_from([1.0, 0.5, 0.25]))
    else:
        steps = draw(st.lists(st.sampled_from([0.125, 0.25, 0.5, 1.0, 1.5]), min_size=K - 1, max_size=K - 1))
        t = np.concatenate([[0.0], np.cumsum(steps)])
    # dense rtamt (piecewise-constant signals) matches the sample semantics for G/F with
    # bounds on samples on any grid; for F G only on uniform grids (see tests/helpers/rtamt_oracle.py)
    kinds = (KIND_G, KIND_F, KIND_FG) if uniform else (KIND_G, KIND_F)
    tasks = []
    for kind in kinds:
        ia, ib, ic, idd = draw(_interval_indices(K, kind))
        tasks.append((kind, (t[ia], t[ib], t[ic] if kind == KIND_FG else 0.0, t[idd] if kind == KIND_FG else 0.0)))
    name = draw(st.sampled_from(sorted(PSI)))
    X = np.array([draw(st.lists(SIGNAL_VALUES, min_size=K, max_size=K)) for _ in range(PSI[name][1])])
    return t, tasks, name, X


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(dense_case())
def test_agrees_with_rtamt_dense_time(rtamt_mod, case):
    t, tasks, name, X = case
    _check_against_rtamt(t, tasks, name, X, "dense")


def test_agrees_with_rtamt_on_long_random_windows(rtamt_mod):
    """Seeded random cases with long inner windows (every sparse-table level is used)."""
    rng = np.random.default_rng(2024)
    for trial in range(8):
        h = [0.1, 0.25, 1.0, 0.05][trial % 4]
        K = int(rng.integers(30, 80))
        t = np.arange(K) * h
        tasks = []
        for _ in range(12):
            kind = int(rng.integers(0, 3))
            ia, ib = np.sort(rng.integers(0, K // 2, 2))
            ic, idd = np.sort(rng.integers(0, K - ib, 2)) if kind == KIND_FG else (0, 0)
            tasks.append((kind, (ia * h, ib * h, ic * h, idd * h)))
        name = sorted(PSI)[trial % len(PSI)]
        X = np.round(rng.uniform(-3, 3, (PSI[name][1], K)), 2)
        _check_against_rtamt(t, tasks, name, X, "discrete")


def test_rtamt_oracle_known_values(rtamt_mod):
    from tests.helpers.rtamt_oracle import rtamt_robustness

    t = np.arange(6) * 0.1
    x = X6[:, 0]
    assert rtamt_robustness(t, {"x1": x}, "always[0.2,0.4](x1 >= 0)") == 0.5
    assert rtamt_robustness(t, {"x1": x}, "eventually[0,0.2](always[0.1,0.2](x1 >= 0))") == 0.5
    # without rewriting the bounds, rtamt takes set_sampling_period(h) itself
    assert rtamt_robustness(t, {"x1": x}, "always[0.2,0.4](x1 >= 0)", rescale=False) == 0.5
    # rtamt's own period handling trips on a float step (0.6 / 6 = 0.10000000000000002)
    t7 = np.arange(7) * 0.1
    with pytest.raises(rtamt_mod.RTAMTException, match="multiple of the sampling period"):
        rtamt_robustness(t7, {"x1": np.ones(7)}, "always[0,0.2](x1 >= 0)", rescale=False)
    assert rtamt_robustness(t7, {"x1": np.ones(7)}, "always[0,0.2](x1 >= 0)") == 1.0
    with pytest.raises(ValueError, match="uniform"):
        rtamt_robustness(np.array([0.0, 1.0, 3.0]), {"x1": x[:3]}, "always[0,1](x1 >= 0)")


def test_rtamt_truncates_where_we_report_an_error(rtamt_mod):
    """Documents rtamt's finite-trace convention that our monitor deliberately rejects."""
    from tests.helpers.rtamt_oracle import rtamt_robustness

    t = np.arange(4.0)
    x = np.array([3.0, 2.0, 1.0, 5.0])
    assert rtamt_robustness(t, {"x1": x}, "always[2,10](x1 >= 0)") == 1.0  # min of t=2,3 only
    r = temporal_robustness(t, x[:, None], one(KIND_G, 2, 10))
    assert not r.success and r.empty_window[0]
