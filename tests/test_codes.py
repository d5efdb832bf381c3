"""The registry of diagnostic codes (``stlagc_cli/codes.py``) and ``stlagc explain``.

What is checked:

- every code the package's source passes to ``error(...)``, ``warning(...)``,
  ``col.error(...)``, ... is registered, with the severity it is raised with, and every
  registered code is used somewhere (a static scan, so that a rare path with a typo'd code
  fails here and not in a user's hands);
- building a :class:`Diagnostic` with an unregistered code, or the wrong severity, is an
  internal error (not a :class:`StlagcError`, which would be shown as a user mistake);
- each code exempted from the golden cases (``Code.no_golden``) is triggered by a test here;
- ``stlagc explain CODE`` / ``stlagc explain`` print the registry's text, an unknown code is
  a usage error (exit 2) suggesting near matches;
- README.md's table of codes is the one the registry generates
  (``STLAGC_UPDATE_README=1`` rewrites it).

``tests/test_golden.py`` checks the other direction: every code that a scenario file can
trigger has a golden case, and the golden cases use registered codes only.
"""

from __future__ import annotations

import ast
import os
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlagc_cli import pipeline
from stlagc_cli.diagnostics import StlagcError
from stlagc_cli.cli import app
from stlagc_cli.codes import CODES, STAGES, UnregisteredCodeError, explain, listing, \
    markdown_table, near_matches
from stlagc_cli.diagnostics import Diagnostic, Severity, UsageError, error, explain_or_list, render_all, \
    warning

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "stlagc_cli"
GOLDEN = Path(__file__).resolve().parent / "golden"
README = ROOT / "README.md"
runner = CliRunner()

#: The paper's \label{...}s (paper/000_cb63e3e982a39c66.txt is not shipped with the package);
#: a registry entry citing anything else is a typo.
PAPER_LABELS = {
    "syntax1", "syntax2", "eqn:subsys", "assmp:lipschitz", "assump:communication", "assmp:task",
    "subsec:task", "thm:main_dag", "thm:main", "goalineq", "eq:epsilon", "eq:J", "assmprho1", "assmprho2",
    "theorem", "controller", "remark:funneldesign", "funnelpara1", "para:rhomax", "funnelpara2",
}


# ------------------------------------------------------------------------------ the registry itself
@pytest.mark.parametrize("name", sorted(CODES))
def test_entry_is_well_formed(name: str) -> None:
    code = CODES[name]
    assert code.name == name and re.fullmatch(r"[a-z]+(-[a-z]+)*", name), name
    assert code.severity in ("error", "warning", "note") and code.stage in STAGES
    assert code.summary and "\n" not in code.summary and not code.summary.endswith(".")
    assert set(code.paper) <= PAPER_LABELS, set(code.paper) - PAPER_LABELS
    assert len(code.explanation.split()) >= 12, "an explanation says what, why and how to fix"
    assert code.no_golden is None or len(code.no_golden.split()) >= 5, "an exemption says why"


def _codes_in_source() -> dict[str, set[str]]:
    """Code literal -> severities it is raised with, from the package's source (AST scan).

    Calls recognised: ``error("code", ...)``, ``warning(...)``, ``note(...)``, ``<obj>.error(...)``,
    ``<obj>.warning(...)``, ``<obj>.note(...)``, ``self._err("code", ...)`` (errors) and
    ``_report(col, plan, "code", ...)`` and ``ch.reject("code", ...)`` (synthesis, errors).
    """
    found: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Call):
                continue
            name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", None)
            position = {"error": 0, "warning": 0, "note": 0, "_err": 0, "_report": 2, "reject": 0,
                        "PlainDataError": 0}.get(name)
            if position is None or len(node.args) <= position:
                continue
            arg = node.args[position]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and re.fullmatch(r"[a-z-]+", arg.value):
                found.setdefault(arg.value, set()).add(name if name in ("warning", "note") else "error")
    return found


