"""The command line: parse arguments, call the library, print, set the exit code.

Exit codes: 0 success; 1 the scenario is ill-formed, the synthesis failed or a task was
not satisfied; 2 a usage error (unknown option, missing file, ``--set`` of an unknown
parameter). A user mistake prints diagnostics, never a traceback; set STLAGC_DEBUG=1
to see the traceback of an internal error.
"""

from __future__ import annotations

import json
import os
import sys
import traceback
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from .diagnostics import StlagcError, UsageError
from .language.solvers import solvers_text

if TYPE_CHECKING:
    from .run import SimulationOverrides

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Compile multi-agent STL scenarios into distributed funnel controllers "
                       "(assume-guarantee contracts, closed-form prescribed-performance feedback).")

def _version(value: bool) -> None:
    if value:
        from . import __version__

        typer.echo(f"stlagc {__version__}")
        raise typer.Exit(0)


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the version and exit")) -> None:
    """Compile multi-agent STL scenarios into distributed funnel controllers."""


SetOption = typer.Option(None, "--set", metavar="NAME=VALUE", help="override a scenario parameter (repeatable)")
JsonOption = typer.Option(False, "--json", help="machine-readable output on stdout")


def _fail(exc: StlagcError, path: str | None, as_json: bool) -> None:
    from .outputs.check_output import failure_json, failure_text

    usage = isinstance(exc, UsageError) or any(d.code in ("file-not-found", "file-unreadable") for d in exc.diagnostics)
    if as_json:
        print(json.dumps(failure_json(exc.diagnostics), indent=1))
    else:
        typer.echo(failure_text(exc.diagnostics, path), err=True)
    # 4: the disk filled up while writing results (README, "Commands").
    raise typer.Exit(4 if any(d.code == "disk-full" for d in exc.diagnostics) else 2 if usage else 1)


def _run(path: str | None, as_json: bool, body) -> None:
    """Run a command body; map StlagcError to diagnostics and exit codes."""
    try:
        body()
    except StlagcError as exc:
        _fail(exc, path, as_json)
    except typer.Exit:
        raise
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(130) from None
    except Exception as exc:  # an internal error, not a user mistake
        if os.environ.get("STLAGC_DEBUG"):
            traceback.print_exc()
        typer.echo(f"internal error: {type(exc).__name__}: {exc}\n"
                   "  this is a bug in stlagc; rerun with STLAGC_DEBUG=1 for the traceback", err=True)
        raise typer.Exit(3) from None


def _sets(items: list[str] | None) -> dict[str, float]:
    from .language.overrides import parse_sets

    return parse_sets(items or [])


def _print_check_failure(result, as_json: bool) -> None:
    """A scenario that failed its checks, for a command that needs it well-formed."""
    from .outputs.check_output import text, to_json

    if as_json:
        print(json.dumps(to_json(result), indent=1))
    else:
        typer.echo(text(result), err=True)


@app.command("check")
def check_cmd(specs: list[str] = typer.Argument(..., help="scenario YAML file(s)"),
              set_: list[str] | None = SetOption, json_: bool = JsonOption,
              contracts: bool = typer.Option(False, "--contracts",
                                             help="also print every cluster's assume-guarantee contracts"),
              table: Path | None = typer.Option(
                  None, "--table", metavar="FILE.parquet",
                  help="write every agent's values (task rule, cluster, funnel parameters with their intervals, "
                       "rho(x0), inputs at t = 0+) as a Parquet table; --json lists agents only up to 10000")) -> None:
    """Parse, build the graphs, check the paper's conditions and synthesise the funnels.

    With several files: one summary line each (diagnostics on stderr) and a combined exit
    code: 0 when every scenario is well-formed, 2 when any had a usage error, else 1.
    """
    if len(specs) > 1:
        if table is not None:
            _run(None, json_, _table_of_many)
        _check_many(specs, set_, json_)

    def body():
        from .outputs.check_output import text
        from .pipeline import check
        from .run import check_document, write_check_table

        result = check(specs[0], _sets(set_))
        if json_:
            print(json.dumps(check_document(result, table), indent=1))
        else:
            if table is not None:
                write_check_table(result, table)
            typer.echo(text(result, contracts=contracts))
            if table is not None:
                typer.echo(f"agents table written to {table}")
        raise typer.Exit(0 if result.ok else 1)

    _run(specs[0], json_, body)


