"""``stlagc sweep``: Monte-Carlo campaigns and CMA-ES falsification over a scenario's ``sweep:`` section, on Dask.

    ctx = prepare("specs/robots.yaml")                 # check once, with the design resolved
    summary = run_campaign(ctx, "out/")                # LocalCluster, or scheduler="tcp://..."

Modules: ``stlagc_cli.compiler.sweep_design`` (the section resolved against the plan, per-sample randomness),
``sample`` (one sample, a pure function), ``engine`` (Dask, batches, Parquet, resume),
``falsify`` (CMA-ES), ``summary`` (rates with Wilson intervals), ``scenario_out``
(a sample written back as a scenario that ``stlagc simulate`` reproduces).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported lazily: the command line starts fast
    from .sample import Context


def prepare(path: str | Path, sets: dict[str, float] | None = None, options=None) -> Context:
    """Check the scenario once; its ``sweep:`` section is resolved by the check.

    Raises
    ------
    StlagcError
        The scenario's own diagnostics (the sweep section's included), or ``no-sweep`` when
        it declares no campaign.
    """
    from ..diagnostics import Span, StlagcError, error
    from ..pipeline import check
    from .sample import Context

    result = check(path, sets)
    if not result.ok:
        raise StlagcError([d for d in result.diagnostics])
    if result.design is None:
        raise StlagcError([error("no-sweep", "the scenario declares no campaign", Span(str(path), 0, 0, 0, 0),
                                 hint="add a 'sweep:' section (samples, seed, initial, plant, ...): see the README")])
    return Context(result, result.design, options or result.plan.options.simulation, (str(path), result.source_text))


__all__ = ["prepare"]
