"""``stlagc export``: every agent's task for other STL tools (rtamt), or as the typed AST (JSON).

rtamt
-----
Each agent's task is instantiated (``i`` replaced by the agent's id, parameters by their
values, ring indices wrapped) and written in rtamt's STL syntax over *scalar* signals, one
per state column the task reads: ``T3_0`` is component 0 of state ``T`` of agent 3. Every
sub-formula is parenthesised. That matters: in this project's grammar a temporal prefix
extends to the right (``F[0,5] G[10,20] a and b`` is ``F[0,5] (G[10,20] (a and b))``),
while in rtamt's a temporal operator binds tighter than ``and`` (``always[0,1] a and b`` is
``(always[0,1] a) and b``). Vector norms become ``sqrt`` of sums of squares, ``deg``/``rad``
multiplications, unary minus ``(0 - e)`` (rtamt's minus applies to literals only).

One block per agent, blocks separated by a blank line, each a complete rtamt specification::

    // agent 3: F[0,5] G[10,20] (|T[i] - T[i+2]| <= 2)   (rule for 3..N-2)
    // signals: T3_0 = x[2], T5_0 = x[4]
    input float T3_0
    input float T5_0
    output float phi_3
    phi_3 = eventually[0.0,5.0]((always[10.0,20.0]((abs((T3_0 - T5_0))) <= (2.0))))

rtamt's discrete-time monitor counts bounds in sampling periods (``set_sampling_period``);
its robustness on our sample grid equals ``stlagc simulate``'s (tested in
``tests/test_export.py`` on real trajectories).

JSON
----
``to_json`` writes each task rule's typed AST (node type, fields, source line and column),
with the ids the rule covers, so another tool can rebuild the formulas without our grammar.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np

from ..json_numbers import NonFinite, json_number
from ..compiler.plan import Plan, TaskGroup
from ..diagnostics import StlagcError, error
from ..language import ast

_DEG = repr(180.0 / math.pi)
_RAD = repr(math.pi / 180.0)


@dataclasses.dataclass(frozen=True)
class RtamtTask:
    """One agent's task in rtamt's syntax.

    Attributes
    ----------
    agent_id : int
        The agent's id (``i`` of its rule).
    formula : str
        The rtamt formula over ``signals``.
    signals : dict[str, int]
        Every signal the formula reads and its column of the global state ``x``.
    source : str
        The task rule as written in the scenario.
    """

    agent_id: int
    formula: str
    signals: dict[str, int]
    source: str

    @property
    def output(self) -> str:
        return f"phi_{self.agent_id}".replace("-", "m")

    def specification(self) -> str:
        """A complete rtamt specification: declarations, then ``output = formula``."""
        lines = [f"// agent {self.agent_id}: {' '.join(self.source.split())}",
                 "// signals: " + ", ".join(f"{k} = x[{c}]" for k, c in self.signals.items())]
        lines += [f"input float {k}" for k in self.signals]
        lines += [f"output float {self.output}", f"{self.output} = {self.formula}"]
        return "\n".join(lines)


class _Untranslatable(Exception):
    """A construct rtamt cannot express (for instance ``sin``)."""


def _num(v: float) -> str:
    v = float(v)
    if not math.isfinite(v):
        raise _Untranslatable(f"the number {v} has no rtamt literal")
    return repr(v) if v >= 0 else f"(0 - {repr(-v)})"


class _Translator:
    """Instantiates one agent's task AST and writes it in rtamt's syntax."""

    def __init__(self, plan: Plan, member_id: int):
        self.plan = plan
        self.i = int(member_id)
        self.signals: dict[str, int] = {}
        self.own = next(f for f in plan.layout.families if f.first_id <= self.i <= f.last_id)

    def value(self, e: ast.Expr) -> float:
        """A number-valued expression of ``i`` and the parameters (indices, bounds)."""
        if isinstance(e, ast.Num):
            return float(e.value)
        if isinstance(e, ast.Name):
            if e.name == "i":
                return float(self.i)
            if e.name in ("pi", "e") and e.name not in self.plan.parameters:
                return math.pi if e.name == "pi" else math.e
            return float(self.plan.parameters[e.name])
        if isinstance(e, ast.Unary):
            v = self.value(e.operand)
            return -v if e.op == "-" else v
        if isinstance(e, ast.Binary):
            a, b = self.value(e.left), self.value(e.right)
            if e.op in ("/", "mod") and b == 0:
                raise _Untranslatable("division by zero in an index")
            return {"+": a + b, "-": a - b, "*": a * b, "/": a / b if b else 0.0, "^": a ** b,
                    "mod": a % b if b else 0.0}[e.op]
        raise _Untranslatable(f"{type(e).__name__} is not a number here")

    def state(self, component: str, agent_id: int, only: int | None = None) -> list[str]:
        fams = [f for f in self.plan.layout.families if f.component(component) is not None]
        fam = next((f for f in fams if f.first_id <= agent_id <= f.last_id), None)
        if fam is None:  # a ring index outside the range: wrapped in the family that owns the component
            fam = next(f for f in fams if f.ring)
            agent_id = int(fam.wrap(np.array([agent_id]))[0])
        comp = fam.component(component)
        assert comp is not None  # fam is one of fams, the families that have this component
        base = fam.x_offset + (agent_id - fam.first_id) * fam.n_state + comp.offset
        names = []
        for k in range(comp.size) if only is None else (only,):
            name = f"{component}{agent_id}_{k}"
            self.signals[name] = base + k
            names.append(name)
        return names

    def expr(self, e: ast.Expr) -> list[str]:
        """rtamt terms, one per vector component."""
        if isinstance(e, ast.Num):
            return [_num(e.value)]
        if isinstance(e, ast.Name):
            if self.own.component(e.name) is not None:
                return self.state(e.name, self.i)
            return [_num(self.value(e))]
        if isinstance(e, ast.StateRef):
            return self.state(e.component, int(round(self.value(e.index))))
        if isinstance(e, ast.ComponentRef):  # p[3][0]: entry 0 of agent 3's p
            return self.state(e.ref.component, int(round(self.value(e.ref.index))), int(round(self.value(e.item))))
        if isinstance(e, ast.Vector):
            return [c for item in e.items for c in self.expr(item)]
        if isinstance(e, ast.Unary):
            return [f"(0 - {c})" if e.op == "-" else c for c in self.expr(e.operand)]
        if isinstance(e, ast.Binary):
            a, b = self.expr(e.left), self.expr(e.right)
            if e.op == "^":
                p = self.value(e.right)
                if len(a) != 1 or p != int(p) or not 1 <= p <= 4:
                    raise _Untranslatable("only small integer powers of scalars translate to rtamt")
                return ["*".join([f"({a[0]})"] * int(p))]
            if len(a) != len(b):
                a = a * len(b) if len(a) == 1 else a
                b = b * len(a) if len(b) == 1 else b
            return [f"({x} {e.op} {y})" for x, y in zip(a, b)]
        if isinstance(e, ast.Call):
            args = [self.expr(a) for a in e.args]
            if len(args) != 1:
                raise _Untranslatable(f"rtamt has no {len(args)}-argument '{e.func}'")
            (v,) = args
            if e.func == "norm":
                return [f"abs({v[0]})"] if len(v) == 1 else ["sqrt(" + " + ".join(f"({c})*({c})" for c in v) + ")"]
            if e.func in ("abs", "sqrt", "exp"):
                return [f"{e.func}({c})" for c in v]
            if e.func == "deg":
                return [f"(({c}) * {_DEG})" for c in v]
            if e.func == "rad":
                return [f"(({c}) * {_RAD})" for c in v]
            raise _Untranslatable(f"rtamt has no '{e.func}'")
        raise _Untranslatable(f"{type(e).__name__} does not translate to rtamt")

    def psi(self, p: ast.Psi) -> str:
        if isinstance(p, ast.And):
            return " and ".join(f"({self.psi(q)})" for q in p.operands)
        if isinstance(p, ast.Not):
            return f"not ({self.psi(p.predicate)})"
        if isinstance(p, ast.Predicate):
            lhs, rhs = self.expr(p.lhs), self.expr(p.rhs)
            if len(lhs) != 1 or len(rhs) != 1:
                raise _Untranslatable("a comparison of vectors")
            return f"({lhs[0]}) {p.op} ({rhs[0]})"
        if isinstance(p, ast.TrueF):
            return "(0.0 <= 1.0)"
        raise _Untranslatable(f"{type(p).__name__} does not translate to rtamt")

    def interval(self, iv: ast.Interval) -> str:
        return f"[{self.value(iv.lo)!r},{self.value(iv.hi)!r}]"

    def phi(self, f: ast.Phi | None) -> str:  # None: a task rule without a temporal formula, untranslatable
        if isinstance(f, ast.Always):
            return f"always{self.interval(f.interval)}({self.psi(f.body)})"
        if isinstance(f, ast.Eventually):
            return f"eventually{self.interval(f.interval)}({self.psi(f.body)})"
        if isinstance(f, ast.EventuallyAlways):
            return f"eventually{self.interval(f.outer)}((always{self.interval(f.inner)}({self.psi(f.body)})))"
        raise _Untranslatable(f"{type(f).__name__} does not translate to rtamt")


def rtamt_task(plan: Plan, task: TaskGroup, member_id: int) -> RtamtTask:
    """Agent ``member_id``'s task (of rule ``task``) in rtamt's syntax.

    Raises
    ------
    StlagcError
        ``export-unsupported``, located at the task, when the task uses something rtamt's
        STL has no counterpart for (``sin``, ``cos``, ``log``, a large power).
    """
    tr = _Translator(plan, member_id)
    try:
        formula = tr.phi(task.phi)
    except _Untranslatable as exc:
        raise StlagcError([error("export-unsupported", f"the task of agent {member_id} cannot be written for rtamt: "
                                 f"{exc}", task.span, hint="rtamt's STL has + - * / abs sqrt exp and comparisons; "
                                 "rewrite the predicate with those, or export --to json")]) from None
    return RtamtTask(int(member_id), formula, dict(tr.signals), task.text)


def rtamt_tasks(plan: Plan) -> Iterator[RtamtTask]:
    """Every agent's task that has a temporal formula, in task-rule then id order."""
    for task in plan.tasks:
        if task.phi is None:
            continue
        for member in task.ids:
            yield rtamt_task(plan, task, int(member))


