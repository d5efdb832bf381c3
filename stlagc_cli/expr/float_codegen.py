"""A float task group as one straight-line Python function, bit for bit the tape interpreter.

Why this exists: :mod:`stlagc_cli.expr.floats` walks each literal's tape with one closure
call per entry and keeps its values and adjoints in lists. For the five robots of Sec. V-B
that interpretation, with the soft-min and the per-slot sums around it, was ~46 us of a
~100 us right-hand side (measured). Here the same walk is written out once per task group:
every tape entry becomes an assignment to a local name, every visit of the reverse pass
another, followed by the soft-min of ``psi_robustness.soft_min`` and the weighted sums of
``floats.smooth_with_gradient``.

Exactness: each statement is the operator table's own float template
(:data:`stlagc_cli.expr.ops.OPS`) formatted with local names where the interpreter formats
it with list positions, and the statements run in the interpreter's order, so every IEEE
operation is the same one on the same operands (tested bitwise on random trees and on every
shipped scenario). A tape this module cannot write out (an ``item`` whose index is not a
constant) keeps the interpreter: :func:`task_functions` returns None.

Code safety: the generated source holds only the table's templates, local names and
integer tape positions. Every number a scenario supplies (constants, the smoothing ``d``,
the soft-min's ``eta``) reaches the function as a variable, never as text.
"""

from __future__ import annotations

import functools

import numpy as np

from .ops import compile_own_source

#: what the generated functions may call (the table's float templates read these names)
_CALLS = {"_exp": np.exp, "_log": np.log}


def task_functions(task, smooth: float):
    """``(gradient_fn, value_fn, flat_cols)`` of a :class:`~stlagc_cli.expr.floats.ScalarTask`,
    or None when a literal cannot be written out.

    ``gradient_fn(x, eta) -> (rho, flat)``: the smooth robustness of ``x`` (a list of floats)
    and its gradient component by component, ``flat[k]`` being ``d rho / d x[flat_cols[k]]``
    (slots in order, a vector slot's components in order; zeros for slots ``rho`` does not
    read): ``floats.smooth_with_gradient`` flattened. ``value_fn(x, eta) -> rho`` is
    ``floats.smooth``."""

    consts: dict[str, object] = {}
    forward: list[str] = []
    reverse: list[str] = []
    roots, grads = [], []
    for n, lit in enumerate(task.literals):
        written = _literal(lit, n, consts)
        if written is None:
            return None
        fwd, rev, root, slot_grads = written
        forward += fwd
        reverse += rev
        roots.append(root)
        grads.append(slot_grads)
    leaves = [f"L{s} = " + (f"x[{c}]" if type(c) is int else "(" + ", ".join(f"x[{k}]" for k in c) + ",)")
              for s, c in enumerate(task.cols)]
    soft_min, weights = _soft_min(roots)
    flat, flat_cols = [], []
    for s, (cols, readers) in enumerate(zip(task.cols, task.readers)):
        parts = [None] if type(cols) is int else [f"[{c}]" for c in range(len(cols))]
        for c, part in enumerate(parts):
            flat_cols.append(cols if part is None else cols[c])
            if not readers:
                flat.append("0.0")
            elif weights is None:
                flat.append(grads[readers[0]][s] + (part or ""))
            else:
                flat.append(" + ".join(f"{weights[l]} * {grads[l][s]}{part or ''}" for l in readers))
    body = leaves + forward
    if weights is None:
        value_src = _function("value", body, roots[0])
    else:  # the soft-min without its weights
        value_src = _function("value", body + soft_min[:-len(weights)], "rho")
    rho = roots[0] if weights is None else "rho"
    grad_src = _function("gradient", body + reverse + soft_min, f"{rho}, (" + "".join(f"{e}, " for e in flat) + ")")
    names = sorted(consts)
    source = (f"def make(d, {', '.join(names)}):\n" if names else "def make(d):\n") + value_src + grad_src + \
        "    return gradient, value\n"
    make = _compiled(source)
    gradient_fn, value_fn = make(smooth, *(consts[k] for k in names))
    return gradient_fn, value_fn, tuple(flat_cols)


