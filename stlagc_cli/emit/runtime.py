"""The fixed part of an emitted program: the library's closed loop, copied, and the glue.

The controller, the closed loop, the funnel exit and its messages, the soft-min, the
coloured Jacobian and the integrator are not written here: ``@@LIBRARY@@`` is replaced by
the source of the library's own functions and classes (:func:`runtime_source`):
everything in ``stlagc_cli.simulation.kernel.COPIED`` (the numpy path of ``ClosedLoop``
and ``simulate``'s stopping rule and events), ``psi_robustness.soft_min``,
``jacobian.ColouredJacobian`` and ``coloured_difference``, ``integrate.solver_arguments``,
and ``integrate.COPIED`` (``LeanBDF``, ``_root``, ``timed``, ``_integrate``).
the program's data builds are handed to those functions (``closed_loop``, ``inputs``,
``simulate``), and ``main`` parses the arguments and prints. ``tests/test_emit.py``
compares the emitted program's trajectory with ``simulate`` to 1e-6.

It reads the generated names: ``N_STATE``, ``N_INPUT``, ``X0``, ``T_EVAL``, ``HORIZON``,
``SOLVER``, ``SOLVER_CLASS``, ``RTOL``, ``ATOL``, ``NEWTON_TOL``, ``DENSE_JACOBIAN``,
``SATURATION``, ``FUNNEL_EXITS_STOP``, ``JACOBIAN``, ``FAMILIES``, ``GROUPS``,
``PATTERN_ROWS``/``PATTERN_COLS``/``COLOUR``, ``AGENT_IDS`` and ``coupling``.
"""

RUNTIME = r'''
def _vec(*parts):
    """A vector from scalar parts (the lowered expressions' op 'vec')."""
    parts = [np.asarray(p, dtype=float) for p in parts]
    shape = np.broadcast_shapes(*(p.shape for p in parts))
    return np.stack([np.broadcast_to(p, shape) for p in parts], axis=-1)


# =====================================================================================
# The library's closed loop, copied: stlagc_cli.simulation.kernel (controller of eq.
# controller, vector field, funnel exit and its events), psi_robustness.soft_min,
# jacobian.ColouredJacobian / coloured_difference, integrate.solver_arguments, LeanBDF,
# _integrate and _root
# =====================================================================================
@@LIBRARY@@


# =====================================================================================
# Glue: this program's records handed to the library's functions
# =====================================================================================
EVALUATIONS = [0]


def closed_loop(t, x):
    """x_dot = f(x) + g(x) u(x, t) + h(x), counting evaluations."""
    EVALUATIONS[0] += 1
    return vector_field(FAMILIES, GROUPS, coupling, N_INPUT, SATURATION, t, x)


def inputs(x, t):
    """u of eq. controller at one state, shape (N_INPUT,)."""
    return family_inputs(FAMILIES, x, weighted_gradient(GROUPS, x, t), N_INPUT, SATURATION)


def margin_of_funnels(t, x):
    return funnel_margin(GROUPS, t, x)


def measures(x):
    return input_measures(FAMILIES, x)


def pattern():
    return sp.csr_matrix((np.ones(len(PATTERN_ROWS)), (PATTERN_ROWS, PATTERN_COLS)), shape=(N_STATE, N_STATE))


def simulate(x0):
    """The closed-loop run of 'stlagc simulate': (t, x, u, events, stats)."""
    x0 = np.array(x0, dtype=float)

    def coloured():
        return ColouredJacobian(closed_loop, PATTERN_ROWS, PATTERN_COLS, COLOUR, (N_STATE, N_STATE), DENSE_JACOBIAN)

    kwargs, jac = solver_arguments(SOLVER, JACOBIAN, NEWTON_TOL, coloured, pattern)
    start = time.perf_counter()
    events = initial_events(margin_of_funnels, x0)
    stop_at = stop_margin(measures, margin_of_funnels, x0, FUNNEL_EXITS_STOP)
    t, X, stop, steps, solver = _integrate(closed_loop, stop_at, x0, HORIZON, T_EVAL, SOLVER_CLASS, RTOL, ATOL, kwargs)
    wall = time.perf_counter() - start
    success, message, _ = run_outcome(solver, stop, events, FAMILIES, GROUPS, AGENT_IDS, x0)
    U = input_samples(inputs, t, X, N_INPUT)
    stats = {"steps": steps, "rhs_evaluations": EVALUATIONS[0],
             "jacobian_evaluations": jac.evaluations if jac is not None else int(getattr(solver, "njev", 0)),
             "wall_time_s": wall, "success": success, "message": message}
    return t, X, U, events, stats


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", default="trajectory.npz", help="npz file to write (t, x, u)")
    parser.add_argument("--x0", default=None, help="initial state: a .npy file of shape (N_STATE,)")
    parser.add_argument("--quiet", action="store_true", help="print nothing")
    args = parser.parse_args(argv)
    x0 = X0 if args.x0 is None else np.load(args.x0)
    if np.shape(x0) != (N_STATE,):
        parser.error(f"--x0 must hold {N_STATE} numbers, got shape {np.shape(x0)}")
    t, X, U, events, stats = simulate(x0)
    np.savez(args.out, t=t, x=X, u=U)
    if not args.quiet:
        margin = sampled_margin(GROUPS, t, X)
        print(f"{SCENARIO}: {N_AGENTS} agents, {N_STATE} states, {N_INPUT} inputs; "
              f"{SOLVER} rtol={RTOL:g} atol={ATOL:g}, horizon {HORIZON:g}")
        print(f"{'reached the horizon' if stats['success'] else 'stopped'} at t = {t[-1]:.6g}: "
              f"{len(t)} samples, {stats['steps']} steps, {stats['rhs_evaluations']} RHS evaluations, "
              f"{stats['jacobian_evaluations']} Jacobians, {stats['wall_time_s']:.2f} s")
        if np.isfinite(margin):  # robustness units, as verdict.json's min_funnel_margin
            print(f"smallest funnel margin {margin:.6g}")
        for e in events:
            print(f"event: {e}")
        print(f"wrote {args.out} (t {t.shape}, x {X.shape}, u {U.shape})")
    return 0 if stats["success"] else 1
'''