def _table_of_many() -> None:
    from .diagnostics import error

    raise UsageError(error("bad-option", "--table writes the agents of one scenario, not of several",
                           hint="check one scenario at a time with --table"))


def _check_many(specs: list[str], set_: list[str] | None, as_json: bool) -> None:
    from .outputs.check_output import check_line, failure_json, failure_text, to_json
    from .pipeline import check

    codes, documents = [], {}
    for spec in specs:
        try:
            result = check(spec, _sets(set_))
        except StlagcError as exc:
            usage = isinstance(exc, UsageError) or any(d.code in ("file-not-found", "file-unreadable")
                                                       for d in exc.diagnostics)
            codes.append(2 if usage else 1)
            if as_json:
                documents[spec] = failure_json(exc.diagnostics)
            else:
                typer.echo(failure_text(exc.diagnostics, spec), err=True)
                typer.echo(f"{spec}: FAILED ({len(exc.diagnostics)} diagnostic(s) above)")
            continue
        codes.append(0 if result.ok else 1)
        if as_json:
            documents[spec] = to_json(result)
        else:
            errors = [d for d in result.diagnostics if d.severity.value == "error"]
            if errors:
                typer.echo(failure_text(errors, spec), err=True)
            typer.echo(check_line(spec, result))
    if as_json:
        print(json.dumps(documents, indent=1))
    raise typer.Exit(2 if 2 in codes else 1 if 1 in codes else 0)


@app.command("export")
def export_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
               to: str = typer.Option("rtamt", "--to", help="rtamt (one rtamt specification per agent) or json "
                                                            "(the typed AST of every task rule)"),
               output: Path | None = typer.Option(None, "-o", "--output", help="file to write (default: stdout)"),
               set_: list[str] | None = SetOption) -> None:
    """Write every agent's task for other STL tools: rtamt's syntax, or the typed AST as JSON."""

    def body():
        from .run import export_tasks

        text = export_tasks(spec, to, _sets(set_))
        if output is None:
            typer.echo(text, nl=False)
        else:
            from .atomic import write_text_atomic
            write_text_atomic(output, text)
            typer.echo(f"wrote {output}", err=True)

    _run(spec, False, body)


@app.command("schema")
def schema_cmd(output: Path | None = typer.Option(None, "-o", "--output",
                                                     help="file to write (default: stdout)")) -> None:
    """Print the JSON Schema of the scenario format (the wheel ships it; specs name it in a modeline)."""

    def body():
        from .language.schema import schema_text

        text = schema_text()
        if output is None:
            typer.echo(text, nl=False)
        else:
            from .atomic import write_text_atomic
            write_text_atomic(output, text)

    _run(None, False, body)