def value_function(lit, smooth: float = 0.0):
    """``leaves -> value`` of a :class:`~stlagc_cli.expr.floats.ScalarLiteral` (a coupling
    term's, say): ``floats.value`` written out; None when the tape cannot be."""
    consts: dict[str, object] = {}
    written = _literal(lit, 0, consts)
    if written is None:
        return None
    lines = [f"L{s} = leaves[{s}]" for s in range(lit.n_slots)] + written[0]
    names = sorted(consts)
    inner = "".join(f"        {line}\n" for line in lines)
    source = (f"def make(d, {', '.join(names)}):\n" if names else "def make(d):\n") + \
        f"    def value(leaves):\n{inner}        return {written[2]}\n    return value\n"
    return _compiled(source)(smooth, *(consts[k] for k in names))


def _function(name: str, lines: list[str], result: str) -> str:
    inner = "".join(f"        {line}\n" for line in lines)
    return f"    def {name}(x, eta):\n{inner}        return {result}\n"


@functools.lru_cache(maxsize=256)  # keyed by source: equal tasks (every member of a rule) compile once
def _compiled(source: str):
    from . import floats

    return compile_own_source(source, "<stlagc float task>", dict(floats.FLOAT_NAMESPACE) | _CALLS, "make")


def _soft_min(roots: list[str]) -> tuple[list[str], list[str] | None]:
    """``floats.soft_min`` written out: statements ending in ``rho`` and the weights' names
    (None for one literal, whose value is ``rho``)."""
    if len(roots) == 1:
        return [], None
    lines = [f"m = {roots[0]}"]
    lines += [f"m = m if m < {r} or m != m else {r}" for r in roots[1:]]  # floats.minimum
    lines += [f"e{n} = 1.0 if {r} == m and m - m == 0.0 else float(_exp(-eta * ({r} - m)))"
              for n, r in enumerate(roots)]
    lines.append("s = " + " + ".join(f"e{n}" for n in range(len(roots))))  # left to right, as _total
    lines.append("rho = m - float(_log(s)) / eta")
    weights = [f"w{n}" for n in range(len(roots))]
    lines += [f"{w} = e{n} / s" for n, w in enumerate(weights)]
    return lines, weights


def _literal(lit, n: int, consts: dict):
    """One literal's forward and reverse statements: ``(forward, reverse, root name,
    {slot: gradient name})``; None when an entry has no written form."""
    from .floats import ENTRY_CONST, ENTRY_LEAF, operands_with_adjoints, part_src, scalar_case

    tape = lit.tape
    v = [f"v{n}_{k}" for k in range(len(tape))]
    fwd: list[str] = []
    if lit.root_slot >= 0:
        return ([f"{v[-1]} = L{lit.root_slot}"], [f"g{n}_{lit.root_slot} = 1.0"], v[-1],
                {lit.root_slot: f"g{n}_{lit.root_slot}"})
    for k, (kind, payload, args, rule, size, sizes, _) in enumerate(tape):
        if kind == ENTRY_LEAF:
            fwd.append(f"{v[k]} = L{payload}")
            continue
        if kind == ENTRY_CONST:
            consts[v[k]] = payload
            continue
        a, b = v[args[0]], v[args[-1]]
        if rule.structural is not None:
            if rule.name == "vec":
                expr = "(" + "".join(f"{v[i]}, " for i in args) + ")"
            elif tape[args[1]][0] == ENTRY_CONST:  # item at a constant index
                expr = f"{a}[{int(tape[args[1]][1])}]"
            else:
                return None
        elif rule.float_unrolled is not None and sizes[0] > 1:  # a whole-vector rule, component by component
            expr = rule.float_unrolled[0]([part_src(a, sizes[0], c) for c in range(sizes[0])], "d")
        elif scalar_case(tape[k]):
            expr = rule.float_value.format(a=a, b=b, d="d")
        else:
            expr = "(" + "".join(rule.float_value.format(a=part_src(a, sizes[0], c), b=part_src(b, sizes[-1], c), d="d")
                                 + ", " for c in range(size)) + ")"
        fwd.append(f"{v[k]} = {expr}")
    rev: list[str] = []
    grad_of: dict[int, str] = {}
    adjoints = ["1.0"]  # visit 0 is the root

    def visit(k: int, me: int) -> bool:
        entry = tape[k]
        for j in operands_with_adjoints(entry, tape):
            child = entry[2][j]
            text = _adjoint(tape, v, k, j, adjoints[me])
            if text is None:
                return False
            name = f"a{n}_{len(adjoints)}"
            adjoints.append(name)
            rev.append(f"{name} = {text}")
            ce = tape[child]
            if ce[0] == ENTRY_LEAF:
                slot, size = ce[1], ce[4]
                if size > 1:  # a scalar adjoint reaching a vector leaf is broadcast (floats.gradient)
                    rev.append(f"{name} = {name} if type({name}) is tuple else ({name},) * {size}")
                g = grad_of.get(slot)
                if g is None:
                    g = grad_of[slot] = f"g{n}_{slot}"
                    rev.append(f"{g} = {name}")
                elif size == 1:
                    rev.append(f"{g} = {g} + {name}")
                else:
                    rev.append(f"{g} = (" + "".join(f"{g}[{c}] + {name}[{c}], " for c in range(size)) + ")")
            elif not visit(child, len(adjoints) - 1):
                return False
        return True

    if tape[-1][0] != ENTRY_CONST and not visit(len(tape) - 1, 0):  # a constant literal has no reverse pass
        return None
    return fwd, rev, v[-1], grad_of