def rtamt_text(plan: Plan) -> str:
    """The ``stlagc export --to rtamt`` document: one rtamt specification per agent."""
    return "\n\n".join(t.specification() for t in rtamt_tasks(plan)) + "\n"


def ast_json(node) -> object:
    """A typed AST node as JSON: ``{"node": type name, fields..., "line", "column"}``."""
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        out: dict[str, object] = {"node": type(node).__name__}
        for f in dataclasses.fields(node):
            if f.name == "span":
                continue
            out[f.name] = ast_json(getattr(node, f.name))
        span = getattr(node, "span", None)
        line = getattr(span, "line", 0)  # 0: a span without a place
        if span is not None and line:
            out["line"], out["column"] = span.line, span.column
        return out
    if isinstance(node, (tuple, list)):
        return [ast_json(x) for x in node]
    if isinstance(node, float) and not math.isfinite(node):
        return json_number(node, NonFinite.TEXT)
    return node


def to_json(plan: Plan) -> dict:
    """The ``stlagc export --to json`` document: every task rule's AST and the ids it covers."""
    rules = []
    for task in plan.tasks:
        rules.append({"family": task.family, "task": task.text, "ids": [int(i) for i in task.ids],
                      "line": task.span.line, "column": task.span.column,
                      "ast": None if task.phi is None else ast_json(task.phi)})
    return {"scenario": plan.name, "parameters": plan.parameters, "rules": rules}
