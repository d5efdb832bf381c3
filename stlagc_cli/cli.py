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

from .diagnostics import Severity, StlagcError, UsageError, render_all

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Compile multi-agent STL scenarios into distributed funnel controllers "
                       "(assume-guarantee contracts, closed-form prescribed-performance feedback).")

SetOption = typer.Option(None, "--set", metavar="NAME=VALUE", help="override a scenario parameter (repeatable)")
JsonOption = typer.Option(False, "--json", help="machine-readable output on stdout")


def _fail(exc: StlagcError, path: str | None, as_json: bool) -> None:
    from .pipeline import load_error_sources

    usage = isinstance(exc, UsageError) or any(d.code in ("file-not-found", "file-unreadable") for d in exc.diagnostics)
    code = 2 if usage else 1
    n_err = sum(d.severity is Severity.ERROR for d in exc.diagnostics)
    n_warn = len(exc.diagnostics) - n_err
    if as_json:
        print(json.dumps({"diagnostics": [d.to_json() for d in exc.diagnostics],
                          "summary": {"ok": False, "errors": n_err, "warnings": n_warn}}, indent=1))
    else:
        sources = load_error_sources(path) if path else {}
        typer.echo(render_all(exc.diagnostics, sources), err=True)
        typer.echo(f"FAILED: {n_err} error(s)" + (f", {n_warn} warning(s)" if n_warn else ""), err=True)
    raise typer.Exit(code)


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


def _check(spec: str, sets: list[str] | None):
    from .pipeline import check, parse_sets

    return check(spec, parse_sets(sets or []))


@app.command("check")
def check_cmd(spec: str = typer.Argument(..., help="scenario YAML file"),
              set_: Optional[list[str]] = SetOption, json_: bool = JsonOption) -> None:
    """Parse, build the graphs, check the paper's conditions and synthesise the funnels."""

    def body():
        from .outputs.check_output import text, to_json

        result = _check(spec, set_)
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
                 csv: bool = typer.Option(False, "--csv", help="also write trajectory.csv")) -> None:
    """Compile, simulate the closed loop, verify every task; write verdict.json and trajectory.npz."""

    def body():
        from .outputs.results_dir import write_results
        from .simulation.integrate import simulate
        from .outputs.check_output import text as check_text

        result = _check(spec, set_)
        if not result.ok:
            if not json_:
                typer.echo(check_text(result), err=True)
            else:
                from .outputs.check_output import to_json
                print(json.dumps(to_json(result), indent=1))
            raise typer.Exit(1)
        options = _sim_options(result, horizon, solver, rtol, atol)
        sim = simulate(result.plan, result.funnels, options=options, progress=not json_ and sys.stderr.isatty())
        verdict = write_results(out, result, sim, csv=csv)
        s = verdict["summary"]
        if json_:
            print(json.dumps(verdict["summary"], indent=1))
        else:
            st = s["solver"]
            smallest = ("not verified (no task's window fits in the run)" if s["min_robustness"] is None else
                        f"{_g(s['min_robustness'])} (agent {s['min_robustness_agent']})")
            typer.echo(f"{s['satisfied']} of {s['total']} tasks satisfied; smallest robustness "
                       f"{smallest}; smallest funnel margin "
                       f"{s['min_funnel_margin'] if s['min_funnel_margin'] is None else round(s['min_funnel_margin'], 6)}")
            typer.echo(f"solver {st['method']}: {st['steps']} steps, {st['rhs_evaluations']} RHS evaluations, "
                       f"{st['jacobian_evaluations']} Jacobians ({st['colours']} colours), {st['wall_time_s']:.2f} s")
            if s.get("unverified"):
                typer.echo(f"{s['unverified']} task(s) not verified: their time windows reach past the end of "
                           f"the run (t = {_g(s['end_time'])})")
            for e in verdict["events"]:
                typer.echo(f"event: {e}")
            for w in verdict["warnings"]:
                typer.echo(f"warning: {w}")
            typer.echo(f"results written to {out}/")
        raise typer.Exit(0 if s["all_satisfied"] else 1)

    _run(spec, json_, body)


def _g(v) -> str:
    """A JSON number (or "inf"/None) for people."""
    return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)


def _sim_options(result, horizon, solver, rtol, atol):
    from .language.scenario import simulation_options

    return simulation_options(result.plan.options.simulation, horizon=horizon, solver=solver, rtol=rtol, atol=atol)


@app.command("report")
def report_cmd(source: str = typer.Argument(..., help="scenario YAML file, or a results directory of 'simulate'"),
               output: Path = typer.Option(Path("report.html"), "-o", "--output", help="HTML file to write"),
               set_: Optional[list[str]] = SetOption,
               simulate_first: bool = typer.Option(True, "--simulate/--no-simulate",
                                                   help="for a YAML source: run the simulation for the report")) -> None:
    """Write one self-contained HTML report (opens offline)."""

    def body():
        from .report import build_report, load_results, write_report

        if Path(source).is_dir():
            check_json, verdict, traj = load_results(source)
        else:
            from .outputs.results_dir import make_verdict, trajectory_arrays
            from .simulation.integrate import simulate
            from .outputs.check_output import to_json

            result = _check(source, set_)
            check_json = to_json(result)
            verdict = traj = None
            if result.ok and simulate_first:
                sim = simulate(result.plan, result.funnels, progress=sys.stderr.isatty())
                verdict = make_verdict(result, sim)
                traj = trajectory_arrays(result, sim)
        focus = check_json.get("report_focus") or []
        html = build_report(check_json, verdict, traj, focus=focus)
        write_report(output, html)
        typer.echo(f"report written to {output} ({len(html.encode()) / 1e6:.2f} MB)")
        ok = check_json["summary"]["ok"] and (verdict is None or verdict["summary"]["all_satisfied"])
        raise typer.Exit(0 if ok else 1)

    _run(source if not Path(source).is_dir() else None, False, body)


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
        from .emit import emit_program

        result = _check(spec, set_)
        if not result.ok:
            from .outputs.check_output import text
            typer.echo(text(result), err=True)
            raise typer.Exit(1)
        source = emit_program(result, _sim_options(result, horizon, solver, rtol, atol))
        tmp = emit.with_name(f".{emit.name}.tmp")
        try:
            tmp.write_text(source, encoding="utf-8")
            os.replace(tmp, emit)
        except OSError as exc:
            from .diagnostics import error
            tmp.unlink(missing_ok=True)
            raise UsageError(error("file-unwritable", f"cannot write {emit}: {exc.strerror or exc}"))
        typer.echo(f"wrote {emit} ({len(source.encode()) / 1e3:.0f} kB); run it with: python {emit}")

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
