"""The Python API, for notebooks and scripts: load, check, simulate, report, export.

::

    import stlagc_cli as stlagc

    scenario = stlagc.load("specs/robots.yaml")          # a path, or a dict of the YAML's data
    checked = scenario.check()                            # graphs, conditions, funnels, diagnostics
    print(checked.theorem.label, checked.ok)              # 'thm:main' True
    run = scenario.simulate(horizon=20.0)                 # the closed loop, verified
    print(run.success, run.message)
    run.simulation.x.shape                                # (K, n): samples x state columns
    ds = run.to_xarray()                                  # dims (time, column, agent); needs xarray
    scenario.report("robots.html", run)

Every method raises :class:`~stlagc_cli.diagnostics.StlagcError` for a user mistake, carrying
the same located diagnostics the command line prints (``exc.diagnostics``, ``exc.codes``);
a scenario that is well-formed but fails its checks, or a run that violates a task, is a
result with ``success``/``ok`` false, not an exception. The command line is a thin layer
over these functions (``stlagc_cli.cli``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .pipeline import CheckResult
from .outputs.results_dir import to_xarray
from .run import RunOptions, RunResult, SimulationOverrides

__all__ = ["Scenario", "load", "to_xarray"]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A scenario to check and run: its file (or text) and parameter overrides.

    Attributes
    ----------
    path : str
        The file, or a name for a scenario given as data (used in diagnostics).
    text : str or None
        The YAML text when the scenario was given as a dict (None: read ``path``).
    sets : dict[str, float]
        Parameter overrides (``--set NAME=VALUE``), e.g. ``{"N": 100}``.
    """

    path: str
    text: str | None = None
    sets: Mapping[str, float] = dataclasses.field(default_factory=dict)

    def check(self) -> CheckResult:
        """Parse, compile, build the graphs, check the conditions, synthesise the funnels.

        Returns
        -------
        CheckResult
            ``ok``, ``diagnostics``, ``plan`` (the frozen compiled plan), ``graphs``,
            ``conditions``, ``theorem``, ``funnels`` (arrays of shape ``(A,)`` per
            parameter, with their intervals), ``contracts()``-ready data.
        """
        from .pipeline import check

        return check(self.path, dict(self.sets), text=self.text)

    def simulate(self, *, horizon: float | None = None, out: str | Path | None = None,
                 x0: np.ndarray | None = None, checked: CheckResult | None = None,
                 **simulation: Any) -> RunResult:
        """Simulate the closed loop under the controller of eq. ``controller`` and verify every task.

        Parameters
        ----------
        horizon : float, optional
            Simulated time [the scenario's time unit]; default the longest task + margin.
        out : path, optional
            Write the results directory (``stlagc simulate --out``) there.
        x0 : np.ndarray, shape (n,), optional
            Another initial state (the controller keeps the scenario's funnels).
        checked : CheckResult, optional
            Reuse a check of this scenario (simulate many times, check once).
        **simulation
            Any field of ``options.simulation`` (``rtol``, ``solver``, ``resolution``, ...).

        Returns
        -------
        RunResult
            ``success``, ``message``, ``verdict`` (the typed verdict; ``verdict.to_json()`` is
            the verdict.json document), ``simulation``
            (``t`` (K,), ``x`` (K, n), ``u`` (K, m), robustness and funnel bounds (K, A)).
        """
        from .run import run_checked

        result = checked if checked is not None else self.check()
        overrides = SimulationOverrides.from_mapping({"horizon": horizon, **simulation})
        options = RunOptions(simulation=overrides, out=out, x0=x0)
        return run_checked(result, options)

    def report(self, output: str | Path, run: RunResult | None = None):
        """Write the self-contained HTML report (simulating first unless ``run`` is given)."""
        from .run import make_report

        if run is not None and run.results_dir is not None:
            return make_report(run.results_dir, output)
        return make_report(self._source_for_report(), output, dict(self.sets))

    def _source_for_report(self) -> str | Path:
        if self.text is None:
            return self.path
        raise _data_only("report")

    def export(self, to: str = "rtamt") -> str:
        """Every agent's task for rtamt (``to="rtamt"``) or as the typed AST (``to="json"``)."""
        import json

        from .outputs.export import rtamt_text, to_json

        plan = self.check().plan
        return rtamt_text(plan) if to == "rtamt" else json.dumps(to_json(plan), indent=1)


def _data_only(what: str):
    from .diagnostics import UsageError, error

    return UsageError(error("bad-option", f"{what} of a scenario given as data needs a results directory",
                            hint="simulate(out=DIR) first, then report(output, run)"))


def load(source: str | Path | Mapping, sets: Mapping[str, float] | None = None, *, name: str = "<scenario>",
         **parameters: float) -> Scenario:
    """A scenario from a YAML file or from the YAML's data as a dict.

    Parameters
    ----------
    source : path or mapping
        A scenario file, or its content as plain data (as ``yaml.safe_load`` gives it).
    sets : mapping, optional
        Parameter overrides; keyword arguments add more (``load(path, N=100)``).
    name : str
        What diagnostics call a scenario given as data.
    """
    overrides = {**(sets or {}), **parameters}
    if isinstance(source, Mapping):
        import yaml

        return Scenario(name, yaml.safe_dump(dict(source), sort_keys=False), overrides)
    return Scenario(str(source), None, overrides)