def test_every_code_in_the_source_is_registered_with_its_severity() -> None:
    found = _codes_in_source()
    assert len(found) >= 40, f"the scan found only {len(found)} codes: is it still recognising the calls?"
    unknown = sorted(set(found) - set(CODES))
    assert not unknown, f"codes raised in stlagc_cli/ but not registered in stlagc_cli/codes.py: {unknown}"
    wrong = sorted(f"{c}: registered {CODES[c].severity}, raised {sorted(s)}" for c, s in found.items()
                   if s != {CODES[c].severity})
    assert not wrong, wrong


def test_every_registered_code_is_used() -> None:
    from stlagc_cli.outputs.ledger import CAUSES  # the run's codes: the hypotheses ledger's causes

    assert set(CAUSES) == {name for name, code in CODES.items() if code.stage == "run"}
    unused = sorted(set(CODES) - set(_codes_in_source()) - set(CAUSES))
    assert not unused, f"registered codes that nothing raises (remove them from stlagc_cli/codes.py): {unused}"


# ------------------------------------------------------------------------------ construction refuses typos
def test_unregistered_code_is_an_internal_error() -> None:
    with pytest.raises(UnregisteredCodeError, match="'task-cylce' is not registered"):
        error("task-cylce", "typo")
    with pytest.raises(UnregisteredCodeError):
        Diagnostic("no-such-code", "message")
    assert not issubclass(UnregisteredCodeError, StlagcError), "a bug must not look like a user mistake"


def test_severity_must_match_the_registry() -> None:
    assert warning("ill-posed", "fine").severity is Severity.WARNING
    with pytest.raises(UnregisteredCodeError, match="registered as warning, raised as error"):
        error("ill-posed", "wrong severity")
    with pytest.raises(UnregisteredCodeError, match="registered as error, raised as warning"):
        warning("task-cycle", "wrong severity")


def test_unregistered_code_reaches_the_user_as_an_internal_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """If a typo'd code slipped into a stage, the CLI says 'internal error' (exit 3), no diagnostic."""
    def broken(*args, **kwargs):
        raise StlagcError(error("parse-failure", "never registered"))
    monkeypatch.setattr(pipeline, "check", broken)
    result = runner.invoke(app, ["check", str(ROOT / "specs" / "example1.yaml")])
    assert result.exit_code == 3, result.output
    assert "internal error: UnregisteredCodeError" in result.output and "parse-failure" in result.output


# ------------------------------------------------------------------------------ exempt codes: triggered here
def _codes_raised(fn) -> set[str]:
    with pytest.raises(StlagcError) as exc:
        fn()
    return set(exc.value.codes)


def _bad_set() -> set[str]:
    from stlagc_cli.language.overrides import parse_sets
    return _codes_raised(lambda: parse_sets(["N"]))


def _bad_option() -> set[str]:
    from stlagc_cli.language.scenario import SimulationOptions, simulation_options
    return _codes_raised(lambda: simulation_options(SimulationOptions(), solver="Euler"))


def _unknown_code() -> set[str]:
    return _codes_raised(lambda: explain_or_list("no-such-code"))


def _emit_ill_formed() -> set[str]:
    from stlagc_cli.emit import emit_program
    failed = pipeline.check(GOLDEN / "task_cycle.yaml")
    assert not failed.ok
    return _codes_raised(lambda: emit_program(failed))


def _emit_unsupported() -> set[str]:
    from stlagc_cli.emit import emit_program
    result = pipeline.check(ROOT / "specs" / "example1.yaml")
    # model_copy skips validation: a solver no scenario can name, as a new solver would be
    options = result.plan.options.simulation.model_copy(update={"solver": "Euler"})
    return _codes_raised(lambda: emit_program(result, options))


def _file_unwritable() -> set[str]:
    result = runner.invoke(app, ["compile", str(ROOT / "specs" / "example1.yaml"),
                                 "--emit", str(ROOT / "no-such-dir" / "sub" / "sim.py")])
    assert result.exit_code == 2, result.output
    return set(re.findall(r"\[([a-z-]+)\]$", result.output, flags=re.M))


