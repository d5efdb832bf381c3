"""SUNDIALS CVODE as the closed loop's integrator (``solver: CVODE``; optional: ``stlagc[cvode]``).

CVODE (variable-order BDF in C, through ``scikit-sundae``) replaces scipy's per-step Python
bookkeeping by C and reuses its Jacobian over many steps (it refactorises ``I - gamma J``
with a new ``gamma`` instead of re-evaluating ``J``). The run is the one
:func:`stlagc_cli.simulation.integrate._integrate` makes, with the same contract:

* the samples are the verdict's grid ``t_eval``, each one CVODE's own interpolant at that
  time (``CV_NORMAL`` output, SUNDIALS' ``CVodeGetDky``), streamed to ``sink`` in chunks of
  ``chunk_rows`` rows as with scipy;
* the stop margin is CVODE's root function (``eventsfn``, one root, falling): a funnel exit
  is located by SUNDIALS' root finder to ``100 u (|t| + |h|)``, the run stops there and
  the exit is the last sample;
* ``max_steps`` bounds the total number of internal steps (``CVodeSetMaxNumSteps`` with what
  is left of the budget before each output time);
* the linear solver is chosen from the size and the graphs' pattern
  (:func:`linear_solver`): SUNDIALS' dense LU with the coloured Jacobian for a small team, a band
  solver in reverse Cuthill-McKee order (the order :class:`~stlagc_cli.simulation.banded.BandedLU`
  uses; CVODE's band difference quotient then needs ``kl + ku + 1`` right-hand sides per
  Jacobian) when the reordered pattern is narrow, else SuperLU_MT with the coloured Jacobian;
* BDF stability limit detection is on (``CVodeSetStabLimDet``): the robots' loop has
  oscillatory modes that orders 3-5 of BDF, not A-stable, do not damp; without it CVODE
  crawls into the step budget there (BENCHMARKS.md, issue 26).

The numbers differ from LeanBDF's by the two integrators' errors (both converge to the same
run as the tolerances shrink; tests/test_cvode.py). CVODE is not the default
(``benchmarks/bench_stiff.py``, BENCHMARKS.md, issue 26): whole process it is 0.65-0.84x
LeanBDF on 10^5 rooms but 1.13x on 10^6 (its band difference quotients), it ties or loses
on example1 and up to 10^4 rooms (1.6x on 3000), is 3.8e-4 off the robots' reference
robustness where LeanBDF is within 1e-7, and on 10^4 rooms under the valve limit its run
leaves a funnel at t = 0.89 that LeanBDF's does not leave: a verdict that changes with the
integrator. ``compile --emit`` does not copy this module and refuses a CVODE run.

scikit-sundae reports only the right-hand sides and Jacobians; the steps and the
factorisations (``CVodeGetNumSteps``, ``CVodeGetNumLinSolvSetups``) and the step budget are
read from and set on the CVODE memory through ``ctypes`` (:class:`_Memory`), which checks
the pointer it reads before using it (and reports None when it cannot).
"""

from __future__ import annotations

import ctypes
import dataclasses
import glob
import os
import time
import warnings

import numpy as np
import scipy.sparse as sp

from .banded import BANDED_MAX_WIDTH, BandedLU
from .jacobian import DENSE_LIMIT

#: the linear solvers :func:`integrate_cvode` can use (``"auto"``: :func:`linear_solver`)
LINEAR_SOLVERS = ("dense", "band", "sparse")


def available() -> bool:
    """Whether scikit-sundae (CVODE) can be imported."""
    try:
        import sksundae.cvode  # noqa: F401
    except ImportError:
        return False
    return True


@dataclasses.dataclass(frozen=True)
class CVODEStatus:
    """What :func:`stlagc_cli.simulation.kernel.run_outcome` and the statistics read of a
    finished CVODE run (the attributes scipy's solvers have).

    Attributes
    ----------
    status : "finished", "failed" or "step budget"
    t : the time the run ended at
    njev : Jacobians evaluated (the coloured ones, or CVODE's band difference quotients)
    nlu : factorisations of ``I - gamma J`` (None when the CVODE memory could not be read)
    linear_solver : "dense", "band" or "sparse"
    flag_message : SUNDIALS' message for a failure, "" otherwise
    """

    status: str
    t: float
    njev: int = 0
    nlu: int | None = None
    linear_solver: str = ""
    flag_message: str = ""


