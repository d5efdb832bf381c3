"""A run's solver statistics, typed: what ``verdict.json``'s ``summary.solver`` writes.

:class:`SolverStats` is built by the continuous loop (``simulation/integrate``, SciPy's or the
lean BDF, or CVODE) and the sampled-data loop (``simulation/sampled``, with its
:class:`SampledCounts`); a deployed plant adds :attr:`SolverStats.deployed`.
:meth:`SolverStats.to_json` is the ``summary.solver`` object of ``verdict.json``, key for key
in the order of format 1 (an optional part only where the run has it).

A :class:`SolverStats` is also a read-only mapping of that document (``stats["steps"]``,
``stats.get("linear_solver")``, ``dict(stats)``), so code written against the plain dict of
earlier versions (the API's ``RunResult.simulation.stats``, the benchmark scripts) reads it
unchanged; the package itself reads the attributes.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator, Mapping
from typing import Any

__all__ = ["SolverStats", "SampledCounts"]


@dataclasses.dataclass(frozen=True)
class SampledCounts:
    """What the sampled-data loop counted (``simulation/sampled``).

    Attributes
    ----------
    control : the run's control clocks and network as JSON (``ControlPlan.to_json``)
    instants : distinct control instants
    input_rows : controller rows computed
    actuations : inputs applied
    messages_sent, messages_lost : over the network (0 without one)
    """

    control: Mapping[str, Any]
    instants: int
    input_rows: int
    actuations: int
    messages_sent: int = 0
    messages_lost: int = 0


@dataclasses.dataclass(frozen=True)
class SolverStats(Mapping[str, Any]):
    """The statistics of one run (README, "Results of simulate": ``summary.solver``).

    Attributes
    ----------
    method : the solver (``BDF``, ``Radau``, ``CVODE``, ``sampled-data (...)``)
    rhs_evaluations, jacobian_evaluations, steps : counts
    colours : the coloured Jacobian's colours (None: no colouring)
    lu_decompositions : None when the solver does not count them
    wall_time_s : the run's wall time, s
    phases_s : where that time went, s (``simulation/integrate.PHASES`` plus ``other``)
    sampling : ``inline`` or ``background`` (the samples computed on a second thread)
    status : ``ok`` or ``stopped``; message : the run's message
    rtol, atol : the tolerances; samples : the sample count; resolution : the sample spacing
    saturation : the global input clip ``[lo, hi]`` (None: none)
    on_funnel_exit : ``stop`` or ``continue``
    linear_solver : CVODE's (``dense``, ``band``, ...), None for the other solvers
    sampled : the sampled-data loop's counts, None for the continuous loop
    deployed : a deployed plant's mode, speed, agents gone and wall time (``deploy/plant``)
    """

    method: str
    rhs_evaluations: int
    jacobian_evaluations: int
    colours: int | None
    lu_decompositions: int | None
    steps: int
    wall_time_s: float
    phases_s: Mapping[str, float]
    sampling: str
    status: str
    message: str
    rtol: float
    atol: float
    samples: int
    resolution: float | None
    saturation: list[float] | None
    on_funnel_exit: str
    linear_solver: str | None = None
    sampled: SampledCounts | None = None
    deployed: Mapping[str, Any] | None = None

    def to_json(self) -> dict:
        """``summary.solver`` of ``verdict.json``: the fields in order, ``linear_solver`` only
        for CVODE, the sampled counts flat after ``on_funnel_exit``, ``deployed`` last."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name not in ("linear_solver", "sampled", "deployed")}
        out["phases_s"] = dict(self.phases_s)
        if self.linear_solver is not None:
            out["linear_solver"] = self.linear_solver
        if self.sampled is not None:
            out.update(dataclasses.asdict(self.sampled))
        if self.deployed is not None:
            out["deployed"] = dict(self.deployed)
        return out

    # the read-only mapping of :meth:`to_json` (module docstring), the document built once
    @functools.cached_property
    def _document(self) -> dict:
        return self.to_json()

    def __getitem__(self, key: str) -> Any:
        return self._document[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._document)

    def __len__(self) -> int:
        return len(self._document)
