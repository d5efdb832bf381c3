"""Which states a task may read: those its agents' inputs steer.

Assumption ``assmp:lipschitz`` asks for ``g g^T > 0``; what eq. ``controller`` needs is
``drho/dx g g^T drho/dx^T > 0`` wherever ``drho/dx != 0``, i.e. ``g`` of full row rank on
the rows the tasks read (``drho/dx`` is zero on the others). A model whose ``g`` has
fewer inputs than states names the rows it does steer (``steered_rows``: a unicycle's
look-ahead point, not its heading, which follows); ``check_inputs`` tests ``g g^T`` on
those rows, and this module refuses a task that reads any other row, at the state
reference in the task.
"""

from __future__ import annotations

import numpy as np

from ..diagnostics import Collector
from ..expr.lowered import Leaf, Op
from .layout import Layout
from .plan import FamilyPlan, TaskGroup


def unsteered_mask(layout: Layout, families: list[FamilyPlan]) -> np.ndarray:
    """``(n,)``: True for the state columns no input steers on its own."""
    unsteered = np.zeros(layout.n_state, bool)
    for fp in families:
        rows = getattr(fp.model, "steered_rows", None)
        if rows is None:
            continue
        L = fp.layout
        block = unsteered[L.x_offset:L.x_offset + L.count * L.n_state].reshape(L.count, L.n_state)
        block[:, np.setdiff1d(np.arange(L.n_state), rows)] = True
    return unsteered


def unsteered_reads(layout: Layout, families: list[FamilyPlan], tasks: list[TaskGroup], col: Collector) -> None:
    """One ``[unsteered-state]`` error per task rule and state reference that reads an unsteered column."""
    unsteered = unsteered_mask(layout, families)
    if not unsteered.any():
        return
    owner, ids = layout.column_agents(), layout.agent_ids()
    models = {fp.layout.name: fp.model for fp in families}
    for t in tasks:
        reported: set[int] = set()
        for root in t.literals:
            stack = [root]  # iterative: a literal may be deep
            while stack:
                node = stack.pop()
                if isinstance(node, Op):
                    stack.extend(node.args)
                    continue
                if not isinstance(node, Leaf) or node.slot in reported:
                    continue
                hit = np.argwhere(unsteered[t.cols[node.slot]])
                if not hit.size:
                    continue
                reported.add(node.slot)
                column = int(t.cols[node.slot][tuple(hit[0])])
                fam = layout.agent_family(int(owner[column]))
                row = (column - fam.x_offset) % fam.n_state
                comp = next(c for c in fam.components if c.offset <= row < c.offset + c.size)
                # the column is unsteered, so its model names the rows it steers (unsteered_mask)
                rows = getattr(models[fam.name], "steered_rows", ())
                steered = [c.name for c in fam.components if c.offset in rows]
                col.error("unsteered-state", f"the task of agent {int(t.ids[hit[0][0]])} reads '{comp.name}' of "
                          f"agent {int(ids[owner[column]])}, a state its inputs do not steer", node.span,
                          hint=f"Assumption assmp:lipschitz (g g^T > 0) must hold on the states tasks read; "
                               f"tasks may read {', '.join(repr(n) for n in steered)} of '{fam.name}' (a "
                               "unicycle's look-ahead point): its heading follows, steered by the same inputs")
