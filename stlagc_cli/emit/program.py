"""The standalone simulation program of ``stlagc compile --emit`` (numpy + scipy only), assembled.

:func:`emit_program` turns a checked scenario (:class:`~stlagc_cli.pipeline.CheckResult`)
into the source of one Python program that needs nothing but numpy and scipy and
reproduces ``stlagc simulate``'s trajectory (same solver, tolerances, horizon, sample
grid and coloured Jacobian; the same floating-point operations in the same order, so the
two agree far below the 1e-6 the tests ask for).

The program holds, in this order:

1. a header comment: scenario, stlagc version, the source's SHA-256, what it does and the
   equations it implements, by the paper's labels (no date: the output is deterministic);
2. the settings (solver, tolerances, horizon, eta, delta);
3. the dynamics ``f_i``, ``g_i`` per family, the coupling ``h(x)``, and per task group the
   smooth robustness and its reverse-mode gradient, all generated from the lowered
   expression trees as vectorised numpy (one evaluation per family / task group);
4. the controller, closed loop, funnel exit, soft-min, coloured Jacobian and integrator:
   the library's own source (``simulation.kernel`` and the rest, see :mod:`.runtime`),
   copied, with the glue that hands them this program's data;
5. the data: initial state, sample grid, the synthesised funnel parameters per agent,
   index arrays, the Jacobian's pattern and colouring (small arrays inline, large ones
   zlib + base64).

Nothing from the scenario is evaluated in our process: the generator walks the validated,
lowered trees, prints numbers with ``repr`` and puts scenario text only in sanitised
comments. Whatever it cannot reproduce exactly raises ``StlagcError`` (code
``emit-unsupported``) instead of writing a program that would differ.
"""

from __future__ import annotations

import hashlib

import numpy as np

from .. import __version__
from ..diagnostics import StlagcError, UsageError, error
from ..simulation.controller import ClosedLoop
from ..simulation.kernel import InputLimits
from ..simulation.jacobian import ColouredJacobian, dense_jacobian, sparsity
from ..language.scenario import SimulationOptions
from ..simulation.integrate import SCIPY_SOLVERS, sample_grid
from ..analysis.psi_robustness import Smoothing
from .data import ArrayTable, num
from .exprgen import check_same, unsupported
from .models import ModelSources, emit_model
from .runtime import runtime_source, sampled_source
from .tasks import emit_coupling, emit_task
from .text import clean


