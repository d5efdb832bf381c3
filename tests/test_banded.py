"""The band factorisation of BDF's Newton matrix for large sparse systems
(``simulation.integrate.BandedLU``): the solution of ``A x = b`` as SuperLU gives it, for
the rooms' own pattern and for random local patterns on rings (reverse Cuthill-McKee order)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings, strategies as st
from scipy.sparse.linalg import splu

from stlagc_cli.pipeline import check
from stlagc_cli.simulation import integrate as integ
from stlagc_cli.simulation.jacobian import sparsity

SPECS = Path(__file__).resolve().parent.parent / "specs"


def _newton_matrix(pattern, rng, c=0.05):
    J = sp.csc_matrix(pattern, dtype=float)
    J.data = rng.normal(size=J.nnz)
    return (sp.eye(pattern.shape[0], format="csc") - c * J).tocsc(), J


def test_the_rooms_pattern_is_a_narrow_band_in_rcm_order():
    """Rooms on a ring: the natural order spans the whole matrix (room 1 couples to room N),
    reverse Cuthill-McKee folds it into at most 7 sub- and super-diagonals at any N."""
    for n in (200, 5000):
        band = integ.BandedLU(sp.csr_matrix(sparsity(check(SPECS / "rooms.yaml", {"N": n}).plan)))
        assert max(band.kl, band.ku) <= 7 and band.narrow


@given(st.integers(30, 400), st.integers(1, 5), st.integers(0, 2**31 - 1))
@settings(max_examples=30, deadline=None)
def test_banded_solution_equals_superlus(n, reach, seed):
    rng = np.random.default_rng(seed)
    rows, cols = [], []
    for d in range(-reach, reach + 1):  # a local pattern on a ring, with random holes
        keep = rng.random(n) < 0.8
        rows.append(np.arange(n)[keep])
        cols.append(((np.arange(n) + d) % n)[keep])
    pattern = sp.csr_matrix((np.ones(sum(map(len, rows))), (np.concatenate(rows), np.concatenate(cols))),
                            shape=(n, n))
    A, J = _newton_matrix(pattern, rng)
    band = integ.BandedLU(J)
    assert band.narrow and max(band.kl, band.ku) <= 4 * reach + 2
    b = rng.normal(size=n)
    x = band.solve(band.factor(A), b)
    np.testing.assert_allclose(x, splu(A).solve(b), rtol=1e-9, atol=1e-12)
    assert np.abs(A @ x - b).max() < 1e-10


def test_a_matrix_outside_the_band_is_left_to_superlu():
    rng = np.random.default_rng(1)
    n = 50
    pattern = sp.diags([np.ones(n - 1), np.ones(n), np.ones(n - 1)], [-1, 0, 1], format="csr")
    band = integ.BandedLU(pattern)
    A, _ = _newton_matrix(pattern, rng)
    A = (A + sp.csc_matrix(([0.3], ([0], [n - 1])), shape=(n, n))).tocsc()  # a corner entry
    assert band.factor(A) is None


def test_a_large_run_uses_the_band_and_satisfies_the_same_tasks(monkeypatch):
    """rooms N = 100 (sparse: above the dense limit of 64 states) with the threshold lowered: every LU is a band
    factorisation, and the verdict is the SuperLU run's (the trajectories differ by rounding: BENCHMARKS.md,
    "Accuracy of the rooms' trajectory")."""
    result = check(SPECS / "rooms.yaml", {"N": 100})
    superlu = integ.simulate(result.plan, result.funnels)
    factored = []
    real = integ.BandedLU.factor

    def spy(self, A):
        out = real(self, A)
        factored.append(out is not None)
        return out

    monkeypatch.setattr(integ, "BANDED_MIN_STATES", 10)
    monkeypatch.setattr(integ.BandedLU, "factor", spy)
    banded = integ.simulate(result.plan, result.funnels)
    assert factored and all(factored) and len(factored) == banded.stats.lu_decompositions
    assert banded.success and superlu.success
    from stlagc_cli.outputs.results_dir import make_verdict

    a, b = make_verdict(result, superlu)["summary"], make_verdict(result, banded)["summary"]
    assert a["satisfied"] == b["satisfied"] == 100
    assert b["min_robustness"] == pytest.approx(a["min_robustness"], abs=5e-3)
