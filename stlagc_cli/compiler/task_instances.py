"""The task of every agent as instantiated for it: the rule as written (``x[i] - x[i-1]``)
with the index substituted and wrapped as the compiler resolved it (``x[4] - x[3]``).

The rule is printed once by :mod:`stlagc_cli.language.printer` with a placeholder for
every agent reference; each agent's text is then the template filled with its ids, which
are evaluated for all members of the rule at once (no per-agent AST walk or print).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..diagnostics import Collector
from ..language import ast
from ..language.printer import format_task
from .lowering import CONSTANTS, Scope, eval_index
from .plan import Plan, TaskGroup

_MARK = "\x00"  # placeholder names are "\x00<k>\x00": no parameter or state can be called that


def _templated(node, scope: Scope, fam, slots: list[np.ndarray]):
    """``node`` with every agent reference replaced by a placeholder name; the ids each
    placeholder stands for, ``(M,)`` per slot, are appended to ``slots``."""

    def slot(ids: np.ndarray, span) -> ast.Name:
        slots.append(ids)
        return ast.Name(f"{_MARK}{len(slots) - 1}{_MARK}", span)

    def ref(n: ast.StateRef) -> ast.StateRef:
        ids = eval_index(n.index, scope, Collector())
        if ids is None:
            raise ValueError("index does not evaluate")
        owners = scope.layout.families_with(n.component)
        if len(owners) == 1:  # as the lowering does: a ring family wraps the id
            ids = owners[0].wrap(ids)
        return dataclasses.replace(n, index=slot(ids, n.span))

    def walk(n):
        if isinstance(n, ast.StateRef):
            return ref(n)
        if isinstance(n, ast.Name):
            if n.name in scope.index_vars:
                return slot(np.asarray(scope.index_vars[n.name], np.int64), n.span)
            if n.name not in scope.params and n.name not in CONSTANTS and fam.component(n.name) is not None:
                return ast.StateRef(n.name, slot(fam.ids[scope.positions], n.span), n.span)
            return n
        if dataclasses.is_dataclass(n) and not isinstance(n, type):
            changes = {}
            for f in dataclasses.fields(n):
                v = getattr(n, f.name)
                new = tuple(walk(x) for x in v) if isinstance(v, tuple) else walk(v)
                if new is not v:
                    changes[f.name] = new
            return dataclasses.replace(n, **changes) if changes else n
        return n

    return walk(node)


def group_instances(plan: Plan, group: TaskGroup) -> list[str]:
    """The instantiated task text of each member of ``group``, in member order (``(M,)``);
    the rule as written for every member if it cannot be instantiated."""
    if group.phi is None:
        return [group.text] * group.size
    fam = plan.layout.family(group.family)
    positions = np.asarray(group.ids, np.int64) - fam.first_id
    scope = Scope(plan.layout, plan.parameters, fam, positions, {"i": np.asarray(group.ids, np.int64)}, False,
                  "a task")
    slots: list[np.ndarray] = []
    try:
        template = format_task(_templated(group.phi, scope, fam, slots))
    except (ValueError, TypeError):
        return [group.text] * group.size
    if not slots:
        return [template] * group.size
    parts = template.split(_MARK)  # text, slot, text, slot, ..., text
    cols = [np.char.mod("%d", np.broadcast_to(slots[int(k)], (group.size,))) for k in parts[1::2]]
    out = []
    for m in range(group.size):
        pieces = [parts[0]]
        for c, tail in zip(cols, parts[2::2]):
            v = c[m]
            pieces.append(f"({v})" if v.startswith("-") else v)
            pieces.append(tail)
        out.append("".join(pieces))
    return out


def task_instances(plan: Plan) -> dict[int, str]:
    """Global agent index -> its instantiated task, for every agent with a task."""
    out: dict[int, str] = {}
    for g in plan.tasks:
        out.update(zip(np.asarray(g.agents).tolist(), group_instances(plan, g)))
    return out