def emit_program(result, options: SimulationOptions | None = None) -> str:
    """Source text of the standalone program for a checked scenario (``result.ok`` must hold)."""
    if not result.ok:
        raise StlagcError(error("emit-ill-formed", "cannot compile a scenario that failed its checks",
                                hint="run 'stlagc check' and fix the errors first"))
    plan, funnels = result.plan, result.funnels
    options = options or plan.options.simulation
    if options.solver not in SCIPY_SOLVERS:
        raise unsupported(f"solver '{options.solver}' has no emitted counterpart")
    if options.jacobian not in ("coloured", "sparse-fd", "none"):
        raise unsupported(f"jacobian strategy '{options.jacobian}' has no emitted counterpart")
    control = plan.control if plan.control is not None and plan.control.changes_the_loop else None
    L = plan.layout
    smoothing = Smoothing.of(plan.options)
    table = ArrayTable()
    try:
        horizon, resolution, t_eval = sample_grid(plan, options)
    except ValueError as exc:  # e.g. a horizon shorter than a task's interval
        raise UsageError(error("bad-option", f"cannot build the sample grid: {exc}",
                               hint="choose a horizon that covers every task interval")) from None

    classes = ModelSources()
    emitted = [emit_model(k, fam, table, plan.x0, classes) for k, fam in enumerate(plan.families)]  # refuses first
    loop = ClosedLoop(plan, funnels, options.saturation)
    # the families' inputs: limits, one kernel.InputLimits over the whole input vector (as ClosedLoop builds it)
    limits = loop.saturation if isinstance(loop.saturation, InputLimits) else None
    parts = [_header(result, options, horizon, t_eval, smoothing, limits), _imports(options, control is not None),
             _settings(result, options, horizon, smoothing, limits)]
    parts.append(_section("Dynamics f_i, g_i of eq. eqn:subsys (instances with their parameters: see Data)"))
    parts.append(classes.source())
    parts += [functions for functions, _, _ in emitted]
    parts.append(_section("Coupling h(x): the internal inputs of eq. eqn:subsys"))
    parts.append(emit_coupling(plan, loop, table, result.source_text))
    parts.append(_section("Robustness rho_j of every task group (Sec. II-A) and d rho_j / d x (eq. controller)"))
    cols_of = {}
    controlled = {gf.index for gf in loop.groups}
    for k, group in enumerate(plan.tasks):
        if k in controlled:
            src, cols_of[k] = emit_task(k, group, plan, table, smoothing)
            parts.append(src)
        else:
            parts.append(f"# task group {k}: {clean(group.text)}: no funnel, no control (agent ids "
                         f"{clean(', '.join(str(int(i)) for i in group.ids[:8]))}{', ...' if group.size > 8 else ''})")
    used = [(gf.index, cols_of[gf.index]) for gf in loop.groups]  # the groups ClosedLoop controls, its order
    for gf in loop.groups:
        a = plan.tasks[gf.index].agents
        for p in ("rho_max", "gamma_0", "gamma_inf", "l"):
            check_same(f"the funnel {p} of task group {gf.index}", getattr(gf, p), funnels.values[p][a])
        check_same(f"the active flags of task group {gf.index}", gf.active, funnels.active[a])
    parts.append(runtime_source().strip("\n") + "\n")
    if control is not None:  # the sampled-data loop replaces simulate (simulation/sampled.py)
        parts.append(sampled_source().strip("\n") + "\n")
        sampled_lines = _sampled_data(plan, control, options, table)

    # ---------------------------------------------------------------- data
    table.define("X0", plan.x0, "initial state, laid out family by family, member by member")
    table.define("T_EVAL", t_eval, f"sample times (resolution {resolution!r}, task endpoints included)")
    table.define("AGENT_IDS", L.agent_ids(), "agent id of every global agent index")
    table.define("ACTIVE", funnels.active, "agents with a funnel (task not 'true')")
    names = {"t_star": "T_STAR", "rho_max": "RHO_MAX", "r": "R", "gamma_0": "GAMMA_0",
             "gamma_inf": "GAMMA_INF", "l": "L"}
    for p, name in names.items():
        table.define(name, np.asarray(funnels.values[p], dtype=float), f"{p} per agent (eqs. funnelpara1-funnelpara2)")
    jac = ColouredJacobian.of_pattern(None, sparsity(plan))
    table.define("PATTERN_ROWS", jac.rows, "Jacobian sparsity pattern from the graphs (row, column)")
    table.define("PATTERN_COLS", jac.cols)
    table.define("COLOUR", jac.colour, f"greedy column colouring: {jac.n_colours} colours, one RHS each")
    # The library's records (ClosedLoop.families / .groups) with the program's functions.
    tables = [
        "FAMILIES = [",
        *(f"    FamilyBlock({fb.x_offset}, {fb.count}, {fb.n_state}, {fb.u_offset}, {fb.n_input}, {fb.agent_offset}, "
          f"{refs}, {fb.batched}, {fb.singular_where!r}),  # {clean(f.layout.name)}"
          for fb, f, (_, _, refs) in zip(loop.families, plan.families, emitted)),
        "]",
        "GROUPS = [",
        *(f"    GroupFunnel({k}, TASK{k}_AGENTS, ({', '.join(cols)}{',' if len(cols) == 1 else ''}), "
          f"{_tuple(gf.distinct)}, task{k}_rho, task{k}_rho_grad, RHO_MAX[TASK{k}_AGENTS], GAMMA_0[TASK{k}_AGENTS], "
          f"GAMMA_INF[TASK{k}_AGENTS], L[TASK{k}_AGENTS], ACTIVE[TASK{k}_AGENTS]),"
          for gf, (k, cols) in zip(loop.groups, used)),
        "]",
        f"SOLVER_CLASS = {SCIPY_SOLVERS[options.solver].__name__}"
        f"  # the class 'stlagc simulate' steps for {options.solver}",
    ]
    if limits is not None:
        tables.append(_limits_record(limits, table))
    if control is not None:
        tables += sampled_lines
    for k, group in enumerate(plan.tasks):
        table.define(f"TASK{k}_AGENTS", group.agents, f"global agent indices of task group {k}")
    parts.append(_section("Data: initial state, sample grid, funnel parameters, index arrays"))
    parts.append(table.blob_source())
    instances = "\n".join(inst for _, inst, _ in emitted if inst)
    parts.append(table.source("data") + "\n\n" + table.source("constants") + "\n\n" + instances + "\n\n"
                 + "\n".join(tables) + "\n")
    parts.append('if __name__ == "__main__":\n    sys.exit(main())\n')
    return "\n\n".join(p.rstrip("\n") + "\n" for p in parts if p)


