"""The fixed part of an emitted program: controller, closed loop, Jacobian, integrator, main.

This text mirrors, statement for statement, the numpy path of
``stlagc_cli.simulation.controller.ClosedLoop`` and ``stlagc_cli.simulation.integrate`` (``simulate``,
``_leavers``). (The library's float path for small teams computes the same numbers bit
for bit.) The sums ``g^T v`` and ``g u``, the integrator loop, its root finder and the
coloured finite difference are not mirrored but copied: ``@@LIBRARY@@`` is replaced by the
source of ``stlagc_cli.simulation.controller.transpose_apply`` and ``apply``,
``stlagc_cli.simulation.jacobian.coloured_difference``, ``stlagc_cli.simulation.integrate.LeanBDF``,
``stlagc_cli.simulation.integrate._root`` and ``stlagc_cli.simulation.integrate._integrate`` (see
:func:`runtime_source`). When the mirrored code changes its arithmetic or its stepping,
change the matching function here (each says what it mirrors); ``tests/test_emit.py``
compares the emitted program's trajectory with ``simulate`` to 1e-6 and fails otherwise.

It reads the generated names: ``N_STATE``, ``N_INPUT``, ``X0``, ``T_EVAL``, ``HORIZON``,
``SOLVER``, ``RTOL``, ``ATOL``, ``NEWTON_TOL``, ``DENSE_JACOBIAN``, ``SATURATION``,
``JACOBIAN``, ``ETA``, ``FAMILIES``, ``GROUPS``, ``PATTERN_ROWS``/``PATTERN_COLS``/``COLOUR``, ``AGENT_IDS`` and ``coupling``.
"""

