"""``stlagc sweep``: Monte-Carlo campaigns and CMA-ES falsification over a scenario's ``sweep:`` section, on Dask.

    ctx = prepare("specs/robots_sweep.yaml")          # check once, resolve the design
    summary = run_campaign(ctx, "out/")                # LocalCluster, or scheduler="tcp://..."

Modules: ``design`` (the section resolved against the plan, per-sample randomness),
``sample`` (one sample, a pure function), ``engine`` (Dask, batches, Parquet, resume),
``falsify`` (CMA-ES), ``summary`` (rates with Wilson intervals), ``scenario_out``
(a sample written back as a scenario that ``stlagc simulate`` reproduces).
"""

from __future__ import annotations

from pathlib import Path

from ..diagnostics import StlagcError, error
from .design import Design, design_of
from .sample import Context


def prepare(path: str | Path, sets: dict[str, float] | None = None, options=None) -> Context:
    """Check the scenario once and resolve its ``sweep:`` section.

    Raises
    ------
    StlagcError
        The scenario's own diagnostics, ``no-sweep`` when it declares no campaign, or the
        sweep section's located diagnostics.
    """
    from ..language.scenario import apply_overrides, validate
    from ..language.source import load_document
    from ..pipeline import check_text

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        text = None
    doc = load_document(path, text)
    if sets:
        apply_overrides(doc, sets)
    scenario = validate(doc)
    if scenario.sweep is None:
        raise StlagcError([error("no-sweep", "the scenario declares no campaign", doc.span_of(()),
                                 hint="add a 'sweep:' section (samples, seed, initial, plant, ...): see the README")])
    result = check_text(doc.text, str(path), sets)
    if not result.ok:
        raise StlagcError(list(result.diagnostics))
    design = design_of(doc, scenario.sweep, result.plan)
    return Context(result, design, options or result.plan.options.simulation, (str(path), doc.text))


__all__ = ["Context", "Design", "prepare"]
