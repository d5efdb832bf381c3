"""Running a scenario end to end: check -> simulate -> verdict -> results directory, and what
the commands make of a run (the HTML report, the standalone program).

This is the library the command line is a thin layer over (``stlagc simulate`` calls
:func:`run`, ``stlagc report`` :func:`make_report`, ``stlagc compile`` :func:`compile_program`),
and the entry point for Python callers::

    from stlagc_cli.run import RunOptions, SimulationOverrides, run

    result = run("specs/example1.yaml", {"k": 0.002}, RunOptions(simulation=SimulationOverrides(rtol=1e-8)))
    print(result.success, result.message)  # True 3 of 3 tasks satisfied
    result.verdict.summary.min_robustness, result.simulation.x  # (K, n) states
    result.verdict.to_json()               # the document verdict.json holds

A user mistake raises :class:`~stlagc_cli.diagnostics.StlagcError` carrying located
diagnostics (a :class:`~stlagc_cli.diagnostics.UsageError` for a bad option, an unknown
``--set`` name, a missing or unwritable file); a scenario that is well-formed but fails
its checks, or a run whose tasks are not all satisfied, is a result with ``success`` false.
To simulate one checked scenario many times, check once (:func:`stlagc_cli.pipeline.check`)
and call :func:`run_checked` with each run's options.
"""

from __future__ import annotations

import dataclasses
import errno
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from .diagnostics import StlagcError, UsageError, error
from .limits import LIMITS, Limits

# The stages are imported by the function that first needs them, not here: ``stlagc report
# DIR`` reads a results directory and must not pay for importing the checker and the
# simulator (scipy), about 0.7 s of CPU.
if TYPE_CHECKING:
    import numpy as np

    from .language.scenario import SimulationOptions
    from .outputs.check_output import CheckSummary
    from .outputs.verdict import Verdict
    from .pipeline import CheckResult
    from .report.campaign import CampaignReport
    from .simulation.integrate import SimulationResult

__all__ = ["SimulationOverrides", "RunOptions", "RunResult", "run", "run_checked", "resolve_simulation_options",
           "ReportResult", "make_report", "ProgramResult", "compile_program", "write_check_table", "check_document"]


@dataclasses.dataclass(frozen=True)
class SimulationOverrides:
    """Overrides of the scenario's ``options.simulation``, one per field of
    :class:`~stlagc_cli.language.scenario.SimulationOptions` (README, "options"); None keeps
    the scenario's value. Validated like the scenario's own when the run resolves them
    (:func:`resolve_simulation_options`): a bad value is a usage error (``bad-option``).
    """

    horizon: float | None = None
    margin: float | None = None
    solver: str | None = None
    rtol: float | None = None
    atol: float | None = None
    newton_tol: float | None = None
    resolution: float | None = None
    saturation: tuple[float, float] | None = None
    input_smoothing: float | None = None
    jacobian: Literal["coloured", "sparse-fd", "none"] | None = None
    max_steps: int | None = None
    on_funnel_exit: Literal["stop", "continue"] | None = None

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> SimulationOverrides:
        """The overrides named in ``values`` (``{"rtol": 1e-8}``); an unknown name is a usage error."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = [k for k in values if k not in names]
        if unknown:
            raise UsageError(error("bad-option", f"{unknown[0]!r}: not a simulation option",
                                   hint="one of " + ", ".join(names)))
        return cls(**values)

    def changes(self) -> dict[str, Any]:
        """The fields given (not None), by name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}