class _Memory:
    """The CVODE memory block behind a scikit-sundae solver, for the counters and settings
    scikit-sundae does not expose. The Cython object ``_CVODE`` starts with its memory
    pointer then its SUNDIALS context (after the Python header and the method table); the
    memory block starts with that same context, which is checked before anything is called."""

    def __init__(self, solver):
        self.mem = None
        try:
            import sksundae

            inner = solver._CVODE__CVODE
            mem = ctypes.c_void_p.from_address(id(inner) + 24).value
            ctx = ctypes.c_void_p.from_address(id(inner) + 32).value
            if not mem or not ctx or ctypes.c_void_p.from_address(mem).value != ctx:
                return
            libs = os.path.join(os.path.dirname(sksundae.__file__), os.pardir, "scikit_sundae.libs")
            found = glob.glob(os.path.join(libs, "libsundials_cvode*.so*"))
            if not found:
                return
            self.lib = ctypes.CDLL(found[0])
            self.mem = ctypes.c_void_p(mem)
        except (AttributeError, OSError, ImportError):
            self.mem = None

    def count(self, name: str) -> int | None:
        if self.mem is None:
            return None
        value = ctypes.c_long()
        if getattr(self.lib, name)(self.mem, ctypes.byref(value)) < 0:
            return None
        return int(value.value)

    def limit_steps(self, steps: int) -> bool:
        """Let the next output take at most ``steps`` (>= 1) internal steps."""
        return self.mem is not None and self.lib.CVodeSetMaxNumSteps(self.mem, ctypes.c_long(steps)) >= 0


def rcm_band(pattern: sp.spmatrix) -> tuple[np.ndarray, int, int]:
    """``(perm, kl, ku)``: the reverse Cuthill-McKee order of ``pattern`` (n, n) and its sub-
    and super-diagonals in that order, as :class:`BandedLU` (LeanBDF's band LU) computes them."""
    band = BandedLU(pattern)
    return band.perm, band.kl, band.ku


def linear_solver(n: int, pattern: sp.spmatrix | None) -> str:
    """The linear solver of a run of ``n`` states with Jacobian pattern ``pattern``: dense up
    to ``DENSE_LIMIT`` states (a dense LU of a few dozen states costs less than sparse
    bookkeeping, as for LeanBDF), band when the pattern in reverse Cuthill-McKee order has at most
    ``BANDED_MAX_WIDTH`` sub- and super-diagonals, else sparse."""
    if n <= DENSE_LIMIT or pattern is None:
        return "dense"
    _, kl, ku = rcm_band(pattern)
    return "band" if max(kl, ku) <= BANDED_MAX_WIDTH else "sparse"


def cvode_run(rhs, margin, x0, horizon, t_eval, options, coloured, pattern, sink, rows, phases, where=None,
              linsolver="auto", settings=None):
    """``(t, x, stop, steps, status, jac)``: :func:`integrate_cvode` as ``integrate.simulate``
    runs it for ``solver: CVODE``, with the options' tolerances and step budget, the coloured
    Jacobian (``coloured()``, its time in ``phases["jacobian"]``) unless the band solver
    differences CVODE's way (``jac`` None then); ``linsolver`` and ``settings`` as
    :func:`integrate_cvode` takes them (the benchmarks try others); ``[bad-option]`` at ``where`` (a
    :class:`~stlagc_cli.diagnostics.Span`) when scikit-sundae is not installed."""
    if not available():
        from ..diagnostics import UNKNOWN_SPAN, UsageError, error

        raise UsageError(error(
            "bad-option", "simulation.solver 'CVODE' needs scikit-sundae (SUNDIALS CVODE), which is not installed",
            where or UNKNOWN_SPAN, hint="pip install 'stlagc[cvode]' (or scikit-sundae), or choose solver: BDF"))
    kind = linear_solver(len(x0), pattern) if linsolver == "auto" else linsolver
    jac = coloured() if options.jacobian == "coloured" and kind != "band" else None
    timed_jac = None
    if jac is not None:
        def timed_jac(t, x):
            start = time.perf_counter()
            try:
                return jac(t, x)
            finally:
                phases["jacobian"] += time.perf_counter() - start
    t, X, stop, steps, status = integrate_cvode(rhs, margin, x0, horizon, t_eval, options.rtol, options.atol,
                                                timed_jac, pattern, options.max_steps, sink, rows, phases, kind,
                                                settings)
    if jac is not None:  # CVODE counts only the Jacobians it asks jacfn for: the same number
        status = dataclasses.replace(status, njev=jac.evaluations)
    return t, X, stop, steps, status, jac


