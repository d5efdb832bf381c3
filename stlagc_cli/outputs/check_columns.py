"""Every agent's check values as columns: the table ``stlagc check --table FILE.parquet``
writes and the first columns of a results directory's ``agents.parquet``.

One row per agent, in layout order (that of ``check.json``'s ``agents`` when it lists them).
The columns, their types, units and meaning are :data:`stlagc_cli.outputs.columns.CHECK_COLUMNS`
(README, "Columns"); this module computes them, in that order.

The funnel values and ``rho0``, ``rho0_exact``, ``rho_opt`` are NaN for an agent without a
funnel (``active`` false), as ``check.json`` lists no ``funnels`` entry for it; an infinite
interval end is ``inf``. ``input_at_start`` is a list column because pyarrow builds it from
the flat input vector and its offsets without a Python loop (10^6 agents: milliseconds).
Everything is numpy work over all agents; only ``task_instance`` is a loop (compiler
``task_instances``), hence its limit.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..compiler.layout import input_norms
from ..analysis.synthesis import PARAMS
from ..compiler.task_instances import task_instances
from ..pipeline import CheckResult
from . import check_output
from .columns import CHECK_COLUMNS, names

__all__ = ["check_columns", "in_schema_order"]


def check_columns(result: CheckResult, limit: int | None = None) -> dict[str, object]:
    """The check's per-agent columns (:data:`~stlagc_cli.outputs.columns.CHECK_COLUMNS`), one row per agent.

    Parameters
    ----------
    result : the check.
    limit : the largest team that gets the ``task_instance`` column; default
        :data:`stlagc_cli.outputs.check_output.CHECK_AGENTS_LISTED` (read at call time).

    Returns
    -------
    dict
        Column name -> numpy array ``(A,)`` (strings as object arrays with None for null),
        except ``input_at_start``, a ``pyarrow.ListArray``.
    """
    import pyarrow as pa

    plan, f = result.plan, result.funnels
    L = plan.layout
    n = L.n_agents
    limit = check_output.CHECK_AGENTS_LISTED if limit is None else limit
    families = sorted(L.families, key=lambda fam: fam.agent_offset)
    group, _ = plan.task_of_agent()
    rule_text = np.array([t.text for t in plan.tasks] + [None], dtype=object)  # index -1: no task
    slices = L.agent_slices()
    active = np.asarray(f.active, bool)
    cols: dict[str, object] = {
        "id": L.agent_ids().astype(np.int64),
        "family": np.repeat(np.array([fam.name for fam in families], dtype=object), [fam.count for fam in families]),
        "task_rule": group.astype(np.int32),
        "task": rule_text[group]}
    if n <= limit:
        instances = task_instances(plan)
        cols["task_instance"] = np.array([instances.get(a) for a in range(n)], dtype=object)
    cols["cluster"] = np.asarray(result.graphs.cluster_of).astype(np.int32)
    cols["slice_start"], cols["slice_stop"] = slices[:, 0].astype(np.int64), slices[:, 1].astype(np.int64)
    for name, values in (("rho0", f.rho0), ("rho0_exact", result.rho0_exact), ("rho_opt", f.rho_opt)):
        cols[name] = np.where(active, np.asarray(values, float), np.nan)
    u0 = result.inputs_at_start
    if u0 is None:
        cols["input_at_start_norm"] = np.full(n, np.nan)
        cols["input_at_start"] = pa.nulls(n, pa.list_(pa.float64()))
    else:
        cols["input_at_start_norm"] = np.asarray(input_norms(plan.layout, u0), float)
        cols["input_at_start"] = _input_lists(np.asarray(u0, float), L.input_slices())
    cols["relaxed"], cols["active"] = np.asarray(f.relaxed, bool), active
    if f.max_period is not None:  # a scenario with a control period: the sampled loop's prediction
        cols["max_period"] = np.where(active, np.asarray(f.max_period, float), np.nan)
    for p in PARAMS:
        cols[p] = np.where(active, np.asarray(f.values[p], float), np.nan)
        cols[p + "_lo"], cols[p + "_hi"] = np.asarray(f.lo[p], float), np.asarray(f.hi[p], float)
        cols[p + "_lo_closed"] = np.asarray(f.lo_closed[p], bool)
        cols[p + "_hi_closed"] = np.asarray(f.hi_closed[p], bool)
    return in_schema_order(cols, CHECK_COLUMNS)


def in_schema_order(cols: Mapping[str, object], schema) -> dict[str, object]:
    """``cols`` in the order of the columns ``schema``; a column the schema does not define is
    an error (its entry in :mod:`stlagc_cli.outputs.columns` is missing)."""
    unknown = set(cols) - set(names(schema))
    if unknown:
        raise KeyError(f"columns not in the schema (outputs/columns.py): {sorted(unknown)}")
    return {c.name: cols[c.name] for c in schema if c.name in cols}


def _input_lists(u: np.ndarray, slices: np.ndarray):
    """``u[start:stop]`` of every agent as one ``pyarrow.ListArray`` (offsets + gathered values)."""
    import pyarrow as pa

    lengths = (slices[:, 1] - slices[:, 0]).astype(np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
    gather = np.repeat(slices[:, 0] - offsets[:-1], lengths) + np.arange(offsets[-1])
    from .store import arrow_column

    return pa.ListArray.from_arrays(arrow_column(offsets), arrow_column(np.ascontiguousarray(u[gather], np.float64)))