def _results_dir_codes(setup, sets=None) -> set[str]:
    import tempfile

    from stlagc_cli.report import load_results
    with tempfile.TemporaryDirectory() as d:
        setup(Path(d))
        return _codes_raised(lambda: load_results(d, sets=sets))


def _not_a_results_dir() -> set[str]:
    return _results_dir_codes(lambda d: None)


def _bad_results_file() -> set[str]:
    return _results_dir_codes(lambda d: (d / "check.json").write_text('{"summary": ', encoding="utf-8"))


def _set_with_results() -> set[str]:
    return _results_dir_codes(lambda d: (d / "check.json").write_text("{}", encoding="utf-8"), sets=["N=1"])


def _invalid_encoding() -> set[str]:
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        bad = Path(d) / "latin1.yaml"
        bad.write_bytes((ROOT / "specs" / "example1.yaml").read_bytes().replace(b"name: example1", b"name: caf\xe9"))
        return _codes_raised(lambda: pipeline.check(bad))


def _no_sweep() -> set[str]:
    from stlagc_cli.campaign import prepare
    return _codes_raised(lambda: prepare(ROOT / "specs" / "example1.yaml"))


def _campaign_codes(code: str) -> set[str]:
    import tempfile

    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import BATCHES, run_campaign
    ctx = prepare(ROOT / "tests" / "data" / "sweep_example1.yaml")
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / BATCHES).mkdir()
        (Path(d) / BATCHES / "batch-000000.parquet").write_bytes(b"")  # a finished batch, as far as resume knows
        if code == "campaign-mismatch":
            (Path(d) / "campaign.json").write_text('{"seed": 99}', encoding="utf-8")
        return _codes_raised(lambda: run_campaign(ctx, d, workers=1, resume=code == "campaign-mismatch"))


def _export_unsupported() -> set[str]:
    import tempfile

    from stlagc_cli.outputs.export import rtamt_text
    text = (ROOT / "specs" / "example1.yaml").read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as d:
        spec = Path(d) / "sin.yaml"
        spec.write_text(text.replace("F[5,10] (norm(x[2] - [50, 20]) <= 5)",
                                     "F[5,10] (0.1*sin(norm(x[2])) + norm(x[2] - [50, 20]) <= 5)"), encoding="utf-8")
        result = pipeline.check(spec)
    return _codes_raised(lambda: rtamt_text(result.plan))


def _disk_full() -> set[str]:
    import errno
    import tempfile
    from unittest import mock

    from stlagc_cli.outputs.streaming import RunStore

    def no_space(self, *rows):
        raise OSError(errno.ENOSPC, "No space left on device")

    with tempfile.TemporaryDirectory() as d, mock.patch.object(RunStore, "write", no_space):
        result = runner.invoke(app, ["simulate", str(ROOT / "specs" / "example1.yaml"), "--out", d])
    assert result.exit_code == 4, result.output
    return set(re.findall(r"\[([a-z-]+)\]$", result.output, flags=re.M))


#: Every code the registry exempts from tests/golden, with a test that triggers it.
def _ledger_codes(name: str, sets: dict | None = None, no_theorem: bool = False) -> set[str]:
    """The failed hypotheses of the run of a scenario (``tests/data/NAME.yaml`` or a shipped spec)."""
    import dataclasses

    from stlagc_cli.analysis.conditions import Theorem
    from stlagc_cli.outputs.ledger import hypotheses_ledger
    from stlagc_cli.simulation.integrate import simulate

    path = ROOT / "tests" / "data" / name if (ROOT / "tests" / "data" / name).is_file() else ROOT / "specs" / name
    result = pipeline.check(path, sets)
    plant = None if result.deployment is None or not result.deployment.parameters else pipeline.compile_plant(
        result.source_text, result.plan.file, dict(result.plan.parameters) | result.deployment.parameters)
    sim = simulate(result.plan, result.funnels, deployment=result.deployment, plant=plant)
    if no_theorem:
        result = dataclasses.replace(result, theorem=Theorem(None, None, "a condition of both theorems fails"))
    return {f.code for f in hypotheses_ledger(result, sim).failed}


