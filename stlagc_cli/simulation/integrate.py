"""Integrating the closed loop: a pure function of (plan, funnels, initial state, options).

The loop is stiff (DESIGN.md: RK45 needed ~550 times the evaluations of BDF on 20
rooms), so the default solver is BDF with the graph-coloured Jacobian of
``stlagc_cli.simulation.jacobian``. The trajectory is sampled on the verification grid
(``stlagc_cli.monitor.temporal_robustness.sample_times``) through ``t_eval``: nothing of size
steps x n is kept, so memory stays ``K x n``; with ``stream`` (``stlagc simulate --out``,
``stlagc_cli.outputs.streaming``) the samples go to disk in chunks and not even that.

A funnel exit is a terminal event: the run stops there and reports
"agent i left its funnel at t = ..." instead of integrating into NaNs. With
``options.simulation.on_funnel_exit: continue`` it is not: the controller holds the
normalised error just inside the edge (``kernel.EDGE``), outside Theorem ``theorem``, the
run goes on to the horizon (only a singular ``g g^T`` stops it), and the exits are read
from the samples afterwards, so that a cascade of broken contracts can be seen and blamed. The stopping
rule and the events are :mod:`stlagc_cli.simulation.kernel`'s (the emitted program copies
them, with :func:`solver_arguments`, :class:`LeanBDF`, :func:`_integrate` and :func:`_root`).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.integrate import BDF, DOP853, LSODA, RK45, Radau
from scipy.linalg import get_lapack_funcs
from scipy.optimize import brentq
from scipy.sparse.linalg import splu

from ..analysis import psi_robustness as robustness
from ..monitor import temporal_robustness as verify
from ..monitor.blame import first_exits
from . import kernel
from ..compiler.control import ControlPlan
from ..compiler.deployment_plan import DeploymentPlan
from ..limits import Limits
from .controller import ClosedLoop
from .deployed_loop import DeployedLoop, disturbance_signal
from .background import BACKGROUND_MIN_STATES, BackgroundSink
from .between import StepInterpolants
from .banded import BANDED_MIN_STATES, BandedLU
from .cvode import cvode_run
from .funnel_bounds import funnel_bounds
from .stats import SolverStats
from .jacobian import ColouredJacobian, dense_jacobian, sparsity
from ..compiler.plan import TRUE_KIND, Plan
from ..compiler.budget import refuse_if_too_large
from ..diagnostics import Span
from ..language.scenario import SimulationOptions
from ..analysis.synthesis import Funnels


@dataclasses.dataclass(frozen=True, eq=False)
class SimulationResult:
    """A sampled closed-loop run.

    Attributes
    ----------
    t : (K,) sample times [time units of the scenario]
    x : (K, n) states, laid out as ``plan.layout``
    u : (K, m) inputs
    rho_exact : (K, A) exact robustness of every agent's psi (inf for ``true`` tasks)
    rho_smooth : (K, A) the smooth robustness the funnel constrains
    lower, upper : (K, A) funnel bounds ``rho_max - gamma(t)`` and ``rho_max``
    between : every solver step's interpolant, for the verdict between the samples
        (``stlagc_cli.monitor.refine``); its ``signal`` is None above 64 MiB of them
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    rho_exact: np.ndarray
    rho_smooth: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    horizon: float
    success: bool
    message: str
    events: tuple[str, ...]
    stats: SolverStats
    left_funnel: tuple[tuple[int, float], ...] = ()  # (agent id, time) of funnel exits
    setup: RunSetup | None = None  # where the run's plant and loop differ from the model's
    #: the run between its samples for the verdict (``between.StepInterpolants``; None: not kept)
    between: StepInterpolants | None = None