@app.command("simulate")
def simulate_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
                 out: Path = typer.Option(..., "--out", "-o", help="results directory"),
                 set_: list[str] | None = SetOption, json_: bool = JsonOption,
                 horizon: float | None = typer.Option(None, help="simulation horizon (default: longest task + margin)"),
                 solver: str | None = typer.Option(None, help=solvers_text(mark_default=True)),
                 rtol: float | None = typer.Option(None), atol: float | None = typer.Option(None),
                 csv: bool = typer.Option(False, "--csv", help="also write trajectory.csv"),
                 continue_past_exits: bool = typer.Option(
                     False, "--continue-past-exits",
                     help="do not stop at a funnel exit (on_funnel_exit: continue; outside the theorem): run on to "
                          "see the cascade of broken contracts and who is to blame"),
                 save: str | None = typer.Option(None, "--save", metavar="ARRAYS[@AGENTS]",
                                                    help="arrays (all, none, x,u,rho,funnel) and agents (all, focus, "
                                                         "worst:K, I..J, joined with +) kept in trajectory.zarr; "
                                                         "default all@auto: every agent up to 10000")) -> None:
    """Compile, simulate the closed loop, verify every task; write verdict.json, trajectory.zarr, agents.parquet."""

    def body():
        from .outputs.results_dir import verdict_text
        from .run import RunOptions, SimulationOverrides, run

        options = RunOptions(simulation=SimulationOverrides(horizon=horizon, solver=solver, rtol=rtol, atol=atol,
                                                            on_funnel_exit="continue" if continue_past_exits else None),
                             out=out, csv=csv, save=save, progress=not json_ and sys.stderr.isatty())
        result = run(spec, _sets(set_), options)
        if result.verdict is None:
            _print_check_failure(result.check, json_)
            raise typer.Exit(1)
        if json_:
            print(json.dumps(result.verdict.summary.to_json(), indent=1))
        else:
            typer.echo(verdict_text(result.verdict))
            typer.echo(f"results written to {out}/")
        raise typer.Exit(0 if result.success else 1)

    _run(spec, json_, body)


@app.command("report")
def report_cmd(source: str = typer.Argument(..., help="scenario YAML file, or a results directory of 'simulate'"),
               output: Path = typer.Option(Path("report.html"), "-o", "--output", help="HTML file to write"),
               set_: list[str] | None = SetOption,
               focus_: list[int] | None = typer.Option(None, "--focus", metavar="ID",
                                                          help="also plot this agent (repeatable)"),
               simulate_first: bool = typer.Option(
                   True, "--simulate/--no-simulate",
                   help="for a YAML source: run the simulation for the report")) -> None:
    """Write one self-contained HTML report (opens offline)."""

    def body():
        from .run import make_report

        report = make_report(source, output, _sets(set_), simulate=simulate_first, progress=sys.stderr.isatty(),
                             focus=focus_ or ())
        typer.echo(f"report written to {output} ({report.size / 1e6:.2f} MB)")
        raise typer.Exit(0 if report.success else 1)

    _run(source, False, body)


@app.command("compile")
def compile_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
                emit: Path | None = typer.Option(None, "--emit", help="write a standalone simulation program here"),
                emit_agent: int | None = typer.Option(None, "--emit-agent", metavar="ID",
                                                         help="write agent ID's standalone controller (numpy only) "
                                                              "to -o instead"),
                output: Path | None = typer.Option(None, "-o", "--output", help="with --emit-agent: the file"),
                set_: list[str] | None = SetOption,
                horizon: float | None = typer.Option(None, help="simulation horizon (default: longest task + margin)"),
                solver: str | None = typer.Option(None, help=solvers_text(mark_default=True)),
                rtol: float | None = typer.Option(None), atol: float | None = typer.Option(None)) -> None:
    """Emit a standalone Python program (numpy + scipy only) with the synthesised controller baked in.

    The program reproduces the trajectory of 'stlagc simulate' with the same options.
    """

    def body():
        from .run import SimulationOverrides, compile_program

        overrides = SimulationOverrides(horizon=horizon, solver=solver, rtol=rtol, atol=atol)
        if emit_agent is not None:
            _emit_agent(spec, emit_agent, output, _sets(set_), overrides)
            return
        if emit is None:
            raise UsageError(_bad_option("give --emit FILE (a simulation program) or --emit-agent ID -o FILE"))
        program = compile_program(spec, emit, _sets(set_), overrides)
        if program.path is None:
            _print_check_failure(program.check, False)
            raise typer.Exit(1)
        typer.echo(f"wrote {emit} ({program.size / 1e3:.0f} kB); run it with: python {emit}")

    _run(spec, False, body)


