"""Emitted robustness functions (one pair per task group) and the coupling ``h(x)``.

For task group ``k`` (one task rule of a family, all its members at once):

* ``task{k}_rho(x)``: the smooth robustness of ``robustness.smooth`` (soft-min of the
  literals ``P_l``, Sec. II-A, with the kinks smoothed), for ``x`` of shape ``(n,)`` or
  ``(K, n)``; the soft-min is ``robustness.soft_min`` itself, copied into the program;
* ``task{k}_rho_grad(x)``: ``robustness.smooth_with_gradient`` at one state: ``rho`` and,
  per leaf slot, ``d rho / d leaf``: the ``d rho_j / d x_i`` of eq. ``controller``.

Every function is traced on the initial state and compared bit for bit with the library
before it is accepted (``exprgen.check_same``).
"""

from __future__ import annotations

import numpy as np

from ..analysis import psi_robustness as robustness
from ..expr.lowered import Node, evaluate
from ..compiler.plan import KIND_NAMES, Plan, TaskGroup
from .data import ArrayTable
from .exprgen import Block, ExprGen, check_same
from .text import clean


def _leaves(b: Block, names: list[str], group: TaskGroup, x0: np.ndarray, generic: bool) -> list:
    out = []
    for s, (name, c) in enumerate(zip(names, group.cols)):
        b.add(f"l{s} = x[..., {name}]" if generic else f"l{s} = x[{name}]")
        out.append((f"l{s}", x0[..., c]))
    return out


def emit_task(k: int, group: TaskGroup, plan: Plan, table: ArrayTable,
              smoothing: robustness.Smoothing) -> tuple[str, list[str]]:
    """Source of ``task{k}_rho`` and ``task{k}_rho_grad``, and the names of the leaf column arrays.

    ``smoothing`` is the plan's (the program's ``ETA``, ``DELTA``)."""
    x0 = plan.x0
    eta, delta = smoothing.eta, smoothing.delta
    M = group.size
    lits = [f"#   P{l} = {clean(t)}" for l, t in enumerate(group.literal_texts)] or ["#   (no predicate: 'true')"]
    head = (f"# task group {k}: {clean(group.text)}\n"
            f"#   kind {KIND_NAMES[group.kind]}, {M} member(s) (agent ids {_ids(group.ids)})\n"
            + "\n".join(lits) + "\n")

    names = [table.define(f"TASK{k}_COLS{s}", np.asarray(c), f"state columns of leaf slot {s} of task group {k}",
                          "constants") for s, c in enumerate(group.cols)]

    # ---------------------------------------------------------------- rho(x), any leading shape
    b = Block()
    leaves = _leaves(b, names, group, x0, True)
    traced = []
    srcs = []
    for p in group.literals:
        gen = ExprGen(b, table, leaves, delta)
        src, v = gen.value(p)
        srcs.append(src)
        traced.append(np.broadcast_to(np.asarray(v, float), x0.shape[:-1] + (M,)))
    if group.literals:
        b.add(f"shape = x.shape[:-1] + ({M},)")
        b.add("P = np.stack([" + ", ".join(f"np.broadcast_to(np.asarray({s}, float), shape)" for s in srcs) + "])")
        b.add("return soft_min(P, ETA, weights=False)[0]")
        rho_t = robustness.soft_min(np.stack(traced), eta, weights=False)[0]
        check_same(f"the robustness of '{group.text}'", rho_t, robustness.smooth(group, x0, smoothing))
    else:
        b.lines = [b.indent + f"return np.full(x.shape[:-1] + ({M},), np.inf)"]
    rho_src = (f"def task{k}_rho(x):\n"
               f'    """Smooth robustness of the {M} member(s): soft-min of the P_l, shape x.shape[:-1] + ({M},)."""\n'
               + b.text() + "\n")

    # ---------------------------------------------------------------- rho and d rho / d leaf at one state
    b = Block()
    leaves = _leaves(b, names, group, x0, False)
    vals, grads = [], []
    for l, p in enumerate(group.literals):
        b.comment(f"P{l} and its reverse-mode gradient")
        gen = ExprGen(b, table, leaves, delta)
        (src, v), g = gen.gradient(p)
        vals.append((src, v))
        grads.append(g)
    if not group.literals:
        grad_src = ""
    else:
        V = np.stack([np.broadcast_to(v, (M,)) for _, v in vals])
        b.add("V = np.stack([" + ", ".join(f"np.broadcast_to({s}, ({M},))" for s, _ in vals) + "])")
        b.comment("soft-min with eta = ETA and its weights W = d rho / d P_l (Sec. II-A; None for one P)")
        b.add("rho, W = soft_min(V, ETA)")
        rho_t, W = robustness.soft_min(V, eta)
        if W is None:
            W = np.ones_like(V)  # traced only: the program adds the one literal's gradient as it is
        outs, traced_g = [], []
        for slot, cols in enumerate(group.cols):
            terms, acc = [], np.zeros(cols.shape)
            for l, g in enumerate(grads):
                g_slot = g[slot]  # (source, traced) of d P_l / d leaf, None: P_l does not read the slot
                if g_slot is None:
                    continue
                w = W[l] if cols.ndim == 1 else W[l][:, None]
                acc = acc + w * g_slot[1]
                if len(vals) == 1:
                    terms.append(g_slot[0])
                else:
                    terms.append(f"W[{l}] * {g_slot[0]}" if cols.ndim == 1 else f"W[{l}][:, None] * {g_slot[0]}")
            b.add(f"d{slot} = " + (" + ".join(terms) if terms else f"np.zeros({names[slot]}.shape)"))
            outs.append(f"d{slot}")
            traced_g.append(acc)
        b.add("return rho, (" + ", ".join(outs) + ("," if len(outs) == 1 else "") + ")")
        lib_rho, lib_g = robustness.smooth_with_gradient(group, x0, smoothing)
        check_same(f"the robustness of '{group.text}'", rho_t, lib_rho)
        for slot, (a, c) in enumerate(zip(traced_g, lib_g)):
            check_same(f"the gradient of '{group.text}' (leaf slot {slot})", a, c)
        grad_src = ("\n\n" + f"def task{k}_rho_grad(x):\n"
                    f'    """rho (shape ({M},)) and d rho / d leaf per leaf slot, at one state x of shape (n,)."""\n'
                    + b.text() + "\n")
    return head + rho_src + grad_src, names