@dataclasses.dataclass(frozen=True, eq=False)
class RunSetup:
    """What a run changed about the paper's closed loop, as the hypotheses ledger reads it.

    Attributes
    ----------
    plant_parameters : parameter names whose plant value differs from the controller's model
    disturbance_columns : (c,) state columns a disturbance ``w(t)`` pushes (empty: none)
    saturation : the global clip ``(lo, hi)`` of ``options.simulation.saturation`` (or a
        deployment's), None without one
    on_funnel_exit : ``"stop"`` or ``"continue"``
    control : the run's :class:`~stlagc_cli.compiler.control.ControlPlan` (control clocks,
        delays, the network), None for the continuous loop
    """

    plant_parameters: tuple[str, ...] = ()
    disturbance_columns: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    saturation: tuple[float, float] | None = None
    on_funnel_exit: str = "stop"
    control: ControlPlan | None = None


def temporal_spec(plan: Plan) -> verify.TemporalSpec:
    A = plan.layout.n_agents
    kind = np.zeros(A, np.int8)
    a, b, c, d = (np.zeros(A) for _ in range(4))
    for t in plan.tasks:
        kind[t.agents] = 0 if t.kind == TRUE_KIND else t.kind
        a[t.agents], b[t.agents], c[t.agents], d[t.agents] = t.a, t.b, t.c, t.d
    return verify.TemporalSpec(kind, a, b, c, d)


def default_horizon(plan: Plan, options: SimulationOptions) -> float:
    if options.horizon is not None:
        return float(options.horizon)
    return verify.horizon(temporal_spec(plan)) + options.margin


def sample_grid(plan: Plan, options: SimulationOptions, streamed: bool = False) -> tuple[float, float, np.ndarray]:
    """``(horizon, resolution, t_eval)``: the verdict's samples, a uniform grid of
    ``resolution`` (default horizon / 400) plus every task interval's end points; refused
    (``[too-large]``) when the run would not fit in memory, ``streamed`` or held whole."""
    horizon = default_horizon(plan, options)
    resolution = options.resolution or horizon / 400.0
    # A horizon shorter than the tasks is allowed (a partial run): the verdict then marks
    # the windows that reach past the data; only end points inside the run are samples.
    ends = [e for e in verify.task_endpoints(temporal_spec(plan)) if e <= horizon]
    refuse_if_too_large("the samples of the run", plan.layout.n_agents, plan.layout.n_state, plan.layout.n_input,
                        horizon / resolution + 1 + len(ends), plan.samples_span(options),
                        hint="choose a coarser simulation.resolution (default: horizon / 400)", streamed=streamed)
    return horizon, resolution, verify.sample_times(horizon, resolution, ends)


