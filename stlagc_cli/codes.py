"""The registry of diagnostic codes: one entry per code, as mypy's ``errorcodes.py``.

Every :class:`~stlagc_cli.diagnostics.Diagnostic` names one of these codes, and its
construction refuses a code that is not registered here or a severity other than the
registered one (:class:`UnregisteredCodeError`, a bug in stlagc, not a user mistake), so a
typo'd code cannot ship. Each entry says

- ``severity``: ``error``, ``warning`` or ``note`` (a code always has the same one; a note
  informs and never changes the exit code);
- ``summary``: one line, shown by ``stlagc explain`` and in README.md's table;
- ``paper``: the ``\\label``s of the paper (DESIGN.md) that the check enforces;
- ``explanation``: what it means, why the method needs it, how to fix it
  (``stlagc explain CODE`` prints it, like ``rustc --explain``);
- ``no_golden``: ``None`` when ``tests/golden/`` must hold a scenario that triggers the code
  (``tests/test_codes.py`` fails otherwise); else why no scenario file can trigger it. Each
  such code is triggered by a test of its own in ``tests/test_codes.py`` instead.

The code strings are stable across releases: tests, ``check --json`` consumers and users
match on them. Add a code here first, then use it.
"""

from __future__ import annotations

import dataclasses
import difflib
import textwrap
from typing import Literal

__all__ = ["Code", "CODES", "STAGES", "UnregisteredCodeError", "check_code", "explain", "listing", "markdown_table",
           "near_matches"]


class UnregisteredCodeError(LookupError):
    """A diagnostic was built with a code (or severity) the registry does not know: a bug."""


@dataclasses.dataclass(frozen=True, slots=True)
class Code:
    name: str
    severity: Literal["error", "warning", "note"]
    stage: str  # a key of STAGES: where in the pipeline the code is raised
    summary: str
    paper: tuple[str, ...]
    explanation: str
    no_golden: str | None = None


#: Stages in pipeline order, with the heading ``stlagc explain`` shows for them.
STAGES = {
    "input": "the scenario file and its format",
    "task": "the STL task: grammar and the fragment of eqs. syntax1-syntax2",
    "compile": "compiling families, expressions, selectors and initial states",
    "conditions": "the paper's conditions on graphs, dynamics and predicates",
    "synthesis": "funnel synthesis, eqs. funnelpara1-funnelpara2",
    "campaign": "deployments and campaigns: the deployment: and sweep: sections, stlagc sweep",
    "run": "what a run proves: the hypotheses ledger of the verdict (failed hypotheses of the theorems)",
    "command": "command-line arguments and outputs",
}

_COMMAND_LINE = "raised for a command-line argument, never for the contents of a scenario file"
_RESULTS_DIR = "raised for a results directory that stlagc report reads, never for a scenario file"

_LEDGER = ("a hypothesis the verdict's ledger records on a run (outputs/ledger.py), never a diagnostic of a scenario "
           "file; tests/test_ledger.py runs a scenario per cause")