# --------------------------------------------------------------------------- pieces
def _sampled_data(plan, control, options, table: ArrayTable) -> list[str]:
    """The control clocks and the network of a sampled-data run, as ``simulate_sampled`` builds
    them: the arrays go to ``table``; returns the lines of the scalar settings."""
    from scipy.integrate import LSODA

    from ..simulation.sampled import PIECE_SOLVER, distance2_colours, links_of

    L = plan.layout
    m = L.n_input
    input_agent = np.concatenate([np.repeat(np.arange(f.agent_offset, f.agent_offset + f.count), f.n_input)
                                  for f in L.families]) if m else np.zeros(0, np.int64)
    sampled = control.sampled
    table.define("PERIOD", np.where(sampled, control.period, np.inf),
                 "seconds between control instants (inf: continuous)")
    table.define("PHASE", np.asarray(control.phase, float), "first control instant per agent")
    table.define("DELAY", np.asarray(control.delay, float), "measurement-to-actuation delay per agent")
    table.define("INPUT_AGENT", input_agent, "agent of every input column")
    table.define("STATE_AGENT", L.column_agents(), "agent of every state column")
    live = np.flatnonzero(~sampled[input_agent])
    table.define("LIVE_COLS", live, "input columns of continuous agents (their live controller)")
    net = control.network
    consts = [f"MAX_STEPS = {'None' if options.max_steps is None else int(options.max_steps)}",
              f"PIECE_CLASS = {(PIECE_SOLVER if not len(live) else LSODA).__name__}  # between two events"]
    if net is None:
        consts.append("NETWORK = None")
    else:
        src, dst = links_of(plan)
        table.define("LINK_SRC", src, "sender of every directed link")
        table.define("LINK_DST", dst, "receiver of every directed link")
        table.define("AGENT_START", np.concatenate([f.x_offset + f.n_state * np.arange(f.count) for f in L.families]),
                     "first state column of every agent")
        table.define("AGENT_SIZE", np.concatenate([np.full(f.count, f.n_state) for f in L.families]),
                     "state size of every agent")
        table.define("COLOUR_D2", distance2_colours(L.n_agents, src, dst), "distance-2 colouring of the links")
        consts.append(f"NETWORK = ({num(net.delay)}, {num(net.jitter)}, {num(net.loss)}, {int(net.seed)})"
                      "  # delay, jitter, loss, seed")
    return consts


def _tuple(values) -> str:
    return "(" + ", ".join(repr(bool(v)) for v in values) + ("," if len(values) == 1 else "") + ")"


def _section(title: str) -> str:
    bar = "# " + "=" * 85
    return f"{bar}\n# {title}\n{bar}"