def _ids(agent_ids: np.ndarray) -> str:
    ids = [int(i) for i in agent_ids]
    if len(ids) > 2 and ids == list(range(ids[0], ids[-1] + 1)):
        return f"{ids[0]}..{ids[-1]}"
    if len(ids) > 8:
        return ", ".join(map(str, ids[:8])) + ", ..."
    return ", ".join(map(str, ids))


def coupling_batches(loop) -> list[tuple[np.ndarray, Node, tuple, str]]:
    """``(rows, node, cols, label)`` of ``loop.couplings``, the stacked batches in the order
    ``ClosedLoop.coupling`` adds them to ``h``."""
    return [(np.asarray(bt.rows), bt.node, tuple(bt.cols), f"batch {k}") for k, bt in enumerate(loop.couplings)]


def emit_coupling(plan: Plan, loop, table: ArrayTable, source_text: str) -> str:
    """Source of ``coupling(x)``: ``h`` of eq. ``eqn:subsys`` as one vector of the size of ``x``."""
    b = Block()
    b.add("h = np.zeros(N_STATE)")
    x0 = plan.x0
    n = plan.layout.n_state
    traced_h = np.zeros(n)
    for count, (rows, node, cols, label) in enumerate(coupling_batches(loop)):
        text = _span_text(source_text, node.span)
        b.comment(f"{label}: {len(rows)} row(s)" + (f", {clean(text)}" if text else ""))
        leaves = []
        for s, c in enumerate(cols):
            name = table.add(f"H{count}_COLS{s}", np.asarray(c), "state columns read by a coupling term")
            lname = b.fresh("l")
            b.add(f"{lname} = x[{name}]")
            leaves.append((lname, x0[c]))
        gen = ExprGen(b, table, leaves, 0.0)
        src, v = gen.value(node)
        rname = table.add(f"H{count}_ROWS", np.asarray(rows), "rows of x_dot the coupling term adds to")
        Mt = len(rows)
        b.add(f"scatter_add(h, {rname}, np.broadcast_to(np.asarray({src}, float), ({Mt},)))")
        val_t = np.broadcast_to(np.asarray(v, float), (Mt,))
        val_l = np.broadcast_to(np.asarray(evaluate(node, [x0[c] for c in cols]), float), (Mt,))
        check_same(f"coupling {label}", val_t, val_l)
        traced_h += np.bincount(rows, weights=val_t, minlength=n)
    check_same("the coupling h(x0)", traced_h, loop.coupling(x0))
    b.add("return h")
    return ("def coupling(x):\n"
            '    """The coupling h(x) of every agent (the internal inputs w_i of eq. eqn:subsys), shape (n,)."""\n'
            + b.text() + "\n")


def _span_text(source: str, span) -> str:
    """The scenario text a span covers, when it is on one line (for a comment)."""
    if not source or span.line <= 0 or span.line != span.end_line:
        return ""
    lines = source.splitlines()
    if span.line > len(lines):
        return ""
    return lines[span.line - 1][max(0, span.column - 1):max(0, span.end_column - 1)]