_ENTRIES = (
    # ---------------------------------------------------------------- input
    Code("file-not-found", "error", "input", "the scenario file does not exist", (), """
        The path given on the command line names no file. This is a usage error (exit code 2).
        Check the spelling and the current directory; the scenarios that ship are in specs/."""),
    Code("file-unreadable", "error", "input", "the scenario path is a directory or cannot be read", (), """
        The path exists but is not a readable file: a directory, or a file without read
        permission. This is a usage error (exit code 2). Pass the YAML file itself."""),
    Code("yaml-syntax", "error", "input", "the file is not valid YAML", (), """
        The YAML parser stopped at the marked position (an unclosed quote or bracket, a tab used
        for indentation, a key without a value, ...). Nothing of the scenario is read until the
        file parses. Quote STL tasks and expressions that contain ':', '#', '[' or '{'."""),
    Code("invalid-encoding", "error", "input", "the file is not valid UTF-8 text", (), """
        A scenario file is UTF-8. The message gives the line and column of the first byte that
        is not UTF-8 (a file saved as Latin-1 or UTF-16 by an editor, say); re-save the file as
        UTF-8.""", no_golden="the golden cases are read as UTF-8 text; tests/test_bad_input.py writes the bytes"),
    Code("yaml-tag", "error", "input", "a YAML tag: a scenario is plain data", (), """
        Tags such as '!!python/name:...', '!include' or '!!int' ask the YAML loader to build
        objects or run code. A scenario is data only: numbers, strings, lists and mappings.
        No tag is ever constructed; write the value itself."""),
    Code("yaml-key", "error", "input", "a mapping key that is not a plain scalar", (), """
        YAML allows lists and mappings as keys ('? {x: 1}'); a scenario's keys are names.
        Write the key as a plain string."""),
    Code("yaml-alias", "error", "input", "a recursive or exploding YAML alias", (), """
        Aliases ('*name') repeat an anchored value. An alias inside the value it refers to
        never ends, and nested aliases can expand exponentially (the 'billion laughs');
        expansion is bounded, and past the bound the file is refused."""),
    Code("yaml-depth", "error", "input", "the YAML nests too deeply", (), """
        Lists and mappings nested hundreds of levels deep are refused before anything is
        built: no scenario needs them, and they would exhaust the stack."""),
    Code("duplicate-key", "error", "input", "a key given twice in one mapping", (), """
        YAML readers silently keep the last of two equal keys, which would drop a whole family
        under a second 'agents:' without a word. The second occurrence is an error; merge the
        two entries."""),
    Code("out-of-range", "error", "input", "a number outside the range its key allows", (), """
        The key takes numbers in a range (a tolerance > 0, a fraction in (0, 1), a radius > 0);
        the message says which. The scenario format documents each range."""),
    Code("wrong-type", "error", "input", "a value has the wrong type for its key", (), """
        The scenario format (stlagc_cli/language/scenario.py) expects another kind of value
        here: a number where a string was given, a mapping where a list was given, a value out
        of its allowed range (e.g. a negative tolerance), or a top level that is not a mapping.
        The hint shows the value that was found; specs/ has complete examples."""),
    Code("unknown-key", "error", "input", "a key the scenario format does not have", (), """
        Unknown keys are errors rather than silently ignored, so that a misspelt option
        ('soft_mn: 5') cannot leave its default in force unnoticed. The hint lists the keys
        allowed at that place. Also raised for a model parameter the dynamics model lacks."""),
    Code("missing-key", "error", "input", "a required key is missing", (), """
        A required key is absent: 'state' or 'dynamics' of a family, a parameter the dynamics
        model needs (give it under dynamics.params or as a scenario parameter), a component
        of an initial state, matrices A and B of a linear model, f and g of an expression
        model, or 'for' on one of several rules."""),
    Code("unknown-parameter", "error", "input", "--set names a parameter the scenario does not declare", (), """
        '--set NAME=VALUE' overrides one entry of the scenario's 'parameters:' mapping; it cannot
        create new ones, so that a typo ('--set n=100' for N) is caught rather than ignored.
        This is a usage error (exit code 2). The hint lists the scenario's parameters."""),
    # ---------------------------------------------------------------- task
    Code("stl-syntax", "error", "task", "the STL task or expression does not parse", ("syntax1", "syntax2"), """
        The text of a task or expression does not follow the grammar (grammar/stl.lark): the
        caret marks the first token the parser could not accept and the message lists what it
        expected. Tasks read 'G[a,b] psi', 'F[a,b] psi' or 'F[a,b] G[c,d] psi' with psi a
        conjunction of predicates 'expr <= expr'; chained comparisons ('a <= x <= b') are
        written as two predicates joined by 'and'."""),
    Code("unknown-function", "error", "task", "a function name the expression language does not have", (), """
        Expressions are compiled by stlagc, never evaluated by Python, so only the functions
        listed in the hint exist (each has a value, a gradient and a curvature rule). Rewrite
        the term with those, e.g. 'sqrt(x^2 + y^2)' or 'norm([x, y])'."""),
    Code("function-arity", "error", "task", "a function called with the wrong number of arguments", (), """
        The function exists but takes another number of arguments; the message says how many.
        'norm' takes one vector: write 'norm(p[1] - [1, 2])', not 'norm(p[1], [1, 2])'."""),
    Code("fragment-equality", "error", "task", "'==' or '!=' is not a robust predicate", ("syntax1",), """
        Predicates mu of eq. syntax1 are 'P(x) >= 0' with a continuous P, whose robustness
        P(x) measures how far the state is from violating them. An equality holds on a set of
        measure zero: its robustness is never positive, so no funnel can enforce it. Write a
        tolerance band instead: 'abs(x[1] - 3) <= 0.1'."""),
    Code("fragment-no-temporal", "error", "task", "the task has no temporal operator", ("syntax2",), """
        Every task phi of eq. syntax2 is 'G[a,b] psi', 'F[a,b] psi' or 'F[a,b] G[c,d] psi': the
        funnel of eq. goalineq needs the time at which psi must hold (t* of eq. funnelpara1).
        Wrap the formula, e.g. 'G[0, 10] (...)' for 'always during [0, 10]'."""),
    Code("fragment-nesting", "error", "task", "a temporal operator nested other than 'F[a,b] G[c,d]'",
         ("syntax2",), """
        Eq. syntax2 allows one temporal operator, or F directly over G; psi beneath it must be
        temporal-free (eq. syntax1). 'G F', 'F F' and a temporal operator inside a conjunction
        are outside the fragment. Note that a temporal operator's scope runs to the end of the
        formula: 'G[0,1] a and G[0,2] b' is 'G[0,1] (a and G[0,2] b)'. Split such a task into
        several agents' tasks, or rewrite it as one prefix over a conjunction."""),
    Code("fragment-disjunction", "error", "task", "disjunction is outside the fragment", ("syntax1",), """
        psi of eq. syntax1 has conjunction only. The robustness of a disjunction is a max of
        the operands' robustness, which is not concave even when every operand is: the gradient
        controller of eq. controller (Assumption assmprho1 (i)) could stall between the two
        goals. Choose one alternative, or split the task."""),
    Code("fragment-until", "error", "task", "the until operator is outside the fragment", ("syntax2",), """
        Eq. syntax2 has G, F and F G only; 'a U[a,b] b' has no prescribed-performance funnel in
        the paper. Express the requirement with F[a,b], G[a,b] and F[a,b] G[c,d] over
        conjunctions, giving each phase to the agent it concerns."""),
    Code("fragment-implication", "error", "task", "implication is outside the fragment", ("syntax1",), """
        'a -> b' is 'not a or b', a disjunction (see fragment-disjunction), and negates a
        formula that need not be a single predicate. State the required predicate directly."""),
    Code("fragment-negation", "error", "task", "negation of anything but a single predicate", ("syntax1",), """
        Eq. syntax1 negates predicates only ('not mu'). Negating a conjunction needs a
        disjunction (De Morgan), negating 'true' is unsatisfiable, a double negation is the
        formula itself, and 'not G[a,b] mu' is 'F[a,b] not mu': push the negation down to the
        predicates, or drop it."""),
    # ---------------------------------------------------------------- compile
    Code("bad-interval", "error", "compile", "a time interval [a, b] that is not 0 <= a <= b < inf",
         ("syntax1", "syntax2"), """
        The operators of eq. syntax2 carry intervals with 0 <= a <= b, finite. A bound may be an
        expression of parameters and the index i; it is evaluated for every agent of the rule
        and the message names the first bad one. Reorder or fix the bounds."""),
    Code("bad-selector", "error", "compile", "an index selector ('for:', 'ids:') is malformed", (), """
        Selectors read '1..N', '3..N-2', '1..N by 2' or a list '1, 2, N' of expressions of the
        scenario's parameters. A bound is empty ('1..') or a step is not positive."""),
    Code("bad-ids", "error", "compile", "a family's ids are not one contiguous range", (), """
        An agent family is laid out as one block of the state vector, so its ids must be one
        range 'lo..hi' (or one id). Split a non-contiguous family into several families."""),
    Code("duplicate-id", "error", "compile", "two families claim the same agent id", (), """
        Agent ids name the agents of the graphs of Sec. II-C and must be unique across the
        scenario. Shift one family's range."""),
    Code("unknown-state", "error", "compile", "a state component that the agent does not have", (), """
        A reference such as 'p[3]' names a component declared under the agent's 'state:'. The
        component is unknown in the scenario, or the agent referenced (its family) does not
        have it. The hint lists the components."""),
    Code("component-of-scalar", "error", "compile", "an entry index on a scalar state component", (), """
        'p[1][0]' selects entry 0 (0-based, as numpy) of the vector state component p of agent 1.
        A scalar component such as 'theta' has no entries: write 'theta[1]' without the second
        index."""),
    Code("component-out-of-range", "error", "compile", "an entry index outside a vector state component", (), """
        'p[1][k]' needs 0 <= k < the size of p declared under 'state:' (entries are 0-based, as
        in numpy: a planar position p: 2 has entries 0 and 1). The message names the size."""),
    Code("unsteered-state", "error", "conditions", "a task reads a state component the inputs do not steer",
         ("assmprho2", "assmp:lipschitz"), """
        The controller of eq. controller moves a task's robustness through the agent's input,
        u = -g^T (d rho / d x) ...; a model that steers only some components (a unicycle
        steers its look-ahead point, not its heading) gives d rho / d x no effect through g
        on the others. A task that reads an unsteered component can then not be enforced.
        Write the task on the steered components (for a unicycle, its look-ahead point)."""),
    Code("too-deep", "error", "task", "an expression or task nested too deeply", (), """
        Parentheses, unary signs or function calls nested past the parser's limit are refused
        with this error rather than exhausting the stack. Long chains of 'and' and long sums
        are not nesting; write deeply nested expressions more flatly."""),
    Code("too-large", "error", "compile", "the scenario would not fit in memory", (), """
        Before allocating, the compiler estimates the memory of the run: agents x states x
        samples (trajectory, inputs, robustness, funnel bounds). A scenario past what the machine
        can hold is refused with the estimate; lower N, the state sizes, or the number of
        samples (options.simulation.resolution)."""),
    Code("empty-selector", "error", "compile", "a 'for:' selector or id range that selects nobody", (), """
        A range such as '3..2' or 'for: 3..N-2' with N < 5 selects no agent, so the rule
        would silently apply to nobody. Fix the bounds, or the parameters they use."""),
    Code("unmet-requirement", "error", "compile", "a 'requires:' condition of the scenario does not hold", (), """
        A scenario may state what its parameters need ('requires: ["N >= 5"]': the rooms need
        five rooms for their five kinds of task). The condition is false for the values given
        (with --set, say)."""),
    Code("bad-requirement", "error", "compile", "a 'requires:' entry that is not a comparison", (), """
        Each entry of 'requires:' is a comparison of the parameters, such as 'N >= 5' or
        'alpha < 0.1'."""),
    Code("constant-predicate", "error", "compile", "a predicate that reads no agent state", (), """
        A predicate such as '1 <= 2' is always true or always false: it gives the controller
        nothing to steer and no robustness to monitor. A task without a requirement is written
        'G[0,10] true'."""),
    Code("self-link", "error", "compile", "a communication link from an agent to itself", ("assump:communication",), """
        Links join two different agents (Assumption assump:communication). '[2, 2]', or a
        'communicates_with' rule that lands on the agent itself (a one-member ring), is a
        mistake."""),
    Code("unknown-name", "error", "compile", "a name that is no parameter, index variable or state", (), """
        Names in expressions are the scenario's parameters, the index variables (i; j in a
        coupling term with neighbours) and state components (written with an index: 'x[i]').
        The hint lists the names known at that place."""),
    Code("unknown-agent", "error", "compile", "a communication link or report.focus names no agent", (), """
        A link under 'communication:' (or an entry of report.focus) names an agent id that no
        family has. The hint lists the families' id ranges."""),
    Code("index-out-of-range", "error", "compile", "an index or selector reaches an agent that does not exist",
         (), """
        A reference x[j], a 'communicates_with' rule or a 'for:' selector evaluates to an id
        that is not an agent (or not a member of the family the rule is written under). Rules
        are evaluated for every member, so 'x[i+1]' fails for the last one: bound the rule with
        'for:', or mark the family 'ring: true' so that indices wrap around."""),
    Code("bad-index", "error", "compile", "an agent index that is not a scalar", (), """
        An agent index (in a reference, a link, report.focus) must be one number per agent: a
        scalar expression of i and parameters, not a vector."""),
    Code("non-integer-index", "error", "compile", "an agent index that is not an integer", (), """
        The index expression evaluates to a fraction (or to inf/NaN) for some agent, e.g.
        'x[i/2]' for odd i. Restrict the rule with a 'for:' selector that keeps the index
        integral ('2..N by 2' for x[i/2]), or use 'mod'."""),
    Code("state-not-allowed", "error", "compile", "a state read where only constants are allowed", (), """
        Interval bounds, index expressions, selectors, initial states and model parameters are
        fixed numbers per agent (expressions of parameters and i); they cannot read the state."""),
    Code("mod-of-state", "error", "compile", "'mod' applied to a state", (), """
        'mod' exists for index arithmetic ('x[(i mod N) + 1]'). Of a state it would be
        discontinuous, and the controller of eq. controller needs a gradient."""),
    Code("shape-mismatch", "error", "compile", "vector sizes that do not fit together", (), """
        Vectors combine elementwise when they have the same size (a scalar combines with
        anything); '/' and '^' take a scalar on the right, '*' of two vectors is ambiguous, a
        vector literal holds scalars, and a dynamics entry must have its component's size."""),
    Code("vector-predicate", "error", "compile", "a predicate compares vectors", ("syntax1",), """
        A predicate mu is 'P(x) >= 0' with a scalar P (Sec. II-A). Reduce a vector with
        norm(...) (e.g. 'norm(p[1] - [2, 3]) <= 1'), or write one predicate per component."""),
    Code("non-finite", "error", "compile", "a constant expression that is not a finite number", (), """
        A constant part of an expression evaluates to inf or NaN (division by zero, overflow,
        sqrt of a negative number). Reported rather than propagated, since the synthesis and
        the integrator would otherwise fail far from the cause. Check the parameters involved."""),
    Code("model-state", "error", "compile", "the declared state does not fit the dynamics model",
         ("eqn:subsys",), """
        A built-in model fixes the shape of x_i in eq. eqn:subsys: thermal_room one scalar,
        omni_robot a position of size 2 and a heading of size 1; a linear model needs A n x n
        and B n x m, an expression model n rows of g. Fix 'state:' or the model's matrices."""),
    Code("coupling-in-f", "error", "compile", "f or g of an expression model reads another agent",
         ("eqn:subsys",), """
        In eq. eqn:subsys, f_i and g_i depend on the agent's own state x_i; other agents enter
        through the coupling h_i(w_i) only, which the controller treats as unknown and which
        builds the dynamical coupling graph G^a. Move terms that read other agents under
        'coupling:'."""),
    Code("uncovered-agent", "error", "compile", "an agent that no rule gives a task or initial state", (), """
        With several 'for:' rules (tasks, initial states) every member needs exactly one; the
        selectors leave some agent out. Widen a selector or add a rule."""),
    Code("overlapping-rules", "error", "compile", "an agent that several rules give a task or initial state",
         (), """
        Two 'for:' rules select the same agent, so it would get two tasks or two initial
        states. Make the selectors disjoint."""),
    Code("conflicting-keys", "error", "compile", "both 'task' and 'tasks' on one family", (), """
        'task:' gives every member the same task, 'tasks:' a list of rules with 'for:'. Write
        one of them."""),
    Code("missing-task", "error", "compile", "a family without a task", (), """
        The method gives every agent one task phi_i (Sec. II-C). For an agent that only moves,
        write 'task: G[0,10] true'."""),
    Code("task-cycle", "error", "conditions", "the task dependency graph G^t has a directed cycle",
         ("assmp:task",), """
        Assumption assmp:task needs G^t, with an edge i -> j when agent i's task reads agent j,
        to be a DAG; the controller of Theorem theorem relies on it. The message prints the
        cycle. Rewrite one task of the cycle so that it no longer reads the next agent (a
        mutual requirement such as |x_1 - x_2| <= c belongs to one of the two agents only)."""),
    Code("missing-link", "error", "conditions", "a task reads an agent it cannot communicate with",
         ("assump:communication",), """
        Assumption assump:communication: G^t must be contained in the communication graph
        G^c, because the controller of eq. controller of agent i uses the states of the agents
        its task reads. Add the link under 'communication:' (or a 'communicates_with' rule)."""),
    Code("coupling-in-cluster", "error", "conditions", "dynamical coupling between agents of one cluster",
         ("subsec:task",), """
        Sec. III-A assumes N_i^a and N_i^c disjoint: no agent's state enters, through the
        coupling h_i, the dynamics of an agent in the same maximal dependency cluster (weakly
        connected component of G^t). Couple agents of different clusters only, or change the
        tasks so that the clusters split."""),
    Code("singular-input", "error", "conditions", "g g^T is singular at an initial state",
         ("assmp:lipschitz",), """
        Assumption assmp:lipschitz: g_i(x_i) g_i(x_i)^T must be positive definite (g_i of full
        row rank, so m_i >= n_i): the controller u_i = -g_i^T (...) of eq. controller must be
        able to push rho in every direction of x_i. It is checked at every initial state; the
        hint says where the model loses rank (e.g. a room at the heater's temperature)."""),
    Code("singular-input-region", "warning", "conditions", "g g^T is singular somewhere in a funnel's region",
         ("assmp:lipschitz", "goalineq"), """
        Assumption assmp:lipschitz asks g g^T > 0 for every state, not only at x0. The funnel of
        eq. goalineq keeps rho_i >= rho_max - gamma_0, so agent i stays in {x : every literal
        of its task >= rho_max - gamma_0}. Where that set bounds the agent's own (scalar) state,
        stlagc computes the interval and samples g's measure on it: this warning says the
        interval contains a state where g loses rank (a room at the heater temperature T_h, an
        expression model g = cos(th) at th = pi/2). If the closed loop approaches it, the input
        grows without bound and the run stops there. Narrow the funnel (a smaller gamma_0),
        or change the task or the model. The condition row says for how many agents the region
        is not computable (tasks that bound only differences of states)."""),
    Code("non-concave", "error", "conditions", "a predicate's robustness is not concave",
         ("assmprho1",), """
        Assumption assmprho1 (i): rho^psi must be concave, because the controller of eq.
        controller follows its gradient and could stall in a local optimum or saddle point
        otherwise. stlagc proves concavity by composition rules (affine, norm, abs, ... on the
        correct side of '<='). 'norm(..) >= r' (stay out of a disc) and 'not (norm(..) <= r)'
        are convex: keep norms and abs on the smaller side of '<=' and never negate them."""),
    Code("ill-posed", "warning", "conditions", "a task's super-level sets are unbounded",
         ("assmprho1",), """
        Assumption assmprho1 (ii) asks every super-level set {x : rho^psi(x) >= C} to be
        bounded, which keeps the closed-loop state bounded. A relative task such as
        |x_1 - x_2| <= c is invariant when both states shift together; boundedness then rests
        on the cluster's other tasks. The paper's remark: conjoin 'norm(...) <= C' with a large
        C. A warning, because the simulation and the monitor still decide satisfaction."""),
    Code("unsatisfiable", "error", "conditions", "rho_opt <= 0: the task can never be satisfied",
         ("assmprho2",), """
        Assumption assmprho2 (i) needs rho_opt = sup_x rho^psi(x) > 0. The conjuncts contradict
        each other (e.g. 'x <= 1 and x >= 2'), or the soft-min (options.soft_min, eta) or the
        smoothing (options.smoothing, delta) lowers the smooth rho_opt below 0: a larger eta
        or a smaller delta brings it closer to the exact value."""),
    Code("own-state-unused", "error", "conditions", "a task does not read its own agent's state",
         ("assmprho2", "controller"), """
        Assumption assmprho2 (ii) needs d rho_i / d x_i != 0. The controller of eq. controller
        gives agent i the input u_i = -g_i^T sum_j (d rho_j / d x_i) J_j eps_j: its own
        robustness rho_i moves with u_i only through x_i. A task of agent i that reads other
        agents only (e.g. agent 1 given '|x[2] - 3| <= 0.5') can therefore not be steered by
        agent i, and the closed loop fails. Give the task to an agent whose state it reads, or
        make it read the agent's own state."""),
    Code("flat-at-start", "warning", "conditions", "d rho_i / d x_i = 0 at the initial state (e.g. on a kink)",
         ("assmprho2",), """
        Assumption assmprho2 (ii) (d rho_i / d x_i != 0) fails at x0: typically the initial
        state sits on the kink of |s| or ||s|| (the paper's rooms start at T_i = T_{i+2} for
        phi_i = ... |T_i - T_{i+2}| <= 2), where the smoothed gradient the controller uses is
        exactly 0 and the exact one does not exist. The agent's own input is 0 at t = 0, and
        which side of the kink it leaves to is decided by round-off. The verdict does not hinge
        on that, but the trajectory does: it converges only at a tight tolerance (rtol <= 1e-8
        on the rooms). Simulate with --rtol 1e-8 when the trajectory matters, or start the
        agents off the kink."""),
    Code("paper-departure", "note", "conditions", "the scenario declares where it departs from the paper's text",
         (), """
        A note, not a finding: the scenario lists under 'scenario.departures' (entries
        {paper: LABEL, note: TEXT}) where it differs from what the paper prints (a constant the
        paper states two ways, an input range its controller ignores, a restriction on a
        parameter). check prints each as a note at its entry, check --json lists it among the
        diagnostics and the report shows it, so that nobody mistakes the scenario for the
        paper's letter. The results hold for the scenario as written."""),
    # ---------------------------------------------------------------- synthesis
    Code("empty-funnel-interval", "error", "synthesis", "a funnel parameter's interval is empty",
         ("funnelpara1", "para:rhomax", "funnelpara2", "remark:funneldesign"), """
        Remark remark:funneldesign picks t*, rho_max, r, gamma_0, gamma_inf and l in turn, each
        in an interval fixed by the values before it (eqs. funnelpara1-funnelpara2). An empty
        interval means no funnel of the method exists for this agent. Most often rho(x0) >=
        rho_opt, so (max(0, rho(x0)), rho_opt) of eq. para:rhomax is empty: the task is already
        optimally satisfied at t = 0. Opt into the documented relaxation
        'options.funnel.relax_rho_max: 0.05' (then reported as funnel-relaxed), or change the
        initial state. A task that must hold from t = 0 (t* = 0, e.g. G[0,b]) also needs
        rho(x0) > 0 and r < rho(x0), and a finite decay rate l needs gamma_inf < rho_max - r."""),
    Code("override-out-of-interval", "error", "synthesis", "a funnel override lies outside its interval",
         ("funnelpara1", "funnelpara2"), """
        A value under an agent's 'funnel:' replaces the policy's choice and is checked against
        the same interval of eqs. funnelpara1-funnelpara2, computed from the values fixed
        before it; the message prints the interval. Move the value inside, or remove the
        override and let the policy choose."""),
    Code("sampled-funnel-untracked", "warning", "synthesis",
         "a sampled controller cannot follow its funnel's decay",
         ("eq:epsilon", "eq:J", "funnelpara2"), """
        With a control period (options.control or the family's control:), the synthesis takes
        t* at the end of its interval and gamma_inf for the largest tolerated period
        (analysis/sampled_funnels.py). At a distance m (options.funnel.sampled_margin) from the
        funnel's edge the controller moves the robustness at (q / gamma) H(-1 + m), with
        q = |g^T d rho/dx|^2 at x0 and H = eps / (e (1 + e)); the lower bound rises at
        l (gamma - gamma_inf). Where even the smallest l of eq. funnelpara2 exceeds what the
        controller follows, the sampled run rides the edge, where the gain grows without
        bound and no period holds it. The message gives both rates; the hint says whether any
        funnel inside the intervals could do better, from bounds over all of them: the
        decay is at least ln(1 - rho(x0)/rho_opt) / t*_max, the loop follows at most
        q H(-1 + m) / ((1 - m) rho(x0)^2). Give the task more time, start the agent nearer
        its goal, or give it more input authority."""),
    Code("sampled-period-too-slow", "warning", "synthesis",
         "a controller's period exceeds the slowest its funnel tolerates", ("eq:epsilon", "eq:J"), """
        The held input of a sampled controller moves the normalised error e by the
        forward-Euler step P (q / gamma^2) H(e) per period; the band at a distance m
        (options.funnel.sampled_margin) from both funnel edges stays invariant while
        P <= (1 - 2m) / (q H(-1 + m) / gamma_inf^2 + l) (check --json: funnels' max_period).
        The declared period plus the delay exceeds it for the agent named: its run may leave
        the funnel. Run the controller faster, or widen the funnel's final width."""),
    Code("small-headroom", "warning", "synthesis", "rho(x0) starts just below rho_max: the funnel's gain explodes",
         ("eq:epsilon", "eq:J", "para:rhomax"), """
        The headroom rho_max - rho(x0) is below 1 % of the funnel's scale rho_max - r, so the
        gain J of eq. eq:J at t = 0 exceeds 1 / headroom whatever gamma_0; the headroom is at most
        rho_opt - rho(x0), so this happens to an agent that starts almost optimally. Such an
        agent either gets a kick at t = 0+ (eps J grows like ln(gamma_0/headroom)/headroom:
        13,681 for an agent 5e-4 from its target under policy: fraction) or, with gamma_0
        near 2 (rho_max - rho(x0)) as policy: bounded picks, a narrow funnel for the whole run
        (gamma_inf <= gamma_0): a stiff loop, sensitive to disturbances. The message gives the
        input at t = 0+. Start the agent farther from the optimum or loosen the predicate."""),
    Code("initial-input-bound-missed", "warning", "synthesis",
         "an input at t = 0+ above max_initial_input (policy: bounded)",
         ("controller", "remark:funneldesign", "eq:epsilon", "eq:J"), """
        The bounded funnel policy (options.funnel.policy: bounded) narrows gamma_0 so that every
        agent's input at t = 0+ (eq. controller at x0) stays within max_initial_input. The input
        of agent i sums one term per task that reads x_i: its own, and those of cluster-mates
        whose tasks read it (collaborative tasks); each is linear in that task's gain eps J at
        t = 0. Where a mate's term keeps the input above the bound, the policy narrows every
        funnel feeding it together, towards zero initial effort (gamma_0 = 2 (rho_max - rho(x0)),
        gain 0). Some terms cannot narrow: a gamma_0 or gamma_inf given in funnel:, or a task due
        at t = 0 (t* = 0) whose gamma_0 = rho_max - r, the upper end of its interval, leaves
        rho(x0) below the funnel's middle. When those alone exceed the bound, no narrowing
        meets it; the message names the agent, its input, the largest term and whose task it
        is. Raise max_initial_input, remove the override, or give the task time (t* > 0)."""),
    Code("input-limit-at-start", "warning", "synthesis",
         "the controller demands an input beyond its family's limits at t = 0+",
         ("controller", "theorem"), """
        A family's 'inputs:' entry bounds its members' inputs, and the input eq. controller
        demands at the initial state (check's input_at_start) already lies outside them.
        stlagc simulate saturates it (a C^1 soft clip, options.simulation.input_smoothing),
        which is outside the hypotheses of Theorem theorem: the funnel guarantee no longer
        holds, and the verdict rests on the simulation and the STL monitor. Widen the limits,
        start closer to the task, or choose wider funnels (options.funnel)."""),
    Code("funnel-relaxed", "warning", "synthesis", "rho_max set above rho_opt by the opted-in relaxation",
         ("para:rhomax", "theorem"), """
        The scenario opted into options.funnel.relax_rho_max and an agent starts at rho(x0) =
        rho_opt, where eq. para:rhomax's interval is empty (the paper's own room tasks phi_i do:
        rho(x0) = rho_opt = 2). rho_max is then rho_opt + margin, outside the hypotheses of
        Theorem theorem: satisfaction of these tasks is established by the simulation and the
        independent STL monitor, not by the theorem."""),
    # ---------------------------------------------------------------- the run: the hypotheses ledger
    Code("no-theorem", "warning", "run", "no theorem applies to the scenario, so none covers its run",
         ("thm:main_dag", "thm:main"), """
        The check found a condition of Theorems thm:main_dag and thm:main violated, so no
        theorem speaks about this run. The verdict (every task's STL robustness) rests on the
        simulation and the independent STL monitor alone. Fix the conditions that stlagc check
        reports to bring the scenario back inside a theorem.""", no_golden=_LEDGER),
    Code("relaxed-funnel", "warning", "run", "a funnel's rho_max is set above rho_opt (relax_rho_max)",
         ("para:rhomax", "theorem"), """
        Theorem theorem assumes rho_max < rho_opt (eq. para:rhomax). An agent that starts at
        rho(x0) = rho_opt has an empty interval; the scenario's opt-in relaxation sets rho_max
        slightly above rho_opt, which is outside the theorem: the run's verdict for those agents
        rests on the STL monitor. Start the agents away from the optimum to stay inside.""",
         no_golden=_LEDGER),
    Code("uncontracted-neighbour", "warning", "run", "an agent is coupled to an agent that has no contract",
         ("theorem", "thm:main_dag"), """
        Agent i's assumption A_i^a is that every agent whose state enters its coupling keeps its
        own guarantee. An agent with the task 'true' has no funnel and so no guarantee: nothing
        bounds its state, and the proof's bound on the coupling w_i (Theorem theorem) is not
        given. The run is outside the theorems; give the neighbour a task (a bound on its state
        suffices) to bring it inside.""", no_golden=_LEDGER),
    Code("outside-funnel-at-start", "warning", "run", "the run starts with rho(x(0)) outside its funnel",
         ("theorem", "goalineq"), """
        Theorem theorem assumes rho_max - gamma_0 < rho(x(0)) < rho_max. A run from another
        initial state (a deployment's or a campaign sample's x0) may start outside the funnels
        synthesised for the scenario's x0: the controller is then undefined there and no theorem
        covers the run. Re-synthesise for that start (sweep: resynthesise: true).""",
         no_golden=_LEDGER),
    Code("input-limited", "warning", "run", "the applied input differed from the controller's demand",
         ("controller", "theorem"), """
        Eq. controller is unbounded; an input limit (a family's inputs: entry, applied through a
        C^1 soft clip that already acts inside the limit, or the global saturation option) makes
        the plant receive another input than the controller's demand. Every sample where the two
        differ by more than the ledger's stated tolerance counts (saturated_fraction counts
        exactly these); the theorem does not cover the run. Widen the limit, or accept that the
        verdict rests on the STL monitor.""", no_golden=_LEDGER),
    Code("plant-mismatch", "warning", "run", "the plant's parameters differ from the controller's model",
         ("eqn:subsys", "theorem"), """
        The controller was synthesised for the scenario's model; a deployment (or a campaign
        sample) runs it on a plant with other parameters. The theorem's closed loop is the
        model's, so it does not cover the run; the verdict rests on the simulation and the STL
        monitor. Re-synthesise for the plant (resynthesise: true) to stay inside.""",
         no_golden=_LEDGER),
    Code("disturbance", "warning", "run", "a disturbance pushes the plant", ("eqn:subsys", "theorem"), """
        The theorem's agents follow eq. eqn:subsys with no exogenous input; a deployment's or a
        campaign's disturbance w(t) is outside it, so the run is not covered and its verdict
        rests on the STL monitor. The ledger lists the agents whose states it pushes.""",
         no_golden=_LEDGER),
    Code("singular-input-along-run", "warning", "run", "g g^T became singular or ill-conditioned along the run",
         ("assmp:lipschitz",), """
        Assumption assmp:lipschitz needs g_i(x_i) g_i(x_i)^T positive definite. Along the run the
        model's signed measure of g (det g, or g itself) fell to the ledger's stated fraction of
        its value at x(0), or changed sign (a room at the heater temperature, a unicycle's
        frame degenerating): the controller loses its authority there and no theorem covers the
        run. Keep the states away from the singular set the model names.""", no_golden=_LEDGER),
    Code("flat-along-run", "warning", "run", "d rho_i/d x_i vanished below rho_opt along the run",
         ("assmprho2",), """
        Assumption assmprho2 (ii) needs the gradient of each agent's robustness in its own state
        to be nonzero; for a concave robustness it vanishes only at the optimum. The ledger
        checks it on every sample (the smooth gradient the controller uses): a zero below
        rho_opt (a kink of |s| crossed at a sample, a stationary point) breaks the hypothesis,
        and the agent's own input is zero there. The check's flat-at-start is the same test at
        x0.""", no_golden=_LEDGER),
    Code("continued-past-exit", "warning", "run", "the run went on past a funnel exit (on_funnel_exit: continue)",
         ("controller", "goalineq"), """
        With on_funnel_exit: continue the simulation holds the normalised error just inside the
        funnel's edge after an exit, which is not eq. controller: the run after the first exit
        is outside the theorem and shows what the cascade looks like. Its verdict rests on the
        STL monitor.""", no_golden=_LEDGER),
    Code("ill-posed-unbounded", "warning", "run", "an ill-posed task's states did not stay bounded on the run",
         ("assmprho1",), """
        Assumption assmprho1 (ii) (well-posedness, a warning of check) is what the paper needs for
        bounded solutions. The ledger decides an ill-posed task from its run: its states stayed
        finite and within the ledger's stated factor of (1 + their largest magnitude at t = 0),
        so the hypothesis's purpose held; or they did not, and no theorem covers the run.
        Conjoin norm(...) <= C to the task, as the paper's remark suggests.""", no_golden=_LEDGER),
    Code("sampled-control", "warning", "run", "the controller ran sampled, delayed or over a lossy network",
         ("controller", "theorem"), """
        Theorem theorem is a statement about the continuous closed loop: every controller
        evaluated at every instant on the exact states of its cluster. With a control period
        (zero-order hold), a measurement-to-actuation delay, or a network that delays and drops
        the neighbours' states (options.control, a family's control:, network:), the plant
        receives another input: the gain of eq. controller grows like 1/gamma near a funnel's
        edge, and a held input can carry the state out of the funnel between two instants. No
        theorem covers the run; the verdict rests on the simulation and the STL monitor.""",
         no_golden=_LEDGER),
    Code("deployed", "warning", "run", "a deployed agent's process stopped answering during the run",
         ("controller", "theorem"), """
        In a deployment (stlagc plant, stlagc launch) every agent's controller runs in its own
        process. When an agent's status key falls silent (its process was killed, crashed or lost
        its network), the plant holds the last input it received from that agent (zero if none)
        from that instant on: the agent's input is no longer eq. controller, and its funnel, and
        those of the agents whose contracts assume it, are no longer guaranteed. The ledger names
        the agent and the time; the contracts' blame starts there.""", no_golden=_LEDGER),
    # ---------------------------------------------------------------- command line and outputs
    Code("not-a-results-dir", "error", "command", "'report DIR' on a folder that holds no results", (), """
        'stlagc report DIR' reads the results directory that 'stlagc simulate SPEC.yaml --out DIR'
        writes (check.json, then trajectory.npz and verdict.json). The folder given has no
        check.json: run the simulation first, or pass the scenario file itself.""",
         no_golden=_RESULTS_DIR),
    Code("bad-results-file", "error", "command", "a results file that cannot be read", (), """
        A file of the results directory is not what 'stlagc simulate' writes: not valid JSON
        (the message points at its line and column), not a numpy archive, or truncated. Rerun
        'stlagc simulate SPEC.yaml --out DIR' to write the directory anew.""",
         no_golden=_RESULTS_DIR),
    Code("set-with-results", "error", "command", "--set given with a results directory", (), """
        Parameters were fixed when the results were computed; 'stlagc report DIR' only reads
        them. Pass '--set' to 'stlagc simulate' (or to 'stlagc report SPEC.yaml', which runs
        the simulation itself). A usage error (exit code 2).""",
         no_golden=_COMMAND_LINE),
    Code("unknown-family", "error", "campaign", "a sweep or deployment rule names no family", (), """
        The rules under 'sweep.initial' and 'deployment.initial' say which family they sample or
        move ('family: robot'), then which members ('for:') and which state components. The
        family named is not one of the scenario's 'agents:' entries; the hint lists them."""),
    Code("bad-input-limits", "error", "compile", "a family's inputs: entry does not fit its model", (), """
        'inputs: {lower: [...], upper: [...]}' gives one limit per input component of the
        family's model (either list may be omitted: unbounded on that side), 'inputs: {norm: b}'
        a bound on each member's Euclidean input norm; not both. The message says what does
        not fit: a list of the wrong length, lower >= upper, or a model without inputs."""),
    Code("bad-control", "error", "compile", "a control: or network: entry that no controller can run", (), """
        options.control and a family's control: say when each controller runs: period (the
        input is computed at phase + k period and held), phase (an expression of i and the
        parameters, in [0, period)) and delay (measurement to actuation). A phase or a delay
        needs a period; a network: needs a sampled controller on every agent, since a message
        is the sender's measurement at one of its control instants."""),
    Code("bad-saturation", "error", "campaign", "input limits [lower, upper] with lower >= upper", (), """
        'saturation: [lo, hi]' clips every input to [lo, hi] (outside the guarantee of Theorem
        theorem); it needs lo < hi. Sampled limits ('{lower: ..., upper: ...}') need it for
        every draw: the lower limit's largest value below the upper limit's smallest, from
        bounded laws (a normal is unbounded)."""),
    Code("shaping-parameter", "error", "campaign",
         "a deployment or a campaign changes a parameter that shapes the team",
         (), """
        A parameter read as an agent id or a range of ids ('ids: 1..N'), in a 'for:' selector,
        a neighbour, a link or the agent index of a state reference ('T[i+k]') decides which
        agents exist and who reads whom. The controller is synthesised for the nominal team, so
        'deployment.parameters' and 'sweep.plant' may change only parameters of the dynamics
        and couplings; a plant with another team would have other state columns. To run
        another team, check and simulate it with '--set NAME=VALUE'."""),
    Code("bad-find", "error", "campaign", "a sweep.find entry that names no dimension or an impossible range", (), """
        sweep.find bisects one dimension for the largest value at which every task holds in
        its samples: control.period, control.delay, network.delay, network.jitter,
        network.loss, or a dimension the sweep declares (plant:NAME, x0:..., saturation:...).
        Its range must lie where that value can (a period > 0, a loss in [0, 1]) and have
        lo < hi; a network dimension needs a sampled controller on every agent."""),
    Code("empty-search", "error", "campaign", "sweep.falsify with nothing to search", (), """
        The CMA-ES falsifier searches the box that the sweep's distributions declare (initial
        states, plant parameters, input limits). With only fixed values there is nothing to
        search: declare a distribution, or drop 'falsify'."""),
    Code("no-sweep", "error", "campaign", "'stlagc sweep' on a scenario without a sweep: section", (), """
        A campaign is declared in the scenario ('sweep: {samples, seed, initial, plant, ...}',
        see the README) so that it is versioned with the scenario and validated like the rest.""",
         no_golden="raised by the stlagc sweep command, never by stlagc check (a scenario needs no campaign)"),
    Code("campaign-exists", "error", "campaign", "the campaign directory already holds batches", (), """
        'stlagc sweep --out DIR' found finished batches of a campaign in DIR. Continue it with
        '--resume' (nothing is redone or duplicated), or choose another directory. A usage
        error (exit code 2).""", no_golden=_COMMAND_LINE),
    Code("campaign-mismatch", "error", "campaign", "--resume on a directory of another campaign", (), """
        The batches in DIR were computed for another scenario, seed, sample count or batch size
        (DIR/campaign.json says which); resuming would mix two campaigns. Use the same scenario
        and sweep section, or a new directory. A usage error (exit code 2).""", no_golden=_COMMAND_LINE),
    Code("export-unsupported", "error", "command", "a task that rtamt's STL cannot express", (), """
        'stlagc export --to rtamt' writes every task in rtamt's syntax; rtamt's STL has + - * /,
        abs, sqrt, exp, pow and comparisons, but no sin, cos, tan, log, min, max or atan2 of
        signals. Rewrite the predicate with those, or export the typed AST with --to json.""",
         no_golden="raised by stlagc export, never by stlagc check: the task is valid for stlagc itself"),
    Code("bad-set", "error", "command", "a malformed --set argument", (), """
        '--set' takes NAME=NUMBER, e.g. '--set N=100000'. A usage error (exit code 2).""",
         no_golden=_COMMAND_LINE),
    Code("bad-option", "error", "command", "an invalid command-line option value", (), """
        An option such as --solver, --horizon, --rtol fails the same validation as the
        scenario's 'options.simulation', or the horizon is too short for the sample grid of
        the tasks' intervals. A usage error (exit code 2); 'stlagc simulate --help' lists
        the allowed values.""", no_golden=_COMMAND_LINE),
    Code("deploy-failed", "error", "command", "a deployment that cannot run", (), """
        stlagc agent, plant and launch run the controllers in their own processes over the Zenoh
        middleware. They refuse: a missing eclipse-zenoh (pip install 'stlagc[deploy]'); an
        agent whose controller is continuous (a deployed controller runs at control instants:
        give control: period); an agent whose input reads a state that no communication link
        brings it (the link to add is named); an endpoint that is not PROTOCOL/ADDRESS or cannot
        be opened; a plant, or an agent, that does not answer within the timeout.""",
         no_golden="concerns processes and endpoints on the command line, tested in tests/test_deploy.py"),
    Code("file-unwritable", "error", "command", "an output file cannot be written", (), """
        The file named by --emit cannot be written: a missing parent directory, no
        permission, a full disk. A usage error (exit code 2).""",
         no_golden="concerns an output path on the command line, not the scenario file"),
    Code("disk-full", "error", "command", "the disk filled up while writing a results directory", (), """
        'stlagc simulate --out DIR' ran out of disk space (or quota) while writing DIR. The
        directory has no verdict.json (it is written last), so it never claims a finished
        run. Free some space, or keep less of the trajectory with --save (e.g. --save
        rho@worst:100), and run again. Exit code 4.""",
         no_golden="concerns the disk the results are written to, not the scenario file"),
    Code("unknown-code", "error", "command", "'stlagc explain' of a code that does not exist", (), """
        'stlagc explain CODE' knows the codes listed by 'stlagc explain' (no argument); the
        hint suggests near matches. A usage error (exit code 2).""", no_golden=_COMMAND_LINE),
    Code("emit-ill-formed", "error", "command", "a program was requested for a scenario that failed its checks",
         (), """
        The standalone program of 'stlagc compile --emit' is generated from a checked scenario
        only; run 'stlagc check' and fix its errors first.""",
         no_golden="the CLI checks the scenario first and prints its own diagnostics; only a library caller "
                   "passing a failed check result reaches it"),
    Code("emit-unsupported", "error", "command", "the emitted program cannot reproduce this scenario exactly",
         (), """
        'stlagc compile --emit' writes a program only when it reproduces 'stlagc simulate'
        exactly; a solver, Jacobian strategy or dynamics model without an emitted counterpart
        stops it instead. Simulate the scenario with 'stlagc simulate'.""",
         no_golden="every solver, Jacobian strategy and model a scenario can name has an emitted counterpart; "
                   "it guards additions to the library"),
)

