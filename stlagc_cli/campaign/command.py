"""What ``stlagc sweep`` does, behind its argument parsing in ``cli.py``.

Kept here, not in ``cli.py``, so the command's logic (option checks, overrides of the
design, the text it prints) is a library function the tests and the benchmark call too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from ..diagnostics import UsageError, error


def _usage(message: str, hint: str) -> UsageError:
    return UsageError(error("bad-option", message, hint=hint))


def run_sweep_command(spec: str, *, out: Path | None, scheduler: str | None, workers: int | None, resume: bool,
                      falsify: bool, samples: int | None, seed: int | None, sample: int | None,
                      output: Path | None, sets: dict[str, float], progress: bool,
                      echo: Callable[[str], None] = print) -> int:
    """Run the command; return its exit code (0: every sample satisfied every task, 1: not).

    Raises
    ------
    StlagcError
        The scenario's diagnostics, ``no-sweep``; ``UsageError`` (exit 2) for contradictory
        options, ``campaign-exists`` / ``campaign-mismatch``.
    KeyboardInterrupt
        Ctrl-C: the finished batches stay on disk for ``--resume``.
    """
    from . import prepare

    if sample is not None and output is None:
        raise _usage("--sample K needs -o FILE, the scenario file to write", "stlagc sweep SPEC --sample 3 -o s3.yaml")
    if sample is None and output is not None:
        raise _usage("-o FILE writes one sample's scenario: it needs --sample K", "use --out DIR to run the campaign")
    if sample is None and out is None:
        raise _usage("stlagc sweep needs --out DIR (or --sample K -o FILE)", "stlagc sweep SPEC --out campaign/")
    ctx = prepare(spec, sets)
    if samples == 0 and not falsify and ctx.design.find is None:
        raise _usage("--samples 0 runs nothing without --falsify or a sweep.find", "pass --falsify, or a positive "
                     "--samples")
    if samples is not None or seed is not None:
        design = ctx.design
        ctx = dataclasses.replace(ctx, design=dataclasses.replace(
            design, samples=design.samples if samples is None else samples, seed=design.seed if seed is None else seed))
    if falsify and ctx.design.falsify is None:
        from ..language.sweep import Falsify

        ctx = dataclasses.replace(ctx, design=dataclasses.replace(ctx.design, falsify=Falsify()))
    if sample is not None:
        from ..atomic import write_atomic
        from .scenario_out import sample_scenario

        assert output is not None  # checked above: --sample K needs -o FILE
        text = sample_scenario(ctx, sample, ctx.design.draw(sample))
        write_atomic(Path(output), lambda f: f.write(text.encode()))
        echo(f"wrote sample {sample} of {spec} to {output}; run it with: stlagc simulate {output} --out DIR")
        return 0
    from .engine import run_campaign

    assert out is not None  # checked above: without --sample, --out DIR is required
    summary = run_campaign(ctx, out, scheduler=scheduler, workers=workers, resume=resume, progress=progress,
                           falsify=falsify)
    echo(summary_text(summary, out))
    fals = summary.get("falsification")
    violated = summary["satisfied"] < summary["samples"] or bool(fals and fals["violation_found"])
    return 1 if violated else 0


def summary_text(summary: dict, out: Path) -> str:
    """The few lines ``stlagc sweep`` prints at the end."""
    lines = []
    n = summary["samples"]
    if n:
        lo, hi = summary["confidence_95"]
        lines.append(f"{summary['satisfied']}/{n} samples satisfy every task: rate {summary['satisfaction_rate']:.3f} "
                     f"(95 % interval [{lo:.3f}, {hi:.3f}], Wilson)")
        lines.append(f"inside the guarantee's domain: {summary['inside_domain']}, outside: {summary['outside_domain']}")
        if summary.get("min_robustness") is not None:
            w = summary["worst"][0]
            lines.append(f"smallest robustness {summary['min_robustness']:.4g} (sample {w['sample']}, "
                         f"agent {w['agent']})")
    if summary.get("alarm"):
        lines.append("ALARM: " + summary["alarm"])
    found = summary.get("find")
    if found:
        lines.append(f"find {found['dimension']}: holds at {found['holds']}, breaks at {found['breaks']} "
                     f"({len(found['points'])} points tried)")
    fals = summary.get("falsification")
    if fals:
        best = fals.get("best_objective")
        lines.append(f"falsification: {fals['evaluations']} simulations, smallest {fals['objective']} "
                     f"{'n/a' if best is None else f'{best:.4g}'} (candidate {fals.get('best_sample')}), "
                     f"{'a violation found' if fals['violation_found'] else 'no violation found'} ({fals['stopped']})")
    lines.append(f"campaign written to {out}/ (runs.parquet, summary.json, worst.yaml"
                 + (", falsify.parquet)" if fals else ")"))
    return "\n".join(lines)