@dataclasses.dataclass(frozen=True, eq=False)
class RunOptions:
    """What :func:`run` does beyond the check, and where it writes.

    Attributes
    ----------
    simulate : run the closed loop and verify every task (False: check only).
    simulation : overrides of the scenario's ``options.simulation`` (:class:`SimulationOverrides`:
        ``horizon``, ``solver``, ``rtol``, ``atol``, ...; None keeps the scenario's),
        validated like the scenario's own: a bad value is a usage error.
    x0 : ``(n,)`` initial state laid out as ``plan.layout``; None: the scenario's. The
        funnels stay those synthesised for the scenario's initial state (a sampled start
        may lie outside the guarantee's domain; the verdict says whether the tasks hold).
    out : the results directory to write (``check.json``, ``trajectory.zarr``,
        ``agents.parquet``, then ``verdict.json``); None writes nothing.
    csv : also write ``trajectory.csv`` into ``out``.
    save : which arrays and agents ``trajectory.zarr`` keeps (``--save``, e.g.
        ``"x,rho@worst:100"``; see :mod:`stlagc_cli.outputs.save`); None: the default.
    progress : draw a progress bar on stderr during a long simulation.
    limits : the sizes at which the run changes how it works (held in memory or streamed,
        sampled inline or on a second thread, interpolants kept); the numbers never change.
    """

    simulate: bool = True
    simulation: SimulationOverrides = SimulationOverrides()
    x0: np.ndarray | None = None
    out: str | Path | None = None
    csv: bool = False
    save: str | None = None
    progress: bool = False
    limits: Limits = LIMITS


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """One run of a scenario.

    Attributes
    ----------
    check : what the check found (graphs, conditions, funnels, diagnostics).
    simulation : the sampled closed loop; None when the check failed or no simulation
        was asked for.
    verdict : the typed verdict (:class:`~stlagc_cli.outputs.verdict.Verdict`: per-agent exact
        STL robustness, funnel margins, solver statistics, the hypotheses ledger); its
        ``to_json()`` is the document of ``verdict.json``; None when not simulated.
    results_dir : where the results were written, or None.
    """

    check: CheckResult
    simulation: SimulationResult | None = None
    verdict: Verdict | None = None
    results_dir: Path | None = None

    @property
    def covered(self) -> bool | None:
        """Whether a theorem covers the run (every hypothesis held: ``verdict.ledger``, the
        hypotheses ledger, ``verdict.json``'s ``guarantee``); None when not simulated."""
        return None if self.verdict is None else self.verdict.ledger.covered

    @property
    def success(self) -> bool:
        """The check passed and, when simulated, every task is satisfied."""
        return self.check.ok and (self.verdict is None or self.verdict.summary.all_satisfied)

    @property
    def message(self) -> str:
        if not self.check.ok or self.verdict is None:
            return self.check.message
        s = self.verdict.summary
        text = f"{s.satisfied} of {s.total} tasks satisfied"
        if s.unverified:
            text += f"; {s.unverified} not verified (their windows reach past t = {s.end_time})"
        sim = self.simulation
        assert sim is not None  # run_checked makes a verdict only from a simulation
        return text if sim.success else f"{text}; {sim.message}"

    def to_xarray(self):
        """The sampled run as an ``xarray.Dataset`` (dims time, column, input, agent):
        :func:`stlagc_cli.outputs.results_dir.to_xarray`."""
        from .outputs.results_dir import to_xarray

        return to_xarray(self)

    def trajectory(self) -> dict[str, np.ndarray] | None:
        """The arrays of the whole run (``t`` (K,), ``x`` (K, n), ``u`` (K, m), ``rho_psi`` (K, A), ...), or None."""
        from .outputs.results_dir import trajectory_arrays

        return None if self.simulation is None else trajectory_arrays(self.check, self.simulation)


def run(spec: str | Path, sets: Mapping[str, float] | None = None, options: RunOptions | None = None) -> RunResult:
    """Check the scenario at ``spec`` and, when it is well-formed, simulate and verify it.

    Parameters
    ----------
    spec : the scenario YAML file.
    sets : parameter overrides ``{name: value}`` (``--set NAME=VALUE``).
    options : what to run and where to write; default: simulate, write nothing.

    Returns
    -------
    RunResult
        ``success`` is true when the check passed and every task is satisfied.

    Raises
    ------
    StlagcError
        The front end's errors (see :func:`stlagc_cli.pipeline.check`), a bad simulation
        option, or a results directory that cannot be written (``file-unwritable``).
    """
    from .pipeline import check

    return run_checked(check(spec, sets), options)