def _deploy_codes(which: str) -> set[str]:
    """``deploy-failed``: a continuous agent refused for deployment; ``deployed``: the ledger
    of a run whose plant recorded agent 1's process gone at t = 0.5 (deploy/plant.py's stats)."""
    import dataclasses

    from stlagc_cli.deploy.common import checked
    from stlagc_cli.deploy.slice import agent_slice
    from stlagc_cli.outputs.ledger import hypotheses_ledger
    from stlagc_cli.simulation.integrate import simulate

    if which == "deploy-failed":
        try:
            agent_slice(checked(ROOT / "specs" / "robots.yaml", None), 1)
        except StlagcError as exc:
            return {d.code for d in exc.diagnostics}
        return set()
    result = pipeline.check(ROOT / "tests" / "data" / "ledger_sampled.yaml")
    sim = simulate(result.plan, result.funnels)
    sim = dataclasses.replace(sim, stats=dataclasses.replace(sim.stats,
                                                             deployed={"mode": "lockstep", "gone": [(1, 0.5)]}))
    ledger = hypotheses_ledger(result, sim)
    return {f.code for f in ledger.failed if f.code != "deployed" or list(f.agents) == [0] and f.t_first[0] == 0.5}


EXEMPT_TRIGGERS = {
    "no-theorem": lambda: _ledger_codes("example1.yaml", no_theorem=True),
    "relaxed-funnel": lambda: _ledger_codes("rooms.yaml", {"N": 6}),
    "uncontracted-neighbour": lambda: _ledger_codes("narrow_funnel.yaml"),
    "outside-funnel-at-start": lambda: _ledger_codes("ledger_start_outside.yaml"),
    "input-limited": lambda: _ledger_codes("ledger_soft_blend.yaml"),
    "plant-mismatch": lambda: _ledger_codes("ledger_plant.yaml"),
    "disturbance": lambda: _ledger_codes("ledger_disturbance.yaml"),
    "singular-input-along-run": lambda: _ledger_codes("singular_along_run.yaml"),
    "flat-along-run": lambda: _ledger_codes("ledger_flat.yaml"),
    "continued-past-exit": lambda: _ledger_codes("cascade.yaml"),
    "ill-posed-unbounded": lambda: _ledger_codes("ledger_unbounded.yaml"),
    "sampled-control": lambda: _ledger_codes("ledger_sampled.yaml"),
    "bad-set": _bad_set,
    "bad-option": _bad_option,
    "unknown-code": _unknown_code,
    "emit-ill-formed": _emit_ill_formed,
    "emit-unsupported": _emit_unsupported,
    "file-unwritable": _file_unwritable,
    "not-a-results-dir": _not_a_results_dir,
    "bad-results-file": _bad_results_file,
    "set-with-results": _set_with_results,
    "invalid-encoding": _invalid_encoding,
    "no-sweep": _no_sweep,
    "campaign-exists": lambda: _campaign_codes("campaign-exists"),
    "campaign-mismatch": lambda: _campaign_codes("campaign-mismatch"),
    "export-unsupported": _export_unsupported,
    "disk-full": _disk_full,
    "deploy-failed": lambda: _deploy_codes("deploy-failed"),
    "deployed": lambda: _deploy_codes("deployed"),
}


def test_exempt_codes_are_exactly_the_triggered_ones() -> None:
    exempt = {name for name, code in CODES.items() if code.no_golden is not None}
    assert exempt == set(EXEMPT_TRIGGERS)


@pytest.mark.parametrize("code", sorted(EXEMPT_TRIGGERS))
def test_exempt_code_is_triggered(code: str) -> None:
    assert code in EXEMPT_TRIGGERS[code]()