@app.command("explain")
def explain_cmd(code: str | None = typer.Argument(None, help="a diagnostic code, e.g. task-cycle")) -> None:
    """Explain a diagnostic code: what it means, the paper's condition, how to fix it (no CODE: list all)."""

    def body():
        from .diagnostics import explain_or_list

        typer.echo(explain_or_list(code))

    _run(None, False, body)


# --- stlagc sweep (issue 12): a Monte-Carlo campaign and CMA-ES falsification on Dask -----------

@app.command("sweep")
def sweep_cmd(spec: str = typer.Argument(..., help="scenario YAML file with a sweep: section"),
              out: Path | None = typer.Option(None, "--out", help="campaign directory (runs.parquet, summary.json)"),
              scheduler: str | None = typer.Option(None, "--scheduler", metavar="ADDR",
                                                      help="a running Dask scheduler, e.g. tcp://host:8786 "
                                                           "(default: a local cluster)"),
              workers: int | None = typer.Option(None, "--workers", min=1,
                                                    help="local worker processes (default: one per core)"),
              resume: bool = typer.Option(False, "--resume", help="continue an interrupted campaign in --out"),
              falsify_: bool = typer.Option(False, "--falsify", help="then run the CMA-ES search of sweep.falsify"),
              samples: int | None = typer.Option(None, "--samples", min=0,
                                                    help="override sweep.samples (0 with --falsify: search only)"),
              seed: int | None = typer.Option(None, "--seed", min=0, help="override sweep.seed"),
              sample: int | None = typer.Option(None, "--sample", metavar="K", min=0,
                                                   help="write sample K as a scenario (with -o) instead of running"),
              output: Path | None = typer.Option(None, "-o", "--output", help="with --sample: the YAML file"),
              set_: list[str] | None = SetOption) -> None:
    """Run the scenario's campaign: Monte-Carlo samples (and a falsification search) on Dask.

    Writes DIR/runs.parquet (one row per sample), DIR/summary.json (satisfaction rate with its
    95 % interval), DIR/worst.yaml; with --falsify also DIR/falsify.parquet. Ctrl-C stops
    cleanly (exit 130); --resume continues without redoing a finished batch.
    """

    def body():
        from .campaign.command import run_sweep_command

        code = run_sweep_command(spec, out=out, scheduler=scheduler, workers=workers, resume=resume,
                                 falsify=falsify_, samples=samples, seed=seed, sample=sample, output=output,
                                 sets=_sets(set_), progress=sys.stderr.isatty(), echo=typer.echo)
        raise typer.Exit(code)

    _run(spec, False, body)


# ------------------------------------------------------------------ deployment over Zenoh (stlagc_cli/deploy)
EndpointOption = typer.Option(None, "--listen", metavar="ENDPOINT", help="a Zenoh endpoint to listen on, e.g. "
                                                                       "tcp/0.0.0.0:7447 (repeatable)")
ConnectOption = typer.Option(None, "--connect", metavar="ENDPOINT", help="a Zenoh endpoint to connect to, e.g. "
                                                                         "tcp/192.168.1.10:7447 (repeatable)")


@app.command("agent")
def agent_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
              id_: int = typer.Option(..., "--id", help="the agent whose controller this process runs"),
              connect: list[str] | None = ConnectOption, listen: list[str] | None = EndpointOption,
              set_: list[str] | None = SetOption,
              timeout: float = typer.Option(10.0, help="seconds to wait for the plant before giving up")) -> None:
    """One agent's controller in its own process, over Zenoh (README "Deployment over Zenoh")."""

    def body():
        from .deploy.agent import run_agent

        count = run_agent(spec, id_, _sets(set_), connect or [], listen or [], timeout)
        typer.echo(f"agent {id_}: {count} input(s) published")

    _run(spec, False, body)