def _limits_record(limits: InputLimits, table: ArrayTable) -> str:
    """``SATURATION`` as the library's ``kernel.InputLimits`` record, its arrays in the data."""
    table.define("INPUT_LOWER", limits.lower, "lower input limit per input component (-inf: none; inputs:)")
    table.define("INPUT_UPPER", limits.upper, "upper input limit per input component (inf: none)")
    table.define("INPUT_WIDTH", limits.width, "soft-clip blend per component (input_smoothing x range; 0: hard)")
    norms = ", ".join(f"({int(off)}, {int(count)}, {int(k)}, {num(bound)}, {num(width)})"
                      for off, count, k, bound, width in limits.norms)
    norms = f"({norms}{',' if len(limits.norms) == 1 else ''})"
    clip = "None" if limits.clip is None else f"({num(limits.clip[0])}, {num(limits.clip[1])})"
    return (f"SATURATION = InputLimits(INPUT_LOWER, INPUT_UPPER, INPUT_WIDTH, {norms}, {clip})"
            "  # the families' input limits (u_offset, count, n_input, bound, blend per norm bound)")


def _header(result, options, horizon, t_eval, smoothing: Smoothing, limits: InputLimits | None) -> str:
    plan = result.plan
    L = plan.layout
    digest = hashlib.sha256(result.source_text.encode("utf-8")).hexdigest()
    params = ", ".join(f"{clean(k, 40)} = {v!r}" for k, v in sorted(plan.parameters.items()))
    jac = ("a graph-coloured finite-difference Jacobian (pattern from the graphs)" if options.jacobian == "coloured"
           else "scipy's sparse finite differences on the graphs' pattern" if options.jacobian == "sparse-fd"
           else "scipy's own dense finite-difference Jacobian")
    lines = [
        "#!/usr/bin/env python3",
        f'"""Standalone closed-loop simulation compiled by stlagc {__version__} (see the comments below)."""',
        "#",
        f"# Generated by `stlagc compile --emit` (stlagc {__version__}); regenerate rather than edit.",
        f"# Scenario: {clean(plan.name)}  ({clean(plan.file)}, sha256 {digest[:16]})",
    ]
    if plan.description:
        lines.append(f"#   {clean(plan.description)}")
    if params:
        lines.append(f"# Parameters: {clean(params, 400)}")
    lines += [
        f"# {L.n_agents} agents, {L.n_state} states, {L.n_input} inputs, {len(plan.tasks)} task groups; "
        f"theorem: {clean(result.theorem.text, 120) if result.theorem.text else 'none'}",
        "#",
        "# What it does: integrates the closed loop of the paper's distributed funnel controller",
        "#   x_dot_i = f_i(x_i) + g_i(x_i) u_i + h_i(w_i)                          (eq. eqn:subsys)",
        "#   u_i = -g_i(x_i)^T sum_{j in I_k} (d rho_j/d x_i) J_j(e_j, t) eps_j(x, t)  (eq. controller)",
        "#   e_j = (rho_j(x) - rho_max_j) / gamma_j(t),  -1 < e_j < 0               (eq. goalineq)",
        "#   gamma_j(t) = (gamma_0_j - gamma_inf_j) exp(-l_j t) + gamma_inf_j",
        "#   eps_j = ln(-(e_j + 1) / e_j)                                            (eq. eq:epsilon)",
        "#   J_j = -1 / (gamma_j(t) e_j (1 + e_j))                                   (eq. eq:J)",
        f"#   rho_j: soft-min with eta = {smoothing.eta!r} of the predicates (Sec. II-A)"
        + (f", |s| -> sqrt(s^2 + delta^2), delta = {smoothing.delta!r}" if smoothing.delta > 0 else ""),
        "#   funnel parameters t*, rho_max, r, gamma_0, gamma_inf, l: synthesised per eqs. funnelpara1-funnelpara2",
        *(["#   then u saturated by the families' input limits (inputs:): a C^1 soft clip of each component,",
           "#   and of |u_i| for a norm bound (kernel.limit_inputs); outside the guarantee of Theorem theorem"]
          if limits is not None else []),
        f"# with scipy's {options.solver} (rtol {options.rtol!r}, atol {options.atol!r}) from t = 0 to {horizon!r}, "
        f"sampled at {len(t_eval)} times,",
        f"# using {jac}; "
        + ("a funnel exit stops the run (located by Brent's method)." if options.on_funnel_exit != "continue" else
           "a funnel exit does not stop the run (on_funnel_exit: continue)."),
        "# It reproduces `stlagc simulate`'s trajectory (same arithmetic, same steps). The theorem above",
        "#   applies to the model; whether it covers a run (every hypothesis held: the hypotheses ledger of",
        "#   verdict.json's `guarantee`) and the tasks' STL verdict are `stlagc simulate`'s, not this program's.",
        "#",
        "# Usage:  python THIS.py [--out trajectory.npz] [--x0 x0.npy] [--quiet]",
        "# Writes t (K,), x (K, n), u (K, m) like trajectory.npz of `stlagc simulate`; exit 0 when",
        "# the horizon is reached inside every funnel. Needs only numpy and scipy."
        if options.on_funnel_exit != "continue" else
        "# the horizon is reached (funnel exits do not stop the run: see the smallest margin). Needs only\n"
        "# numpy and scipy.",
    ]
    return "\n".join(lines)


