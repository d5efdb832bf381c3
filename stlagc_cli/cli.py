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
from typing import Optional

import typer

from .diagnostics import StlagcError, UsageError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Compile multi-agent STL scenarios into distributed funnel controllers "
                       "(assume-guarantee contracts, closed-form prescribed-performance feedback).")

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
        raise typer.Exit(130)
    except Exception as exc:  # an internal error, not a user mistake
        if os.environ.get("STLAGC_DEBUG"):
            traceback.print_exc()
        typer.echo(f"internal error: {type(exc).__name__}: {exc}\n"
                   "  this is a bug in stlagc; rerun with STLAGC_DEBUG=1 for the traceback", err=True)
        raise typer.Exit(3)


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
def check_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
              set_: Optional[list[str]] = SetOption, json_: bool = JsonOption) -> None:
    """Parse, build the graphs, check the paper's conditions and synthesise the funnels."""

    def body():
        from .outputs.check_output import text, to_json
        from .pipeline import check

        result = check(spec, _sets(set_))
        if json_:
            print(json.dumps(to_json(result), indent=1))
        else:
            typer.echo(text(result))
        raise typer.Exit(0 if result.ok else 1)

    _run(spec, json_, body)


@app.command("simulate")
def simulate_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
                 out: Path = typer.Option(..., "--out", "-o", help="results directory"),
                 set_: Optional[list[str]] = SetOption, json_: bool = JsonOption,
                 horizon: Optional[float] = typer.Option(None, help="simulation horizon (default: longest task + margin)"),
                 solver: Optional[str] = typer.Option(None, help="BDF (default), Radau, LSODA, RK45, DOP853"),
                 rtol: Optional[float] = typer.Option(None), atol: Optional[float] = typer.Option(None),
                 csv: bool = typer.Option(False, "--csv", help="also write trajectory.csv"),
                 save: Optional[str] = typer.Option(None, "--save", metavar="ARRAYS[@AGENTS]",
                                                    help="arrays (all, none, x,u,rho,funnel) and agents (all, focus, "
                                                         "worst:K, I..J, joined with +) kept in trajectory.zarr; "
                                                         "default all@auto: every agent up to 10000")) -> None:
    """Compile, simulate the closed loop, verify every task; write verdict.json, trajectory.zarr, agents.parquet."""

    def body():
        from .outputs.results_dir import verdict_text
        from .run import RunOptions, run

        options = RunOptions(simulation={"horizon": horizon, "solver": solver, "rtol": rtol, "atol": atol},
                             out=out, csv=csv, save=save, progress=not json_ and sys.stderr.isatty())
        result = run(spec, _sets(set_), options)
        if result.verdict is None:
            _print_check_failure(result.check, json_)
            raise typer.Exit(1)
        if json_:
            print(json.dumps(result.verdict["summary"], indent=1))
        else:
            typer.echo(verdict_text(result.verdict))
            typer.echo(f"results written to {out}/")
        raise typer.Exit(0 if result.success else 1)

    _run(spec, json_, body)


@app.command("report")
def report_cmd(source: str = typer.Argument(..., help="scenario YAML file, or a results directory of 'simulate'"),
               output: Path = typer.Option(Path("report.html"), "-o", "--output", help="HTML file to write"),
               set_: Optional[list[str]] = SetOption,
               focus_: Optional[list[int]] = typer.Option(None, "--focus", metavar="ID",
                                                          help="also plot this agent (repeatable)"),
               simulate_first: bool = typer.Option(True, "--simulate/--no-simulate",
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
                emit: Path = typer.Option(..., "--emit", help="write a standalone simulation program here"),
                set_: Optional[list[str]] = SetOption,
                horizon: Optional[float] = typer.Option(None, help="simulation horizon (default: longest task + margin)"),
                solver: Optional[str] = typer.Option(None, help="BDF (default), Radau, LSODA, RK45, DOP853"),
                rtol: Optional[float] = typer.Option(None), atol: Optional[float] = typer.Option(None)) -> None:
    """Emit a standalone Python program (numpy + scipy only) with the synthesised controller baked in.

    The program reproduces the trajectory of 'stlagc simulate' with the same options.
    """

    def body():
        from .run import compile_program

        program = compile_program(spec, emit, _sets(set_),
                                  {"horizon": horizon, "solver": solver, "rtol": rtol, "atol": atol})
        if program.path is None:
            _print_check_failure(program.check, False)
            raise typer.Exit(1)
        typer.echo(f"wrote {emit} ({program.size / 1e3:.0f} kB); run it with: python {emit}")

    _run(spec, False, body)


@app.command("explain")
def explain_cmd(code: Optional[str] = typer.Argument(None, help="a diagnostic code, e.g. task-cycle")) -> None:
    """Explain a diagnostic code: what it means, the paper's condition, how to fix it (no CODE: list all)."""

    def body():
        from .codes import explain_or_list

        typer.echo(explain_or_list(code))

    _run(None, False, body)


def main() -> None:
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