@app.command("plant")
def plant_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
              out: Path = typer.Option(..., "--out", "-o", help="results directory"),
              realtime: bool = typer.Option(False, "--realtime", help="wall-clock instants (default: lockstep)"),
              lockstep: bool = typer.Option(False, "--lockstep", help="the clock waits for every input (default)"),
              speed: float = typer.Option(1.0, help="with --realtime: scenario seconds per wall second"),
              listen: list[str] | None = EndpointOption, connect: list[str] | None = ConnectOption,
              kill: list[str] | None = typer.Option(None, "--kill", metavar="ID@T",
                                                       help="raise agent ID's kill request at t = T (launch kills it)"),
              wait: float = typer.Option(60.0, help="seconds to wait for every agent to start"),
              set_: list[str] | None = SetOption) -> None:
    """The physical world of a deployment: every agent's dynamics; records the run to --out."""

    def body():
        from .deploy.launch import parse_kill
        from .deploy.plant import run_plant
        from .outputs.results_dir import verdict_text

        if realtime and lockstep:
            raise UsageError(_bad_option("--lockstep and --realtime exclude each other"))
        verdict, _ = run_plant(spec, out, _sets(set_), listen or [], connect or [], not realtime, speed,
                               dict(parse_kill(k) for k in kill or []), wait)
        typer.echo(verdict_text(verdict))
        typer.echo(f"results written to {out}/ (and messages.json)")
        raise typer.Exit(0 if verdict["summary"]["all_satisfied"] else 1)

    _run(spec, False, body)


@app.command("launch")
def launch_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
               out: Path = typer.Option(..., "--out", "-o", help="results directory"),
               lockstep: bool = typer.Option(False, "--lockstep", help="the clock waits for every input (default)"),
               realtime: bool = typer.Option(False, "--realtime", help="wall-clock instants"),
               speed: float = typer.Option(1.0, help="with --realtime: scenario seconds per wall second"),
               kill: list[str] | None = typer.Option(None, "--kill", metavar="ID@T",
                                                        help="kill agent ID's process at t = T (repeatable)"),
               timeout: float = typer.Option(600.0, help="wall seconds for the whole run"),
               set_: list[str] | None = SetOption) -> None:
    """The plant and one process per agent on this machine, over Zenoh on 127.0.0.1."""

    def body():
        from .deploy.launch import launch, parse_kill

        if realtime and lockstep:
            raise UsageError(_bad_option("--lockstep and --realtime exclude each other"))
        code, err = launch(spec, out, set_ or [], not realtime, speed, [parse_kill(k) for k in kill or []], timeout)
        if err.strip():
            typer.echo(err.rstrip(), err=True)
        if code in (0, 1) and (out / "verdict.json").is_file():
            from .outputs.results_dir import verdict_text

            typer.echo(verdict_text(json.loads((out / "verdict.json").read_text())))
            typer.echo(f"results written to {out}/ (and messages.json)")
        raise typer.Exit(code if code in (0, 1, 2, 130) else 1)

    _run(spec, False, body)


def _emit_agent(spec: str, agent_id: int, output: Path | None, sets, simulation: SimulationOverrides) -> None:
    from .atomic import write_text_atomic
    from .deploy.common import checked
    from .deploy.emit_agent import emit_agent_program
    from .run import resolve_simulation_options

    if output is None:
        raise UsageError(_bad_option("--emit-agent ID needs -o FILE, the program to write"))
    result = checked(spec, sets)
    source = emit_agent_program(result, agent_id, resolve_simulation_options(result, simulation))
    try:
        write_text_atomic(output, source)
    except OSError as exc:
        from .diagnostics import error

        raise UsageError(error("file-unwritable", f"cannot write {output}: {exc.strerror or exc}")) from exc
    typer.echo(f"wrote {output}: agent {agent_id}'s controller (numpy only): Controller().step(t, own_state, "
               "neighbour_states)")


def _bad_option(message: str):
    from .diagnostics import error

    return error("bad-option", message)


def main() -> None:
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