def run_checked(result: CheckResult, options: RunOptions | None = None) -> RunResult:
    """:func:`run` for a scenario already checked: simulate, verify and write the results.

    Nothing is simulated when ``result.ok`` is false or ``options.simulate`` is false. The
    check result is not modified, so one result serves any number of runs.
    """
    from .outputs.results_dir import prepare_directory, write_results
    from .outputs.save import keeps_every_agent, parse_save
    from .outputs.streaming import RunStore, reopened
    from .outputs.verdict import build_verdict
    from .simulation.integrate import simulate

    options = options or RunOptions()
    if not result.ok or not options.simulate:
        return RunResult(result)
    try:
        save = parse_save(options.save)
    except ValueError as exc:
        raise UsageError(error("bad-option", str(exc), hint="e.g. --save all, --save x,rho@focus+worst:100, "
                                                            "--save rho@1..100")) from None
    sim_options = resolve_simulation_options(result, options.simulation)
    plant = deployed_plant(result)
    if options.out is None:
        sim = simulate(result.plan, result.funnels, options.x0, sim_options, progress=options.progress,
                       deployment=result.deployment, plant=plant, limits=options.limits)
        return RunResult(result, sim, build_verdict(result, sim)[0])
    out = Path(options.out)
    stream = None
    try:
        # The samples stream to disk as they are computed (outputs/streaming.py): a run of
        # 10^6 agents never holds its (K, n) or (K, A) arrays.
        L = result.plan.layout
        stream = RunStore(prepare_directory(out), L.n_state, L.n_input, L.n_agents,
                          whole=keeps_every_agent(save, L.n_agents), held_bytes=options.limits.held_bytes)
        sim = simulate(result.plan, result.funnels, options.x0, sim_options, progress=options.progress,
                       deployment=result.deployment, plant=plant, stream=stream, limits=options.limits)
        verdict = write_results(out, result, sim, csv=options.csv, save=save, stream=stream)
        sim = reopened(out, sim, stream)
    except BaseException as exc:
        if stream is not None:
            stream.discard()
        if not isinstance(exc, OSError):
            raise
        if exc.errno in _DISK_FULL:
            raise StlagcError(error("disk-full", f"the disk is full: cannot finish writing {out}/ "
                                    f"({exc.strerror or exc}); it has no verdict.json, so it is not a finished run",
                                    hint="free some space, or keep less with --save (e.g. --save rho@worst:100), "
                                         "and run again")) from exc
        raise _unwritable(out, exc) from exc
    return RunResult(result, sim, verdict, out)


def deployed_plant(result: CheckResult):
    """The plant's plan when the scenario's ``deployment:`` changes parameters, else None: the
    scenario compiled again with those values (the controller keeps ``result``'s plan), by
    :func:`~stlagc_cli.pipeline.compile_plant`, as a campaign's sample builds it."""
    dep = result.deployment
    if dep is None or not dep.parameters:
        return None
    from .pipeline import compile_plant

    return compile_plant(result.source_text, result.plan.file, dict(result.plan.parameters) | dep.parameters)


def resolve_simulation_options(result: CheckResult, overrides: SimulationOverrides | None = None
                               ) -> SimulationOptions:
    """The scenario's simulation options with ``overrides`` (None values keep the scenario's)."""
    from .language.scenario import simulation_options

    return simulation_options(result.plan.options.simulation, **(overrides or SimulationOverrides()).changes())