def _imports(options, sampled: bool = False) -> str:
    solvers = {"BDF", options.solver} | ({"RK45", "LSODA"} if sampled else set())
    return ("from __future__ import annotations\n\n"
            "import argparse\nimport base64\nimport dataclasses\nimport functools\n"
            + ("import heapq\n" if sampled else "") + "import sys\nimport time\n"
            "import zlib\nfrom collections.abc import Callable, Sequence  # the copied records' annotations\n\n"
            "import numpy as np\nimport scipy.sparse as sp\n"
            f"from scipy.integrate import {', '.join(sorted(solvers))}\n"
            "from scipy.linalg import get_lapack_funcs\nfrom scipy.optimize import brentq\n"
            "from scipy.sparse.csgraph import reverse_cuthill_mckee\nfrom scipy.sparse.linalg import splu")


def _settings(result, options, horizon, smoothing: Smoothing, limits: InputLimits | None) -> str:
    plan = result.plan
    L = plan.layout
    sat = "None" if options.saturation is None else f"({num(options.saturation[0])}, {num(options.saturation[1])})"
    saturation = (f"SATURATION = {sat}" + ("  # clipping u: outside Theorem theorem" if options.saturation else "")
                  if limits is None else
                  "# SATURATION: the families' input limits (kernel.InputLimits), defined after the data below")
    return "\n".join([
        f"SCENARIO = {clean(plan.name, 80)!r}",
        f"N_AGENTS, N_STATE, N_INPUT = {L.n_agents}, {L.n_state}, {L.n_input}",
        f"SOLVER = {options.solver!r}",
        f"RTOL, ATOL = {num(options.rtol)}, {num(options.atol)}",
        f"NEWTON_TOL = {'None' if options.newton_tol is None else num(options.newton_tol)}"
        "  # BDF's Newton tolerance (None: scipy's own rule)",
        f"HORIZON = {num(horizon)}",
        f"JACOBIAN = {options.jacobian!r}",
        f"DENSE_JACOBIAN = {dense_jacobian(options.solver, L.n_state)}  # dense LU for a small system, else sparse",
        saturation,
        f"FUNNEL_EXITS_STOP = {options.on_funnel_exit != 'continue'}"
        + ("" if options.on_funnel_exit != "continue" else
           "  # on_funnel_exit: continue: e held just inside the edge, outside Theorem theorem"),
        f"ETA = {num(smoothing.eta)}  # soft-min sharpness (Sec. II-A)",
        f"DELTA = {num(smoothing.delta)}  # |s| -> sqrt(s^2 + DELTA^2) in the predicates (0: exact)",
    ])