RUNTIME = r'''
# =====================================================================================
# Helpers of the lowered expressions (mirror stlagc_cli.expr.lowered / stlagc_cli.analysis.psi_robustness)
# =====================================================================================
def _vec(*parts):
    """A vector from scalar parts (exprs op 'vec')."""
    parts = [np.asarray(p, dtype=float) for p in parts]
    shape = np.broadcast_shapes(*(p.shape for p in parts))
    return np.stack([np.broadcast_to(p, shape) for p in parts], axis=-1)


def _soft_min(values):
    """-1/eta ln sum_l exp(-eta P_l) over axis 0, computed stably (Sec. II-A)."""
    if values.shape[0] == 1:
        return values[0]
    m = values.min(axis=0)
    return m - np.log(np.exp(-ETA * (values - m)).sum(axis=0)) / ETA


# =====================================================================================
# The controller of eq. controller and the closed loop (mirror stlagc_cli.simulation.controller)
# =====================================================================================
#: Modulated errors are kept this far inside (-1, 0) when evaluating eps and J.
EDGE = 1e-9


class Group:
    """One task group with an active funnel: its members, leaf columns, robustness, funnel."""

    def __init__(self, index, agents, cols, rho, rho_grad):
        self.index = index
        self.agents = agents
        self.cols = cols
        self.rho = rho
        self.rho_grad = rho_grad
        self.rho_max = RHO_MAX[agents]
        self.gamma_0 = GAMMA_0[agents]
        self.gamma_inf = GAMMA_INF[agents]
        self.l = L[agents]
        self.active = ACTIVE[agents]

    def gamma(self, t):
        """gamma(t) = (gamma_0 - gamma_inf) exp(-l t) + gamma_inf (the funnel of eq. goalineq)."""
        return (self.gamma_0 - self.gamma_inf) * np.exp(-self.l * t) + self.gamma_inf


class Family:
    """A block of agents with the same dynamics: x[x_offset : x_offset + count*n_state]."""

    def __init__(self, x_offset, count, n_state, u_offset, n_input, f, g, input_margin, agent_offset=0):
        self.x_offset, self.count, self.n_state, self.agent_offset = x_offset, count, n_state, agent_offset
        self.u_offset, self.n_input = u_offset, n_input
        self.f, self.g, self.input_margin = f, g, input_margin

    def block(self, v):
        return v[self.x_offset:self.x_offset + self.count * self.n_state].reshape(self.count, self.n_state)

    @property
    def xs(self):
        return slice(self.x_offset, self.x_offset + self.count * self.n_state)

    @property
    def us(self):
        return slice(self.u_offset, self.u_offset + self.count * self.n_input)


EVALUATIONS = [0]


def modulated_errors(x, t):
    """e_j = (rho_j - rho_max_j) / gamma_j(t) for every active task (the funnel is -1 < e_j < 0)."""
    return [np.where(grp.active, (grp.rho(x) - grp.rho_max) / grp.gamma(t), -0.5) for grp in GROUPS]


def weighted_gradient(x, t):
    """sum_j J_j eps_j d rho_j / d x (eqs. eq:epsilon, eq:J), a vector of the size of x."""
    acc = np.zeros(N_STATE)
    for grp in GROUPS:
        rho, grads = grp.rho_grad(x)
        gamma = grp.gamma(t)
        e = np.clip((rho - grp.rho_max) / gamma, -1.0 + EDGE, -EDGE)
        eps = np.log(-(e + 1.0) / e)                # eq. eq:epsilon
        J = -1.0 / (gamma * e * (1.0 + e))          # eq. eq:J
        coef = np.where(grp.active, J * eps, 0.0)
        for cols, g in zip(grp.cols, grads):
            w = coef * g if cols.ndim == 1 else coef[:, None] * g
            acc += np.bincount(cols.ravel(), weights=w.ravel(), minlength=N_STATE)
    return acc


def inputs(x, t, G=None):
    """u_i = -g_i(x_i)^T sum_j (d rho_j / d x_i) J_j eps_j (eq. controller), shape (m,)."""
    grad = weighted_gradient(x, t)
    u = np.empty(N_INPUT)
    for k, fam in enumerate(FAMILIES):
        Gk = fam.g(fam.block(x)) if G is None else G[k]
        u[fam.us] = -transpose_apply(Gk, fam.block(grad)).ravel()
    if SATURATION is not None:
        np.clip(u, SATURATION[0], SATURATION[1], out=u)
    return u


def closed_loop(t, x):
    """x_dot = f(x) + g(x) u(x, t) + h(x)."""
    EVALUATIONS[0] += 1
    G = []
    xdot = coupling(x)
    for fam in FAMILIES:
        X = fam.block(x)
        G.append(fam.g(X))
        xdot[fam.xs] += fam.f(X).ravel()
    u = inputs(x, t, G)
    for k, fam in enumerate(FAMILIES):
        U = u[fam.us].reshape(fam.count, fam.n_input)
        xdot[fam.xs] += apply(G[k], U).ravel()
    return xdot


def input_measures(x):
    """Per family, the signed measure of g (mirror ClosedLoop.input_measures)."""
    return [fam.input_margin(fam.block(x)) for fam in FAMILIES]


def stop_margin(x0):
    """Mirror stlagc_cli.simulation.integrate._stop_margin: funnel margin, and g's measure relative to x0."""
    ref = [np.where(m0 != 0, m0, 1.0) for m0 in input_measures(x0)]
    watched = [k for k, r in enumerate(ref) if np.isfinite(r).any()]
    if not watched:
        return funnel_margin

    def margin(t, x):
        m = input_measures(x)
        worst = min(float(np.min(m[k] / ref[k])) for k in watched if m[k].size)
        return min(funnel_margin(t, x), worst)

    return margin


def funnel_margin(t, x):
    """Smallest normalised distance min(e + 1, -e) of any agent to its funnel bounds."""
    worst = np.inf
    for e in modulated_errors(x, t):
        if e.size:
            worst = min(worst, float(np.min(np.minimum(e + 1.0, -e))))
    return worst


# =====================================================================================
# Graph-coloured finite-difference Jacobian (mirror stlagc_cli.simulation.jacobian.ColouredJacobian)
# =====================================================================================
class ColouredJacobian:
    """d x_dot / d x with the pattern of the graphs, one right-hand side per colour."""

    def __init__(self, fun, dense=False):
        self.fun, self.dense = fun, dense
        self.rows, self.cols, self.colour = PATTERN_ROWS, PATTERN_COLS, COLOUR
        self.n_colours = int(self.colour.max()) + 1 if self.colour.size else 0
        self.shape = (N_STATE, N_STATE)
        self.evaluations = 0

    def __call__(self, t, x):
        self.evaluations += 1
        return coloured_difference(self.fun, t, x, self.colour, self.n_colours, self.rows, self.cols, self.shape,
                                   self.dense)


def pattern():
    return sp.csr_matrix((np.ones(len(PATTERN_ROWS)), (PATTERN_ROWS, PATTERN_COLS)), shape=(N_STATE, N_STATE))


# =====================================================================================
# Integration (stlagc_cli.simulation.integrate._root and _integrate, copied verbatim above; simulate and
# leavers mirror stlagc_cli.simulation.integrate.simulate / _leavers)
# =====================================================================================
@@LIBRARY@@


def leavers(t, x):
    """Ids of the agents at (or past) their funnel bounds (mirror stlagc_cli.simulation.integrate._leavers)."""
    margins = [np.minimum(e + 1.0, -e) for e in modulated_errors(x, t)]
    if not any(m.size for m in margins):
        return []
    worst = max(min(float(m.min()) for m in margins if m.size), 0.0)
    out = []
    for grp, m in zip(GROUPS, margins):
        out.extend(int(AGENT_IDS[grp.agents[k]]) for k in np.flatnonzero(m <= worst + 1e-9))
    return sorted(out)[:10]


def singular(x0, x):
    """Agents whose g measure reached zero or changed sign since x0 (mirror simulate._singular)."""
    out = []
    for fam, m0, m in zip(FAMILIES, input_measures(x0), input_measures(x)):
        with np.errstate(invalid="ignore"):
            bad = np.flatnonzero(np.isfinite(m0) & (m * np.sign(m0) <= 1e-9 * np.abs(m0)))
        out.extend(int(AGENT_IDS[fam.agent_offset + k]) for k in bad[:10])
    return out[:10]


def simulate(x0):
    """The closed-loop run of 'stlagc simulate': (t, x, u, events, stats)."""
    x0 = np.array(x0, dtype=float)
    kwargs = {}
    jac = None
    if SOLVER.__name__ in ("BDF", "Radau", "LSODA") and JACOBIAN == "coloured":
        jac = ColouredJacobian(closed_loop, dense=DENSE_JACOBIAN)
        kwargs["jac"] = jac
    elif SOLVER.__name__ in ("BDF", "Radau", "LSODA") and JACOBIAN == "sparse-fd":
        kwargs["jac_sparsity"] = pattern()
    solver_class = SOLVER
    if SOLVER.__name__ == "BDF":  # stlagc runs BDF as LeanBDF (copied above)
        solver_class = LeanBDF
        if NEWTON_TOL is not None:
            kwargs["newton_tol"] = NEWTON_TOL
    start = time.perf_counter()
    events = []
    if funnel_margin(0.0, x0) <= 0:
        events.append("the initial state is outside a funnel: the synthesis did not hold")
    t, X, stop, steps, solver = _integrate(closed_loop, stop_margin(x0), x0, HORIZON, T_EVAL, solver_class, RTOL,
                                           ATOL, kwargs)
    wall = time.perf_counter() - start
    success = solver.status == "finished" and stop is None
    if solver.status == "failed":
        events.append(f"the solver failed at t = {solver.t:.6g}")
    if stop is not None:
        te, xe = stop
        stuck = singular(x0, xe)
        for agent_id in ([] if stuck else leavers(te, xe)):
            events.append(f"agent {agent_id} left its funnel at t = {te:.6g}")
        for agent_id in stuck:
            events.append(f"agent {agent_id}: g g^T became singular at t = {te:.6g}")
    U = np.empty((len(t), N_INPUT))
    for k in range(len(t)):
        U[k] = inputs(X[k], t[k])
    stats = {"steps": steps, "rhs_evaluations": EVALUATIONS[0],
             "jacobian_evaluations": jac.evaluations if jac is not None else int(getattr(solver, "njev", 0)),
             "wall_time_s": wall, "success": success}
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
        margins = [funnel_margin(tk, xk) for tk, xk in zip(t, X)]
        print(f"{SCENARIO}: {N_AGENTS} agents, {N_STATE} states, {N_INPUT} inputs; "
              f"{SOLVER.__name__} rtol={RTOL:g} atol={ATOL:g}, horizon {HORIZON:g}")
        print(f"{'reached the horizon' if stats['success'] else 'stopped'} at t = {t[-1]:.6g}: "
              f"{len(t)} samples, {stats['steps']} steps, {stats['rhs_evaluations']} RHS evaluations, "
              f"{stats['jacobian_evaluations']} Jacobians, {stats['wall_time_s']:.2f} s")
        if margins:
            print(f"smallest funnel margin min(e + 1, -e) over the samples: {min(margins):.6g}")
        for e in events:
            print(f"event: {e}")
        print(f"wrote {args.out} (t {t.shape}, x {X.shape}, u {U.shape})")
    return 0 if stats["success"] else 1
'''


def runtime_source() -> str:
    """``RUNTIME`` with the library's self-contained numerical functions copied in."""
    import inspect
    import textwrap

    from ..simulation.controller import apply, transpose_apply
    from ..simulation.jacobian import coloured_difference
    from ..simulation.integrate import LeanBDF, _integrate, _root

    library = "\n\n".join(textwrap.dedent(inspect.getsource(f)).strip("\n")
                            for f in (transpose_apply, apply, coloured_difference, LeanBDF, _root, _integrate))
    return RUNTIME.replace("@@LIBRARY@@", library)
