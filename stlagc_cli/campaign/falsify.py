"""Falsification: a CMA-ES search (the ``cma`` package) for the worst sample in the declared box.

The search runs in the unit cube of the sampled dimensions (``x = lo + (hi - lo) z``), so
that one step size fits dimensions of any scale, starting at the nominal point (clipped
into the box) with ``sigma0`` of the box. It minimises the smallest STL robustness (or the
smallest funnel margin) of a simulation; every generation's candidates run in parallel on
the same Dask workers as the Monte-Carlo samples. A budget caps the simulations, and with
``stop_at_violation`` the search stops at the first sample whose robustness is <= 0.
Candidates are numbered after the Monte-Carlo samples (``samples + k``), which also seeds
their disturbance, so each is reproducible.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..compiler.sweep_design import FIXED
from .sample import Context, run_sample

#: The value a candidate the scenario refuses (its perturbed check fails) is scored with:
#: not a violation of a task, but no better than any simulated one.
REFUSED = math.inf


def _cma():
    with warnings.catch_warnings():  # cma warns at import when matplotlib is missing: we do not plot
        warnings.simplefilter("ignore")
        import cma
    return cma


def objective(row: dict, which: str) -> float:
    v = row.get("min_robustness" if which == "robustness" else "min_funnel_margin")
    return REFUSED if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def falsify(ctx: Context, evaluate_many, progress=None, start: np.ndarray | None = None) -> dict:
    """Search for the worst sample; ``evaluate_many(list of (index, values)) -> rows`` runs them.

    ``start`` (shape ``(D,)``, default the nominal point) is where the search begins: the
    campaign passes its worst Monte-Carlo sample, so the search refines it instead of
    rediscovering it.

    Returns
    -------
    dict
        ``evaluations``, ``best`` (the worst row found), ``curve`` (best objective after each
        evaluation), ``violation_found``, ``stopped`` (why), ``rows`` (every candidate).
    """
    design = ctx.design
    spec = design.falsify
    if spec is None:  # run_sweep_command gives --falsify a default Falsify()
        raise ValueError("the campaign's design has no sweep.falsify to search with")
    lo, hi = design.box()
    free = np.array([d.law != FIXED for d in design.dimensions])
    nominal = np.array([d.nominal if math.isfinite(d.nominal) else 0.5 * (a + b)
                        for d, a, b in zip(design.dimensions, lo, hi)])
    width = np.where(hi > lo, hi - lo, 1.0)
    origin = nominal if start is None else np.asarray(start, float)
    z0 = np.clip((origin - lo) / width, 0.0, 1.0)[free]
    cma = _cma()
    opts = {"bounds": [0.0, 1.0], "seed": int(design.seed) + 1, "verbose": -9, "maxfevals": spec.budget,
            "tolfun": 0.0, "tolx": 1e-9}
    if spec.population:
        opts["popsize"] = spec.population
    if z0.size == 1:  # cma needs two dimensions: search a dummy second one that nothing reads
        z0 = np.r_[z0, 0.5]
    es = cma.CMAEvolutionStrategy(z0.tolist(), spec.sigma0, opts)
    rows: list[dict] = []
    curve: list[float] = []
    best_row, best = None, math.inf
    stopped = "budget"
    k = 0
    while k < spec.budget:
        cand = es.ask(number=min(es.popsize, spec.budget - k))
        batch: list[tuple[int, np.ndarray]] = []  # (sample index, its values)
        for z in cand:
            values = nominal.copy()
            values[free] = lo[free] + (hi[free] - lo[free]) * np.asarray(z)[: int(free.sum())]
            batch.append((design.samples + k + len(batch), values))
        got = evaluate_many(batch)
        scores = []
        for row in got:
            score = objective(row, spec.objective)
            scores.append(score if math.isfinite(score) else 1e300)
            rows.append(row)
            if score < best:
                best, best_row = score, row
            curve.append(best)
        k += len(got)
        if progress is not None:
            progress(k, best)
        if len(cand) == es.popsize:
            es.tell(cand, scores)
        if spec.stop_at_violation and best_row is not None and objective(best_row, "robustness") <= 0:
            stopped = "violation found"
            break
        if es.stop() and not set(es.stop()) <= {"maxfevals"}:
            stopped = "converged: " + ", ".join(sorted(es.stop()))
            break
    violated = best_row is not None and objective(best_row, "robustness") <= 0
    return {"evaluations": k, "objective": spec.objective, "best": best_row, "best_objective": best,
            "curve": curve, "violation_found": violated, "stopped": stopped, "rows": rows}


def local_evaluator(ctx: Context):
    """Evaluate candidates in this process (tests, and a campaign without workers)."""
    return lambda batch: [run_sample(ctx, k, v) for k, v in batch]