class ProgressBar:
    """A one-line progress bar on stderr, shown only after the run has taken a second."""

    def __init__(self, horizon: float, enabled: bool):
        self.horizon, self.enabled = horizon, enabled
        self.start = time.perf_counter()
        self.last = 0.0
        self.shown = False

    def update(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.start < 1.0 or now - self.last < 0.2:
            return
        self.last, self.shown = now, True
        frac = min(1.0, max(0.0, t / self.horizon))
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\rsimulating [{bar:<30}] t = {t:8.3f} / {self.horizon:g}  ({now - self.start:5.1f} s)")
        sys.stderr.flush()

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def simulate(plan: Plan, funnels: Funnels, x0: np.ndarray | None = None, options: SimulationOptions | None = None,
             *, progress: bool = False, float_path: bool = True, deployment: DeploymentPlan | None = None,
             plant: Plan | None = None, stream=None, limits: Limits | None = None) -> SimulationResult:
    """Run the closed loop of eq. ``controller`` from ``x0`` (default: the scenario's) and sample it.

    ``float_path=False`` evaluates every state on the vectorised numpy path (the same
    trajectory bit for bit; the benchmarks and tests compare the two).

    With ``deployment`` the plant differs from the controller's model (``stlagc_cli.simulation.deployed_loop``):
    it starts from ``deployment.x0`` (unless ``x0`` is given), has the dynamics of ``plant``
    (the scenario compiled with ``deployment.parameters``), is pushed by the disturbance and
    limited by ``deployment.saturation``; the controller is the one of ``plan`` and ``funnels``.

    With ``stream`` (a :class:`stlagc_cli.outputs.streaming.RunStore`), the samples are
    written out in chunks of ``stream.time_chunk`` samples as the integrator passes them,
    never held whole: ``stream.write(t, x, u, rho_exact, rho_smooth)`` per chunk, and the
    result's arrays are what ``stream.finish(K)`` returns (numpy for a run the store held in
    memory, lazy zarr arrays on disk for one it streamed); the funnel bounds,
    closed-form in ``t``, are :class:`~stlagc_cli.simulation.funnel_bounds.FunnelBound`
    (computed when read, never stored). The numbers are the same as without it.

    ``limits`` (:class:`~stlagc_cli.limits.Limits`): the bytes of step interpolants kept for
    the verdict, the size from which a streamed run samples on a second thread (None: the
    defaults, ``between.INTERPOLANT_BYTES`` and ``BACKGROUND_MIN_STATES`` read now).
    """
    options, x0 = run_start(plan, options, x0, deployment)
    horizon, resolution, t_eval = sample_grid(plan, options, streamed=stream is not None)
    loop = integrated_loop(plan, funnels, options, horizon, float_path, deployment, plant)
    if plan.control is not None and plan.control.changes_the_loop:  # control: / network: (simulation/sampled.py)
        from .sampled import simulate_sampled
        result = simulate_sampled(plan, funnels, loop, x0, options, horizon, resolution, t_eval, stream)
        return dataclasses.replace(result, setup=run_setup(plan, options, deployment, plant))
    bar = ProgressBar(horizon, progress)

    phases = dict.fromkeys(PHASES, 0.0)  # where the run's time goes, s (stats["phases_s"])

    def rhs(t, x):
        bar.update(t)
        start = time.perf_counter()
        dx = loop(t, x)
        phases["rhs"] += time.perf_counter() - start
        return dx

    def coloured():
        dense = dense_jacobian(options.solver, plan.layout.n_state)
        return ColouredJacobian.of_pattern(loop, sparsity(plan), dense=dense)

    kwargs, jac = solver_arguments(options.solver, options.jacobian, options.newton_tol, coloured,
                                   lambda: sparsity(plan))
    if callable(kwargs.get("jac")):
        kwargs["jac"] = timed(kwargs["jac"], phases, "jacobian")
    t0 = time.perf_counter()
    events = kernel.initial_events(loop.funnel_margin, x0)
    continuing = options.on_funnel_exit == "continue"
    margin = kernel.stop_margin(loop.input_measures, loop.funnel_margin, x0, not continuing)
    sink, background, rows = sample_sink(plan, loop, stream, phases,
                                         BACKGROUND_MIN_STATES if limits is None else limits.background_min_states)
    interpolants = StepInterpolants(plan, plan.layout.n_state, None if limits is None else limits.interpolant_bytes)
    between: StepInterpolants | None = interpolants  # what the result keeps
    try:
        if options.solver == "CVODE":  # SUNDIALS (simulation/cvode.py), its own linear solver and Jacobian
            between = None  # CVODE's interpolant is not kept: the verdict decides on the samples and says so
            t, X, stop, steps, solver, jac = cvode_run(rhs, margin, x0, horizon, t_eval, options, coloured,
                                                       sparsity(plan), sink, rows, phases,
                                                       Span(plan.file, 0, 0, 0, 0))
        else:
            t, X, stop, steps, solver = _integrate(rhs, margin, x0, horizon, t_eval, SCIPY_SOLVERS[options.solver],
                                                   options.rtol, options.atol, kwargs, options.max_steps, sink,
                                                   rows, phases, interpolants.keeping)
        if background is not None:
            background.close()
    except BaseException:
        if background is not None:
            background.abandon()
        raise
    wall = time.perf_counter() - t0
    # Sampled in the background, "samples" and "writing" ran beside the rest: the solver's
    # wall time is the other phases plus the time spent waiting for the worker.
    concurrent = ("samples", "writing") if background is not None else ()
    if background is not None:
        phases["waiting"] = background.waiting
    bar.close()
    success, message, left = kernel.run_outcome(solver, stop, events, loop.families, loop.groups, loop.agent_ids, x0,
                                                steps)
    X, U, rho_e, rho_s, lower, upper = run_samples(plan, funnels, loop, t, X, stream)
    if continuing:
        left = sampled_exits(t, rho_s, lower, upper, funnels.active, loop.agent_ids, events)
        if left and success:
            message += f"; {len(left)} agent(s) left their funnels (on_funnel_exit: continue, outside Theorem theorem)"
    stats = SolverStats(
        method=options.solver, rhs_evaluations=int(loop.evaluations),
        jacobian_evaluations=int(getattr(solver, "njev", 0) if jac is None else jac.evaluations),
        colours=int(jac.n_colours) if jac is not None else None,
        lu_decompositions=None if getattr(solver, "nlu", 0) is None else int(getattr(solver, "nlu", 0)),
        steps=steps, wall_time_s=wall,
        phases_s=dict(phases, other=max(0.0, wall - sum(v for k, v in phases.items() if k not in concurrent))),
        sampling="background" if background is not None else "inline",
        status="ok" if success else "stopped", message=message,
        rtol=options.rtol, atol=options.atol, samples=int(len(t)), resolution=resolution,
        saturation=list(options.saturation) if options.saturation is not None else None,
        on_funnel_exit=options.on_funnel_exit,
        linear_solver=solver.linear_solver if options.solver == "CVODE" else None)
    return SimulationResult(t, X, U, rho_e, rho_s, lower, upper, horizon, success, message, tuple(events), stats,
                            tuple(left), run_setup(plan, options, deployment, plant), between)


def run_start(plan: Plan, options: SimulationOptions | None, x0: np.ndarray | None,
              deployment: DeploymentPlan | None) -> tuple[SimulationOptions, np.ndarray]:
    """``(options, x0)`` of a run: the scenario's unless given, the deployment's input limits
    and initial state in place of the model's."""
    options = options or plan.options.simulation
    if deployment is not None and deployment.saturation is not None:
        options = options.model_copy(update={"saturation": deployment.saturation})
    if x0 is None:
        x0 = (deployment.x0 if deployment is not None else plan.x0).copy()
    return options, np.asarray(x0, float)


def integrated_loop(plan: Plan, funnels: Funnels, options: SimulationOptions, horizon: float, float_path: bool,
                    deployment: DeploymentPlan | None, plant: Plan | None) -> ClosedLoop | DeployedLoop:
    """The loop a run integrates: ``plan``'s controller (eq. ``controller``) on the model, or,
    with a ``plant`` or a disturbance, on the deployed plant (:class:`DeployedLoop`)."""
    controller = ClosedLoop(plan, funnels, options.saturation, float_path=float_path)
    if plant is None and (deployment is None or deployment.disturbance is None):
        return controller
    dist = None
    if deployment is not None and deployment.disturbance is not None:
        d = deployment.disturbance
        dist = (deployment.disturbance_columns, disturbance_signal(
            d.kind, d.bound, d.hold, d.period, d.seed, d.sample, len(deployment.disturbance_columns), horizon))
    return DeployedLoop(controller,
                        ClosedLoop(plant, funnels, None, float_path=float_path) if plant is not None else None,
                        dist)


def sample_sink(plan: Plan, loop, stream, phases: dict, background_min_states: int = BACKGROUND_MIN_STATES):
    """``(sink, background, rows)``: where the integrator hands its samples, ``rows`` at a time.

    Without ``stream`` none (``sink`` None: the samples are kept); with it, each block's
    signals computed and written to ``stream`` inline, or from ``background_min_states``
    states on a second thread (``background``, a :class:`BackgroundSink`, else None)."""
    if stream is None:
        return None, None, 128

    def sink(t_rows, x_rows):
        start = time.perf_counter()
        signals = sample_signals(plan, loop, t_rows, x_rows)
        phases["samples"] += time.perf_counter() - start
        timed(stream.write, phases, "writing")(t_rows, x_rows, *signals)

    if plan.layout.n_state >= background_min_states:  # beside the integrator
        background, rows = background_sampler(plan, loop, stream, phases)
        return background.put, background, rows
    return sink, None, stream.time_chunk


def run_samples(plan: Plan, funnels: Funnels, loop, t: np.ndarray, X, stream):
    """``(X, U, rho_exact, rho_smooth, lower, upper)`` of a run on the samples ``t``: computed
    from the kept states ``X``, or what ``stream`` wrote (``stream.finish``) and the funnel
    bounds computed when read."""
    if stream is None:
        return (X, *sample_arrays(plan, funnels, loop, t, X))
    arrays = stream.finish(len(t))
    X, U, rho_e, rho_s = (arrays[k] for k in ("x", "u", "rho_psi", "rho_smooth"))
    lower, upper = funnel_bounds(funnels.values, t)
    return X, U, rho_e, rho_s, lower, upper


def run_setup(plan: Plan, options: SimulationOptions, deployment: DeploymentPlan | None, plant: Plan | None
              ) -> RunSetup:
    """The :class:`RunSetup` of a run of ``plan``'s controller on ``plant`` (None: the model)."""
    changed: tuple[str, ...] = ()
    if plant is not None:
        nominal, actual = dict(plan.parameters), dict(plant.parameters)
        changed = tuple(sorted(k for k in set(nominal) | set(actual) if nominal.get(k) != actual.get(k)))
    columns = np.zeros(0, np.int64)
    if deployment is not None and deployment.disturbance is not None:
        columns = np.asarray(deployment.disturbance_columns, np.int64)
    sat = (float(options.saturation[0]), float(options.saturation[1])) if options.saturation is not None else None
    control = plan.control if plan.control is not None and plan.control.changes_the_loop else None
    return RunSetup(changed, columns, sat, options.on_funnel_exit, control)


def sampled_exits(t, rho, lower, upper, active, agent_ids, events, listed=10):
    """``(agent id, time)`` of every agent's first sample outside its funnel, in time order; the
    first ``listed`` are also added to ``events`` (a run that continued past its exits)."""
    exits = first_exits(t, rho, lower, upper, active)
    who = np.flatnonzero(np.isfinite(exits))
    who = who[np.lexsort((who, exits[who]))]
    left = [(int(agent_ids[a]), float(exits[a])) for a in who]
    for agent_id, te in left[:listed]:
        events.append(f"agent {agent_id} left its funnel at t = {te:.6g} (the run continued: on_funnel_exit: "
                      "continue, outside Theorem theorem)")
    if len(left) > listed:
        events.append(f"... and {len(left) - listed} more agents left their funnels")
    return left


def background_sampler(plan: Plan, loop, stream, phases: dict, rows: int = 8) -> tuple[BackgroundSink, int]:
    """``(sink, rows)``: a :class:`~stlagc_cli.simulation.background.BackgroundSink` that samples
    every ``rows`` samples as the integrator hands them over (small pieces, so that the work
    overlaps the integration finely) and writes the store a whole ``stream.time_chunk`` at a
    time, as the inline sink does: the same rows in the same writes."""
    pending: list[tuple] = []

    def flush():
        if pending:
            parts = [np.concatenate(p) for p in zip(*pending)]
            pending.clear()
            timed(stream.write, phases, "writing")(*parts)

    def work(t_rows, x_rows):
        start = time.perf_counter()
        pending.append((t_rows, x_rows, *sample_signals(plan, loop, t_rows, x_rows)))
        phases["samples"] += time.perf_counter() - start
        if sum(len(p[0]) for p in pending) >= stream.time_chunk:
            flush()

    rows = max(1, min(rows, stream.time_chunk))
    while stream.time_chunk % rows:  # pieces that add up to whole store chunks
        rows -= 1
    return BackgroundSink(work, flush), rows


def sample_arrays(plan: Plan, funnels: Funnels, loop, t: np.ndarray, X: np.ndarray):
    """``(u, rho_exact, rho_smooth, lower, upper)`` at the samples ``t`` (K,), ``X`` (K, n).

    Allocates each (K, m) / (K, A) array once (at 10^5 agents and K = 400, ~0.3 GB each);
    ``upper`` is a read-only broadcast view (``rho_max`` is constant).
    """
    U, rho_e, rho_s = sample_signals(plan, loop, t, X)
    upper = np.broadcast_to(funnels.values["rho_max"], (len(t), plan.layout.n_agents))
    lower = funnel_bounds(funnels.values, t)[0][:, :]  # the streamed run's bounds, materialised
    return U, rho_e, rho_s, lower, upper


def sample_rows(n_state: int) -> int:
    """Samples whose inputs are computed in one batched evaluation. At small N the
    controller's cost per call is Python's (1000 rooms: 0.15 s row by row, 0.03 s in blocks
    of 64); at large N a block's scatter ``acc[..., cols] += w`` leaves the cache (10^5
    rooms: 0.56 s per 40 rows in blocks against 0.34 s row by row), so blocks hold at most
    2^16 values (512 kB) and from 65,536 states it is row by row."""
    return max(1, min(64, (1 << 16) // max(1, n_state)))


def sample_signals(plan: Plan, loop, t: np.ndarray, X: np.ndarray):
    """``(u, rho_exact, rho_smooth)`` at the samples ``t`` (K,), ``X`` (K, n).

    Rows are independent (the inputs in blocks of :func:`sample_rows` samples, element by
    element one row's arithmetic): the rows of a chunk come out bitwise equal to the same
    rows of the whole run.
    """
    U = kernel.input_samples(loop.inputs, t, X, plan.layout.n_input, sample_rows(plan.layout.n_state))
    A = plan.layout.n_agents
    rho_e = np.full((len(t), A), np.inf)
    rho_s = np.full((len(t), A), np.inf)
    for task in plan.tasks:
        rho_e[:, task.agents] = robustness.exact(task, X)
        rho_s[:, task.agents] = robustness.smooth(task, X, loop.smoothing)
    return U, rho_e, rho_s


def solver_arguments(solver, jacobian, newton_tol, coloured, pattern):
    """``(kwargs, jac)``: the solver's keyword arguments for a Jacobian strategy (``jacobian``:
    "coloured" calls ``coloured()`` for the graph-coloured finite difference, returned as
    ``jac``; "sparse-fd" hands scipy ``pattern()``; "none" lets scipy difference densely) and
    BDF's Newton tolerance (None: scipy's rule). Self-contained: the emitted program copies it."""
    kwargs = {}
    jac = None
    if solver in ("BDF", "Radau", "LSODA") and jacobian == "coloured":
        jac = coloured()
        kwargs["jac"] = jac
    elif solver in ("BDF", "Radau", "LSODA") and jacobian == "sparse-fd":
        kwargs["jac_sparsity"] = pattern()
    if solver == "BDF" and newton_tol is not None:
        kwargs["newton_tol"] = newton_tol
    return kwargs, jac


class LeanBDF(BDF):
    """scipy's BDF with three changes, none of which touches its method.

    * LAPACK's ``getrf``/``getrs`` are called directly for a dense Jacobian: the very
      routines ``scipy.linalg.lu_factor``/``lu_solve`` call, so the same numbers, without the
      wrappers' checks and dispatch, which on the robots' 15 states cost more than the solve
      (~4,300 solves per run). A non-finite Jacobian, which ``lu_factor`` would refuse, is
      not expected: the controller keeps eps and J finite (``EDGE``).
    * A large sparse system whose pattern has a narrow band in reverse Cuthill-McKee order
      (from ``BANDED_MIN_STATES`` states) is factorised as a band matrix (:class:`BandedLU`)
      instead of by SuperLU: the same Newton iteration, a cheaper factorisation.
    * ``newton_tol``, when given (``options.simulation.newton_tol``; default: not given),
      replaces scipy's ``min(0.03, sqrt(rtol))``: when the Newton iteration may stop, in
      units of the local error tolerance. BENCHMARKS.md measures what a looser value saves
      on smooth runs and why it is not the default.

    Self-contained: ``stlagc compile --emit`` copies it.
    """

    def __init__(self, *args, newton_tol=None, **kwargs):
        super().__init__(*args, **kwargs)
        if newton_tol is not None:
            self.newton_tol = newton_tol
        if isinstance(self.J, np.ndarray) and self.y.dtype == np.float64 and hasattr(self, "solve_lu"):
            getrf, getrs = get_lapack_funcs(("getrf", "getrs"), (self.J,))

            def lu(A):
                self.nlu += 1
                factor, piv, _ = getrf(A, overwrite_a=True)
                return factor, piv

            def solve_lu(LU, b):
                return getrs(LU[0], LU[1], b, overwrite_b=True)[0]

            self.lu, self.solve_lu = lu, solve_lu
        elif sp.issparse(self.J) and self.y.dtype == np.float64 and self.n >= BANDED_MIN_STATES:
            band = BandedLU(self.J)
            if band.narrow:
                def lu(A):
                    self.nlu += 1
                    factors = band.factor(A)
                    return (True, factors) if factors is not None else (False, splu(A))

                def solve_lu(LU, b):
                    return band.solve(LU[1], b) if LU[0] else LU[1].solve(b)

                self.lu, self.solve_lu = lu, solve_lu


#: The parts of a run's time in ``stats["phases_s"]`` (plus ``other``: the solver's own
#: bookkeeping, the interpolation of the samples and the stop events). ``waiting``: the time
#: the integrator waited for the background sampler (``stats["sampling"]``, module
#: ``background``), whose ``samples`` and ``writing`` then ran beside the other phases.
PHASES = ("rhs", "jacobian", "lu", "linear_solves", "samples", "writing", "waiting")


def timed(fun, phases: dict, name: str):
    """``fun`` adding its wall time to ``phases[name]`` (a few hundred ns a call)."""
    clock = time.perf_counter

    def call(*args, **kwargs):
        start = clock()
        try:
            return fun(*args, **kwargs)
        finally:
            phases[name] += clock() - start
    return call


SCIPY_SOLVERS = {"BDF": LeanBDF, "Radau": Radau, "LSODA": LSODA, "RK45": RK45, "DOP853": DOP853}


def _integrate(fun, margin, x0, horizon, t_eval, solver_class, rtol, atol, kwargs, max_steps=None, sink=None,
               chunk_rows=128, phases=None, steps_to=None):
    """Step ``solver_class`` by hand from 0 to ``horizon``: count steps, sample ``t_eval``
    from each step's interpolant into one preallocated (K, n) array, and stop at the first
    time ``margin(t, x) <= 0`` (a funnel exit, located by Brent's method on the interpolant).

    Self-contained on purpose (numpy and ``_root`` only): ``stlagc compile --emit`` copies
    this very function into the standalone program. Returns ``(t, x, stop, steps, solver)``
    with ``stop = (t_exit, x_exit)`` or None. After ``max_steps`` steps (None: no limit) the
    solver's status becomes ``"step budget"`` and the samples so far are returned.

    With ``sink``, the samples are streamed instead of kept: every ``chunk_rows`` samples
    (and the rest at the end) are handed to ``sink(t_rows, x_rows)`` as the integrator
    passes them, in order, the ``x_rows`` buffer being reused afterwards; memory stays
    ``chunk_rows x n`` and the returned ``x`` is None. The samples are the same either way.

    With ``steps_to``, every step's interpolant is handed to ``steps_to(t_old, t_new, dense)``
    (``between.StepInterpolants.keep``: the verdict reads the run between its samples) until
    it returns False; the samples are read from the same interpolants, so they do not change.
    """
    solver = solver_class(fun, 0.0, x0, horizon, rtol=rtol, atol=atol, **kwargs)
    if phases is not None and hasattr(solver, "solve_lu"):  # BDF's own LU and solve (Radau has its own names)
        solver.lu, solver.solve_lu = timed(solver.lu, phases, "lu"), timed(solver.solve_lu, phases, "linear_solves")
    start = 1 if len(t_eval) and t_eval[0] <= 0.0 else 0
    ts = np.empty(len(t_eval) - start + 2)
    xs = np.empty((len(ts) if sink is None else max(1, chunk_rows), len(x0)))
    row = base = 0  # ts[row] is the next sample; xs[0] holds sample number base

    def put(tk, xk):
        nonlocal row, base
        if row - base == len(xs):  # only with a sink: the buffer is full
            sink(ts[base:row], xs)
            base = row
        ts[row], xs[row - base] = tk, xk
        row += 1

    def finish(stop):
        if sink is None:
            return ts[:row], xs[:row], stop, steps, solver
        sink(ts[base:row], xs[:row - base])
        return ts[:row], None, stop, steps, solver

    put(0.0, x0)
    k, steps = start, 0
    while solver.status == "running":
        if max_steps is not None and steps >= max_steps:
            solver.status = "step budget"
            break
        t_old = solver.t
        solver.step()
        steps += 1
        if solver.status == "failed":
            break
        t_new = solver.t
        if margin(t_new, solver.y) <= 0.0:
            dense = solver.dense_output()
            if steps_to is not None:
                steps_to(t_old, t_new, dense)
            te = _root(lambda s, dense=dense: margin(s, dense(s)), t_old, t_new)
            while k < len(t_eval) and t_eval[k] < te:
                put(t_eval[k], dense(t_eval[k]))
                k += 1
            if te > ts[row - 1]:  # (an exit at the last sample's time, e.g. t = 0, adds no sample)
                put(te, dense(te))
            return finish((te, xs[row - 1 - base].copy()))
        # The interpolant is built only for steps that cover a sample (most steps of a
        # stiff run cover none).
        dense = solver.dense_output() if steps_to is not None or (k < len(t_eval) and t_eval[k] <= t_new) else None
        if steps_to is not None and not steps_to(t_old, t_new, dense):
            steps_to = None  # over its budget: no more interpolants for steps that cover no sample
        while k < len(t_eval) and t_eval[k] <= t_new:
            assert dense is not None  # built above for a step that covers a sample
            put(t_eval[k], dense(t_eval[k]))
            k += 1
    return finish(None)


def _root(fun, a: float, b: float) -> float:
    fa = fun(a)
    if fa <= 0:
        return a
    # The tolerance is also a fraction of the step: at a funnel's edge the loop is so stiff
    # that one step of 1e-9 can carry the margin from +1e-5 to -1e-5.
    xtol = max(min(1e-10 * max(1.0, abs(b)), 1e-6 * (b - a)), 1e-300)
    try:
        return float(brentq(fun, a, b, xtol=xtol))
    except ValueError:
        return b


#: What ``stlagc compile --emit`` copies of this module, in the program's order, under the
#: same names (``emit/runtime.py``; :func:`solver_arguments` is copied too, before them).
COPIED = (LeanBDF, _root, timed, _integrate)