SAMPLED = r'''
# =====================================================================================
# The sampled-data loop, copied: stlagc_cli.simulation.sampled_loop (control instants,
# held inputs, delays, the network's seeded draws), and its glue
# =====================================================================================
@@SAMPLED@@


def plant(t, x, u):
    """f(x) + g(x) u + h(x) under the held input u (ClosedLoop.open_loop); a continuous
    agent's input (LIVE_COLS) from its live controller."""
    EVALUATIONS[0] += 1
    if len(LIVE_COLS):
        u = u.copy()
        u[LIVE_COLS] = inputs(x, t)[LIVE_COLS]
    xdot, G = drift(FAMILIES, coupling, x)
    return add_input(FAMILIES, xdot, G, u, x)


def view_inputs(x, t):
    """u of eq. controller at one state, or at each view of a batch (B, N_STATE) in turn."""
    if x.ndim == 1:
        return inputs(x, t)
    return np.array([inputs(v, t) for v in x])


def simulate(x0):
    """The sampled-data run of 'stlagc simulate' (simulation/sampled.py): (t, x, u, events, stats)."""
    x0 = np.array(x0, dtype=float)
    start = time.perf_counter()
    events = initial_events(margin_of_funnels, x0)
    stop_at = stop_margin(measures, margin_of_funnels, x0, FUNNEL_EXITS_STOP)
    rows = []

    def put(tk, xk, u):
        if rows and tk <= rows[-1][0]:  # an exit at the last sample's time adds no sample
            return
        u = np.array(u, dtype=float)
        if len(LIVE_COLS):
            u[LIVE_COLS] = inputs(np.asarray(xk, float), tk)[LIVE_COLS]
        rows.append((tk, np.array(xk, dtype=float), u))

    network = None if NETWORK is None else Network(LINK_SRC, LINK_DST, AGENT_START, AGENT_SIZE, x0, COLOUR_D2,
                                                   *NETWORK)
    t_end, stop, status, steps, locality, counts = event_loop(
        view_inputs, plant, stop_at, x0, HORIZON, T_EVAL, PERIOD, PHASE, DELAY, INPUT_AGENT, STATE_AGENT, AGENT_IDS,
        put, PIECE_CLASS, RTOL, ATOL, MAX_STEPS, network)
    if locality is not None:
        events.append(locality)
    wall = time.perf_counter() - start
    success, message, _ = run_outcome(_Status(status, t_end), stop, events, FAMILIES, GROUPS, AGENT_IDS, x0, steps)
    if locality is not None:
        message = f"stopped at t = {t_end:.6g}: " + locality
    t = np.array([r[0] for r in rows])
    X = np.array([r[1] for r in rows]).reshape(len(rows), N_STATE)
    U = np.array([r[2] for r in rows]).reshape(len(rows), N_INPUT)
    stats = {"steps": steps, "rhs_evaluations": EVALUATIONS[0], "jacobian_evaluations": 0, "wall_time_s": wall,
             "success": success, "message": message, "instants": counts["instants"],
             "messages_sent": 0 if network is None else network.sent,
             "messages_lost": 0 if network is None else network.lost}
    return t, X, U, events, stats
'''