@dataclasses.dataclass(frozen=True, eq=False)
class ReportResult:
    """An HTML report written by :func:`make_report`.

    Attributes
    ----------
    path : the file written.
    size : its size in bytes.
    check : the summary of the ``check.json`` it shows (typed:
        :class:`~stlagc_cli.outputs.check_output.CheckSummary`; ``check.ok``, ``check.errors``, ...).
    verdict : the verdict it shows: the run's typed :class:`~stlagc_cli.outputs.verdict.Verdict`
        (a scenario source), or ``verdict.json``'s document (a results directory), read alike
        (``verdict["summary"]["satisfied"]``); None when not simulated.
    run : the run made for it (a scenario source), or None (a results directory).
    """

    path: Path
    size: int
    check: CheckSummary
    verdict: Mapping[str, Any] | None
    run: RunResult | None

    @property
    def success(self) -> bool:
        """The check passed and, when there is a verdict, every task is satisfied."""
        return self.check.ok and (self.verdict is None or bool(self.verdict["summary"]["all_satisfied"]))

    @property
    def message(self) -> str:
        if self.run is not None:
            return self.run.message
        if self.verdict is None:
            return "scenario well-formed" if self.success else "the scenario failed its checks"
        s = self.verdict["summary"]
        return f"{s['satisfied']} of {s['total']} tasks satisfied"


def make_report(source: str | Path, output: str | Path, sets: Mapping[str, float] | None = None, *,
                simulate: bool = True, progress: bool = False,
                focus: Sequence[int] = ()) -> ReportResult | CampaignReport:
    """Write the self-contained HTML report of ``source`` to ``output``.

    Parameters
    ----------
    source : a scenario YAML file (checked, and simulated when ``simulate``), or a results
        directory written by :func:`run` / ``stlagc simulate`` (read as it is), or a campaign
        directory written by ``stlagc sweep`` (its own page: a ``CampaignReport`` is returned).
    output : the HTML file to create or replace (written all or nothing).
    sets : parameter overrides, for a scenario source.
    simulate : for a scenario source: simulate it, so that the report shows the run.
    progress : draw a progress bar on stderr during a long simulation.
    focus : agent ids to plot besides the scenario's ``report.focus`` and the worst agents.
    """
    from .report import build_report, load_results, write_report

    from .report.campaign import is_campaign_dir, write_campaign_report

    if is_campaign_dir(source):  # the output of stlagc sweep: its own page (campaign.py)
        try:
            return write_campaign_report(source, output)
        except OSError as exc:
            raise _unwritable(Path(output), exc) from exc
    from .outputs.check_output import CheckSummary

    run_result, table = None, None
    shown: Mapping[str, Any] | None
    if Path(source).is_dir():
        check_json, verdict, traj = load_results(source, sets=[f"{k}={v:g}" for k, v in (sets or {}).items()])
        shown = verdict
    else:
        from .outputs.check_output import to_json

        run_result = run(source, sets, RunOptions(simulate=simulate, progress=progress))
        # The page a results directory of this run gives: beyond the listing limit the
        # per-agent values come as columns (those of agents.parquet), not as JSON lists.
        check_json = to_json(run_result.check)
        shown = run_result.verdict
        verdict = None if run_result.verdict is None else run_result.verdict.to_json()
        traj = run_result.trajectory()
        if check_json["agents"] is None:
            from .outputs.check_columns import check_columns
            from .outputs.results_dir import agent_table, verdict_and_columns

            table = (check_columns(run_result.check) if run_result.simulation is None else
                     agent_table(run_result.check, verdict_and_columns(run_result.check, run_result.simulation)[1]))
    html = build_report(check_json, verdict, traj, focus=list(focus) + list(check_json.get("report_focus") or []),
                        agent_table=table)
    path = Path(output)
    try:
        write_report(path, html)
    except OSError as exc:
        raise _unwritable(path, exc) from exc
    return ReportResult(path, len(html.encode()), CheckSummary.from_json(check_json["summary"]), shown, run_result)


