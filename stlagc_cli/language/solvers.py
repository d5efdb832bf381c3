"""The solvers a run can name (``simulation.solver``, ``--solver``), written once.

The scenario's field is :data:`SolverName`; the command line's help and a bad ``--solver``'s
hint are :func:`solvers_text`; the integrator's scipy classes (``simulation/integrate``) and
the emitted program are checked against :data:`SOLVERS` (``tests/test_solvers.py``). Plain
data only, so that the command line can read it without importing the pipeline.
"""

from __future__ import annotations

from typing import Literal, get_args

#: Every solver a scenario may name.
SolverName = Literal["BDF", "Radau", "LSODA", "RK45", "DOP853", "CVODE"]
SOLVERS: tuple[str, ...] = get_args(SolverName)
#: The scenario's default.
DEFAULT_SOLVER: SolverName = "BDF"
#: The implicit ones: they take a Jacobian (the coloured one, or a sparsity pattern).
IMPLICIT_SOLVERS: tuple[str, ...] = ("BDF", "Radau", "LSODA")
#: The solvers outside scipy, and the package each needs.
NEEDS: dict[str, str] = {"CVODE": "scikit-sundae"}


def solvers_text(mark_default: bool = False) -> str:
    """``"BDF, Radau, LSODA, RK45, DOP853 or CVODE (needs scikit-sundae)"``; ``mark_default``:
    ``"BDF (default), ..."``."""
    names = [name + (" (default)" if mark_default and name == DEFAULT_SOLVER else "")
             + (f" (needs {NEEDS[name]})" if name in NEEDS else "") for name in SOLVERS]
    return ", ".join(names[:-1]) + " or " + names[-1]