def integrate_cvode(fun, margin, x0, horizon, t_eval, rtol, atol, jac=None, pattern=None, max_steps=None, sink=None,
                    chunk_rows=128, phases=None, linsolver="auto", settings=None):
    """Integrate ``x' = fun(t, x)`` from 0 to ``horizon`` with CVODE, as
    :func:`stlagc_cli.simulation.integrate._integrate` does with scipy: the samples at
    ``t_eval`` (K,), a stop at the first zero of ``margin(t, x)`` (falling), ``max_steps``,
    ``sink``. Returns ``(t, x, stop, steps, status)`` with ``x`` (K', n) or None (streamed),
    ``stop = (t_exit, x_exit)`` or None, ``steps`` CVODE's internal steps (None when its memory
    could not be read), ``status`` a :class:`CVODEStatus`.

    ``jac(t, x)`` is the coloured Jacobian (:class:`~stlagc_cli.simulation.jacobian.ColouredJacobian`):
    dense for the dense solver, sparse on ``pattern`` (n, n) for the sparse one; the band
    solver differences CVODE's own way in the reordered coordinates (scikit-sundae hands a
    user Jacobian an n x n array, which does not fit in memory at 10^5 states). ``settings``:
    more of scikit-sundae's CVODE options (``max_order``, ...; the benchmarks try some).
    """
    from sksundae.cvode import CVODE

    x0 = np.asarray(x0, float)
    n = len(x0)
    kind = linear_solver(n, pattern) if linsolver == "auto" else linsolver
    settings = dict(settings or {})
    stability_limit = settings.pop("stability_limit_detection", True)
    options = {"rtol": rtol, "atol": atol, "method": "BDF", "max_num_steps": 500, **settings}
    perm = inv = None
    if kind == "band":
        perm, kl, ku = rcm_band(pattern)
        inv = np.empty_like(perm)
        inv[perm] = np.arange(n)
        options.update(linsolver="band", lband=kl, uband=ku)
    elif kind == "sparse":
        S = sp.csc_matrix(pattern, dtype=float)
        S.sum_duplicates()
        S.sort_indices()
        options.update(linsolver="sparse", sparsity=S)
        if jac is not None:
            options["jacfn"] = _sparse_jacfn(jac, S)
    elif kind == "dense":
        options.update(linsolver="dense")
        if jac is not None:
            def jacfn(t, y, yp, JJ):
                J = jac(t, y)
                JJ[:, :] = J.toarray() if sp.issparse(J) else J
            options["jacfn"] = jacfn
    else:
        raise ValueError(f"unknown CVODE linear solver {kind!r} (one of {', '.join(LINEAR_SOLVERS)})")

    if perm is None:
        def rhsfn(t, y, yp):
            yp[:] = fun(t, y)

        def state(y):
            return y
    else:
        def rhsfn(t, y, yp):
            yp[:] = fun(t, y[inv])[perm]

        def state(y):
            return y[inv]

    eventsfn = _StopEvent(margin, state)
    with warnings.catch_warnings():  # "the custom sparse Jacobian will be ignored in favour of jacfn": as meant
        warnings.simplefilter("ignore", UserWarning)
        solver = CVODE(rhsfn, eventsfn=eventsfn, num_events=1, **options)

    start = 1 if len(t_eval) and t_eval[0] <= 0.0 else 0
    ts = np.empty(len(t_eval) - start + 2)
    xs = np.empty((len(ts) if sink is None else max(1, chunk_rows), n))
    row = base = 0

    def put(tk, xk):
        nonlocal row, base
        if row - base == len(xs):
            sink(ts[base:row], xs)
            base = row
        ts[row], xs[row - base] = tk, xk
        row += 1

    memory = None  # read once CVODE is set up (_Memory)

    def finish(stop, outcome="finished", t_end=horizon, message=""):
        counts = (0, 0, 0) if memory is None else tuple(memory.count(name) for name in (
            "CVodeGetNumSteps", "CVodeGetNumLinSolvSetups", "CVodeGetNumJacEvals"))  # None: unread
        status = CVODEStatus(outcome, float(t_end), counts[2] or 0, counts[1], kind, message)
        if sink is None:
            return ts[:row], xs[:row], stop, counts[0], status
        sink(ts[base:row], xs[:row - base])
        return ts[:row], None, stop, counts[0], status

    put(0.0, x0)
    if margin(0.0, x0) <= 0.0:  # already at the edge: stopped at t = 0, as _integrate does
        return finish((0.0, x0.copy()), t_end=0.0)
    y0 = x0[perm] if perm is not None else x0
    solver.init_step(0.0, y0)
    memory = _Memory(solver)
    if stability_limit and memory.mem is not None:
        memory.lib.CVodeSetStabLimDet(memory.mem, ctypes.c_int(1))
    outputs: list[float | None] = [float(tk) for tk in t_eval[start:]]
    if not outputs or outputs[-1] < horizon:
        outputs.append(None)  # on to the horizon without a sample, as scipy's run does
    t_now = 0.0
    for tk in outputs:
        if max_steps is not None:
            done = memory.count("CVodeGetNumSteps")
            if done is not None and done >= max_steps:
                return finish(None, "step budget", solver_time(memory, t_now))
            memory.limit_steps(max_steps - done if done is not None else max_steps)  # unread: per output time
        result = solver.step(horizon if tk is None else tk, "normal", horizon)
        t_now = float(result.t)
        if result.status == 2:  # CV_ROOT_RETURN: the margin reached 0
            xe = state(result.y)
            if t_now > ts[row - 1]:
                put(t_now, xe)
            return finish((t_now, np.array(xe, float)), t_end=t_now)
        if result.status == -1:  # CV_TOO_MUCH_WORK: the step budget
            return finish(None, "step budget", t_now)
        if result.status < 0:
            return finish(None, "failed", t_now, str(result.message))
        if tk is not None:
            put(tk, state(result.y))
    return finish(None)


