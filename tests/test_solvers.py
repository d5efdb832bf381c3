"""The solver list is written once (``language/solvers.py``) and everything else agrees with it."""

from __future__ import annotations

import json
import typing

import typer

from stlagc_cli.cli import app
from stlagc_cli.language.scenario import SimulationOptions
from stlagc_cli.language.schema import shipped_schema_text
from stlagc_cli.language.solvers import DEFAULT_SOLVER, IMPLICIT_SOLVERS, NEEDS, SOLVERS, solvers_text
from stlagc_cli.simulation.integrate import SCIPY_SOLVERS, solver_arguments


def test_the_scenario_field_is_the_list():
    field = SimulationOptions.model_fields["solver"]
    assert typing.get_args(field.annotation) == SOLVERS and field.default == DEFAULT_SOLVER == SOLVERS[0]
    schema = json.loads(shipped_schema_text())
    solver = schema["$defs"]["SimulationOptions"]["properties"]["solver"]
    assert tuple(solver["enum"]) == SOLVERS and solver["default"] == DEFAULT_SOLVER


def test_the_integrator_has_a_class_for_every_scipy_solver_and_the_rest_are_named_with_their_package():
    assert tuple(SCIPY_SOLVERS) == tuple(s for s in SOLVERS if s not in NEEDS)
    assert set(NEEDS) <= set(SOLVERS) and set(IMPLICIT_SOLVERS) <= set(SCIPY_SOLVERS)


def test_the_implicit_solvers_are_the_ones_given_a_jacobian():
    """``solver_arguments`` is copied into the emitted program, so it spells the implicit
    solvers out itself; here it is held to :data:`IMPLICIT_SOLVERS`."""
    for solver in SCIPY_SOLVERS:
        for jacobian, key in (("coloured", "jac"), ("sparse-fd", "jac_sparsity")):
            kwargs, _ = solver_arguments(solver, jacobian, None, lambda: "J", lambda: "P")
            assert (key in kwargs) == (solver in IMPLICIT_SOLVERS), (solver, jacobian)


def test_the_help_and_the_hint_are_generated_from_the_list():
    assert solvers_text() == "BDF, Radau, LSODA, RK45, DOP853 or CVODE (needs scikit-sundae)"
    assert solvers_text(mark_default=True).startswith(f"{DEFAULT_SOLVER} (default), ")
    command = typer.main.get_command(app)
    for name in ("simulate", "compile"):
        option = next(p for p in command.commands[name].params if p.name == "solver")
        assert option.help == solvers_text(mark_default=True), name