# ------------------------------------------------------------------------------ stlagc explain
@pytest.mark.parametrize("name", sorted(CODES))
def test_explain_prints_the_registry_entry(name: str) -> None:
    code = CODES[name]
    text = explain(name)
    assert text is not None and text.startswith(f"{name} ({code.severity}): {code.summary}\n")
    for label in code.paper:
        assert label in text.splitlines()[1]
    assert " ".join(code.explanation.split()) in " ".join(text.split())
    assert max(len(line) for line in text.splitlines()) <= 100


def test_explain_accepts_what_a_user_pastes() -> None:
    assert explain("[task-cycle]") == explain("Task_Cycle") == explain(" task-cycle ") == explain("task-cycle")
    assert explain("task cycle") is None


def test_listing_has_every_code_once_by_stage() -> None:
    text = listing()
    for name, code in CODES.items():
        assert len(re.findall(rf"^  {re.escape(name)} +{code.severity} +{re.escape(code.summary)}$", text,
                              flags=re.M)) == 1, name
    headings = [line[:-1] for line in text.splitlines() if line.endswith(":") and not line.startswith(" ")]
    assert headings == list(STAGES.values())


@pytest.mark.parametrize("typo, best", [("taks-cycle", "task-cycle"), ("missing-links", "missing-link"),
                                        ("nonconcave", "non-concave"), ("fragment-disjuction", "fragment-disjunction")])
def test_near_matches(typo: str, best: str) -> None:
    assert near_matches(typo)[0] == best


def test_unknown_code_is_a_usage_error_with_suggestions() -> None:
    with pytest.raises(UsageError) as exc:
        explain_or_list("taks-cycle")
    (d,) = exc.value.diagnostics
    assert d.code == "unknown-code" and "'taks-cycle'" in d.message and "'task-cycle'" in d.hint


def test_cli_explain() -> None:
    result = runner.invoke(app, ["explain", "non-concave"])
    assert result.exit_code == 0 and result.output == explain("non-concave") + "\n"
    result = runner.invoke(app, ["explain"])
    assert result.exit_code == 0 and result.output == listing() + "\n"
    result = runner.invoke(app, ["explain", "non-concav"])
    assert result.exit_code == 2
    assert "stlagc: error: no diagnostic code 'non-concav'  [unknown-code]" in result.output
    assert "did you mean 'non-concave'?" in result.output and "Traceback" not in result.output


# ------------------------------------------------------------------------------ the footer
def test_footer_names_the_codes_shown() -> None:
    one = [error("task-cycle", "a"), error("task-cycle", "b")]
    assert render_all(one).splitlines()[-1] == "for more about [task-cycle], run: stlagc explain task-cycle"
    two = one + [warning("ill-posed", "c")]
    assert render_all(two).splitlines()[-1] == \
        "for more about a code, run: stlagc explain CODE (here: task-cycle, ill-posed)"
    assert "stlagc explain" not in render_all(two, footer=False)
    assert render_all([]) == ""


def test_no_footer_for_command_line_codes() -> None:
    assert "stlagc explain" not in render_all([error("bad-set", "--set expects NAME=NUMBER")])


# ------------------------------------------------------------------------------ README.md
_BEGIN = "<!-- diagnostic codes: generated from stlagc_cli/codes.py, do not edit by hand -->\n"
_END = "\n<!-- end of diagnostic codes -->"


def test_readme_table_is_the_registry() -> None:
    text = README.read_text(encoding="utf-8")
    assert text.count(_BEGIN) == 1 and text.count(_END) == 1, "README.md lost the markers of its codes table"
    head, rest = text.split(_BEGIN)
    table, tail = rest.split(_END)
    if os.environ.get("STLAGC_UPDATE_README", "") not in ("", "0"):
        README.write_text(head + _BEGIN + markdown_table() + _END + tail, encoding="utf-8")
        table = markdown_table()
    assert table == markdown_table(), "README.md's codes table differs from the registry; " \
                                      "rerun with STLAGC_UPDATE_README=1 to regenerate it"
    assert len(table.splitlines()) == len(CODES) + 2
