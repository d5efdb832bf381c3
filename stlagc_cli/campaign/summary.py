"""``DIR/summary.json``: the satisfaction rate with its 95 % interval, the guarantee's domain, the worst samples."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..atomic import write_atomic
from ..json_numbers import NonFinite, json_number

Z95 = 1.959963984540054  # the 97.5 % quantile of the standard normal


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default).

    Parameters
    ----------
    successes, n : int
        Satisfied samples and samples, ``0 <= successes <= n``.

    Returns
    -------
    (lo, hi) : tuple of float
        ``(0, 1)`` when ``n = 0``. Unlike the normal approximation it stays inside
        ``[0, 1]`` and is not degenerate at 0 or n successes.
    """
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def reproduce(source: str, sample: int) -> str:
    """The commands that rerun sample ``sample`` of the campaign of ``source`` on its own."""
    return f"stlagc sweep {source} --sample {sample} -o sample.yaml && stlagc simulate sample.yaml --out sample"


def _alarm(cols: dict, violating: np.ndarray, source: str) -> str:
    """The alarm of a campaign with violations inside the guarantee's domain (a covered run,
    by the hypotheses ledger, that violates a task): a counterexample to the theorem or a bug."""
    k = int(np.flatnonzero(violating)[0])
    sample = int(cols["sample"][k])
    return (f"{int(violating.sum())} sample(s) violate a task in a run the hypotheses ledger says Theorem theorem "
            f"covers (every hypothesis held): the theorem says this cannot happen, so it is a counterexample or a "
            f"bug in stlagc. Reproduce the first (sample {sample}): {reproduce(source, sample)}")


def summarise(table, source: str, dimensions: list[str], worst: int = 10) -> dict:
    """The summary of a campaign table (a pyarrow Table of sample rows)."""
    cols = table.to_pydict()
    n = len(cols["sample"])
    ok = np.array(cols["all_satisfied"], bool)
    inside = np.array(cols["inside_domain"], bool)
    rob = np.array([math.nan if v is None else v for v in cols["min_robustness"]], float)
    lo, hi = wilson_interval(int(ok.sum()), n)
    order = np.argsort(np.where(np.isnan(rob), -np.inf, rob), kind="stable")[:worst]
    worst_rows = []
    for k in order.tolist():
        worst_rows.append({"sample": int(cols["sample"][k]), "min_robustness": json_number(rob[k], NonFinite.NULL),
                           "agent": int(cols["min_robustness_agent"][k]), "satisfied": bool(ok[k]),
                           "inside_domain": bool(inside[k]), "message": cols["message"][k],
                           "values": {d: json_number(cols[d][k], NonFinite.NULL) for d in dimensions},
                           "reproduce": reproduce(source, int(cols["sample"][k]))})
    vi = int((inside & ~ok).sum())
    in_lo, in_hi = wilson_interval(int((ok & inside).sum()), int(inside.sum()))
    return {
        "samples": n, "satisfied": int(ok.sum()), "satisfaction_rate": ok.mean() if n else None,
        "confidence_95": [lo, hi], "confidence_method": "Wilson score interval",
        "inside_domain": int(inside.sum()), "outside_domain": int((~inside).sum()),
        "satisfaction_rate_inside_domain": float(ok[inside].mean()) if inside.any() else None,
        "confidence_95_inside_domain": [in_lo, in_hi],
        "violations_inside_domain": vi,
        "alarm": _alarm(cols, inside & ~ok, source) if vi else None,
        "min_robustness": json_number(np.nanmin(rob), NonFinite.NULL) if np.isfinite(rob).any() else None,
        "worst": worst_rows,
        "wall_time_s": float(np.sum(cols["wall_time_s"])),
    }


def write_summary(directory: Path, ctx, table, falsification: dict | None = None, find: dict | None = None) -> dict:
    summary = summarise(table, ctx.source[0], [d.name for d in ctx.design.dimensions])
    summary["scenario"] = ctx.source[0]
    summary["seed"] = ctx.design.seed
    summary["dimensions"] = [d.name for d in ctx.design.dimensions]
    if falsification is not None:
        summary["falsification"] = falsification
    if find is not None:  # sweep.find: {dimension, holds, breaks, points} (campaign/find.py)
        summary["find"] = find
    write_atomic(directory / "summary.json", lambda f: f.write(json.dumps(summary, indent=1).encode()))
    return summary