def sampled_source() -> str:
    """``SAMPLED`` with :data:`stlagc_cli.simulation.sampled_loop.COPIED` copied in."""
    import inspect
    import textwrap

    from ..simulation import sampled_loop

    return SAMPLED.replace("@@SAMPLED@@", "\n\n\n".join(textwrap.dedent(inspect.getsource(f)).strip("\n")
                                                          for f in sampled_loop.COPIED))


def runtime_source() -> str:
    """``RUNTIME`` with the library's closed loop and integrator copied in (their source)."""
    import inspect
    import textwrap

    from ..analysis.psi_robustness import soft_min
    from ..simulation import kernel
    from ..simulation.banded import BANDED_MAX_WIDTH, BandedLU
    from ..simulation import integrate
    from ..simulation.jacobian import ColouredJacobian, coloured_difference

    copied = (*kernel.COPIED, soft_min, ColouredJacobian, coloured_difference, integrate.solver_arguments, BandedLU,
              *integrate.COPIED)
    library = (f"EDGE = {kernel.EDGE!r}\nBANDED_MIN_STATES, BANDED_MAX_WIDTH = {integrate.BANDED_MIN_STATES!r}, "
               f"{BANDED_MAX_WIDTH!r}\n\n\n") + "\n\n\n".join(
        _without_classmethods(textwrap.dedent(inspect.getsource(f)).strip("\n")) for f in copied)
    return RUNTIME.replace("@@LIBRARY@@", library)


def _without_classmethods(source: str) -> str:
    """A class's source without its ``@classmethod`` constructors (which read the package,
    e.g. ``ColouredJacobian.of_pattern``): the program builds its objects from baked data."""
    import ast

    tree = ast.parse(source)
    cls = tree.body[0]
    if not isinstance(cls, ast.ClassDef):
        return source
    lines = source.splitlines()
    drop: set[int] = set()
    for node in cls.body:
        if isinstance(node, ast.FunctionDef) and any(isinstance(d, ast.Name) and d.id == "classmethod"
                                                      for d in node.decorator_list):
            first = min(d.lineno for d in node.decorator_list)
            end = node.end_lineno
            assert end is not None  # ast.parse sets every node's end position
            drop.update(range(first - 1, end))
            if end < len(lines) and not lines[end].strip():
                drop.add(end)  # the blank line after it
    return "\n".join(line for k, line in enumerate(lines) if k not in drop)
