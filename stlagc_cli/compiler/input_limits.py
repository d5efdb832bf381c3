"""A family's ``inputs:`` entry (its input limits) compiled into arrays of the plan.

``inputs: {lower: [...], upper: [...]}`` gives one bound per input component of the family's
model (either side may be omitted: unbounded there); ``inputs: {norm: b}`` bounds each
member's Euclidean norm. The plan keeps them per family (:class:`FamilyLimits`); the
simulation turns them into one record over the whole input vector
(:func:`stlagc_cli.simulation.kernel.InputLimits`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .context import Context
from .layout import FamilyLayout


@dataclasses.dataclass(frozen=True, eq=False)
class FamilyLimits:
    """``lower``/``upper`` ``(k,)`` per input component (``-inf``/``inf`` where unbounded) and
    ``norm`` (``inf``: none), for every member of one family."""

    lower: np.ndarray
    upper: np.ndarray
    norm: float


def family_limits(ctx: Context, k: int, spec, fam: FamilyLayout) -> FamilyLimits | None:
    """The limits of family ``k`` (None without an ``inputs:`` entry, or after a diagnostic)."""
    lim = spec.inputs
    if lim is None:
        return None
    span = ctx.doc.span_of(("agents", k, "inputs"))
    if fam.n_input == 0:
        ctx.col.error("bad-input-limits", f"family '{fam.name}' has input limits but its model has no input", span,
                      hint="remove the inputs: entry")
        return None
    if lim.lower is None and lim.upper is None and lim.norm is None:
        ctx.col.error("bad-input-limits", f"family '{fam.name}': inputs: needs lower/upper or norm", span,
                      hint="e.g. inputs: {lower: [0], upper: [1]} or inputs: {norm: 2}")
        return None
    if lim.norm is not None and (lim.lower is not None or lim.upper is not None):
        ctx.col.error("bad-input-limits", f"family '{fam.name}': give either a norm bound or lower/upper limits",
                      span, hint="a box and a norm bound together are not supported")
        return None
    out = {}
    for side, default in (("lower", -np.inf), ("upper", np.inf)):
        values = getattr(lim, side)
        if values is None:
            out[side] = np.full(fam.n_input, default)
            continue
        if len(values) != fam.n_input:
            ctx.col.error("bad-input-limits", f"family '{fam.name}': inputs.{side} has {len(values)} value(s) but "
                          f"its model has {fam.n_input} input component(s)",
                          ctx.doc.span_of(("agents", k, "inputs", side)),
                          hint=f"give one limit per input component ({fam.n_input})")
            return None
        out[side] = np.asarray(values, float)
    if not np.all(out["lower"] < out["upper"]):
        c = int(np.flatnonzero(~(out["lower"] < out["upper"]))[0])
        ctx.col.error("bad-input-limits", f"family '{fam.name}': input component {c} has lower limit "
                      f"{out['lower'][c]:g} >= upper limit {out['upper'][c]:g}", span,
                      hint="the lower limit must be below the upper one")
        return None
    return FamilyLimits(out["lower"], out["upper"], float(lim.norm) if lim.norm is not None else np.inf)