class _StopEvent:
    """CVODE's root function ``eventsfn(t, y, g)``: the stop margin at the state of ``y``
    (``state`` undoes the band solver's reordering). An object rather than a function so
    that what scikit-sundae reads from it, scipy's event attributes, are declared."""

    def __init__(self, margin, state):
        self.margin, self.state = margin, state
        self.terminal = [True]  # the root ends the run
        self.direction = [-1]  # falling: the margin reaching 0 from above

    def __call__(self, t, y, g):
        value = self.margin(t, self.state(y))
        g[0] = value if np.isfinite(value) else 1.0  # inf: nothing stops the run


def solver_time(memory: _Memory, fallback: float) -> float:
    if memory.mem is None:
        return fallback
    value = ctypes.c_double()
    return float(value.value) if memory.lib.CVodeGetCurrentTime(memory.mem, ctypes.byref(value)) >= 0 else fallback


def _sparse_jacfn(jac, S: sp.csc_matrix):
    """CVODE's sparse ``jacfn``: the coloured Jacobian's values in the CSC order of ``S``."""

    def jacfn(t, y, yp, JJ):
        J = sp.csc_matrix(jac(t, y))
        J.sum_duplicates()
        J.sort_indices()
        if J.nnz == S.nnz and np.array_equal(J.indices, S.indices) and np.array_equal(J.indptr, S.indptr):
            JJ[:] = J.data
        else:  # a structure that differs from the pattern's (not expected): place it entry by entry
            JJ[:] = _scatter(J, S)

    return jacfn


def _scatter(J: sp.csc_matrix, S: sp.csc_matrix) -> np.ndarray:
    """``J``'s values at the entries of ``S``, in ``S``'s CSC order (0 where ``J`` has none)."""
    rows, cols = S.indices, np.repeat(np.arange(S.shape[1]), np.diff(S.indptr))
    return np.asarray(J[rows, cols]).ravel()
