"""``sweep.find``: the largest value of one dimension at which every task holds, by bisection.

At each value tried, K samples (the campaign's samples 0..K-1, every other dimension drawn
as Monte-Carlo sample k draws it: the same draws at every point) run with that dimension set
to the value; the point *holds* when every one of them satisfies every task. The search
evaluates both ends of the range, then halves the bracket ``[holds, breaks]`` until it is
narrower than the tolerance.

Monotonicity caveat: bisection assumes that the outcome changes once along the range (holds
below some value, breaks above it). Where it does not (a period that breaks, a longer one
that holds again by luck of the phase), the bracket returned is *a* crossing, not
necessarily the smallest breaking value; every point tried is in ``points`` to show it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .sample import Context


def point_record(value: float, rows: list[dict]) -> dict:
    """What one tried value found: ``{value, samples, satisfied, satisfaction_rate,
    min_robustness, holds}`` (``satisfied``: samples satisfying every task)."""
    ok = [bool(r.get("all_satisfied")) for r in rows]
    rob = [r.get("min_robustness") for r in rows]
    finite = [float(v) for v in rob if v is not None and math.isfinite(v)]
    return {"value": float(value), "samples": len(rows), "satisfied": int(sum(ok)),
            "satisfaction_rate": float(sum(ok)) / len(rows) if rows else 0.0,
            "min_robustness": min(finite) if finite else None, "holds": bool(rows) and all(ok)}


def bisect_largest(evaluate: Callable[[float], dict], lo: float, hi: float, tolerance: float,
                   dimension: str = "") -> dict:
    """The bracket of the largest holding value in ``[lo, hi]``.

    Parameters
    ----------
    evaluate : value -> :func:`point_record` (its ``holds`` decides).
    lo, hi : the range searched (``lo < hi``).
    tolerance : stop when ``breaks - holds <= tolerance``.

    Returns
    -------
    dict
        ``{dimension, holds, breaks, points}``: ``holds`` the largest value found to hold
        (None: even ``lo`` breaks), ``breaks`` the smallest found to break above it (None:
        ``hi`` holds), ``points`` every record in the order tried.
    """
    points = []

    def tried(v: float) -> bool:
        rec = evaluate(v)
        points.append(rec)
        return bool(rec["holds"])

    out: dict[str, object] = {"dimension": dimension, "holds": None, "breaks": None, "points": points}
    if not tried(lo):
        out["breaks"] = float(lo)
        return out
    if tried(hi):
        out["holds"] = float(hi)
        return out
    good, bad = float(lo), float(hi)
    while bad - good > tolerance:
        mid = 0.5 * (good + bad)
        if tried(mid):
            good = mid
        else:
            bad = mid
    out["holds"], out["breaks"] = good, bad
    return out


def search(ctx: Context, run_many: Callable[[list[tuple[int, np.ndarray]]], list[dict]]) -> dict:
    """``ctx.design.find`` with ``run_many`` running ``[(sample, values), ...]`` (on Dask)."""
    design, find = ctx.design, ctx.design.find
    if find is None or design.find_index is None:
        raise ValueError("the campaign's sweep has no find: entry")
    k = design.find_index
    base = [design.draw(s) for s in range(find.samples)]

    def evaluate(value: float) -> dict:
        batch = []
        for s, values in enumerate(base):
            v = values.copy()
            v[k] = value
            batch.append((s, v))
        return point_record(value, run_many(batch))

    return bisect_largest(evaluate, float(find.range[0]), float(find.range[1]), float(find.tolerance), find.dimension)