def _adjoint(tape, v: list[str], k: int, j: int, g: str) -> str | None:
    """The adjoint of operand ``j`` of entry ``k`` given the entry's adjoint ``g``, as
    ``floats._child_fn`` computes it."""
    from .floats import ENTRY_CONST, part_src, scalar_case

    _, _, args, rule, size, sizes, _ = tape[k]
    if rule.structural is not None:
        if rule.name == "vec":
            return f"{g}[{j}]"
        if tape[args[1]][0] != ENTRY_CONST:
            return None
        n = sizes[0]
        r = int(tape[args[1]][1]) % n
        return "(" + "".join((g if q == r else "0.0") + ", " for q in range(n)) + ")"
    template = rule.float_adjoints[j]
    a, b, out = v[args[0]], v[args[-1]], v[k]
    if rule.float_unrolled is not None and sizes[0] > 1:
        return rule.float_unrolled[1](g, [part_src(a, sizes[0], c) for c in range(sizes[0])], out)
    if scalar_case(tape[k]):
        return template.format(g=g, a=a, b=b, out=out, d="d")
    if template == "{g}" and sizes[j] == size:  # the adjoint passes through
        return g
    comps = [template.format(g=f"{g}[{c}]", a=part_src(a, sizes[0], c), b=part_src(b, sizes[-1], c),
                             out=f"{out}[{c}]", d="d") for c in range(size)]
    return " + ".join(f"({e})" for e in comps) if sizes[j] == 1 else "(" + "".join(f"{e}, " for e in comps) + ")"


def weighted_gradient_function(groups, n: int, edge: float):
    """``(xs, eta, gammas) -> acc``: the controller's ``sum_j J_j eps_j d rho_j / d x`` of one
    state on floats (``ClosedLoop.weighted_gradient_list``) written out as one function, or
    None when a task is not written out itself.

    ``groups`` is ``[(task, rho_max)]`` (one member each, :func:`task_functions` done);
    ``acc`` is a list of ``n`` floats. Per group, in order: the task's ``gradient``, the
    modulated error clipped to ``[-1 + edge, -edge]`` (``floats.clip``: ``maximum`` then
    ``minimum``, NaN kept), ``eps`` and ``J`` (eqs. ``eq:epsilon``, ``eq:J``), then
    ``acc[c] += J eps d rho / d x_c`` column by column: the same operations in the same
    order as the loop it replaces, whose per-group calls and zips were a quarter of its
    cost on the robots. The tasks, ``rho_max`` and the clip bounds are passed in."""
    if any(task.gradient is None for task, _ in groups):
        return None
    lines = [f"acc = [0.0] * {n}"]
    for j, (task, _) in enumerate(groups):
        lines += [f"rho, gr = T{j}(xs, eta)", f"gamma = gammas[{j}]", f"e = (rho - R{j}) / gamma",
                  "e = e if e > LO or e != e else LO", "e = e if e < HI or e != e else HI",
                  "eps = float(_log(-(e + 1.0) / e))", "J = -1.0 / (gamma * e * (1.0 + e))", "coef = J * eps"]
        lines += [f"acc[{c}] += coef * gr[{i}]" for i, c in enumerate(task.flat_cols)]
    lines.append("return acc")
    body = "".join(f"        {line}\n" for line in lines)
    params = "".join(f"T{j}, R{j}, " for j in range(len(groups)))
    source = f"def make({params}LO, HI):\n    def weighted(xs, eta, gammas):\n{body}    return weighted\n"
    make = compile_own_source(source, "<stlagc float weighted gradient>", dict(_CALLS), "make")
    args = [a for task, rho_max in groups for a in (task.gradient, float(rho_max))]
    return make(*args, -1.0 + edge, -edge)