CODES: dict[str, Code] = {c.name: c for c in _ENTRIES}
assert len(CODES) == len(_ENTRIES), "a code is registered twice"


def check_code(name: str, severity: str) -> None:
    """Raise :class:`UnregisteredCodeError` unless ``name`` is registered with ``severity``."""
    code = CODES.get(name)
    if code is None:
        raise UnregisteredCodeError(f"diagnostic code '{name}' is not registered in stlagc_cli/codes.py "
                                    "(a bug in stlagc)")
    if code.severity != severity:
        raise UnregisteredCodeError(f"diagnostic code '{name}' is registered as {code.severity}, "
                                    f"raised as {severity} (a bug in stlagc)")


def normalise(name: str) -> str:
    """What a user may paste: ``[task-cycle]``, ``Task_Cycle`` -> ``task-cycle``."""
    return name.strip().strip("[]").strip().lower().replace("_", "-")


def near_matches(name: str, n: int = 3) -> list[str]:
    """Registered codes close to ``name`` (difflib ratio >= 0.6), best first."""
    return difflib.get_close_matches(normalise(name), CODES, n=n, cutoff=0.6)


def _paper(code: Code) -> str:
    return ", ".join(code.paper)


def explain(name: str) -> str | None:
    """The text of ``stlagc explain NAME``, or None when no such code is registered."""
    code = CODES.get(normalise(name))
    if code is None:
        return None
    lines = [f"{code.name} ({code.severity}): {code.summary}"]
    if code.paper:
        lines.append(f"paper (\\label): {_paper(code)}")
    lines.append(f"stage: {STAGES[code.stage]}")
    lines += ["", textwrap.dedent(code.explanation).strip("\n")]
    return "\n".join(lines)


def listing() -> str:
    """The text of ``stlagc explain`` with no code: every code with its one-liner, by stage."""
    width = max(len(c) for c in CODES)
    lines = ["diagnostic codes; 'stlagc explain CODE' explains one"]
    for stage, title in STAGES.items():
        lines += ["", f"{title}:"]
        lines += [f"  {c.name:<{width}}  {c.severity:<7}  {c.summary}" for c in _ENTRIES if c.stage == stage]
    return "\n".join(lines)


def markdown_table() -> str:
    """README.md's table of codes (``tests/test_codes.py`` checks that the README holds it)."""
    rows = ["| code | severity | paper | what it means |", "| --- | --- | --- | --- |"]
    for stage in STAGES:
        for c in (c for c in _ENTRIES if c.stage == stage):
            paper = ", ".join(f"`{p}`" for p in c.paper)
            rows.append(f"| `{c.name}` | {c.severity} | {paper} | {c.summary.replace('|', '&#124;')} |")
    return "\n".join(rows)