@dataclasses.dataclass(frozen=True, eq=False)
class ProgramResult:
    """A standalone program written by :func:`compile_program`.

    Attributes
    ----------
    check : what the check found.
    path : the program written, or None when the check failed (nothing is written).
    size : its size in bytes (0 when not written).
    """

    check: CheckResult
    path: Path | None
    size: int = 0

    @property
    def success(self) -> bool:
        return self.path is not None

    @property
    def message(self) -> str:
        return f"wrote {self.path}" if self.path is not None else self.check.message


def compile_program(spec: str | Path, target: str | Path, sets: Mapping[str, float] | None = None,
                    simulation: SimulationOverrides | None = None) -> ProgramResult:
    """Check ``spec`` and write the standalone program that reproduces its simulation to ``target``.

    ``simulation`` overrides the scenario's simulation options as in :class:`RunOptions`;
    the program then reproduces ``run`` with the same overrides. Raises
    :class:`StlagcError` for what the program cannot reproduce (``emit-unsupported``) or
    a target that cannot be written (``file-unwritable``).
    """
    from .atomic import write_text_atomic
    from .emit import emit_program
    from .pipeline import check

    result = check(spec, sets)
    if not result.ok:
        return ProgramResult(result, None)
    source = emit_program(result, resolve_simulation_options(result, simulation))
    path = Path(target)
    try:
        write_text_atomic(path, source)
    except OSError as exc:
        raise _unwritable(path, exc) from exc
    return ProgramResult(result, path, len(source.encode()))


def write_check_table(result: CheckResult, path: str | Path) -> Path:
    """Write every agent's check values (``stlagc check --table``) to the Parquet file ``path``.

    The columns are :func:`stlagc_cli.outputs.check_columns.check_columns`' (README,
    "agents.parquet"), written all or nothing (``stlagc_cli.atomic``).

    Raises
    ------
    StlagcError
        ``file-unwritable`` (a usage error) for a path that cannot be written, ``disk-full``
        when the disk fills up (the command's exit 4); the file is then left as it was.
    """
    from .outputs.check_columns import check_columns
    from .outputs.store import write_table

    path = Path(path)
    try:
        write_table(path, check_columns(result))
    except OSError as exc:
        if exc.errno in _DISK_FULL:
            raise StlagcError(error("disk-full", f"the disk is full: cannot write {path} ({exc.strerror or exc})",
                                    hint="free some space and run again; the file was left as it was")) from exc
        raise UsageError(error("file-unwritable", f"cannot write {path}: {exc.strerror or exc}",
                               hint="--table names a Parquet file in an existing, writable folder")) from exc
    return path


def check_document(result: CheckResult, table: str | Path | None = None) -> dict:
    """The ``stlagc check --json`` document; with ``table``, first write the agents' table
    there (:func:`write_check_table`) and name it in ``summary.agents_table``."""
    from .outputs.check_output import to_json

    if table is not None:
        write_check_table(result, table)
    return to_json(result, table=None if table is None else str(table))


_DISK_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def _unwritable(path: Path, exc: OSError) -> StlagcError:
    return UsageError(error("file-unwritable", f"cannot write {path}: {exc.strerror or exc}"))


def export_tasks(spec: str | Path, to: str, sets: Mapping[str, float] | None = None) -> str:
    """Every agent's task of the scenario at ``spec``, for other STL tools.

    Parameters
    ----------
    spec : the scenario YAML file (checked first; its tasks must parse and compile).
    to : ``"rtamt"`` (one rtamt specification per agent, signals declared, every
        sub-formula parenthesised) or ``"json"`` (the typed AST of every task rule).

    Raises
    ------
    StlagcError
        The front end's errors; ``export-unsupported`` at a task rtamt cannot express;
        a :class:`UsageError` for an unknown ``to``.
    """
    import json

    from .outputs.export import rtamt_text, to_json
    from .pipeline import check

    if to not in ("rtamt", "json"):
        raise UsageError(error("bad-option", f"--to {to!r}: not a format", hint="--to rtamt or --to json"))
    plan = check(spec, sets).plan
    return rtamt_text(plan) if to == "rtamt" else json.dumps(to_json(plan), indent=1) + "\n"
